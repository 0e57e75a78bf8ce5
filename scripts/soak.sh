#!/usr/bin/env bash
# The adaptive surface's soak test: SESSIONS random sessions (default 1, seeds
# from SOAK_SEED on) of GESTURES gestures each (default 1000) on a fine and on
# a coarse start sphere, every check after every gesture (the replay of a
# dumped gesture, `soak_replay`, is run by hand: see tests/soak.rs).
set -euo pipefail
cd "$(dirname "$0")/.."
SOAK_GESTURES="${1:-1000}" SOAK_SESSIONS="${2:-1}" \
    cargo test --release -p spacewarp-mesh --test soak -- --ignored --nocapture --test-threads 1 soak_on_a
