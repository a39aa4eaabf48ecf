"""Study files: malformed ones are refused naming table and key; good ones expand
deterministically into instances and episodes."""
from __future__ import annotations

import copy
import math
from pathlib import Path
from unittest.mock import sentinel

import pytest

from models.robot.design import RobotDesign
from models.terrain.families import build_terrain
from sweep.study import space
from sweep.study.instances import make_instance, terrain_values
from sweep.study.load import StudyError, episodes, expand, load_default_study, load_study

REPO = Path(__file__).resolve().parents[2]
# Marks a key to delete; a named sentinel's repr, unlike object()'s address, is the same in
# every xdist worker, so they collect the same test ids.
DROP = sentinel.DROP
BASE = {
    "study": {"name": "t", "seed": 1, "sampling": "grid", "trials": 2},
    "design": {"link_length": [0.0905, 0.1], "wheel_radius": {"min": 0.04, "max": 0.06,
                                                              "step": 0.01}},
    "terrain": {"family": "step", "height": [0.1, 0.2], "riser": True},
    "controller": {"kind": "ftl", "operator": "straight", "speed": 0.25},
    "episode": {"duration": 5.0, "control_dt": 0.02},
}


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if v != v else ("inf" if v > 0 else "-inf")
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"


def dump(doc: dict) -> str:
    top = [f"{k} = {_toml(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [f"[{t}]\n" + "\n".join(f"{k} = {_toml(v)}" for k, v in body.items())
              for t, body in doc.items() if isinstance(body, dict)]
    return "\n".join(top + tables) + "\n"


def variant(**changes) -> dict:
    """BASE with `table__key=value` changes (DROP removes; `table=DROP` a whole table)."""
    doc = copy.deepcopy(BASE)
    for name, value in changes.items():
        table, _, key = name.partition("__")
        if not key:
            doc.pop(table) if value is DROP else doc.__setitem__(table, value)
        elif value is DROP:
            doc[table].pop(key)
        else:
            doc.setdefault(table, {})[key] = value
    return doc


def write(tmp_path: Path, doc: dict | str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else dump(doc))
    return path


def load(tmp_path, **changes):
    return load_study(write(tmp_path, variant(**changes)))


