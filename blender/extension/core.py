"""What the operators do, without the user interface: read a mesh's vertices,
apply a recipe, store the result as shape keys or as a new object.

Vertices travel through ``foreach_get`` / ``foreach_set`` and numpy (float32,
as Blender stores them; the deformation runs in float64).
"""

from __future__ import annotations

import os
from typing import Any

import bpy
import numpy as np
import spacewarp


class RecipeError(Exception):
    """A recipe that cannot be read or applied: the message names the file, line or field."""


def load_recipe(source: str, text: bpy.types.Text | None = None) -> tuple[spacewarp.Recipe, str]:
    """The recipe of a ``.toml`` file, or of a text block when ``text`` is
    given, and its name (the file's stem or the text block's name)."""
    try:
        if text is not None:
            name = os.path.splitext(text.name)[0]
            return spacewarp.Recipe.from_toml(text.as_string()), name
        if not source:
            raise RecipeError("no recipe: choose a .toml file or a text block")
        path = bpy.path.abspath(source)
        return spacewarp.Recipe.load(path), os.path.splitext(os.path.basename(path))[0]
    except ValueError as e:
        where = text.name if text is not None else source
        raise RecipeError(f"{where}: {e}") from None


def changes_topology(recipe: spacewarp.Recipe) -> bool:
    """Surface kinds (SFD) and the adaptive surface make a new mesh."""
    return recipe.needs_surface or "adaptive" in recipe.to_dict()


def vertices(mesh: bpy.types.Mesh) -> np.ndarray:
    """The mesh's vertex positions (its basis shape), (n, 3) float64."""
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def faces(mesh: bpy.types.Mesh) -> np.ndarray:
    """The mesh's faces as triangles, (m, 3) int64 (polygons fanned)."""
    mesh.calc_loop_triangles()
    tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri)
    return tri.reshape(-1, 3).astype(np.int64)


def _to_space(obj: bpy.types.Object, p: np.ndarray, world: bool) -> np.ndarray:
    if not world:
        return p
    m = np.array(obj.matrix_world, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]


def _from_space(obj: bpy.types.Object, p: np.ndarray, world: bool) -> np.ndarray:
    if not world:
        return p
    m = np.linalg.inv(np.array(obj.matrix_world, dtype=np.float64))
    return p @ m[:3, :3].T + m[:3, 3]


def _set_key(obj: bpy.types.Object, name: str, co: np.ndarray) -> bpy.types.ShapeKey:
    """The shape key `name` (made, or replaced when it exists) with positions `co`."""
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    key = obj.data.shape_keys.key_blocks.get(name)
    if key is None:
        key = obj.shape_key_add(name=name, from_mix=False)
    key.data.foreach_set("co", co.astype(np.float32).ravel())
    obj.data.update()
    return key


def deformed_frames(
    obj: bpy.types.Object, recipe: spacewarp.Recipe, name: str, world: bool = False, per_step: bool = False
) -> list[np.ndarray]:
    """``obj``'s basis shape deformed by ``recipe``: one array of positions
    (in the object's coordinates), or one per step when ``per_step``. Nothing
    is written; a point the recipe sends to a non-finite position raises
    :class:`RecipeError` naming it."""
    if obj.type != "MESH":
        raise RecipeError(f"{obj.name} is not a mesh")
    if changes_topology(recipe):
        raise RecipeError(f"{name} changes the topology (surface kind or adaptive surface): it makes a new object")
    p = _to_space(obj, vertices(obj.data), world)
    try:
        frames = recipe.apply_steps(p) if per_step else [recipe.apply(p)]
    except ValueError as e:
        raise RecipeError(f"{name} on {obj.name}: {e}") from None
    out = [_from_space(obj, q, world) for q in frames]
    for q in out:
        # float32 is what Blender keeps: a position beyond its range is refused too.
        if not np.isfinite(q.astype(np.float32)).all():
            i = int(np.flatnonzero(~np.isfinite(q.astype(np.float32)).all(axis=1))[0])
            raise RecipeError(f"{name} on {obj.name}: vertex {i} would move to {q[i].tolist()}, beyond what Blender stores")
    return out


