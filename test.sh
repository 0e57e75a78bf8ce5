#!/usr/bin/env bash
# Every test of the project: the Rust workspace's (with the modeler's viewport
# rendering tests where a Vulkan driver is installed), the browser modeler's
# (where Node and Chromium are installed), then the Python package's
# (built once as an abi3 wheel, tested under numpy 2.x and numpy 1.26, the
# one Blender ships), then the Blender extension's under bpy 5.0.1 (Blender as
# a Python module, headless). Python environments go to .venv-np2, .venv-np1
# and .venv-bpy, made on the first run from the package index.
set -euo pipefail
cd "$(dirname "$0")"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-auto}"

cargo test --workspace --locked
# The modeler's viewport rendering tests need a wgpu adapter: a GPU, or Mesa's
# software Vulkan driver (Debian's mesa-vulkan-drivers). On by default where a
# Vulkan driver is installed; SPACEWARP_GPU_TESTS=1 forces them, =0 turns them off.
gpu="${SPACEWARP_GPU_TESTS:-auto}"
if [ "$gpu" = auto ]; then
    gpu=0
    if ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json >/dev/null 2>&1; then gpu=1; fi
fi
if [ "$gpu" = 1 ]; then
    echo "== viewport rendering tests (wgpu)"
    cargo test --locked -p spacewarp-modeler --features gpu-tests --test render
else
    echo "== viewport rendering tests: NOT RUN (no Vulkan driver here; apt-get install mesa-vulkan-drivers, or SPACEWARP_GPU_TESTS=1)"
fi
cargo build --release --locked --bin spacewarp

# The browser modeler (web/): built for wasm32 into web/dist, then driven in
# headless Chromium by playwright-core, its mesh checked against the native
# replay. On by default where Node and Chromium are installed (Debian's
# chromium; .ci/run installs it); SPACEWARP_WEB_TESTS=1 forces it, =0 turns it off.
web="${SPACEWARP_WEB_TESTS:-auto}"
if [ "$web" = auto ]; then
    web=0
    if command -v node >/dev/null && [ -x "${CHROMIUM:-/usr/bin/chromium}" ]; then web=1; fi
fi
if [ "$web" = 1 ]; then
    echo "== browser modeler (wasm32, headless Chromium)"
    web/build.sh
    (cd web/test && npm ci --silent --no-audit --no-fund)
    SPACEWARP_BIN="$PWD/target/release/spacewarp" node web/test/e2e.mjs
else
    echo "== browser modeler test: NOT RUN (needs node and chromium: apt-get install chromium nodejs npm, or SPACEWARP_WEB_TESTS=1)"
fi

PYTHON="${PYTHON:-python3}"
"$PYTHON" -c 'import sys; assert sys.version_info >= (3, 11), "the Python package needs CPython >= 3.11"'

venv() { # venv DIR NUMPY-SPEC
    if [ ! -x "$1/bin/python" ]; then
        "$PYTHON" -m venv "$1"
    fi
    "$1/bin/python" -m pip install --quiet --disable-pip-version-check \
        "$2" pytest "dask[array]" distributed mypy maturin
}
venv .venv-np2 "numpy>=2,<3"
venv .venv-np1 "numpy==1.26.*"
if [ ! -x .venv-bpy/bin/python ]; then
    "$PYTHON" -m venv .venv-bpy
fi
.venv-bpy/bin/python -m pip install --quiet --disable-pip-version-check "numpy==1.26.*" pytest "bpy==5.0.1"

rm -rf target/wheels
.venv-np2/bin/maturin build --release --locked -i .venv-np2/bin/python \
    -m crates/spacewarp-py/Cargo.toml -o target/wheels
wheel=$(ls target/wheels/spacewarp-*.whl)

export SPACEWARP_BIN="$PWD/target/release/spacewarp"
for env in .venv-np2 .venv-np1; do
    "$env/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "$wheel"
    echo "== pytest with $("$env/bin/python" -c 'import numpy; print("numpy", numpy.__version__)')"
    (cd crates/spacewarp-py && "../../$env/bin/python" -m pytest -q tests)
done
.venv-np2/bin/python -m mypy --ignore-missing-imports crates/spacewarp-py/python/spacewarp

echo "== Blender extension under bpy $(.venv-bpy/bin/python -c 'import importlib.metadata as m; print(m.version("bpy"))')"
PYTHON=.venv-np2/bin/python blender/build.sh >/dev/null
(cd blender && ../.venv-bpy/bin/python -m pytest -q tests)
