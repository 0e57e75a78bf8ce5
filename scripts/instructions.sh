#!/usr/bin/env bash
# Instructions per point of each benchmark recipe's kernel, counted by
# valgrind's callgrind: repeatable where timings move by 10-15 % (the count is
# the same with the other core loaded). One thread; the kernel is everything
# under `Compose::apply_chunk` (the recipe's chunk kernel), divided by the
# points it was given over all of `spacewarp bench`'s runs.
#
#   scripts/instructions.sh [RECIPE.toml ...]   (default: benches/recipes/*.toml)
#
# Needs valgrind (apt-get install valgrind) and python3; builds the release binary.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "needs valgrind (apt-get install valgrind)" >&2; exit 2; }
cargo build --release --locked --bin spacewarp -q
bin="$(cargo metadata --format-version 1 --no-deps --offline | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')/release/spacewarp"
recipes=("$@")
[ ${#recipes[@]} -gt 0 ] || recipes=(benches/recipes/*.toml)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '%-28s %8s %14s %12s\n' recipe points instructions "per point"
for r in "${recipes[@]}"; do
    # Fewer points for the kernels that cost microseconds a point.
    case "$(basename "$r")" in
        dffd_* | soffd_* | surface_axial_*) n=2000 ;;
        wires_* | scodef_*) n=20000 ;;
        *) n=100000 ;;
    esac
    valgrind --tool=callgrind --callgrind-out-file="$out/cg" "$bin" bench --recipe "$r" --points "$n" --threads 1 \
        >/dev/null 2>&1
    callgrind_annotate --tree=caller --inclusive=yes "$out/cg" >"$out/tree" 2>/dev/null
    python3 - "$out/tree" "$n" "$r" <<'EOF'
import re, sys
tree, n, recipe = open(sys.argv[1]).read().splitlines(), int(sys.argv[2]), sys.argv[3]
chunk = 4096  # spacewarp::CHUNK: apply_slice hands the kernel chunks of this size
kernel = "<spacewarp::combine::Compose as spacewarp::deformation::Deformation>::apply_chunk"
for i, line in enumerate(tree):
    if "*" in line and kernel in line:
        ir = int(line.split()[0].replace(",", ""))
        calls = 0
        j = i - 1
        while j >= 0 and "<" in tree[j]:
            m = re.search(r"\((\d+)x\)", tree[j])
            calls += int(m.group(1)) if m else 0
            j -= 1
        per_run = -(-n // chunk)
        runs = calls / per_run
        print(f"{recipe.split('/')[-1]:<28} {n:>8} {ir:>14,} {ir / (runs * n):>12.0f}")
        break
else:
    print(f"{recipe}: no chunk kernel found in the profile", file=sys.stderr)
EOF
done
