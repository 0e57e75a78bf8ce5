# Sourced by .ci/run and test.sh (bash): timed stages and their table, where
# cargo puts build outputs, and the cache folder.
#
#   stage NAME CMD [ARG...]      runs CMD in the foreground as the stage NAME
#   stage_bg NAME CMD [ARG...]   starts CMD in the background, its output kept
#   stage_wait NAME              waits for it, prints its output, fails as it did
#   stage_table                  the table of every stage so far
#
# Stages are recorded in $SPACEWARP_STAGES (one line each: name, start, end,
# exit status); the first script that sources this file creates it, prints
# the table when it exits (also on failure: the failing stage is marked) and
# removes it. A script it runs that sources this file too adds its stages to
# the same table.

spacewarp_cache() { # the cache folder: $SPACEWARP_CACHE, else $XDG_CACHE_HOME/spacewarp, else ~/.cache/spacewarp
    printf '%s\n' "${SPACEWARP_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/spacewarp}"
}

target_dir() { # cargo's target folder for the workspace here: CARGO_TARGET_DIR, build.target-dir, or target/
    cargo metadata --format-version 1 --no-deps --offline 2>/dev/null |
        sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p'
}

_stage_now() { date +%s.%N; }

if [ -z "${SPACEWARP_STAGES:-}" ]; then
    SPACEWARP_STAGES=$(mktemp "${TMPDIR:-/tmp}/spacewarp-stages.XXXXXX")
    SPACEWARP_STAGES_T0=$(_stage_now)
    export SPACEWARP_STAGES SPACEWARP_STAGES_T0
    _stage_owner=1
else
    _stage_owner=0
fi
_stage_current=""
_stage_start=""
_stage_bg_pids=()
_stage_bg_dir=$(mktemp -d "${TMPDIR:-/tmp}/spacewarp-bg.XXXXXX")

_stage_record() { # _stage_record NAME START END STATUS
    printf '%s\t%s\t%s\t%s\n' "$1" "$2" "$3" "$4" >>"$SPACEWARP_STAGES"
}

stage() {
    _stage_current=$1
    shift
    echo "== $_stage_current"
    _stage_start=$(_stage_now)
    "$@"
    _stage_record "$_stage_current" "$_stage_start" "$(_stage_now)" 0
    _stage_current=""
}

_stage_key() { printf '%s' "$1" | tr -c 'A-Za-z0-9' '_'; }

stage_bg() {
    local name=$1 key
    shift
    key=$(_stage_key "$name")
    echo "== $name (in the background)"
    (
        trap 'echo $? >"$_stage_bg_dir/$key.rc"; _stage_now >"$_stage_bg_dir/$key.end"' EXIT
        _stage_now >"$_stage_bg_dir/$key.start"
        "$@"
    ) </dev/null >"$_stage_bg_dir/$key.log" 2>&1 &
    _stage_bg_pids+=($!)
    printf '%s\n' "$!" >"$_stage_bg_dir/$key.pid"
}

stage_wait() {
    local name=$1 key rc
    key=$(_stage_key "$name")
    wait "$(cat "$_stage_bg_dir/$key.pid")" || true
    rc=$(cat "$_stage_bg_dir/$key.rc" 2>/dev/null || echo 1)
    echo "== $name (from the background)"
    cat "$_stage_bg_dir/$key.log"
    _stage_record "$name (background)" "$(cat "$_stage_bg_dir/$key.start")" "$(cat "$_stage_bg_dir/$key.end")" "$rc"
    if [ "$rc" != 0 ]; then
        echo "$name failed (exit $rc)" >&2
        return "$rc"
    fi
}

stage_table() {
    local t1
    t1=$(_stage_now)
    echo
    echo "== stages (start and duration in minutes:seconds from the first stage)"
    awk -F '\t' -v t0="$SPACEWARP_STAGES_T0" -v t1="$t1" '
        function fmt(s) { s = int(s + 0.5); return sprintf("%d:%02d", s / 60, s % 60) }
        { n++; name[n] = $1; st[n] = $2 - t0; d[n] = $3 - $2; rc[n] = $4; if (length($1) > w) w = length($1) }
        END {
            if (w < 5) w = 5
            for (i = 2; i <= n; i++)  # by start (background stages are recorded when waited for)
                for (j = i; j > 1 && st[j] < st[j - 1]; j--) {
                    t = name[j]; name[j] = name[j - 1]; name[j - 1] = t
                    t = st[j]; st[j] = st[j - 1]; st[j - 1] = t
                    t = d[j]; d[j] = d[j - 1]; d[j - 1] = t
                    t = rc[j]; rc[j] = rc[j - 1]; rc[j - 1] = t
                }
            printf "%-" w "s  %6s  %6s  %s\n", "stage", "start", "time", "status"
            for (i = 1; i <= n; i++)
                printf "%-" w "s  %6s  %6s  %s\n", name[i], fmt(st[i]), fmt(d[i]), rc[i] == 0 ? "ok" : "FAILED (" rc[i] ")"
            printf "%-" w "s  %6s  %6s\n", "total (wall)", "", fmt(t1 - t0)
        }' "$SPACEWARP_STAGES"
}

_stage_exit() {
    local rc=$?
    local pid
    for pid in "${_stage_bg_pids[@]}"; do
        pkill -TERM -P "$pid" 2>/dev/null || true
        kill "$pid" 2>/dev/null || true
    done
    if [ -n "$_stage_current" ]; then
        _stage_record "$_stage_current" "$_stage_start" "$(_stage_now)" "$rc"
    fi
    rm -rf "$_stage_bg_dir"
    if [ "$_stage_owner" = 1 ]; then
        stage_table
        rm -f "$SPACEWARP_STAGES"
    fi
    exit "$rc"
}
trap _stage_exit EXIT
