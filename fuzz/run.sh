#!/usr/bin/env bash
# Fuzzes every target for SECONDS each (default 600): the mesh readers, the
# recipe parser and builder, and PyGeM .prm files. Installs cargo-fuzz from
# crates.io if it is missing, and runs on the nightly toolchain when rustup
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
targets=(obj ply stl off glb xyz recipe prm)
# A recipe may legitimately simulate: the skeleton example's 13 frames take
# 0.8 s natively and several seconds under the sanitizers, twice (its handles
# show the simulated bones): 20 s is the recipe target's hang limit, 1 s every
# other's.
limit() { if [ "$1" = recipe ]; then echo 20; else echo 1; fi; }
for t in "${targets[@]}"; do
    mkdir -p "runs/$t"
    echo "== $t, ${SECONDS_EACH} s"
    # -rss_limit_mb: memory over 2 GB is a finding; -timeout: a run over 1 s is one.
    cargo "${toolchain[@]}" fuzz run -O "$t" "runs/$t" "corpus/$t" -- \
        -max_total_time="$SECONDS_EACH" -timeout="$(limit "$t")" -rss_limit_mb=2048 -max_len=262144 \
        -print_final_stats=1 2>&1 | tee "runs/$t.log" | grep -E "^(#[0-9]+.*DONE|stat::|==|SUMMARY)" || true
done
