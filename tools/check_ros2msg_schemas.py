#!/usr/bin/env python3
"""Checks tagnav's ROS 2 message definitions with an independent parser and decoder.

Reads `crates/tagnav-io/tests/data/ros2msg_definitions.json` (type name -> the
`RosMessage::DEFINITION` text, written by
`TAGNAV_BLESS=1 cargo test -p tagnav-io --test ros_fixture`), parses every definition with
`mcap_ros2._dynamic.generate_dynamic` (the Python `mcap-ros2-support` package, what MCAP
tools use for `ros2msg` schemas) and decodes with it every CDR blob of
`rosbags_fixture.jsonl` (written by `rosbags`, see `tools/ros_fixture.py`), comparing
the decoded top-level field names and a few values with the fixture's.

Run (from the repository root):

    python3 -m venv /tmp/venv-ros && /tmp/venv-ros/bin/pip install mcap-ros2-support==0.6.0
    /tmp/venv-ros/bin/python tools/check_ros2msg_schemas.py

Exits non-zero on the first failure; prints one line per type otherwise.
"""

import json
import sys
from pathlib import Path

from mcap_ros2._dynamic import generate_dynamic

DATA = Path(__file__).resolve().parent.parent / "crates" / "tagnav-io" / "tests" / "data"


def plain(v):
    """A decoded value as JSON-like data (bytes as {"hex": ...}, like the fixture)."""
    if isinstance(v, (bytes, bytearray)):
        return {"hex": bytes(v).hex()}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if hasattr(v, "__slots__"):
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    return v


def close(a, b, path):
    """Fixture value `b` against mcap_ros2's `a` (floats: f32 values compare within 1e-6)."""
    if isinstance(b, dict) and "hex" in b and isinstance(a, list):
        a = {"hex": bytes(a).hex()}
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b), f"{path}: {sorted(a)} != {sorted(b)}"
        for k in b:
            close(a[k], b[k], f"{path}.{k}")
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f"{path}[{i}]")
    elif isinstance(b, float):
        assert abs(a - b) <= 1e-6 * max(1.0, abs(b)), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def main():
    defs = json.loads((DATA / "ros2msg_definitions.json").read_text())
    decoders = {}
    for name, text in sorted(defs.items()):
        decoders[name] = generate_dynamic(name, text)[name]
    print(f"parsed {len(decoders)} definitions")
    checked = {}
    for line in (DATA / "rosbags_fixture.jsonl").read_text().splitlines():
        rec = json.loads(line)
        name = rec["type"]
        msg = decoders[name](bytes.fromhex(rec["cdr"]))
        close(plain(msg), rec["fields"], rec["topic"])
        checked[name] = checked.get(name, 0) + 1
    for name, n in sorted(checked.items()):
        print(f"ok {name}: {n} message(s) decoded with tagnav's definition")
    print(f"{sum(checked.values())} messages of {len(checked)} types decoded; "
          f"{len(decoders) - len(checked)} definitions parsed only")


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print(f"FAIL: {e}", file=sys.stderr)
        sys.exit(1)
