#!/usr/bin/env bash
# The adaptive surface's soak test: random modeling sessions on a fine and on
# a coarse start sphere, every check after every gesture, then a summary.
# With no arguments, 1 000 gestures on each: 10 sessions of 100 on the fine
# sphere, 20 of 50 on the coarse one (the two run beside each other, one
# thread each: about three hours for the fine sessions, half an hour for the
# coarse ones, on a 2-core AMD EPYC). `scripts/soak.sh GESTURES [SESSIONS]` runs
# SESSIONS sessions (default 1) of GESTURES gestures on each, with the seeds
# from SOAK_SEED on. The replay of a dumped gesture, `soak_replay`, is run by
# hand: see crates/spacewarp-mesh/tests/soak.rs.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -gt 0 ]; then
    export SOAK_GESTURES="$1" SOAK_SESSIONS="${2:-1}"
fi
RAYON_NUM_THREADS="${RAYON_NUM_THREADS:-1}" \
    cargo test --release -p spacewarp-mesh --test soak -- --ignored --nocapture --test-threads 2 soak_on_a
