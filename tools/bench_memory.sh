#!/usr/bin/env bash
# Peak memory of long simulated runs: the small-arena circle (rendered camera, seed 1) for
# 60 s and 600 s (or the durations given), each run's peak resident set size as
# `/usr/bin/time -v` reports it ("Maximum resident set size"), and each longer run's peak
# against the first's. tagnav's goal (issue 24): a 600 s run within 1.2x of a 60 s one,
# memory bounded by the work in flight, not by the run's length.
#
# usage: tools/bench_memory.sh [DURATION_S...]      (default: 60 600)
# env:   TAGNAV_BIN  the binary (default: target/release/tagnav; build it first with
#                    `cargo build --release -p tagnav`)
#        OUT         where the runs write (default: target/bench-memory; emptied first)
# Run from the repository root. Not a timed test: a 600 s run takes a few minutes.
set -euo pipefail
BIN=${TAGNAV_BIN:-target/release/tagnav}
OUT=${OUT:-target/bench-memory}
DURATIONS=("$@")
[ ${#DURATIONS[@]} -gt 0 ] || DURATIONS=(60 600)
if [ ! -x /usr/bin/time ]; then
    echo "bench_memory: /usr/bin/time (GNU time) is needed: apt-get install -y time" >&2
    exit 1
fi
if [ ! -x "$BIN" ]; then
    echo "bench_memory: no binary at $BIN: cargo build --release -p tagnav (or set TAGNAV_BIN)" >&2
    exit 1
fi
rm -rf "$OUT"
mkdir -p "$OUT"
cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
os=$(. /etc/os-release 2>/dev/null && echo "${PRETTY_NAME:-unknown}")
echo "Measured $(date -u '+%Y-%m-%d %H:%M') UTC on ${cpu:-unknown CPU} ($(nproc) cores), $os, Linux $(uname -r)"
echo "command: $BIN sim --world small-arena --duration D --seed 1 --out DIR   (peak RSS by /usr/bin/time -v)"
printf '%-12s %-14s %-10s %-12s\n' "duration (s)" "peak RSS (MB)" "wall (s)" "against first"
first=""
for d in "${DURATIONS[@]}"; do
    dir="$OUT/sim-$d"
    log="$OUT/time-$d.txt"
    if ! /usr/bin/time -v "$BIN" sim --world small-arena --duration "$d" --seed 1 --out "$dir" \
        > "$OUT/sim-$d.txt" 2> "$log"; then
        echo "bench_memory: the $d s run failed (see $log):" >&2
        tail -n 5 "$log" >&2
        exit 1
    fi
    kb=$(sed -n 's/^[[:space:]]*Maximum resident set size (kbytes): //p' "$log")
    wall=$(sed -n 's/^[[:space:]]*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$log")
    secs=$(echo "$wall" | awk -F: '{ s = 0; for (i = 1; i <= NF; i++) s = s * 60 + $i; printf "%.1f", s }')
    mb=$(awk -v k="$kb" 'BEGIN { printf "%.1f", k / 1000 }')
    if [ -z "$first" ]; then
        first=$kb
        ratio="1x"
    else
        ratio=$(awk -v a="$kb" -v b="$first" 'BEGIN { printf "%.2fx", a / b }')
    fi
    printf '%-12s %-14s %-10s %-12s\n' "$d" "$mb" "$secs" "$ratio"
done
