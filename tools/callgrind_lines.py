#!/usr/bin/env python3
"""Instructions per source line of a callgrind run, charged through the binary's own
disassembly (so inlined code counts under its own lines, not its caller's).

Usage (DEVELOPERS.md, "Speed work"):

    B=target/release/deps/pipeline-<hash>
    TAGNAV_BENCH_SECONDS=2 valgrind --tool=callgrind --dump-instr=yes \
        --callgrind-out-file=cg.out $B --bench nomatch
    objdump -dl --no-show-raw-insn $B > dis.txt
    python3 tools/callgrind_lines.py cg.out dis.txt --frames 60 --top 40

Prints millions of instructions per frame for each line of this repository's sources
(lines of the standard library are charged to the last line of ours before them, that is
to the loop or call they belong to). Only the profiled binary's own code is counted.
"""

import argparse
import bisect
import collections
import re
import sys


def self_costs(path):
    """Self cost per instruction address of the main object (calls' inclusive costs left out)."""
    costs = collections.Counter()
    objs, obj, last, in_call = {}, None, 0, False
    main = None
    with open(path) as f:
        for line in f:
            if line.startswith(("ob=", "cob=")):
                m = re.match(r"c?ob=\((\d+)\)(?: (.*))?", line.strip())
                if m and m.group(2):
                    objs[m.group(1)] = m.group(2)
                if line.startswith("ob=") and m:
                    obj = objs.get(m.group(1))
                continue
            if line.startswith("cmd:"):
                # The profiled binary: the command's first word.
                main = line.split()[1]
                continue
            if line.startswith("calls="):
                in_call = True
                continue
            if line[:1] in "0123456789+-*":
                parts = line.split()
                a = parts[0]
                if a.startswith("0x"):
                    addr = int(a, 16)
                elif a.startswith("+"):
                    addr = last + int(a[1:])
                elif a.startswith("-"):
                    addr = last - int(a[1:])
                else:
                    addr = last
                last = addr
                if in_call:
                    in_call = False
                    continue
                if obj is not None and obj == main and len(parts) >= 3:
                    costs[addr] += int(parts[2])
    return costs


def line_table(path, root):
    """Sorted instruction addresses and the source line of ours each belongs to."""
    addrs, where, cur = [], [], "?"
    with open(path) as f:
        for line in f:
            m = re.match(r"^\s+([0-9a-f]+):\t", line)
            if m:
                addrs.append(int(m.group(1), 16))
                where.append(cur)
                continue
            m = re.match(r"^(/\S+):(\d+)", line)
            if m and root in m.group(1):
                cur = m.group(1).split(root, 1)[1].lstrip("/") + ":" + m.group(2)
                continue
            if re.match(r"^[0-9a-f]+ <.*>:$", line):
                cur = "?"
    return addrs, where


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("callgrind_out")
    ap.add_argument("objdump_dl")
    ap.add_argument("--frames", type=float, default=60.0, help="divide the counts by this")
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--root", default="/work/main/", help="path prefix of this repository")
    a = ap.parse_args()
    costs = self_costs(a.callgrind_out)
    if not costs:
        sys.exit(f"{a.callgrind_out}: no per-instruction costs (run callgrind with --dump-instr=yes)")
    addrs, where = line_table(a.objdump_dl, a.root)
    if not addrs:
        sys.exit(f"{a.objdump_dl}: no disassembly (objdump -dl of the profiled binary)")
    per_line = collections.Counter()
    for addr, c in costs.items():
        i = bisect.bisect_right(addrs, addr) - 1
        per_line[where[i] if i >= 0 else "?"] += c
    total = sum(costs.values())
    print(f"{total / a.frames / 1e6:.2f} M instructions per frame in all")
    for k, v in per_line.most_common(a.top):
        print(f"{v / a.frames / 1e6:7.2f} M  {k}")


if __name__ == "__main__":
    main()
