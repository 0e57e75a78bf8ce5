"""The README's examples run as printed on a fresh clone: its Python snippets
(one after the other, in one namespace, as a reader pastes them) and its
first command-line session."""

from __future__ import annotations

import pathlib
import re
import shlex
import subprocess

import numpy as np
from conftest import ROOT

README = (ROOT / "README.md").read_text()


def blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README, flags=re.S | re.M)


def in_a_fresh_folder(tmp: pathlib.Path) -> None:
    """The repository's examples in `tmp` (the working folder), as in a clone."""
    (tmp / "examples").symlink_to(ROOT / "examples")


def test_every_python_snippet_of_the_readme_runs(tmp_path, monkeypatch) -> None:
    snippets = blocks("python")
    assert len(snippets) >= 3
    monkeypatch.chdir(tmp_path)
    in_a_fresh_folder(tmp_path)
    namespace: dict = {}
    for n, code in enumerate(snippets):
        try:
            exec(compile(code, f"README.md python snippet {n + 1}", "exec"), namespace)
        except Exception as e:  # the snippet, named, with what went wrong
            raise AssertionError(f"README python snippet {n + 1} fails: {e!r}\n{code}") from e
    # What the snippets claim: the inverse round-trips, the mesh was written.
    assert np.abs(namespace["back"] - namespace["points"]).max() < 1e-9
    assert (tmp_path / "out.glb").stat().st_size > 0


def test_the_readmes_command_line_session_runs(cli, tmp_path, monkeypatch) -> None:
    # The first block of `spacewarp …` lines after the quick start.
    session = next(b for b in blocks("sh") if b.lstrip().startswith("spacewarp "))
    monkeypatch.chdir(tmp_path)
    in_a_fresh_folder(tmp_path)
    for line in session.splitlines():
        words = shlex.split(line, comments=True)
        if not words:
            continue
        assert words[0] == "spacewarp", line
        run = subprocess.run([str(cli), *words[1:]], capture_output=True, text=True)
        assert run.returncode == 0, f"{line}: {run.stderr}"