RND = {"study__sampling": "random", "study__samples": 8}
STAIRS = {"terrain": {"family": "stairs", "rises": [0.2, 0.2], "treads": [0.3]}}
BAD = [  # (changes, table, key, words the message must contain)
    ({"desing": {"link_length": 0.1}}, "desing", None, "design"),
    ({"design__wheel_radus": 0.05}, "design", "wheel_radus", "wheel_radius"),
    ({"design__wheel_radius": -0.05}, "design", "wheel_radius", "positive"),
    ({"design__link_length": True}, "design", "link_length", "number"),
    ({"design__link_length": "0.1"}, "design", "link_length", "number"),
    ({"design__link_length": float("nan")}, "design", "link_length", "finite"),
    ({"design__friction": float("inf")}, "design", "friction", "finite"),
    ({"design__link_length": []}, "design", "link_length", "empty"),
    ({"design__link_length": [0.1, 0.1]}, "design", "link_length", "duplicate"),
    ({"design__wheel_radius": {"min": 0.06, "max": 0.04, "step": 0.01}}, "design",
     "wheel_radius", "above max"),
    ({"design__wheel_radius": {"min": 0.04, "max": 0.06, "step": 0.0}}, "design",
     "wheel_radius", "step"),
    ({"design__wheel_radius": {"min": 0.04, "max": 0.06, "step": -0.01}}, "design",
     "wheel_radius", "step"),
    ({"design__wheel_radius": {"min": 0.04, "max": 0.06}}, "design", "wheel_radius", "uniform"),
    ({"design__wheel_radius": {"min": 0.04, "max": 0.06, "stp": 0.01}}, "design",
     "wheel_radius", "step"),
    ({"design__joint_stall_torque": {"distribution": "uniform", "min": 4.0, "max": 14.0}},
     "design", "joint_stall_torque", "random"),
    ({**RND, "design__joint_stall_torque": {"distribution": "normal", "mean": 8.0}}, "design",
     "joint_stall_torque", "std"),
    ({**RND, "design__joint_stall_torque": {"distribution": "uniform", "min": 4.0, "max": 9.0,
                                            "std": 1.0}}, "design", "joint_stall_torque", "std"),
    ({**RND, "design__joint_stall_torque": {"distribution": "gauss", "mean": 8.0, "std": 1.0}},
     "design", "joint_stall_torque", "normal"),
    ({**RND, "design__n_modules": {"distribution": "uniform", "min": 5, "max": 9}}, "design",
     "n_modules", "integer"),
    ({"design__n_modules": 9.0}, "design", "n_modules", "integer"),
    ({"design__n_modules": 1}, "design", "n_modules", "at least 2"),
    ({"design__pitch_limit": 1.5}, "design", "pitch_limit", "pitch_limit_deg"),
    ({"design__pitch_limit_deg": 200.0}, "design", "pitch_limit_deg", "180"),
    ({"design__joint_no_load_rpm": 0.0}, "design", "joint_no_load_rpm", "positive"),
    ({"design__wheel_radius": [0.05, 0.095]}, "design", "wheel_radius", "wheel_radius=0.095"),
    ({"terrain__family": "stap"}, "terrain", "family", "step"),
    ({"terrain__family": DROP}, "terrain", "family", "required"),
    ({"terrain__hieght": 0.3}, "terrain", "hieght", "height"),
    ({"terrain__height": [0.1, -0.1]}, "terrain", "height", "positive"),
    ({"terrain__top_length": 0.05}, "terrain", "top_length", "wheel diameter"),
    ({"terrain": {"family": "stairs", "rises": [0.2, -0.1], "treads": [0.3]}}, "terrain",
     "rises[1]", "positive"),
    ({"terrain": {"family": "stairs", "rises": [0.2, 0.2], "treads": [0.05]}}, "terrain",
     "treads[0]", "wheel"),
    ({"terrain": {"family": "stairs", "rises": 0.2, "treads": []}}, "terrain", "rises", "array"),
    ({"terrain": {"family": "crossing_ramps", "angle_deg": 60.0}}, "terrain", "angle_deg", "45"),
    ({"study__trials": 0}, "study", "trials", "positive"),
    ({"study__seed": -1}, "study", "seed", "zero or positive"),
    ({"study__sampling": "lhs"}, "study", "sampling", "sobol"),
    ({"study__name": DROP}, "study", "name", "required"),
    ({"study__max_instances": 5}, "study", "max_instances", "12 instances"),
    ({**RND, "study__samples": 0}, "study", "samples", "positive"),
    ({"study__sampling": "sobol"}, "study", "samples", "required"),
    ({"study": DROP}, "study", None, "missing"),
    ({"episode__duration": 0.0}, "episode", "duration", "positive"),
    ({"episode__duration": [5.0, 10.0]}, "episode", "duration", "single value"),
    ({"episode__durration": 5.0}, "episode", "durration", "duration"),
    ({"episode__control_dt": 0.0}, "episode", "control_dt", "positive"),
    ({"episode__control_dt": 0.001}, "episode", "control_dt", "below"),
    ({"episode__control_dt": 0.005}, "episode", "control_dt", "multiple"),
    ({"controller__kind": "ftll"}, "controller", "kind", "ftl"),
    ({"controller__turn_radious": 1.0}, "controller", "turn_radious", "turn_radius"),
    ({"controller__operator": "given"}, "controller", "operator", "box_climb"),
    ({"controller__operator": DROP}, "controller", "operator", "required"),
    ({"controller__t_psi": 2.0}, "controller", "t_psi", "unknown"),
    ({"controller__speed": 0.0}, "controller", "speed", "positive"),
    ({"controller__adaptation": 1}, "controller", "adaptation", "true or false"),
    ({"physics__timestep": 0.05}, "physics", "timestep", "10 ms"),
    ({"physics__solver": "pgs"}, "physics", "solver", "newton"),
    ({"physics__iterations": 2.5}, "physics", "iterations", "integer"),
    ({"randomize__friction_scale": [0.9, 1.1]}, "randomize", "friction_scale", "distribution"),
    ({"randomize__friction_scale": {"distribution": "normal", "mean": 1.0, "std": 0.5}},
     "randomize", "friction_scale", "3 std"),
    ({"randomize__sensor_noise": -0.01}, "randomize", "sensor_noise", "zero or positive"),
    ({"physics": 3}, "physics", None, "table"),
    ({"terrain": {**STAIRS["terrain"], "cases": [{"landing": 2.0}, {"start_gap": 0.3}]}}, "terrain",
     "cases", "same keys"),
    ({"terrain": {**STAIRS["terrain"], "cases": [{"rises": [0.2, 0.3]}]}}, "terrain", "rises",
     "both"),
    ({"terrain": {"family": "stairs", "cases": [{"rises": [[0.2], [0.3]], "treads": []}]}},
     "terrain", "rises", "single values"),
    ({"terrain": {"family": "stairs", "cases": [{"rises": [0.2, 0.2], "tred": [0.3]}]}},
     "terrain", "tred", "treads"),
    ({"terrain": {"family": "stairs", "cases": 3}}, "terrain", "cases", "list of tables"),
]


