"""The spacewarp extension inside Blender (bpy 5.0.1, headless)."""

from __future__ import annotations

import pathlib
import subprocess

import bpy
import numpy as np
import pytest
from conftest import ROOT

import spacewarp

RECIPES = ROOT / "examples" / "recipes"


def fresh_scene() -> None:
    """An empty scene (factory settings would also drop the extension)."""
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    for collection in (bpy.data.meshes, bpy.data.texts, bpy.data.actions, bpy.data.shape_keys):
        for item in list(collection):
            if item.users == 0 or collection is bpy.data.texts:
                collection.remove(item) if hasattr(collection, "remove") else None
    s = bpy.context.scene.spacewarp
    s.entries.clear()
    s.recipe_path = ""
    s.text = None
    bpy.context.scene.frame_start = 1
    bpy.context.scene.frame_end = 250


def mesh_object(cli, shape: list[str], name: str, tmp: pathlib.Path) -> bpy.types.Object:
    """A Blender object of one of the command's primitives."""
    path = tmp / f"{name}.ply"
    subprocess.run([str(cli), "primitive", *shape, "-o", str(path)], check=True, capture_output=True)
    v, f = spacewarp.read_mesh(path)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(v.tolist(), [], f.tolist())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    select(obj)
    return obj


def select(*objs) -> None:
    for o in bpy.context.scene.objects:
        o.select_set(False)
    for o in objs:
        o.select_set(True)
    bpy.context.view_layer.objects.active = objs[0]


def key_co(obj, name: str) -> np.ndarray:
    kb = obj.data.shape_keys.key_blocks[name]
    co = np.empty(len(kb.data) * 3, dtype=np.float32)
    kb.data.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def basis(obj) -> np.ndarray:
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def cli_apply(cli, recipe: pathlib.Path, points: np.ndarray, faces: np.ndarray, tmp: pathlib.Path) -> np.ndarray:
    """The command's output for these (float32-stored) points."""
    src, out = tmp / "in.off", tmp / "out.ply"
    spacewarp.write_mesh(src, points, faces)
    subprocess.run([str(cli), "apply", str(recipe), str(src), "-o", str(out)], check=True, capture_output=True)
    return spacewarp.read_mesh(out)[0]


def _changes_topology(path: pathlib.Path) -> bool:
    r = spacewarp.Recipe.load(path)
    return r.needs_surface or "adaptive" in r.to_dict()


# Recipes that keep the topology become shape keys; the others are tested below.
SPACE_RECIPES = [p for p in sorted(RECIPES.glob("*.toml")) if not _changes_topology(p)]


@pytest.mark.parametrize("recipe", SPACE_RECIPES, ids=lambda p: p.stem)
def test_the_shape_key_equals_the_command_line(recipe, cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["superellipsoid"], "shape", tmp_path)
    before = basis(obj)
    assert bpy.ops.object.spacewarp_apply_recipe(filepath=str(recipe)) == {"FINISHED"}
    keys = obj.data.shape_keys.key_blocks
    assert [k.name for k in keys] == ["Basis", recipe.stem]
    assert keys[recipe.stem].value == 1.0
    assert np.array_equal(basis(obj), before), "the basis shape is untouched"
    expect = cli_apply(cli, recipe, before, np.array([list(p.vertices) for p in obj.data.polygons]), tmp_path)
    assert np.abs(key_co(obj, recipe.stem) - expect).max() < 1e-6


def test_reapplying_replaces_the_key_and_several_objects_get_one_each(cli, tmp_path) -> None:
    fresh_scene()
    a = mesh_object(cli, ["icosphere", "--level", "3"], "a", tmp_path)
    b = mesh_object(cli, ["u-shape"], "b", tmp_path)
    select(a, b)
    twist = RECIPES / "twist.toml"
    for _ in range(2):
        assert bpy.ops.object.spacewarp_apply_recipe(filepath=str(twist)) == {"FINISHED"}
    for o in (a, b):
        assert [k.name for k in o.data.shape_keys.key_blocks] == ["Basis", "twist"]


