#!/usr/bin/env python3
"""Checks that the Python crate, resolved alone (as `maturin build` resolves
it), turns on the same features in every dependency it shares with the
workspace's test build. Where one differs, the wheel's build compiles that
dependency again, and everything above it (minutes). Prints what to add to
crates/spacewarp-py/Cargo.toml; exit code 1 when anything differs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def features(*args: str) -> dict[str, set[str]]:
    out = subprocess.run(
        ["cargo", "tree", "--locked", *args, "--prefix", "none", "-f", "{p} [{f}]"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout
    found: dict[str, set[str]] = {}
    for line in out.splitlines():
        m = re.match(r"(\S+ v\S+)(?: \(.*?\))? \[(.*)\]", line.strip())
        if m:
            found.setdefault(m.group(1), set()).update(f for f in m.group(2).split(",") if f)
    return found


def main() -> int:
    alone = features("-p", "spacewarp-py", "-e", "normal,build")
    workspace = features("--workspace", "-e", "normal,build,dev")
    differ = [(p, workspace[p] - f, f - workspace[p]) for p, f in sorted(alone.items()) if p in workspace and workspace[p] != f]
    for package, more, fewer in differ:
        print(f"{package}: the workspace also turns on {sorted(more)}; the Python crate alone {sorted(fewer)}")
    if differ:
        print("turn these on in crates/spacewarp-py/Cargo.toml (its list of shared features)", file=sys.stderr)
        return 1
    print(f"the Python crate shares the workspace's features in all {len(alone)} of its dependencies")
    return 0


if __name__ == "__main__":
    sys.exit(main())
