#!/usr/bin/env python3
"""scripts/speed-table.py [--points N] [--runs K] [--threads T] [--write] [RECIPE ...]

Times every example recipe (examples/recipes/*.toml, or the recipes named)
with `spacewarp bench --recipe R --json` on the built-in cloud of N points
(default 10^6), K runs each (default 3), and prints one Markdown table: the
median time, the ratio to a plain copy of the points measured in the same
run, points per second and the SIMD path the CPU picked. With --write the
table replaces the one between the markers in docs/speed.md.

The command is $SPACEWARP_BIN, else target/release/spacewarp, else
target/ci/spacewarp (build one with `cargo build --release -p spacewarp-cli`).
Recipes that move no space (surface deformations: SFD, smoothing) and those
whose run `bench` refuses are listed under the table with the reason.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BEGIN = "<!-- speed-table: begin (scripts/speed-table.py --write) -->"
END = "<!-- speed-table: end -->"


def command() -> str:
    if os.environ.get("SPACEWARP_BIN"):
        return os.environ["SPACEWARP_BIN"]
    for profile in ("release", "ci"):
        p = ROOT / "target" / profile / "spacewarp"
        if p.exists():
            return str(p)
    sys.exit("speed-table.py: no spacewarp command: set SPACEWARP_BIN or `cargo build --release -p spacewarp-cli`")


def cpu() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def bench(exe: str, recipe: pathlib.Path, points: int, threads: int | None) -> dict | str:
    args = [exe, "bench", "--recipe", str(recipe), "--points", str(points), "--json"]
    if threads:
        args += ["--threads", str(threads)]
    run = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    if run.returncode != 0:
        why = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else f"exit {run.returncode}"
        return why.replace(f"{ROOT}/", "")
    return json.loads(run.stdout.strip().splitlines()[-1])


def table(rows: list[tuple[str, str, float, float, float, str]], points: int, threads: int, runs: int) -> str:
    out = [
        f"{points:,} points in [−1, 1]³ (the built-in cloud), {threads} threads, the median of {runs} run{'s' if runs > 1 else ''} of "
        f"`spacewarp bench --recipe examples/recipes/R.toml --points {points} --json`; {cpu()}, {os.cpu_count()} cores.",
        "",
        "| recipe | kind | ms | × copy | M points/s | SIMD path |",
        "|---|---|---|---|---|---|",
    ]
    for name, kind, ms, ratio, mps, simd in rows:
        out.append(f"| `{name}` | {kind} | {ms:.2f} | {ratio:.2f} | {mps:.3g} | {simd} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--write", action="store_true", help="replace the table in docs/speed.md")
    ap.add_argument("recipes", nargs="*", type=pathlib.Path)
    a = ap.parse_args()
    if a.points < 1 or a.runs < 1:
        sys.exit("speed-table.py: --points and --runs must be at least 1")
    exe = command()
    recipes = a.recipes or sorted((ROOT / "examples" / "recipes").glob("*.toml"))
    rows, skipped, threads = [], [], a.threads or os.cpu_count() or 1
    for r in recipes:
        r = r.resolve()
        results = []
        for _ in range(a.runs):
            got = bench(exe, r, a.points, a.threads)
            if isinstance(got, str):
                skipped.append(f"`{r.name}`: {got}")
                break
            results.append(got)
        if len(results) < a.runs:
            continue
        seconds = statistics.median(x["seconds"] for x in results)
        ratio = statistics.median(x["ratio_to_copy"] for x in results)
        threads = results[0]["threads"]
        rows.append((r.name, results[0]["kind"], seconds * 1e3, ratio, a.points / seconds / 1e6, results[0]["simd"]))
        print(f"{r.name}: {seconds * 1e3:.2f} ms, {ratio:.2f}× copy", file=sys.stderr, flush=True)
    text = table(rows, a.points, threads, a.runs)
    if skipped:
        text += "\n\nNot timed (`bench` times space deformations of points):\n" + "\n".join(f"- {s}" for s in skipped)
    print(text)
    if a.write:
        doc = ROOT / "docs" / "speed.md"
        body = doc.read_text()
        if BEGIN not in body or END not in body:
            sys.exit(f"speed-table.py: {doc} has no markers {BEGIN!r} … {END!r}")
        head, rest = body.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        new = f"{head}{BEGIN}\n{text}\n{END}{tail}"
        tmp = doc.with_suffix(".md.tmp")
        tmp.write_text(new)
        tmp.replace(doc)
        print(f"wrote the table into {doc.relative_to(ROOT)}", file=sys.stderr)


if __name__ == "__main__":
    main()