@pytest.mark.parametrize("changes,table,key,words", BAD, ids=[str(b[:2]) for b in BAD])
def test_malformed_study_is_refused_naming_table_and_key(tmp_path, changes, table, key, words):
    with pytest.raises(StudyError) as err:
        load(tmp_path, **changes)
    e = err.value
    assert (e.table, e.key) == (table, key), str(e)
    assert words in str(e)
    text = str(e)
    assert "\n" not in text and text.startswith(f"{tmp_path / 's.toml'}:")
    if key:
        assert f"[{table}] {key}: " in text


@pytest.mark.parametrize("text,words", [
    ("[study\nname = 'x'\n", "syntax"),
    ("[study]\nname = 'x'\nname = 'y'\n", "syntax"),
    ("foo = 1\n" + dump(BASE), "top-level"),
])
def test_unparseable_files_are_refused(tmp_path, text, words):
    with pytest.raises(StudyError, match=words) as err:
        load_study(write(tmp_path, text))
    assert "\n" not in str(err.value)


def test_missing_file_or_folder_is_refused(tmp_path):
    with pytest.raises(StudyError, match="no such study file"):
        load_study(tmp_path / "nope.toml")
    with pytest.raises(StudyError, match="folder"):
        load_study(tmp_path)


def test_smoke_study_loads():
    study = load_study(REPO / "studies" / "smoke.toml")
    inst = expand(study)
    assert len(inst) == 24 and study.trials == 1
    assert sorted({i.terrain.params["height"] for i in inst}) == [0.05, 0.16, 0.27, 0.38, 0.49, 0.6]


def test_grid_counts_and_episodes(tmp_path):
    study = load(tmp_path)
    inst = expand(study)
    assert len(inst) == 2 * 3 * 2 and len({i.instance_id for i in inst}) == 12
    eps = episodes(study, inst)
    assert eps[0].episode_id == f"{inst[0].instance_id}-0"
    assert eps[1].episode_id.startswith(f"{inst[0].instance_id}-1-")
    assert len(eps) == 24
    for i in inst:  # built: the design and terrain the model builders were given
        assert isinstance(i.design, RobotDesign)
        assert i.terrain == build_terrain(**terrain_values(i.terrain))
    assert {i.design.wheel_radius for i in inst} == {0.04, 0.05, 0.06}


def test_episode_ids_name_the_randomised_physics(tmp_path):
    """Two studies that differ only in [randomize] share the nominal trial's id (the same
    physics) and never a randomised trial's."""
    kw = dict(study__trials=3)
    a = episodes(load(tmp_path, **kw))
    b = episodes(load(tmp_path, randomize__friction_scale={"distribution": "uniform",
                                                            "min": 0.5, "max": 0.6}, **kw))
    c = episodes(load(tmp_path, study__seed=7, **kw))  # other seed: other draws
    again = episodes(load(tmp_path, **kw))
    nominal = {e.episode_id for e in a if e.trial == 0}
    assert nominal == {e.episode_id for e in b if e.trial == 0}
    for other in (b, c):
        assert not {e.episode_id for e in a if e.trial} & {e.episode_id for e in other}
    assert [e.episode_id for e in again] == [e.episode_id for e in a]
    assert len({e.episode_id for e in a}) == len(a)


