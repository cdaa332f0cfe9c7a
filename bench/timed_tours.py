#!/usr/bin/env python3
"""Time-dependent tours (paper §4.4, issue 21): `tgxc solve` defaults
against the best over all visiting orders (enumerated with `--order`, small
N) and against `--improve` (larger N), on seeded instances of
`examples/dynamic_tsp.tgx` (moving disks with time windows and dwells, a
forbidden ring).

    python3 bench/timed_tours.py [--tgxc target/release/tgxc] [--sizes 4,5,6,10,20]
        [--enumerate-up-to 6] [--improve 60] [--out bench/results/timed_tours.md]
"""
import argparse
import itertools
import json
import math
import os
import random
import subprocess
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(ROOT, "examples", "dynamic_tsp.tgx")


def instance(n, seed, windows, moving):
    """Cities in a square of side 6 sqrt(n); with `windows`, half of them
    get a window built around a reference schedule (a nearest-neighbour
    tour flown at 0.6 of the speed limit, intercepting moving cities), so
    that every instance has a feasible order, as in Solomon's VRPTW
    generator; the window opens 2-8 s before that arrival and closes 4-12 s
    after its dwell."""
    rng = random.Random(seed)
    side = 6.0 * n ** 0.5
    c0, v, r, tau, windowed = [], [], [], [], []
    while len(c0) < n:
        c = [rng.uniform(0, side), rng.uniform(0, side)]
        rad = rng.uniform(0.4, 0.8)
        if all(((c[0] - d[0]) ** 2 + (c[1] - d[1]) ** 2) ** 0.5 > rad + e + 1.0 for d, e in zip(c0, r)):
            c0.append(c)
            r.append(rad)
            v.append([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)] if moving else [0.0, 0.0])
            tau.append(round(rng.uniform(0.3, 1.5), 2))
            windowed.append(windows and rng.random() < 0.5)
    depot = [side / 2, side / 2]
    at = lambda i, t: [c0[i][0] + v[i][0] * t, c0[i][1] + v[i][1] * t]
    def schedule(speed):
        p, t, left, arrive = depot, 0.0, set(range(n)), [0.0] * n
        while left:
            i = min(left, key=lambda k: math.dist(p, at(k, t)))
            ta = t
            for _ in range(30):
                ta = t + max(0.0, math.dist(p, at(i, ta)) - r[i]) / speed
            arrive[i] = ta
            t = ta + tau[i]
            p = at(i, t)
            left.remove(i)
        return t, arrive
    # 0.6 of the speed limit, faster when that schedule would end after
    # 150 s (the model's horizon is tf <= 200).
    speed = 0.6 * 2.0
    end, arrive = schedule(speed)
    while end > 150.0 and speed < 1.9:
        speed = min(1.9, 1.1 * speed)
        end, arrive = schedule(speed)
    ta, tb = [], []
    for i in range(n):
        if windowed[i]:
            ta.append(round(max(0.0, arrive[i] - rng.uniform(2, 8)), 2))
            tb.append(round(arrive[i] + tau[i] + rng.uniform(4, 12), 2))
        else:
            ta.append(0.0)
            tb.append(round(10.0 * side + 200.0, 2))
    # The ring far outside the cities (the model needs one).
    return {"c0": c0, "v": v, "r": r, "ta": ta, "tb": tb, "tau": tau,
            "depot": depot, "ring_center": [-50.0, -50.0],
            "ring_in": 1.0, "ring_out": 2.0}


def solve(tgxc, data, extra, limit):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "data.json")
        with open(path, "w") as f:
            json.dump(data, f)
        out = os.path.join(d, "out")
        t = time.time()
        p = subprocess.run([tgxc, "solve", MODEL, "--data", path, "--out", out, "--quiet",
                            "--time-limit", str(limit)] + extra, capture_output=True, text=True)
        wall = time.time() - t
        try:
            with open(os.path.join(out, "solution.json")) as f:
                s = json.load(f)
        except (OSError, ValueError):
            return None, False, wall, p.returncode
        return s.get("objective"), bool(s.get("verified")), wall, p.returncode


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tgxc", default=os.path.join(ROOT, "target", "release", "tgxc"))
    ap.add_argument("--sizes", default="4,5,6,10,20")
    ap.add_argument("--enumerate-up-to", type=int, default=6)
    ap.add_argument("--improve", type=float, default=60)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "timed_tours.md"))
    a = ap.parse_args()
    rows = []
    for n in [int(x) for x in a.sizes.split(",")]:
        for kind, (w, m) in {"moving": (False, True), "windows": (True, False), "both": (True, True)}.items():
            data = instance(n, 1000 * n + len(kind), w, m)
            j, ok, wall, code = solve(a.tgxc, data, [], 120)
            best, how = None, ""
            if n <= a.enumerate_up_to:
                t = time.time()
                count = 0
                for p in itertools.permutations(range(1, n + 1)):
                    names = ",".join(f"C[{k}]" for k in p)
                    jj, okk, _, _ = solve(a.tgxc, data, ["--order", names], 3)
                    count += 1
                    if okk and jj is not None and (best is None or jj < best):
                        best = jj
                how = f"best of all {count} orders ({time.time() - t:.0f} s)"
            else:
                jj, okk, w2, _ = solve(a.tgxc, data, ["--improve", str(a.improve)], 120 + a.improve)
                best = jj if okk else None
                how = f"--improve {a.improve:.0f} ({w2:.0f} s)"
            ratio = (j / best) if (ok and best) else float("nan")
            rows.append((n, kind, j, ok, wall, best, how, ratio))
            print(rows[-1], flush=True)
    with open(a.out, "w") as f:
        f.write("# Time-dependent tours: defaults vs the best order\n\n")
        f.write(f"Command: `python3 bench/timed_tours.py --sizes {a.sizes} --enumerate-up-to {a.enumerate_up_to} "
                f"--improve {a.improve:.0f}`; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; 2 cores.\n\n")
        f.write("Model `examples/dynamic_tsp.tgx` (holonomic point, |w| <= 2; moving disks with windows and dwells). "
                "Windows are built around a reference schedule (a nearest-neighbour tour at 0.6 of the speed limit, faster if it would end after 150 s of the 200 s horizon), "
                "so every instance has a feasible order. "
                "Each comparison answer is verified; enumerated orders get a 3 s limit each (orders that break a "
                "window end unverified).\n\n")
        f.write("| N | cities | default tf | verified | wall s | comparison tf | comparison | default / comparison |\n")
        f.write("|---|---|---|---|---|---|---|---|\n")
        for n, kind, j, ok, wall, best, how, ratio in rows:
            js = f"{j:.4f}" if j is not None else "-"
            bs = f"{best:.4f}" if best is not None else "-"
            f.write(f"| {n} | {kind} | {js} | {'yes' if ok else 'no'} | {wall:.1f} | {bs} | {how} | {ratio:.4f} |\n")
    print("wrote", a.out)


if __name__ == "__main__":
    main()
