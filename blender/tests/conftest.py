"""bpy (Blender as a Python module) with its user folders in a temporary
directory, and the spacewarp extension installed from its zip the way a user
installs it (Get Extensions ▸ Install from Disk)."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import tempfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
_home = tempfile.mkdtemp(prefix="spacewarp-blender-")
os.environ["BLENDER_USER_CONFIG"] = os.path.join(_home, "config")
os.environ["BLENDER_USER_SCRIPTS"] = os.path.join(_home, "scripts")
os.environ["BLENDER_USER_EXTENSIONS"] = os.path.join(_home, "extensions")

import bpy  # noqa: E402



def _install() -> None:
    """Installs the zip as a user does; its bundled wheel makes `spacewarp` importable."""
    zip_path = pathlib.Path(os.environ.get("SPACEWARP_BLENDER_ZIP", ROOT / "blender" / "dist" / "spacewarp-0.1.0.zip"))
    if not zip_path.exists():
        raise RuntimeError(f"build the extension first: blender/build.sh (no {zip_path})")
    res = bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo="user_default", enable_on_install=True)
    if res != {"FINISHED"} or not hasattr(bpy.ops.object, "spacewarp_apply_recipe"):
        raise RuntimeError(f"installing {zip_path} failed: {res}")


# At import, before the test modules (which import spacewarp) are collected.
_install()


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    given = os.environ.get("SPACEWARP_BIN")
    if given:
        path = pathlib.Path(given)
    else:
        # Where cargo puts the workspace's builds (CARGO_TARGET_DIR, build.target-dir, or target/).
        meta = subprocess.run(
            ["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
            cwd=ROOT, check=True, capture_output=True, text=True,
        )
        path = pathlib.Path(json.loads(meta.stdout)["target_directory"]) / "release" / "spacewarp"
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "spacewarp"], cwd=ROOT, check=True)
    return path
