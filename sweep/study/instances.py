"""Points of a study's space -> instances (a design on a terrain with a controller) ->
episodes (an instance's randomised trials).

Ids are hashes of canonical SI values, so one point gets one id in any study and in any
key order; seeds are hashes of the study seed and the id.
"""
from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import itertools
import json
import math
import warnings
from typing import Any, Iterator, Mapping

import numpy as np

from models.robot.design import RobotDesign
from models.terrain.base import Terrain
from sweep.study import schema, space
from sweep.study.space import Param

Point = dict[tuple[str, str], Any]  # (table, study key) -> value in study units
SWEPT_TABLES = ("design", "terrain", "controller")


@dataclasses.dataclass(frozen=True)
class Instance:
    """One design on one terrain with one controller setting, all in SI."""

    instance_id: str
    design: RobotDesign
    terrain: Terrain  # built, with every parameter (defaults filled in) in `params`
    controller: dict  # kind, operator and the keys the study sets (SI names)
    group: str  # topology key: instances of a group can share one compiled program
    seed: int


@dataclasses.dataclass(frozen=True)
class Episode:
    """One trial of an instance. Trial 0 is nominal: no friction scaling, no sensor
    noise, no start-yaw error; trials >= 1 draw from [randomize]."""

    episode_id: str  # see episode_id()
    instance: Instance
    trial: int
    seed: int  # for the trial's own random streams (sensor noise)
    friction_scale: float
    sensor_noise: float  # std of the bottom distance sensors' noise [m]
    start_yaw: float  # [rad]

    @property
    def instance_id(self) -> str:
        return self.instance.instance_id

    @property
    def group(self) -> str:
        return self.instance.group


class PointError(ValueError):
    """An expanded point that cannot be built: which table and key, and why."""

    def __init__(self, table: str, key: str, message: str):
        self.table, self.key, self.message = table, key, message
        super().__init__(f"[{table}] {key}: {message}")


def dims(params: Mapping[tuple[str, str], Param]) -> list[tuple[str, str]]:
    """The swept (non-fixed) keys in a canonical order, independent of the file's."""
    return sorted(k for k, p in params.items() if not isinstance(p, space.Fixed))


def grid_size(params: Mapping[tuple[str, str], Param]) -> int:
    return math.prod(len(space.grid_values(params[k])) for k in dims(params))


def points(params: Mapping[tuple[str, str], Param], sampling: str, samples: int,
           seed: int) -> list[Point]:
    """grid: the cartesian product; random / sobol: `samples` quantile vectors (uniform
    draws, or a scrambled Sobol sequence) mapped through each swept param. A `cases`
    row is spread into its keys."""
    fixed = {k: p.value for k, p in params.items() if isinstance(p, space.Fixed)}
    swept = dims(params)
    if sampling == "grid":
        axes = [space.grid_values(params[k]) for k in swept]
        rows = [dict(zip(swept, combo)) for combo in itertools.product(*axes)]
    else:
        if sampling == "random":
            u = np.random.default_rng(seed).random((samples, len(swept)))
        else:
            from scipy.stats import qmc
            with warnings.catch_warnings():  # n not a power of 2: still a valid sequence
                warnings.simplefilter("ignore", UserWarning)
                try:
                    sobol = qmc.Sobol(max(len(swept), 1), scramble=True, rng=seed)
                except TypeError:  # scipy < 1.15 calls it seed
                    sobol = qmc.Sobol(max(len(swept), 1), scramble=True, seed=seed)
                u = sobol.random(samples)
        rows = [{k: space.sample(params[k], float(r[j])) for j, k in enumerate(swept)}
                for r in u]
    return [_spread({**fixed, **row}) for row in rows]


def _spread(point: Point) -> Point:
    out = {}
    for (table, key), value in point.items():
        if key == "cases":
            out.update({(table, k): v for k, v in value})
        else:
            out[(table, key)] = value
    return out


