#!/usr/bin/env bash
# Fuzzes every target for SECONDS each (default 600): the mesh readers, the
# LAS reader, the chunked point-file streamer, the volume-mesh readers (Gmsh,
# VTK legacy and XML), the recipe parser and builder, and PyGeM .prm files.
# Installs cargo-fuzz from crates.io if it is missing, and runs on the nightly toolchain when rustup
# has one, else on stable with RUSTC_BOOTSTRAP=1 (the sanitizer flags need it).
# New findings land in fuzz/artifacts/<target>/; fix them, then copy the input
# into fuzz/corpus/<target>/ so that the stable smoke test
# (crates/spacewarp-mesh/tests/fuzz_corpus.rs) keeps it fixed.
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_EACH="${1:-600}"
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
toolchain=()
if rustup toolchain list 2>/dev/null | grep -q nightly; then
    toolchain=(+nightly)
else
    export RUSTC_BOOTSTRAP=1
fi
targets=(obj ply stl off glb xyz las msh vtk vtu recipe prm)
# Some targets only: fuzz/run.sh SECONDS ply stl
if [ $# -gt 1 ]; then targets=("${@:2}"); fi
# A recipe may legitimately simulate: the skeleton example's 13 frames take
# 0.8 s natively and 10 to 30 s under the sanitizers (27 s beside a CI run),
# twice (its handles show the simulated bones). 20 s is the recipe target's
# hang limit, 1 s every other's; a timeout counts only if its input is still
# over the limit when timed alone (below), and libFuzzer's slow-unit-* reports
# (inputs over 10 s) are not counted.
limit() { if [ "$1" = recipe ]; then echo 20; else echo 1; fi; }
# The recipe target also starts from every example recipe (read only): a new
# kind's example is a seed without a copy here.
seeds() { if [ "$1" = recipe ]; then echo ../examples/recipes; fi; }
# The las crate's writer closes itself in Drop and panics when that fails, so
# spacewarp_mesh::stream leaks it on an error path (by design, one writer per
# failed file): LeakSanitizer would report each such input.
leaks() { if [ "$1" = las ]; then echo 0; else echo 1; fi; }
# libFuzzer's limit is wall time: on a loaded machine a 10 ms input can pass
# 1 s. So the run goes on past a timeout (-fork=1 -ignore_timeouts=1; crashes
# and memory over 2 GB still stop it), and each timeout's input is timed again
# alone at the end: only those still over the limit count.
printf '%-8s %8s %12s %6s %9s %6s %s\n' target seconds executions ooms timeouts crashes "timeouts confirmed alone"
for t in "${targets[@]}"; do
    mkdir -p "runs/$t" "artifacts/$t"
    rm -f artifacts/"$t"/timeout-*
    ASAN_OPTIONS="detect_leaks=$(leaks "$t")" cargo "${toolchain[@]}" fuzz run -O "$t" "runs/$t" "corpus/$t" $(seeds "$t") -- \
        -fork=1 -ignore_timeouts=1 -ignore_crashes=0 -ignore_ooms=0 -detect_leaks="$(leaks "$t")" \
        -max_total_time="$SECONDS_EACH" -timeout="$(limit "$t")" -rss_limit_mb=2048 -max_len=262144 \
        > "runs/$t.log" 2>&1 || true
    last=$(grep -E '^#[0-9]+:.*oom/timeout/crash' "runs/$t.log" | tail -1 || true)
    execs=$(sed -E 's/^#([0-9]+):.*/\1/' <<<"$last")
    read -r ooms timeouts crashes < <(sed -E 's|.*oom/timeout/crash: ([0-9]+)/([0-9]+)/([0-9]+).*|\1 \2 \3|' <<<"$last") || true
    confirmed=0
    for f in artifacts/"$t"/timeout-*; do
        [ -e "$f" ] || continue
        # The fastest of three runs: the others may have shared the CPU too.
        ms=999999
        for _ in 1 2 3; do
            start=$(date +%s%N)
            timeout 60 "target/x86_64-unknown-linux-gnu/release/$t" "$f" >/dev/null 2>&1 || true
            run=$(( ($(date +%s%N) - start) / 1000000 ))
            [ "$run" -lt "$ms" ] && ms=$run
        done
        if [ "$ms" -gt $(( $(limit "$t") * 1000 )) ]; then confirmed=$((confirmed + 1)); echo "  $f: ${ms} ms alone"; fi
    done
    crash_files=$(find artifacts/"$t" -name 'crash-*' -o -name 'oom-*' | wc -l)
    printf '%-8s %8s %12s %6s %9s %6s %s\n' "$t" "$SECONDS_EACH" "${execs:-?}" "${ooms:-?}" "${timeouts:-?}" "${crashes:-?}" "$confirmed"
    [ "$crash_files" -eq 0 ] || echo "  findings in fuzz/artifacts/$t/: $(ls artifacts/"$t" | grep -v '^timeout-' | tr '\n' ' ')"
done
