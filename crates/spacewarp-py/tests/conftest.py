"""Shared fixtures: the repository's folders and the command-line binary."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
REFERENCE = pathlib.Path(__file__).resolve().parent / "pygem_reference"
RECIPES = ROOT / "examples" / "recipes"


def reference(name: str) -> list[dict]:
    """The cases of one of PyGeM's reference files."""
    return json.loads((REFERENCE / name).read_text())["cases"]


def target_dir() -> pathlib.Path:
    """Where cargo puts the workspace's builds (CARGO_TARGET_DIR, build.target-dir, or target/)."""
    meta = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps", "--offline"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )
    return pathlib.Path(json.loads(meta.stdout)["target_directory"])


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The `spacewarp` binary: $SPACEWARP_BIN, or the workspace's release build."""
    given = os.environ.get("SPACEWARP_BIN")
    path = pathlib.Path(given) if given else target_dir() / "release" / "spacewarp"
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "spacewarp"], cwd=ROOT, check=True)
    assert path.exists(), f"no spacewarp binary at {path}"
    return path


@pytest.fixture()
def tmp(tmp_path: pathlib.Path) -> pathlib.Path:
    return tmp_path
