"""The extension's operator on a 10⁶-vertex mesh against the command line's
`apply` of the same recipe on the same points, and Blender's own Simple Deform
(twist) and Lattice modifiers on the same mesh, in one run (medians of 5).

    .venv-bpy/bin/python blender/bench.py     (after blender/build.sh)
"""

from __future__ import annotations

import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent / "tests"))
import conftest  # noqa: E402  (bpy with temporary user folders, the extension installed)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import spacewarp  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
CLI = pathlib.Path(os.environ.get("SPACEWARP_BIN", ROOT / "target" / "release" / "spacewarp"))


def median(f, runs: int = 5) -> float:
    f()
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main() -> None:
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=1000, y_subdivisions=1000, size=2.0)
    obj = bpy.context.active_object
    # Stand the grid up along z so that the twist and the lattice have work everywhere.
    obj.rotation_euler = (np.pi / 2, 0.0, 0.0)
    bpy.ops.object.transform_apply(rotation=True)
    n = len(obj.data.vertices)
    recipe_text = '[[deform]]\nkind = "twist"\naxis = "z"\nrange = [-1.0, 1.0]\nangle_deg = 90.0\n'
    tmp = pathlib.Path(tempfile.mkdtemp())
    (tmp / "twist.toml").write_text(recipe_text)
    results = {"vertices": n}

    results["operator_seconds"] = median(lambda: bpy.ops.object.spacewarp_apply_recipe(filepath=str(tmp / "twist.toml")))

    co = np.empty(n * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    spacewarp.write_mesh(tmp / "grid.ply", co.reshape(-1, 3).astype(np.float64))
    results["cli_apply_seconds"] = median(
        lambda: subprocess.run([str(CLI), "apply", str(tmp / "twist.toml"), str(tmp / "grid.ply"), "-o", str(tmp / "out.ply")], check=True)
    )

    def evaluate() -> None:
        dg = bpy.context.evaluated_depsgraph_get()
        obj.data.update()
        dg.update()
        ev = obj.evaluated_get(dg)
        m = ev.to_mesh()
        ev.to_mesh_clear()
        del m

    obj.shape_key_clear()
    mod = obj.modifiers.new("twist", "SIMPLE_DEFORM")
    mod.deform_method = "TWIST"
    mod.deform_axis = "Z"
    mod.angle = np.pi / 2
    results["simple_deform_seconds"] = median(evaluate)
    obj.modifiers.remove(mod)

    lat_data = bpy.data.lattices.new("lattice")
    lat_data.points_u = lat_data.points_v = lat_data.points_w = 4
    lattice = bpy.data.objects.new("lattice", lat_data)
    bpy.context.scene.collection.objects.link(lattice)
    lattice.scale = (2.2, 2.2, 2.2)
    rng = np.random.default_rng(0)
    for p in lat_data.points:
        p.co_deform = tuple(np.array(p.co) + rng.uniform(-0.05, 0.05, 3))
    mod = obj.modifiers.new("lattice", "LATTICE")
    mod.object = lattice
    results["lattice_seconds"] = median(evaluate)
    results["operator_over_cli"] = results["operator_seconds"] / results["cli_apply_seconds"]
    for k, v in results.items():
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")


if __name__ == "__main__":
    main()