def swept_keys(params: Mapping[tuple[str, str], Param]) -> list[tuple[str, str]]:
    """The keys that vary between points (those inside `cases` included)."""
    out = []
    for table, key in dims(params):
        p = params[(table, key)]
        out += [(table, k) for k, _ in p.values[0]] if isinstance(p, space.Cases) \
            else [(table, key)]
    return out


def build_all(params: Mapping[tuple[str, str], Param], sampling: str, samples: int, seed: int,
              family: str, kind: str) -> list[Instance]:
    """Build and check every point, in order; PointError (its values appended) for the
    first that fails. Grids repeat designs, terrains and controllers, so each is built,
    checked and serialised once."""
    from models.scene import check_placement
    from models.terrain.families import build_terrain
    varying = swept_keys(params)
    designs: dict = {}  # key -> (SI dict, canonical json, RobotDesign)
    terrains: dict = {}  # key -> (SI dict, canonical json, Terrain)
    controllers: dict = {}  # key -> (SI dict, canonical json)
    groups: dict = {}
    out, seen = [], set()
    for pt in points(params, sampling, samples, seed):
        dkey, tkey, ckey = (tuple(sorted((k, v) for (t, k), v in pt.items() if t == table))
                            for table in SWEPT_TABLES)
        try:
            if dkey not in designs:
                design, obj = design_of(pt)
                designs[dkey] = (design, canonical_json(design), obj)
            if tkey not in terrains:
                terrain = terrain_of(pt, family)
                with terrain_errors(family):
                    built = build_terrain(**terrain)
                terrains[tkey] = (terrain, canonical_json(terrain), built)
            if (dkey, tkey) not in groups:
                with terrain_errors(family):
                    check_placement(designs[dkey][2], terrains[tkey][2])
                groups[(dkey, tkey)] = group_of(designs[dkey][0], terrains[tkey][0], kind)
        except PointError as e:
            at = ", ".join(f"{k}={_show(pt[(t, k)])}" for t, k in varying)
            raise PointError(e.table, e.key, e.message + (f" (at {at})" if at else "")) \
                from None
        if ckey not in controllers:
            controller = controller_of(pt, kind)
            controllers[ckey] = (controller, canonical_json(controller))
        (_, dj, design), (_, tj, terrain), (c, cj) = (designs[dkey], terrains[tkey],
                                                      controllers[ckey])
        # the same text as canonical_json({"design": d, "terrain": t, "controller": c})
        iid = short_hash(f'{{"controller":{cj},"design":{dj},"terrain":{tj}}}')
        if iid not in seen:  # random draws over lists can repeat a point
            seen.add(iid)
            out.append(Instance(iid, design, terrain, c, groups[(dkey, tkey)],
                                derive_seed(seed, iid)))
    return out


def _show(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    return str(v)


def _canon(x: Any) -> Any:
    if isinstance(x, float):
        return space.canon(x)
    if isinstance(x, (tuple, list)):
        return [_canon(v) for v in x]
    if isinstance(x, dict):
        return {k: _canon(v) for k, v in x.items()}
    return x


def canonical_json(x: Any) -> str:
    return json.dumps(_canon(x), sort_keys=True, separators=(",", ":"))


def short_hash(text: str, n: int = 12) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:n]