def test_a_text_block_recipe_in_world_space(cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["icosphere", "--level", "2"], "moved", tmp_path)
    obj.location = (0.5, -0.2, 0.3)
    obj.rotation_euler = (0.3, 0.0, 0.7)
    obj.scale = (1.2, 1.0, 0.8)
    bpy.context.view_layer.update()
    text = bpy.data.texts.new("bend_it.toml")
    text.write((RECIPES / "bend.toml").read_text())
    assert bpy.ops.object.spacewarp_apply_recipe(text_name=text.name, world=True) == {"FINISHED"}
    m = np.array(obj.matrix_world)
    world = basis(obj) @ m[:3, :3].T + m[:3, 3]
    moved = spacewarp.Recipe.load(RECIPES / "bend.toml").apply(world)
    local = (moved - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
    assert np.abs(key_co(obj, "bend_it") - local).max() < 1e-5


def test_one_key_per_step_animates_the_steps(cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["icosphere", "--level", "3"], "s", tmp_path)
    recipe = RECIPES / "sweeper_translate.toml"
    r = spacewarp.Recipe.load(recipe)
    assert bpy.ops.object.spacewarp_apply_recipe(filepath=str(recipe), per_step=True) == {"FINISHED"}
    keys = [k for k in obj.data.shape_keys.key_blocks if k.name != "Basis"]
    assert len(keys) == r.step_count > 2
    assert keys[0].name == "sweeper_translate.001"
    assert np.abs(key_co(obj, keys[-1].name) - r.apply(basis(obj))).max() < 1e-6
    curves = obj.data.shape_keys.animation_data.action.fcurves if hasattr(obj.data.shape_keys.animation_data.action, "fcurves") else None
    scene = bpy.context.scene
    for k in (0, len(keys) // 2, len(keys) - 1):
        scene.frame_set(scene.frame_start + k)
        on = [key.name for key in keys if key.value > 0.5]
        assert on == [keys[k].name], f"frame {scene.frame_current}: {on}"
    del curves


def test_topology_changing_recipes_make_a_new_object(cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["u-shape"], "u", tmp_path)
    n = len(obj.data.vertices)
    assert bpy.ops.object.spacewarp_apply_recipe(filepath=str(RECIPES / "adaptive_twist.toml")) == {"FINISHED"}
    new = bpy.data.objects.get("u (adaptive_twist)")
    assert new is not None and len(new.data.vertices) > n
    assert obj.data.shape_keys is None and len(obj.data.vertices) == n


def test_a_bad_recipe_is_reported_and_the_mesh_is_untouched(cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["icosphere", "--level", "2"], "e", tmp_path)
    before = basis(obj)
    text = bpy.data.texts.new("bad.toml")
    text.write('[[deform]]\nkind = "twist"\naxis = "z"\nrange = [1.0, 0.0]\nangle_deg = 30\n')
    with pytest.raises(RuntimeError, match=r"bad\.toml.*deform\[0\]\.range"):
        bpy.ops.object.spacewarp_apply_recipe(text_name=text.name)
    with pytest.raises(RuntimeError, match="no-such.toml"):
        bpy.ops.object.spacewarp_apply_recipe(filepath="/no/such/no-such.toml")
    assert obj.data.shape_keys is None and np.array_equal(basis(obj), before)


def test_the_operator_takes_part_in_undo() -> None:
    # Blender pushes an undo step for operators with UNDO in their options (the
    # state before the operator); a cancelled one pushes none and changes
    # nothing (test above). Undoing itself needs a window, which bpy as a
    # module does not have (ed.undo's poll fails headless).
    op = bpy.types.OBJECT_OT_spacewarp_apply_recipe
    assert {"REGISTER", "UNDO"} <= set(op.bl_options)


def test_the_panel_edits_parameters_and_reapplies(cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["icosphere", "--level", "3"], "p", tmp_path)
    s = bpy.context.scene.spacewarp
    s.recipe_path = str(RECIPES / "twist.toml")
    assert bpy.ops.object.spacewarp_load_recipe() == {"FINISHED"}
    assert [e.kind for e in s.entries] == ["twist"]
    params = {p.name: p for p in s.entries[0].params}
    assert "angle_deg" in params and "°" in params["angle_deg"].doc or "deg" in params["angle_deg"].doc
    params["angle_deg"].value = "45"
    assert bpy.ops.object.spacewarp_apply_recipe(use_panel=True) == {"FINISHED"}
    edited = spacewarp.Recipe.load(RECIPES / "twist.toml").to_dict()
    edited["deform"][0]["angle_deg"] = 45
    expect = spacewarp.Recipe.from_dict(edited).apply(basis(obj))
    assert np.abs(key_co(obj, "twist") - expect).max() < 1e-6
    params["angle_deg"].value = "nan"
    with pytest.raises(RuntimeError, match=r"deform\[0\]\.angle_deg"):
        bpy.ops.object.spacewarp_apply_recipe(use_panel=True)


def test_handles_become_line_segments_in_world_space(cli, tmp_path) -> None:
    fresh_scene()
    obj = mesh_object(cli, ["icosphere", "--level", "1"], "h", tmp_path)
    obj.location = (1.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    import importlib

    core = importlib.import_module("bl_ext.user_default.spacewarp.core")
    r = spacewarp.Recipe.load(RECIPES / "scodef.toml")
    segs = core.handle_segments(r, obj)
    raw = np.concatenate([h["segments"] for h in r.handles()])
    assert segs.shape == raw.shape and np.allclose(segs, raw + [1.0, 0.0, 0.0])


def test_the_operator_works_from_edit_mode_and_its_key_survives_leaving_it(cli, tmp_path) -> None:
    import bmesh

    fresh_scene()
    obj = mesh_object(cli, ["icosphere", "--level", "2"], "edited", tmp_path)
    bpy.ops.object.mode_set(mode="EDIT")
    # An edit made in Edit Mode, not yet in the mesh's vertices.
    bm = bmesh.from_edit_mesh(obj.data)
    bm.verts.ensure_lookup_table()
    bm.verts[0].co.z += 0.25
    bmesh.update_edit_mesh(obj.data)
    recipe = RECIPES / "twist.toml"
    assert bpy.ops.object.spacewarp_apply_recipe(filepath=str(recipe)) == {"FINISHED"}
    assert bpy.context.mode == "EDIT_MESH", "the operator returns to Edit Mode"
    bpy.ops.object.mode_set(mode="OBJECT")
    edited = basis(obj)
    original = spacewarp.read_mesh(tmp_path / "edited.ply")[0]
    assert abs(edited[0, 2] - original[0, 2] - 0.25) < 1e-6, "the edit reached the mesh"
    expect = spacewarp.Recipe.load(recipe).apply(edited)
    got = key_co(obj, "twist")
    assert np.abs(got - expect).max() < 1e-6, "the key is the recipe of the edited mesh, after leaving Edit Mode"
    assert np.abs(got - edited).max() > 1e-3, "the key is not the basis"


def far_triangle(name: str, far: float) -> bpy.types.Object:
    """A triangle with a vertex `far` along x, at z = 1."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(0.0, 0.0, 0.0), (far, 0.0, 1.0), (0.0, 0.1, 1.0)], [], [(0, 1, 2)])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


# A taper that scales the plane z = 1 by 10^300: a point 10^10 from the axis
# there leaves the range of floating-point numbers.
OVERFLOW = '[[deform]]\nkind = "taper"\naxis = "z"\nrange = [-1.0, 1.0]\nscale = [1.0, 1e300]\n'


def test_a_point_sent_to_infinity_is_refused_and_no_mesh_or_key_is_touched(cli, tmp_path) -> None:
    fresh_scene()
    import mathutils

    fine = mesh_object(cli, ["icosphere", "--level", "1"], "fine", tmp_path)
    # Below the taper's range, where it is the identity: this one would succeed.
    fine.data.transform(mathutils.Matrix.Translation((0.0, 0.0, -3.0)))
    far = far_triangle("far", 1e10)
    select(fine, far)
    text = bpy.data.texts.new("overflow.toml")
    text.write(OVERFLOW)
    before = (basis(fine), basis(far))
    with pytest.raises(RuntimeError, match=r"point 1 \(counted from 0\), at \[10000000000, 0, 1\].*not finite"):
        bpy.ops.object.spacewarp_apply_recipe(text_name=text.name)
    for obj, b in zip((fine, far), before):
        assert obj.data.shape_keys is None, f"{obj.name} got a key"
        assert np.array_equal(basis(obj), b)
