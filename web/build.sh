#!/usr/bin/env bash
# Builds the browser modeler into web/dist/: index.html, the .wasm and its
# JavaScript glue. Installs what it needs from the package registries: the
# wasm32 target (rustup) and wasm-bindgen-cli at the version of the
# wasm-bindgen crate in Cargo.lock (crates.io). WASM_OPT=1 also shrinks the
# .wasm with wasm-opt from npm's binaryen package. SPACEWARP_WASM_BINDGEN_OPT
# is the opt-level wasm-bindgen-cli is installed at (default cargo install's;
# at 0 it compiles in half the time and runs in 16 s instead of 2, with the
# same output: CI's choice).
set -euo pipefail
cd "$(dirname "$0")/.."
target=wasm32-unknown-unknown
if ! rustup target list --installed | grep -qx "$target"; then
    rustup target add "$target"
fi
version=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
if ! wasm-bindgen --version 2>/dev/null | grep -qF " $version"; then
    # --locked first; its lock file may name a crate version the registry does not have yet.
    install=(env)
    if [ -n "${SPACEWARP_WASM_BINDGEN_OPT:-}" ]; then
        install+=("CARGO_PROFILE_RELEASE_OPT_LEVEL=$SPACEWARP_WASM_BINDGEN_OPT" CARGO_PROFILE_RELEASE_DEBUG=false)
    fi
    "${install[@]}" cargo install --quiet wasm-bindgen-cli --version "=$version" --locked ||
        "${install[@]}" cargo install --quiet wasm-bindgen-cli --version "=$version"
fi
cargo build --release --locked --target "$target" -p spacewarp-modeler --bin spacewarp-modeler
# Where cargo put it: CARGO_TARGET_DIR, build.target-dir, or target/.
target_dir=$(cargo metadata --format-version 1 --no-deps --offline | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')
rm -rf web/dist
mkdir -p web/dist
wasm-bindgen --target web --no-typescript --out-dir web/dist --out-name spacewarp_modeler \
    "$target_dir/$target/release/spacewarp-modeler.wasm"
wasm=web/dist/spacewarp_modeler_bg.wasm
if [ "${WASM_OPT:-0}" = 1 ]; then
    (cd web && npm install --no-save --silent --no-audit --no-fund binaryen >/dev/null)
    web/node_modules/.bin/wasm-opt -Os --enable-bulk-memory --enable-nontrapping-float-to-int \
        --enable-sign-ext --enable-mutable-globals "$wasm" -o "$wasm.opt"
    mv "$wasm.opt" "$wasm"
fi
cp web/index.html web/dist/
raw=$(stat -c %s "$wasm")
gz=$(gzip -9 -c "$wasm" | wc -c)
echo "web/dist: $(basename "$wasm") $((raw / 1024)) KiB raw, $((gz / 1024)) KiB gzip"
