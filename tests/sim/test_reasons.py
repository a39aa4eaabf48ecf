"""Why an episode ended: the metrics keep the numbers behind each verdict, and the reason
text names them (the joint, the axle, the stuck window)."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from sweep.sim.metrics import Limits, Outcome, TerrainData, TickPhysics, init_metrics, update_metrics
from sweep.sim.reasons import joint_name, reason, reasons, stored_reason

N = 3  # modules: 3 yaw joints, 2 pitch joints, 4 axles
DT = 0.02
TERRAIN = TerrainData(goal_lo=jnp.array([50.0, -1.0, -1.0]), goal_hi=jnp.array([60.0, 1.0, 1.0]),
                      fall_z=jnp.array(-0.5), path=jnp.array([[-1.0, 0.0], [60.0, 0.0],
                                                              [60.0, 0.0], [60.0, 0.0]]))
LIMITS = Limits(joint_stall_torque=jnp.array(8.4), wheel_stall_torque=jnp.array(2.5),
                yaw_limit=jnp.array(1.1), pitch_limit=jnp.array(1.9),
                stuck_time=jnp.array(1.0), stuck_distance=jnp.array(0.02))
AXLES = jnp.array([[0.3, 0.0, 0.05], [0.2, 0.0, 0.05], [0.1, 0.0, 0.05], [0.0, 0.0, 0.05]])


def tick(t, axle_pos=AXLES, joint_torque=None, phi=None):
    zeros = jnp.zeros(2 * N - 1)
    return TickPhysics(
        t=jnp.array(t), dt=jnp.array(DT), axle_pos=axle_pos, qpos=jnp.zeros(7), qvel=jnp.zeros(6),
        body_qvel=jnp.zeros(6), phi=jnp.zeros(N) if phi is None else phi, psi=jnp.zeros(N - 1),
        joint_torque=zeros if joint_torque is None else joint_torque, joint_speed=zeros,
        wheel_torque=jnp.zeros(2), wheel_speed=jnp.zeros(2), wheel_axle=jnp.array([0, 1]),
        wheel_radius=jnp.array(0.05), on_ground=jnp.ones(N + 1, bool),
        heading=jnp.tile(jnp.array([1.0, 0.0]), (N + 1, 1)), ctrl_finite=jnp.array(True))


def run(ticks):
    m = init_metrics(TERRAIN, AXLES)
    for k, tp in enumerate(ticks):
        m = update_metrics(m, TERRAIN, LIMITS, tp, jnp.array(k == len(ticks) - 1))
    return m


def test_joints_are_named_yaw_then_pitch_from_the_head():
    assert [joint_name(i, N) for i in range(2 * N - 1)] == [
        "yaw joint 1", "yaw joint 2", "yaw joint 3", "pitch joint 1", "pitch joint 2"]


def test_a_saturated_joint_is_named_with_its_time():
    torque = jnp.zeros(2 * N - 1).at[N + 1].set(8.3)  # pitch joint 2 at 99 % of stall
    m = run([tick(DT * (k + 1), joint_torque=torque) for k in range(80)])
    assert Outcome(int(m.outcome)) == Outcome.TORQUE_SATURATED
    sat = np.asarray(m.joint_saturated_time)
    assert np.argmax(sat) == N + 1 and sat[N + 1] == pytest.approx(float(m.t_end), abs=DT)
    text = reasons(m, N)[0]
    assert text.startswith("torque_saturated: pitch joint 2 above 95 % of stall for 1.0")
    assert "the tail gained 0.000 m in the last 1.0" in text


def test_a_joint_at_its_limit_is_named():
    phi = jnp.zeros(N).at[1].set(1.09)  # yaw joint 2 within 1 deg of 1.1 rad
    m = run([tick(DT * (k + 1), phi=phi) for k in range(80)])
    assert Outcome(int(m.outcome)) == Outcome.JOINT_LIMIT
    assert reasons(m, N)[0].startswith("joint_limit: yaw joint 2 within 1 deg of its limit")


def test_the_axle_that_fell_is_named():
    low = AXLES.at[2, 2].set(-0.6)
    m = run([tick(DT), tick(2 * DT, axle_pos=low), tick(3 * DT)])
    assert Outcome(int(m.outcome)) == Outcome.FELL and int(m.fell_axle) == 2
    assert reasons(m, N)[0] == "fell: axle 2 dropped below the fall height at 0.04 s"


def test_a_stuck_robot_without_saturation_is_stuck_and_says_what_it_gained():
    m = run([tick(DT * (k + 1)) for k in range(80)])
    assert Outcome(int(m.outcome)) == Outcome.STUCK and int(m.fell_axle) == -1
    assert reasons(m, N)[0].startswith("stuck: the tail gained 0.000 m in the last 1.0")


def test_batched_metrics_give_one_reason_each():
    one = run([tick(DT * (k + 1)) for k in range(80)])
    two = jax_stack([one, one])
    assert reasons(two, N) == reasons(one, N) * 2


def jax_stack(ms):
    import jax
    return jax.tree.map(lambda *x: jnp.stack(x), *ms)


def test_stored_rows_get_the_reason_their_columns_hold():
    assert stored_reason("timeout", 60.0, 1.25) == "timeout at 60.00 s with 1.250 m of progress"
    assert stored_reason("torque_saturated", 30.0, 0.4) == reason("torque_saturated", 30.0, 0.4)
    assert "a joint above 95 % of stall" in stored_reason("torque_saturated", 30.0, 0.4)
