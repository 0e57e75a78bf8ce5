#!/usr/bin/env bash
# Builds the Blender extension: the spacewarp wheel (maturin, abi3 for
# CPython >= 3.11) bundled with the add-on into blender/dist/spacewarp-<version>.zip,
# installable by Edit > Preferences > Get Extensions > Install from Disk.
# SPACEWARP_WHEEL=PATH bundles that wheel instead of building one (test.sh
# passes the one it built and tested).
set -euo pipefail
PYTHON="$(command -v "${PYTHON:-python3}" || echo "${PYTHON:-python3}")"
case "$PYTHON" in /*) ;; *) PYTHON="$PWD/$PYTHON" ;; esac
cd "$(dirname "$0")/.."
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
if [ -n "${SPACEWARP_WHEEL:-}" ]; then
    [ -f "$SPACEWARP_WHEEL" ] || { echo "SPACEWARP_WHEEL: no file $SPACEWARP_WHEEL" >&2; exit 2; }
    mkdir -p "$stage/wheels"
    cp "$SPACEWARP_WHEEL" "$stage/wheels/"
else
    if ! "$PYTHON" -m maturin --version >/dev/null 2>&1; then
        echo "maturin is needed: $PYTHON -m pip install maturin" >&2
        exit 2
    fi
    "$PYTHON" -m maturin build --release --locked -m crates/spacewarp-py/Cargo.toml -o "$stage/wheels" >&2
fi
wheel=$(basename "$(ls "$stage"/wheels/spacewarp-*.whl)")
mkdir -p "$stage/spacewarp"
cp blender/extension/*.py "$stage/spacewarp/"
mv "$stage/wheels" "$stage/spacewarp/wheels"
sed "s|^wheels = .*|wheels = [\"./wheels/$wheel\"]|" blender/extension/blender_manifest.toml > "$stage/spacewarp/blender_manifest.toml"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' blender/extension/blender_manifest.toml)
mkdir -p blender/dist
out="blender/dist/spacewarp-$version.zip"
rm -f "$out"
(cd "$stage/spacewarp" && "$PYTHON" -c "import sys, zipfile, pathlib; z = zipfile.ZipFile(sys.argv[1], 'w', zipfile.ZIP_DEFLATED); [z.write(p, p.as_posix()) for p in sorted(pathlib.Path('.').rglob('*')) if p.is_file()]; z.close()" "$OLDPWD/$out")
echo "$out"
