"""Pytrees shared by every controller: robot geometry, observation, control.

Conventions (paper Fig. 1(a), eq. 2), head = index 0, tail = the highest index:

* ``n`` modules of length ``L = 2 l``. Arc length ``s`` runs along the backbone curve,
  increasing towards the head; the head is at ``s_head`` and the tail at ``s_head - n L``.
* Yaw joint ``i`` (paper i = 1..n) sits at ``s_head - (2i - 1) l``: arrays of yaw
  quantities have shape ``(n,)`` and element ``k`` is paper index ``i = k + 1``.
* Pitch joint ``i`` (paper i = 1..n-1) sits at ``s_head - 2 i l``: shape ``(n - 1,)``.
* Wheel axle ``k`` (k = 0..n) sits at ``s_head - k L``: axle 0 carries the passive,
  low-friction dummy wheels at the head, axles 1..n-1 are coaxial with pitch joint k
  (one active, one passive wheel), axle n is the tail with both wheels active.
* Signs: ``phi_i = -int kappa_yaw ds`` and ``psi_i = -int kappa_pitch ds`` over the
  joint's span (eq. 2). ``kappa_yaw > 0`` turns the curve to the left (+y) as s grows;
  ``kappa_pitch > 0`` bends it down. So ``psi_i > 0`` means the head-side link is pitched
  up relative to the tail-side link (a climbing bend), ``phi_i > 0`` means the tail-side
  link is turned to the left of the head-side one.
* SI units throughout: metres, radians, seconds.
"""
from __future__ import annotations

import jax

from controller_jax.pytree import pytree_dataclass, static_field


@pytree_dataclass
class Geometry:
    """What a controller knows of the robot. Leaves may be batched over designs."""

    link_length: jax.Array  # l [m]
    wheel_radius: jax.Array  # r [m]
    wheel_offset: jax.Array  # l_w: axle centre to wheel centre [m] (eq. 4)
    yaw_limit: jax.Array  # |phi_i| <= yaw_limit [rad]
    pitch_limit: jax.Array  # |psi_i| <= pitch_limit [rad]
    n_modules: int = static_field(default=9)

    @property
    def module_length(self) -> jax.Array:
        return 2.0 * self.link_length


@pytree_dataclass
class Observation:
    """What the robot measures at one control tick."""

    t: jax.Array  # time since start [s]
    phi: jax.Array  # (n,) measured yaw angles [rad]
    psi: jax.Array  # (n-1,) measured pitch angles [rad]
    effort_yaw: jax.Array  # (n,) joint torque [N m]
    effort_pitch: jax.Array  # (n-1,) joint torque [N m]
    bottom_range: jax.Array  # (n+1,) downward distance under each axle [m], -1: no hit
    head_quat: jax.Array  # (4,) head orientation, wxyz
    head_pos: jax.Array  # (3,) head position [m] (an external localisation)


@pytree_dataclass
class Control:
    """What the controller asks of the servos at one control tick."""

    phi: jax.Array  # (n,) yaw targets [rad]
    psi: jax.Array  # (n-1,) pitch targets [rad]
    relax_yaw: jax.Array  # (n,) bool: zero torque on that joint (eq. 5 adaptation)
    relax_pitch: jax.Array  # (n-1,) bool
    wheel_speed: jax.Array  # (n+1, 2) ground speed of the [left, right] wheel [m/s]