def store_frames(obj: bpy.types.Object, frames: list[np.ndarray], name: str, per_step: bool = False, animate: bool = True) -> list[str]:
    """Stores positions from :func:`deformed_frames` as the shape key
    ``name`` (value 1), or one key per step (``name.001``, …) when
    ``per_step``, keyed so that frame k shows step k. Returns the keys' names."""
    names = []
    keys = []
    for k, q in enumerate(frames):
        key_name = f"{name}.{k + 1:03d}" if per_step else name
        key = _set_key(obj, key_name, q)
        key.value = 0.0 if per_step else 1.0
        names.append(key_name)
        keys.append(key)
    if per_step and animate:
        start = bpy.context.scene.frame_start
        for k, key in enumerate(keys):
            for frame, value in ((start + k - 1, 0.0), (start + k, 1.0), (start + k + 1, 0.0)):
                key.value = value
                key.keyframe_insert("value", frame=frame)
        bpy.context.scene.frame_end = max(bpy.context.scene.frame_end, start + len(keys))
    return names


def apply_to_object(
    obj: bpy.types.Object,
    recipe: spacewarp.Recipe,
    name: str,
    world: bool = False,
    per_step: bool = False,
    animate: bool = True,
) -> list[str]:
    """Stores ``recipe`` applied to ``obj``'s basis shape as the shape key
    ``name`` (value 1), or one key per step (``name.001``, …) when
    ``per_step``, keyed so that frame k shows step k. Returns the keys' names.
    A recipe that changes the topology makes a new object instead (see
    :func:`apply_as_new_object`). On error nothing is written."""
    return store_frames(obj, deformed_frames(obj, recipe, name, world, per_step), name, per_step, animate)


def deformed_mesh(obj: bpy.types.Object, recipe: spacewarp.Recipe, name: str, world: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``obj`` deformed by a recipe that changes the topology: (vertices in
    the object's coordinates, triangles). Nothing is written."""
    p = _to_space(obj, vertices(obj.data), world)
    try:
        v, f = spacewarp.deform_mesh(recipe, p, faces(obj.data))
    except ValueError as e:
        raise RecipeError(f"{name} on {obj.name}: {e}") from None
    return _from_space(obj, v, world), f


def new_object(obj: bpy.types.Object, v: np.ndarray, f: np.ndarray, name: str) -> bpy.types.Object:
    """A new mesh object beside ``obj`` from :func:`deformed_mesh`'s arrays."""
    mesh = bpy.data.meshes.new(f"{obj.data.name} ({name})")
    mesh.vertices.add(len(v))
    mesh.vertices.foreach_set("co", v.astype(np.float32).ravel())
    mesh.loops.add(len(f) * 3)
    mesh.loops.foreach_set("vertex_index", f.astype(np.int32).ravel())
    mesh.polygons.add(len(f))
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(f), 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(f), 3, dtype=np.int32))
    mesh.update(calc_edges=True)
    mesh.validate()
    new = bpy.data.objects.new(f"{obj.name} ({name})", mesh)
    new.matrix_world = obj.matrix_world.copy()
    for c in obj.users_collection:
        c.objects.link(new)
    return new


def apply_as_new_object(obj: bpy.types.Object, recipe: spacewarp.Recipe, name: str, world: bool = False) -> bpy.types.Object:
    """A new mesh object: ``obj`` deformed by a recipe that changes the
    topology (the adaptive surface, surface kinds)."""
    v, f = deformed_mesh(obj, recipe, name, world)
    return new_object(obj, v, f, name)


def handle_segments(recipe: spacewarp.Recipe, obj: bpy.types.Object | None, world: bool = False) -> np.ndarray:
    """The recipe's handles as line segments in world coordinates, (k, 2, 3)."""
    segs = [h["segments"] for h in recipe.handles() if len(h["segments"])]
    if not segs:
        return np.zeros((0, 2, 3))
    s = np.concatenate(segs).reshape(-1, 3)
    if obj is not None and not world:
        s = _to_space(obj, s, True)
    return s.reshape(-1, 2, 3)


def entries(recipe: spacewarp.Recipe) -> list[dict[str, Any]]:
    """The recipe's entries with their parameters, each parameter with the
    catalogue's doc (units) and default."""
    catalogue = {k["name"]: k for k in spacewarp.kinds()}
    out = []
    for e in recipe.to_dict()["deform"]:
        kind = e["kind"]
        info = catalogue.get(kind, {"params": []})
        params = []
        for p in info["params"]:
            params.append({"name": p["name"], "doc": p["doc"], "default": p["default"], "value": e.get(p["name"], p["default"])})
        out.append({"kind": kind, "section": info.get("section", ""), "params": params})
    return out
