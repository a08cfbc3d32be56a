#!/usr/bin/env python3
"""Writes gt.tum and est.tum, the sample trajectories of tagnav's evo parity test.

gt.tum: a robot driving a 1 m radius circle at 0.3 m/s, poses every 0.05 s for 30 s
(601 poses, z = 0, yaw = heading), stamps from 1700000000.0.
est.tum: a noisy estimate of it: every 3rd ground-truth pose dropped, the rest stamped
up to +-4 ms off (so evo's 0.01 s association has work to do), a further 6 poses stamped
30 ms away from any ground-truth stamp (evo drops them), position noise 2 cm (Gaussian),
a slow bias, and the whole estimate carried by a fixed planar transform (0.3 m, -0.2 m,
10 degrees) plus a 0.05 m height offset so that `evo_ape -a` (Umeyama alignment) differs
from the plain APE. Pure Python, seeded: the same files on every run.
"""
import math
import random

rng = random.Random(20261212)
T0 = 1700000000.0
R, V, DT, N = 1.0, 0.3, 0.05, 601


def quat_yaw(yaw):
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def line(t, x, y, z, yaw):
    qx, qy, qz, qw = quat_yaw(yaw)
    return f"{t:.6f} {x:.9f} {y:.9f} {z:.9f} {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}\n"


gt = []
for i in range(N):
    t = T0 + i * DT
    a = V / R * i * DT
    gt.append((t, R * math.cos(a), R * math.sin(a), 0.0, a + math.pi / 2.0))

with open("gt.tum", "w") as f:
    f.write("# timestamp x y z qx qy qz qw\n")
    for p in gt:
        f.write(line(*p))

dx, dy, dth = 0.3, -0.2, math.radians(10.0)
c, s = math.cos(dth), math.sin(dth)
est = []
for i, (t, x, y, z, yaw) in enumerate(gt):
    if i % 3 == 2:
        continue
    ts = t + rng.uniform(-0.004, 0.004)
    bias = 0.03 * math.sin(0.2 * (t - T0))
    ex = x + rng.gauss(0.0, 0.02) + bias
    ey = y + rng.gauss(0.0, 0.02) - 0.5 * bias
    est.append((ts, c * ex - s * ey + dx, s * ex + c * ey + dy, 0.05, yaw + dth + rng.gauss(0.0, 0.02)))
for k in range(6):
    t = T0 + (40 * k + 7) * DT + 0.025  # 25 ms from both neighbours: no match
    est.append((t, 9.0, 9.0, 0.0, 0.0))
est.sort()

with open("est.tum", "w") as f:
    f.write("# timestamp x y z qx qy qz qw\n")
    for p in est:
        f.write(line(*p))
