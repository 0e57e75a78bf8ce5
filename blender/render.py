"""Renders docs/blender.png: a superellipsoid with a spacewarp shape key
(the twist example recipe), by Cycles on the CPU, headless.

    .venv-bpy/bin/python blender/render.py     (after blender/build.sh)
"""

from __future__ import annotations

import math
import pathlib
import subprocess
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "tests"))
import conftest  # noqa: E402,F401  (bpy with temporary user folders, the extension installed)

import bpy  # noqa: E402

import spacewarp  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main() -> None:
    tmp = pathlib.Path(tempfile.mkdtemp())
    cli = ROOT / "target" / "release" / "spacewarp"
    subprocess.run([str(cli), "primitive", "superellipsoid", "-o", str(tmp / "s.ply")], check=True)
    v, f = spacewarp.read_mesh(tmp / "s.ply")
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    scene = bpy.context.scene
    objs = []
    for k, x in enumerate((-1.6, 1.6)):
        mesh = bpy.data.meshes.new(f"shape{k}")
        mesh.from_pydata(v.tolist(), [], f.tolist())
        mesh.shade_smooth()
        obj = bpy.data.objects.new(f"shape{k}", mesh)
        obj.location = (x, 0.0, 0.0)
        scene.collection.objects.link(obj)
        mat = bpy.data.materials.new(f"m{k}")
        mat.diffuse_color = (0.55, 0.62, 0.72, 1) if k == 0 else (0.85, 0.62, 0.42, 1)
        mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = mat.diffuse_color
        obj.data.materials.append(mat)
        objs.append(obj)
    # The right one gets the shape key, through the operator.
    for o in scene.objects:
        o.select_set(False)
    objs[1].select_set(True)
    bpy.context.view_layer.objects.active = objs[1]
    bpy.ops.object.spacewarp_apply_recipe(filepath=str(ROOT / "examples" / "recipes" / "twist.toml"))
    objs[1].data.shape_keys.key_blocks["twist"].value = 1.0

    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.location = (0.0, -9.0, 1.6)
    cam.rotation_euler = (math.radians(81), 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 4.0
    sun.rotation_euler = (math.radians(40), math.radians(20), math.radians(30))
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.6, 0.62, 0.66, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.5
    scene.world = world
    scene.view_settings.view_transform = "Standard"
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 48
    scene.render.resolution_x, scene.render.resolution_y = 960, 420
    scene.render.filepath = str(ROOT / "docs" / "blender.png")
    bpy.ops.render.render(write_still=True)
    print("wrote", scene.render.filepath)


if __name__ == "__main__":
    main()