def test_random_and_sobol_counts(tmp_path):
    dist = {"distribution": "uniform", "min": 4.0, "max": 14.0}
    for sampling in ("random", "sobol"):
        study = load(tmp_path, study__sampling=sampling, study__samples=16,
                     design__joint_stall_torque=dist)
        inst = expand(study)
        assert len(inst) == 16
        torques = [i.design.joint_stall_torque for i in inst]
        assert all(4.0 <= t <= 14.0 for t in torques) and len(set(torques)) == 16
        assert {i.design.link_length for i in inst} <= {0.0905, 0.1}
    # lists only: repeated draws collapse, ids stay unique
    inst = expand(load(tmp_path, study__sampling="random", study__samples=40))
    assert len(inst) == 12 and len({i.instance_id for i in inst}) == 12


def test_sobol_depends_on_seed_and_is_stratified(tmp_path):
    dist = {"distribution": "uniform", "min": 0.0, "max": 1.0}
    kw = dict(study__sampling="sobol", study__samples=16, controller__adapt_speed_scale=dist)
    a = [i.controller["adapt_speed_scale"] for i in expand(load(tmp_path, **kw))]
    b = [i.controller["adapt_speed_scale"] for i in expand(load(tmp_path, study__seed=2, **kw))]
    assert a != b
    # 16 Sobol points of one dimension fill the 16 bins [k/16, (k+1)/16) once each
    assert sorted(int(x * 16) for x in a) == list(range(16))


def test_normal_draws_stay_within_three_std(tmp_path):
    dist = {"distribution": "normal", "mean": 8.0, "std": 1.0}
    inst = expand(load(tmp_path, study__sampling="random", study__samples=200,
                       design__joint_stall_torque=dist))
    t = [i.design.joint_stall_torque for i in inst]
    assert 5.0 <= min(t) and max(t) <= 11.0 and abs(sum(t) / len(t) - 8.0) < 0.3


def test_expansion_is_deterministic(tmp_path):
    kw = dict(study__sampling="random", study__samples=10, study__trials=3,
              design__joint_stall_torque={"distribution": "loguniform", "min": 4.0, "max": 14.0},
              randomize__friction_scale={"distribution": "uniform", "min": 0.9, "max": 1.1})
    a, b = load(tmp_path, **kw), load(tmp_path, **kw)
    assert a.study_hash == b.study_hash
    assert expand(a) == expand(b) and episodes(a) == episodes(b)
    c = load(tmp_path, **{**kw, "study__seed": 7})
    assert [i.design for i in expand(c)] != [i.design for i in expand(a)]


def test_ids_ignore_key_order_and_are_shared_between_studies(tmp_path):
    flipped = {t: dict(reversed(list(body.items()))) for t, body in reversed(BASE.items())}
    a, b = load(tmp_path), load_study(write(tmp_path, flipped, "flip.toml"))
    assert a.study_hash == b.study_hash
    assert [(i.instance_id, i.seed) for i in expand(a)] == \
        [(i.instance_id, i.seed) for i in expand(b)]
    # the same point in another study (one value fixed, a default written out) keeps its id
    c = load(tmp_path, study__name="other", design__link_length=0.1, design__wheel_width=0.02)
    ids_a = {(i.design.link_length, i.design.wheel_radius, i.terrain.params["height"]):
             i.instance_id for i in expand(a)}
    for i in expand(c):
        key = (i.design.link_length, i.design.wheel_radius, i.terrain.params["height"])
        assert ids_a[key] == i.instance_id
    assert c.study_hash != a.study_hash
    i = expand(a)[0]  # the id is the hash of the instance's values, however it was built
    assert make_instance(i.design, i.terrain, i.controller, a.seed) == i


