#!/usr/bin/env bash
# scripts/ci/venv.sh NAME: makes or reuses the Python environment NAME, with
# the packages of scripts/ci/requirements/NAME.txt, and prints its folder.
#
# Environments live in the cache, $SPACEWARP_CACHE/venv (by default
# ~/.cache/spacewarp/venv), keyed by the requirement list and the Python
# ($PYTHON, default python3): a change to either makes a new one, and the
# older ones of that NAME are removed. The wheels are kept too, in
# $SPACEWARP_CACHE/wheels (`pip download` reuses a file already there), so
# that a remade environment does not fetch bpy's 374 MB or numpy again: pip's
# own HTTP cache is not to be relied on (behind some proxies it stores
# nothing). An environment is used only once it is complete: a run that
# stopped half-way is redone.
set -euo pipefail
name=$1
here=$(cd "$(dirname "$0")" && pwd)
list="$here/requirements/$name.txt"
[ -f "$list" ] || { echo "venv.sh: no requirement list $list" >&2; exit 2; }
PYTHON="${PYTHON:-python3}"
cache="${SPACEWARP_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/spacewarp}"
key=$({ "$PYTHON" -c 'import sys; print(sys.version); print(sys.base_prefix)'; cat "$list"; } | sha256sum | cut -c1-16)
dir="$cache/venv/$name-$key"
mkdir -p "$cache/venv"
exec 9>"$cache/venv/$name.lock"
flock 9
if [ ! -f "$dir/.complete" ]; then
    rm -rf "$dir"
    "$PYTHON" -m venv "$dir"
    mkdir -p "$cache/wheels"
    "$dir/bin/python" -m pip download --quiet --disable-pip-version-check -d "$cache/wheels" -r "$list" >&2
    "$dir/bin/python" -m pip install --quiet --disable-pip-version-check --no-index \
        --find-links "$cache/wheels" -r "$list" >&2
    touch "$dir/.complete"
fi
for old in "$cache/venv/$name"-*; do
    [ "$old" = "$dir" ] || [ ! -d "$old" ] || rm -rf "$old"
done
printf '%s\n' "$dir"
