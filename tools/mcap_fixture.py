#!/usr/bin/env python3
"""Writes the MCAP fixtures of tagnav-io's bag reader tests with an independent writer.

Regenerate (from the repository root):

    python3 -m venv /tmp/venv-mcap && /tmp/venv-mcap/bin/pip install mcap==1.6.0
    /tmp/venv-mcap/bin/python tools/mcap_fixture.py crates/tagnav-io/tests/data

Writes mcap_zstd.mcap, mcap_lz4.mcap and mcap_none.mcap (the same messages, chunks
compressed with zstd, lz4 or not at all; small chunks, so several per file) and
mcap_messages.jsonl: one line per message in file order with its topic, sequence, log and
publish time, length and bytes (hex), which the Rust test compares message by message.
Each payload spells its own index (`msg 0042 ...`), so a wrong message is visible by eye.
Message 30 is logged before message 29: readers must deliver file order.
"""

import json
import sys
from pathlib import Path

from mcap.writer import CompressionType, Writer

COUNT = 60
CHANNELS = [
    # topic, schema name, schema encoding, message encoding
    ("/fixture/a", "std_msgs/msg/ByteMultiArray", "ros2msg", "cdr"),
    ("/fixture/b", "std_msgs/msg/ByteMultiArray", "ros2msg", "cdr"),
    ("/fixture/json", "fixture.Json", "jsonschema", "json"),
]


def payload(i: int) -> bytes:
    head = f"msg {i:04d} ".encode()
    return head + bytes((i * 31 + k) % 256 for k in range((i * 37) % 180))


def log_time(i: int) -> int:
    t = 1_700_000_000_000_000_000 + i * 10_000_000
    return t - 15_000_000 if i == 30 else t


def write(path: Path, compression: CompressionType) -> list:
    expected = []
    with path.open("wb") as f:
        w = Writer(f, chunk_size=1024, compression=compression)
        w.start(profile="ros2", library="tools/mcap_fixture.py")
        schema_ids = {}
        channel_ids = []
        for topic, name, senc, menc in CHANNELS:
            if name not in schema_ids:
                data = b"int8[] data" if senc == "ros2msg" else b'{"type":"object"}'
                schema_ids[name] = w.register_schema(name=name, encoding=senc, data=data)
            channel_ids.append(
                w.register_channel(topic=topic, message_encoding=menc, schema_id=schema_ids[name])
            )
        for i in range(COUNT):
            c = i % len(CHANNELS)
            data = payload(i)
            t = log_time(i)
            w.add_message(
                channel_id=channel_ids[c], log_time=t, publish_time=t + 1000 + i,
                data=data, sequence=i,
            )
            expected.append({
                "topic": CHANNELS[c][0], "sequence": i, "log_time": t,
                "publish_time": t + 1000 + i, "len": len(data),
                "hex": data.hex(),
            })
        w.finish()
    return expected


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "crates/tagnav-io/tests/data")
    out.mkdir(parents=True, exist_ok=True)
    expected = None
    for name, c in [("zstd", CompressionType.ZSTD), ("lz4", CompressionType.LZ4),
                    ("none", CompressionType.NONE)]:
        e = write(out / f"mcap_{name}.mcap", c)
        assert expected is None or e == expected
        expected = e
    with (out / "mcap_messages.jsonl").open("w") as f:
        for e in expected:
            f.write(json.dumps(e, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
