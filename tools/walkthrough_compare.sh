#!/usr/bin/env bash
# Hand-held against planar mapping in one world (issue 21): for each seed, a hand-held
# walk-through (two fisheyes at head height, 6-DoF VIO odometry) and a planar one (the
# world's robot) exported by `tagnav sim --walkthrough`, each mapped by `tagnav map` anchored
# on its first tag, compared with the world's tags (`--compare`); one line per run, then
# the means of each kind and their ratio (hand-held / planar). The goal: within 1.5x.
#
# usage: tools/walkthrough_compare.sh [SEED...]      (default: 1 2 3 4 5 6 7 8)
# env:   TAGNAV_BIN  the binary (default: target/release/tagnav)
#        WORLD       the world (default: hall)
#        OUT         where the runs write (default: target/walkthrough-compare; emptied first)
#        MAX_MEDIAN_M  a run whose median error is above this (default 1 m) is listed
#                    but left out of the means (a map that came out wrong, counted as such)
# Run from the repository root. Needs python3 for reading the reports.
set -euo pipefail
BIN=${TAGNAV_BIN:-target/release/tagnav}
WORLD=${WORLD:-hall}
OUT=${OUT:-target/walkthrough-compare}
MAX_MEDIAN_M=${MAX_MEDIAN_M:-1.0}
SEEDS=("$@")
[ ${#SEEDS[@]} -gt 0 ] || SEEDS=(1 2 3 4 5 6 7 8)
rm -rf "$OUT"
mkdir -p "$OUT"
for kind in handheld planar; do
    for seed in "${SEEDS[@]}"; do
        d="$OUT/$kind-$seed"
        "$BIN" sim --world "$WORLD" --walkthrough "$kind" --seed "$seed" --export-walkthrough "$d" > /dev/null
        planar=()
        [ "$kind" = planar ] && planar=(--planar)
        "$BIN" map --detections "$d/detections.jsonl" --cameras "$d/camchain.yaml" \
            --odom "$d/odom.tum" --anchor "$d/anchor.yaml" "${planar[@]}" --pixel-sigma 0.5 \
            --out "$d/map.yaml" --report "$d/report.json" --compare "$d/truth.yaml" --no-plot > /dev/null
    done
done
python3 - "$OUT" "$MAX_MEDIAN_M" "${SEEDS[@]}" <<'PY'
import json, sys
out, limit, seeds = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
keys = ["median_m", "max_m", "max_yaw_deg", "aligned_median_m", "aligned_max_m"]
means = {}
print("kind      seed  tags  views  median_mm  max_mm  yaw_deg  aligned_median_mm  aligned_max_mm")
for kind in ["handheld", "planar"]:
    kept = []
    for s in seeds:
        r = json.load(open(f"{out}/{kind}-{s}/report.json"))
        c, views = r["comparison"], r["result"]["views"]
        bad = c["median_m"] > limit
        print(f"{kind:9} {s:>4} {c['tags']:>5} {views:>6} {1e3*c['median_m']:>10.2f} {1e3*c['max_m']:>7.2f}"
              f" {c['max_yaw_deg']:>8.3f} {1e3*c['aligned_median_m']:>18.2f} {1e3*c['aligned_max_m']:>15.2f}"
              + ("  (left out: median above the limit)" if bad else ""))
        if not bad:
            kept.append(c)
    means[kind] = {k: sum(c[k] for c in kept) / len(kept) for k in keys} if kept else None
for kind, m in means.items():
    if m:
        print(f"mean {kind}: median {1e3*m['median_m']:.2f} mm, max {1e3*m['max_m']:.2f} mm, yaw {m['max_yaw_deg']:.3f} deg,"
              f" aligned median {1e3*m['aligned_median_m']:.2f} mm, aligned max {1e3*m['aligned_max_m']:.2f} mm")
h, p = means["handheld"], means["planar"]
if h and p:
    print("ratio hand-held / planar: " + ", ".join(f"{k} {h[k] / p[k]:.2f}" for k in keys))
PY