def derive_seed(*parts: object) -> int:
    """A stable 63-bit seed from its parts (fits a signed int64 column)."""
    digest = hashlib.sha256(":".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _table(point: Point, table: str) -> dict[str, Any]:
    return {k: v for (t, k), v in point.items() if t == table}


def design_of(point: Point) -> tuple[dict, Any]:
    """(RobotDesign kwargs in SI with every field, the RobotDesign), or PointError."""
    from models.errors import ParameterError
    try:
        design = RobotDesign.from_degrees(**_table(point, "design"))
    except ParameterError as e:
        raise PointError("design", schema.key_of(schema.design_keys(), e.field),
                         _message(e)) from None
    return dataclasses.asdict(design), design


def terrain_of(point: Point, family: str) -> dict:
    """The family and every parameter in SI (defaults filled in)."""
    keys = schema.terrain_keys(family)
    params = dict(schema.terrain_defaults(family))
    params.update({keys[k].name: schema.to_si(k, v) for k, v in _table(point, "terrain").items()})
    return {"family": family, **params}


@contextlib.contextmanager
def terrain_errors(family: str) -> Iterator[None]:
    """Turn a model builder's ParameterError into a PointError on its [terrain] key."""
    from models.errors import ParameterError
    try:
        yield
    except ParameterError as e:
        raise PointError("terrain", schema.key_of(schema.terrain_keys(family), e.field),
                         _message(e)) from None


def _message(e: Exception) -> str:
    text = str(e)
    field = getattr(e, "field", "")
    return text.removeprefix(f"{field}: ")


def controller_of(point: Point, kind: str) -> dict:
    keys = schema.CONTROLLERS[kind]
    out = {"kind": kind}
    out.update({keys[k].name: schema.to_si(k, v) for k, v in _table(point, "controller").items()})
    return out


def group_of(design: dict, terrain: dict, kind: str) -> str:
    """n_modules, family, the terrain's integer / bool / string parameters and tuple
    lengths, and the controller kind: what fixes the compiled model's shapes."""
    parts = [terrain["family"], f"n_modules={design['n_modules']}"]
    for name, value in sorted(terrain.items()):
        if name == "family" or isinstance(value, float):
            continue
        parts.append(f"len({name})={len(value)}" if isinstance(value, tuple)
                     else f"{name}={value}")
    parts.append(f"controller={kind}")
    return "|".join(parts)


def terrain_values(terrain: Terrain) -> dict:
    """The family and every parameter, as the study resolved them."""
    return {"family": terrain.family, **terrain.params}


def make_instance(design: RobotDesign, terrain: Terrain, controller: dict,
                  study_seed: int) -> Instance:
    """The instance `build_all` makes of these values (the same id and seed)."""
    d, t = dataclasses.asdict(design), terrain_values(terrain)
    iid = short_hash(canonical_json({"design": d, "terrain": t, "controller": controller}))
    return Instance(iid, design, terrain, controller, group_of(d, t, controller["kind"]),
                    derive_seed(study_seed, iid))


def episode_id(instance_id: str, trial: int, seed: int, friction_scale: float,
               sensor_noise: float, start_yaw: float) -> str:
    """What was simulated: trial 0 is the nominal instance (`<instance>-0`); a randomised
    trial's id carries a hash of its draw and seed (`<instance>-<trial>-<draw>`), so two
    studies that randomise differently never share an id for different physics."""
    if trial == 0:
        return f"{instance_id}-0"
    draw = canonical_json({"friction_scale": friction_scale, "sensor_noise": sensor_noise,
                           "start_yaw": start_yaw, "seed": seed})
    return f"{instance_id}-{trial}-{short_hash(draw, 8)}"


def make_episodes(instances: list[Instance], trials: int,
                  randomize: Mapping[str, Param]) -> list[Episode]:
    """Trials of every instance, instance-major. A trial's draws come from its own seed,
    so they do not depend on the other instances or on the number of trials."""
    out = []
    for inst in instances:
        for trial in range(trials):
            seed = derive_seed(inst.seed, trial)
            if trial == 0:
                values = dict(friction_scale=1.0, sensor_noise=0.0, start_yaw=0.0)
            else:
                u = np.random.default_rng(seed).random(2)
                values = dict(
                    friction_scale=float(space.sample(randomize["friction_scale"], u[0])),
                    sensor_noise=float(space.sample(randomize["sensor_noise"], 0.0)),
                    start_yaw=math.radians(space.sample(randomize["start_yaw_deg"], u[1])))
            out.append(Episode(episode_id(inst.instance_id, trial, seed, **values), inst, trial,
                               seed, **values))
    return out
