#!/usr/bin/env bash
# Every message tagnav writes into a ROS 2 bag decodes with the independent Python readers
# (`mcap` + `mcap-ros2-support`): the raw sensor bag of `sim --export-bag` and the results
# bags of `sim` and `localize --bag`. Run from the repository root after a build; TAGNAV_BIN
# names the binary (default: the release build).
set -euo pipefail
OUT=${1:-target/ci-bags}
rm -rf "$OUT"
mkdir -p "$OUT"
python3 -m venv "$OUT/venv"
"$OUT/venv/bin/pip" install --quiet mcap==1.6.0 mcap-ros2-support==0.6.0
T=${TAGNAV_BIN:-./target/release/tagnav}
$T sim --duration 3 --out "$OUT/sim" --export-bag "$OUT/run.mcap" > "$OUT/sim.txt"
$T localize --bag "$OUT/run.mcap" --map "$OUT/run.map.yaml" --robot "$OUT/run.robot.yaml" \
    --out "$OUT/loc" > "$OUT/loc.txt"
check() {
    "$OUT/venv/bin/python" tools/check_bag.py "$@" > "$OUT/check.json"
    python3 -c "import json,sys; d=json.load(open('$OUT/check.json')); print(sys.argv[1], d['messages'], 'messages,', len(d['topics']), 'topics, all decoded')" "$1"
}
check "$OUT/run.mcap" --expect-topic /camera/image_raw --expect-topic /camera/camera_info \
    --expect-topic /joint_states --expect-topic /odom --expect-topic /tf --expect-topic /tf_static \
    --expect-topic /scan --expect-topic /ground_truth
for b in "$OUT/sim/tagnav.mcap" "$OUT/loc/tagnav.mcap"; do
    check "$b" --expect-topic /tf --expect-topic /tf_static --expect-topic /tagnav/tagnav/pose \
        --expect-topic /tagnav/thesis/pose --expect-topic /tagnav/tagnav/path \
        --expect-topic /tagnav/detections --expect-topic /tagnav/tag_map \
        --expect-topic /camera/image/compressed --expect-topic /camera/camera_info
done
