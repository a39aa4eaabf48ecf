"""Batch MJX models of one topology by compiling each design and stacking what differs.

Every instance is compiled by MjSpec on the CPU (milliseconds), so fields MuJoCo derives
at compile time (geom_rbound, geom_aabb, body_subtreemass, *_invweight0, actuator_acc0,
dof_M0, stat.*) are right for each instance by construction, never stale. Leaves equal in
all instances stay unbatched (vmap in_axes None); only the differing ones are stacked.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx


def _getter(path: tuple[Any, ...]):
    """The MjModel attribute chain behind an mjx.Model leaf path, or None."""
    names = []
    for key in path:
        name = getattr(key, "name", None)
        if name == "_impl":  # MJX's backend-specific sub-struct mirrors MjModel names
            continue
        if name is None or name.startswith("_"):
            return None
        names.append(name)

    def get(model: mujoco.MjModel):
        obj = model
        for name in names:
            obj = getattr(obj, name)
        return np.asarray(obj)

    return get


def _check_static(template: mjx.Model, models: Sequence[mujoco.MjModel]) -> None:
    """MJX keeps some fields as static NumPy (part of the compiled program): they must agree,
    or the instances cannot share a program."""
    for f in dataclasses.fields(template):
        value = getattr(template, f.name)
        if not isinstance(value, (np.ndarray, int, float)) or not hasattr(models[0], f.name):
            continue
        ref = np.asarray(getattr(models[0], f.name))
        for k, m in enumerate(models[1:], 1):
            if not np.array_equal(ref, np.asarray(getattr(m, f.name))):
                raise ValueError(f"static model field {f.name} differs between instance 0 and "
                                 f"{k}: they cannot share one compiled program")
    if any(m.nhfield for m in models):  # geom_rbound_hfield is static and per instance
        raise ValueError("height fields are not supported in batched models")


def stack_models(models: Sequence[mujoco.MjModel]) -> tuple[mjx.Model, mjx.Model]:
    """(batched model, vmap in_axes tree) for models compiled from one spec topology."""
    template = mjx.put_model(models[0])
    _check_static(template, models)
    flat, treedef = jax.tree_util.tree_flatten_with_path(template)
    columns: list[list[np.ndarray] | None] = []
    for path, leaf in flat:
        get = _getter(path)
        try:
            values = [get(m) for m in models] if get is not None else None
        except AttributeError:
            values = None
        if values is not None and np.shape(values[0]) != np.shape(leaf):
            if np.size(values[0]) == np.size(leaf):  # e.g. cam_mat0: (n, 9) -> (n, 3, 3)
                values = [np.reshape(v, np.shape(leaf)) for v in values]
            else:
                values = None
        if values is None and jax.tree_util.keystr(path) == "._sizes":
            values = [np.asarray(leaf)]  # array sizes: equal within a topology by definition
        columns.append(values)
    if any(c is None for c in columns) and len(models) > 1:
        # Fields MJX derives itself: put every model once and read them from there.
        put = [[np.asarray(x) for x in jax.tree_util.tree_leaves(mjx.put_model(m))] for m in models]
        columns = [c if c is not None else [p[i] for p in put] for i, c in enumerate(columns)]
    leaves, axes = [], []
    for (_, leaf), values in zip(flat, columns):
        if values is None or all(np.array_equal(values[0], v) for v in values[1:]):
            leaves.append(leaf)
            axes.append(None)
        else:
            leaves.append(jnp.asarray(np.stack(values), dtype=jnp.asarray(leaf).dtype))
            axes.append(0)
    return (jax.tree_util.tree_unflatten(treedef, leaves),
            jax.tree_util.tree_unflatten(treedef, axes))


def unstack(batched: mjx.Model, axes: mjx.Model, index: int) -> mjx.Model:
    """Instance `index` of a batched model, as an unbatched mjx.Model."""
    return jax.tree.map(lambda x, a: x if a is None else x[index], batched, axes,
                        is_leaf=lambda x: x is None)