def test_range_endpoints_are_inclusive_despite_float_error():
    assert space.Range(0.1, 0.3, 0.1).values == (0.1, 0.2, 0.3)
    heights = space.Range(0.1, 1.1, 0.05).values
    assert len(heights) == 21 and heights[-1] == 1.1 and heights[3] == 0.25
    assert space.Range(0.0, 1.0, 0.3).values == (0.0, 0.3, 0.6, 0.9)  # max off the grid
    assert space.Range(5, 9, 2).values == (5, 7, 9)
    assert all(isinstance(v, int) for v in space.Range(5, 9, 2).values)


def test_study_units_are_converted_to_si(tmp_path):
    study = load(tmp_path, design__pitch_limit_deg=90.0, design__wheel_no_load_rpm=60.0,
                 controller__roll_deg=30.0)
    i = expand(study)[0]
    assert i.design.pitch_limit == pytest.approx(math.pi / 2)
    assert i.design.wheel_no_load_speed == pytest.approx(2 * math.pi)
    assert i.controller["roll"] == pytest.approx(math.pi / 6) and "roll_deg" not in i.controller
    ramps = load(tmp_path, terrain={"family": "crossing_ramps", "angle_deg": 10.0})
    assert expand(ramps)[0].terrain.params["angle"] == pytest.approx(math.radians(10.0))


def test_groups_follow_topology(tmp_path):
    # cases vary rises and treads together (a product would pair 2 rises with 2 treads)
    stairs = {"family": "stairs", "landing": 2.0, "cases": [
        {"rises": [0.2, 0.2], "treads": [0.3]}, {"rises": [0.2, 0.25], "treads": [0.3]},
        {"rises": [0.2, 0.2, 0.2], "treads": [0.3, 0.3]}]}
    inst = expand(load(tmp_path, terrain=stairs))
    assert len(inst) == 3 * 2 * 3
    groups = {i.terrain.params["rises"]: i.group for i in inst}
    assert groups[(0.2, 0.2)] == groups[(0.2, 0.25)] != groups[(0.2, 0.2, 0.2)]
    assert "len(rises)=3" in groups[(0.2, 0.2, 0.2)]
    assert len({i.group for i in expand(load(tmp_path, terrain__riser=[True, False]))}) == 2
    # a list of staircases with a fixed treads array is a plain sweep
    inst = expand(load(tmp_path, terrain={"family": "stairs", "rises": [[0.2, 0.2], [0.25, 0.2]],
                                          "treads": [0.3], "landing": 2.0}))
    assert sorted({i.terrain.params["rises"] for i in inst}) == [(0.2, 0.2), (0.25, 0.2)]


def test_trials_randomise_and_trial_zero_is_nominal(tmp_path):
    study = load(tmp_path, study__trials=4, randomize={
        "friction_scale": {"distribution": "uniform", "min": 0.9, "max": 1.1},
        "sensor_noise": 0.005,
        "start_yaw_deg": {"distribution": "normal", "mean": 0.0, "std": 2.0}})
    eps = episodes(study)[:4]
    assert (eps[0].friction_scale, eps[0].sensor_noise, eps[0].start_yaw) == (1.0, 0.0, 0.0)
    rest = eps[1:]
    assert len({e.friction_scale for e in rest}) == 3 and len({e.start_yaw for e in rest}) == 3
    assert all(0.9 <= e.friction_scale <= 1.1 and e.sensor_noise == 0.005 for e in rest)
    assert all(abs(e.start_yaw) <= math.radians(6.0) for e in rest)
    assert len({e.seed for e in eps}) == 4
    # a trial's draws do not depend on how many trials there are
    fewer = episodes(load(tmp_path, study__trials=2, randomize=study.spec_dict["randomize"]))
    assert fewer[1] == eps[1]


def test_embedded_default_study_matches_the_studies_file():
    packaged = (REPO / "sweep" / "study" / "default_study.toml").read_bytes()
    assert packaged == (REPO / "studies" / "smoke.toml").read_bytes()
    study = load_default_study()
    assert study.name == "smoke" and len(expand(study)) == 24
    assert study.study_hash == load_study(REPO / "studies" / "smoke.toml").study_hash
