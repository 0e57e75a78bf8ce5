"""Malformed and hostile files — every file of the fuzzing corpora, the
inputs kept as regressions among them — meet Python as they meet the command
line: a ValueError with the command line's own message, which names the file
(and the line, where the format has lines), and nothing else."""

from __future__ import annotations

import pathlib
import shutil
import subprocess

import pytest
from conftest import ROOT

import spacewarp
from spacewarp import pygem

CORPUS = ROOT / "fuzz" / "corpus"
FORMATS = ("obj", "ply", "stl", "off", "glb", "xyz", "las")
FILES = sorted(p for f in FORMATS for p in (CORPUS / f).iterdir() if p.is_file())


def test_the_corpora_hold_hostile_files() -> None:
    assert sum(p.name.startswith("regression-") for p in FILES) >= 20


@pytest.mark.parametrize("src", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_file_reads_or_raises_what_the_command_line_says(src: pathlib.Path, cli, tmp) -> None:
    path = tmp / f"{src.stem}.{src.parent.name}"
    shutil.copyfile(src, path)
    run = subprocess.run([str(cli), "info", str(path)], capture_output=True, text=True, timeout=60)
    try:
        vertices, faces = spacewarp.read_mesh(path)
    except ValueError as e:
        assert run.returncode == 2, run.stderr
        assert path.name in str(e)
        assert run.stderr.strip() == f"error: {e}"
    else:
        assert run.returncode == 0, run.stderr
        assert vertices.shape[1] == 3 and faces.shape[1] == 3
        assert f"{len(vertices)}" in run.stdout


PRM = sorted((CORPUS / "prm").iterdir())


@pytest.mark.parametrize("src", PRM, ids=lambda p: p.name)
def test_a_prm_file_reads_or_raises_naming_the_file(src: pathlib.Path) -> None:
    ffd = pygem.FFD()
    try:
        ffd.read_parameters(str(src))
    except ValueError as e:
        assert src.name in str(e)
