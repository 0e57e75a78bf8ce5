#!/usr/bin/env bash
# Every test of the project: the Rust workspace's (with the modeler's viewport
# rendering tests where a Vulkan driver is installed), the browser modeler's
# (where Node and Chromium are installed), then the Python package's
# (built once as an abi3 wheel, tested under numpy 2.x and numpy 1.26, the
# one Blender ships), then the Blender extension's under bpy 5.0.1 (Blender as
# a Python module, headless). Each stage is timed; a table of them ends the run.
#
# Where things go:
# - Rust builds: where cargo puts them (CARGO_TARGET_DIR, or target/). Every
#   Rust part is compiled once, in the `ci` profile (Cargo.toml): the tests,
#   the `spacewarp` command that the Python, browser and Blender tests drive,
#   and the Python wheel share its artifacts; the browser build is wasm32.
# - Python environments: the cache, ${SPACEWARP_CACHE:-${XDG_CACHE_HOME:-~/.cache}/spacewarp}/venv,
#   one per list in scripts/ci/requirements/, made from the package index on
#   first use (while Rust compiles) and remade when its list changes.
#   `rm -rf ~/.cache/spacewarp` clears them (and .ci/run's caches).
set -euo pipefail
cd "$(dirname "$0")"
. scripts/ci/lib.sh
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-auto}"

PYTHON="${PYTHON:-python3}"
"$PYTHON" -c 'import sys; assert sys.version_info >= (3, 11), "the Python package needs CPython >= 3.11"'
export PYTHON
SPACEWARP_CACHE=$(spacewarp_cache)
export SPACEWARP_CACHE

# The Python environments download and install while Rust compiles.
make_venvs() {
    local name
    for name in np2 np1 bpy; do scripts/ci/venv.sh "$name"; done
}
stage_bg "Python environments" make_venvs

# The browser modeler (web/): built for wasm32 into web/dist, then driven in
# headless Chromium by playwright-core, its mesh checked against the native
# replay. On by default where Node and Chromium are installed (Debian's
# chromium; .ci/run installs it); SPACEWARP_WEB_TESTS=1 forces it, =0 turns it off.
# It is built after the host's tests, not beside them: on 2 cores two
# compiles at once took longer than the two in turn.
web="${SPACEWARP_WEB_TESTS:-auto}"
if [ "$web" = auto ]; then
    web=0
    if command -v node >/dev/null && [ -x "${CHROMIUM:-/usr/bin/chromium}" ]; then web=1; fi
fi
if [ "$web" != 1 ]; then
    echo "== browser modeler test: NOT RUN (needs node and chromium: apt-get install chromium nodejs npm, or SPACEWARP_WEB_TESTS=1)"
fi

profile=ci
target=$(target_dir)
out="$target/$profile"

# The modeler's viewport rendering tests need a wgpu adapter: a GPU, or Mesa's
# software Vulkan driver (Debian's mesa-vulkan-drivers). On by default where a
# Vulkan driver is installed; SPACEWARP_GPU_TESTS=1 forces them, =0 turns them off.
gpu="${SPACEWARP_GPU_TESTS:-auto}"
if [ "$gpu" = auto ]; then
    gpu=0
    if ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json >/dev/null 2>&1; then gpu=1; fi
fi
features=()
if [ "$gpu" = 1 ]; then
    features=(--features spacewarp-modeler/gpu-tests)
    echo "== viewport rendering tests (wgpu): on, among the workspace's tests"
else
    echo "== viewport rendering tests: NOT RUN (no Vulkan driver here; apt-get install mesa-vulkan-drivers, or SPACEWARP_GPU_TESTS=1)"
fi
# One build serves the tests and the `spacewarp` command (cargo test builds
# the binaries its integration tests run).
stage "build: workspace tests and the command ($profile)" \
    cargo test --workspace --locked --profile "$profile" "${features[@]}" --no-run
stage "test: Rust workspace" cargo test --workspace --locked --profile "$profile" "${features[@]}"
export SPACEWARP_BIN="$out/spacewarp"

if [ "$web" = 1 ]; then
    stage "build: browser modeler (wasm32)" web/build.sh
    stage "test: browser modeler (headless Chromium)" \
        bash -c '(cd web/test && npm ci --silent --no-audit --no-fund) && node web/test/e2e.mjs'
fi

stage_wait "Python environments"
np2=$(scripts/ci/venv.sh np2)
np1=$(scripts/ci/venv.sh np1)
bpy=$(scripts/ci/venv.sh bpy)

wheels="$target/wheels"
rm -rf "$wheels"
stage "build: Python wheel ($profile)" \
    "$np2/bin/maturin" build --profile "$profile" --locked -i "$np2/bin/python" \
    -m crates/spacewarp-py/Cargo.toml -o "$wheels"
wheel=$(ls "$wheels"/spacewarp-*.whl)
# The wheel goes into a folder of its own, on PYTHONPATH: the cached
# environments stay as their lists made them.
site="$target/python-site"
rm -rf "$site"
"$np2/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --target "$site" "$wheel"

pytest_under() { # pytest_under VENV
    (cd crates/spacewarp-py && PYTHONPATH="$site" "$1/bin/python" -m pytest -q tests)
}
for env in "$np2" "$np1"; do
    stage "test: Python under $("$env/bin/python" -c 'import numpy; print("numpy", numpy.__version__)')" pytest_under "$env"
done
stage "test: mypy" "$np2/bin/python" -m mypy --ignore-missing-imports crates/spacewarp-py/python/spacewarp

stage "build: Blender extension" env SPACEWARP_WHEEL="$wheel" PYTHON="$np2/bin/python" blender/build.sh
blender_tests() {
    echo "bpy $("$bpy/bin/python" -c 'import importlib.metadata as m; print(m.version("bpy"))')"
    (cd blender && "$bpy/bin/python" -m pytest -q tests)
}
stage "test: Blender extension (bpy)" blender_tests
