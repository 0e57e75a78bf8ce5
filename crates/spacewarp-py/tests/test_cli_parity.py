"""Every example recipe through Python gives the command line's output, bit
for bit, on the survey's three test shapes."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from conftest import RECIPES

import spacewarp

SHAPES = {
    "superellipsoid": ["superellipsoid"],
    "icosphere": ["icosphere", "--level", "3"],
    "plane": ["plane"],
}


@pytest.fixture(scope="module")
def shapes(cli, tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("shapes")
    out = {}
    for name, args in SHAPES.items():
        path = d / f"{name}.ply"
        subprocess.run([str(cli), "primitive", *args, "-o", str(path)], check=True, capture_output=True)
        out[name] = path
    return out


@pytest.mark.parametrize("recipe", sorted(RECIPES.glob("*.toml")), ids=lambda p: p.stem)
def test_python_equals_the_cli(recipe, cli, shapes, tmp_path) -> None:
    r = spacewarp.Recipe.load(recipe)
    for name, mesh in shapes.items():
        out = tmp_path / f"{name}.ply"
        run = subprocess.run([str(cli), "apply", str(recipe), str(mesh), "-o", str(out)], capture_output=True, text=True)
        v, f, n = spacewarp.read_mesh(mesh, normals=True)
        assert n is not None
        if run.returncode != 0:
            # The command refused (a surface kind on a point set, say): so must Python.
            with pytest.raises(ValueError):
                spacewarp.deform_mesh(r, v, f, normals=n)
            continue
        cv, cf, cn = spacewarp.read_mesh(out, normals=True)
        dv, df, dn = spacewarp.deform_mesh(r, v, f, normals=n)
        assert np.array_equal(dv, cv) and np.array_equal(df, cf), f"{recipe.stem} on {name}: deform_mesh"
        assert np.array_equal(dn, cn), f"{recipe.stem} on {name}: normals"
        if not r.needs_surface and "adaptive" not in r.to_dict():
            assert np.array_equal(r.apply(v), cv), f"{recipe.stem} on {name}: apply"
            w = v.copy()
            r.apply_inplace(w)
            assert np.array_equal(w, cv), f"{recipe.stem} on {name}: apply_inplace"
