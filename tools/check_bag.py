#!/usr/bin/env python3
"""Checks a ROS 2 bag (MCAP) with independent readers: decodes EVERY message.

    python3 -m venv /tmp/venv-mcap && /tmp/venv-mcap/bin/pip install mcap mcap-ros2-support
    /tmp/venv-mcap/bin/python tools/check_bag.py BAG [--expect-topic T ...]

Opens BAG with the Python `mcap` reader, decodes every message with
`mcap_ros2.decoder.DecoderFactory` (ros2msg schemas, CDR messages) and prints a JSON
summary: per topic its type, message count and first/last log time (ns), plus the profile,
the library and the number of failures. Exits 1 if any message fails to decode (the first
failures are listed), if a channel has no ROS 2 schema, or if an --expect-topic is missing
or empty; 2 if the file cannot be read at all.
"""

import argparse
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

MAX_LISTED = 10


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag")
    ap.add_argument("--expect-topic", action="append", default=[], metavar="T")
    args = ap.parse_args()
    factory = DecoderFactory()
    topics = {}
    failures = []
    decoders = {}
    try:
        with open(args.bag, "rb") as f:
            reader = make_reader(f)
            header = reader.get_header()
            for schema, channel, message in reader.iter_messages():
                t = topics.setdefault(channel.topic, {
                    "type": schema.name if schema else None, "count": 0,
                    "first_log_time": None, "last_log_time": None,
                })
                t["count"] += 1
                if t["first_log_time"] is None:
                    t["first_log_time"] = message.log_time
                t["last_log_time"] = message.log_time
                where = f"{channel.topic} message {t['count'] - 1} (log time {message.log_time})"
                if channel.id not in decoders:
                    decoders[channel.id] = (
                        factory.decoder_for(channel.message_encoding, schema) if schema else None
                    )
                decode = decoders[channel.id]
                if decode is None:
                    failures.append(f"{where}: no decoder for encoding "
                                    f"{channel.message_encoding!r} / schema "
                                    f"{schema.encoding if schema else None!r}")
                    continue
                try:
                    decode(message.data)
                except Exception as e:  # any decode failure is reported, not raised
                    failures.append(f"{where}: {type(e).__name__}: {e}")
    except Exception as e:
        print(json.dumps({"bag": args.bag, "error": f"{type(e).__name__}: {e}"}))
        return 2
    missing = [t for t in args.expect_topic if topics.get(t, {}).get("count", 0) == 0]
    print(json.dumps({
        "bag": args.bag, "profile": header.profile, "library": header.library,
        "topics": topics, "messages": sum(t["count"] for t in topics.values()),
        "failures": len(failures), "first_failures": failures[:MAX_LISTED],
        "missing_topics": missing,
    }, indent=2, sort_keys=True))
    return 1 if failures or missing else 0


if __name__ == "__main__":
    sys.exit(main())
