#!/usr/bin/env bash
# The long fuzz campaign: every target of crates/tagnav-fuzz in turn for SECONDS each
# (default 600), one core, with a resident-memory limit, each target's summary line and its
# peak RSS (/usr/bin/time -v). A failing case is saved in crates/tagnav-fuzz/corpus/<target>/
# (crash-*, hang-*, oom-*): commit it, it becomes a regression input of the smoke test.
#
# usage: tools/fuzz_long.sh [SECONDS] [SEED]        (defaults: 600, 20261221)
# env:   MAX_RSS_MB  resident memory that counts as a failure (default 200: a bad input
#                    must not cost more, issue 24)
# Run from the repository root; builds the release fuzz runner first. 13 targets x 10 min
# is a little over two hours.
set -euo pipefail
SECONDS_EACH=${1:-600}
SEED=${2:-20261221}
MAX_RSS_MB=${MAX_RSS_MB:-200}
cargo build --release -p tagnav-fuzz >&2
BIN=target/release/fuzz
echo "Fuzzed $(date -u '+%Y-%m-%d %H:%M') UTC, $SECONDS_EACH s per target, seed $SEED, memory limit $MAX_RSS_MB MB"
status=0
for t in $("$BIN" list); do
    log=$(mktemp)
    if /usr/bin/time -v "$BIN" "$t" --seconds "$SECONDS_EACH" --seed "$SEED" \
        --max-rss-mb "$MAX_RSS_MB" > "$log.out" 2> "$log"; then
        rc=0
    else
        rc=$?
        status=1
    fi
    peak=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$log")
    echo "$(tail -n 1 "$log.out")  peak ${peak:-?} kB  rc $rc"
    rm -f "$log" "$log.out"
done
exit $status
