#!/usr/bin/env python3
"""Seeded generator of the fastCEMTSPFN instance family (issue 20, item 1).

Data keys as examples/data/fast_cemtspfn_2.json (center, axes, angle, tau,
obs_center, obs_axes, obs_angle, depot, vmax, umax); the same file serves the
l2 model (examples/fast_cemtspfn_2.tgx) and the l-infinity one
(examples/fast_cemtspfn_1.tgx).

Per instance (N cities, M forbidden zones, seed s):
* region [0, L]^2 with L = 10 sqrt(N / 11) (the 11-city example's density);
* cities: ellipses with semi-axes a in [0.3, 0.6], b in [0.2, a], random
  angle, pairwise disjoint with a clearance of >= 0.15 (sampled exact test);
  dwell tau uniform in [0.1, 2] s (2 decimals);
* zones: ellipses with a in [0.4, 1.2], b in [0.25, min(a, 0.7)], of three
  kinds: `overlap` (placed across an earlier zone, the two intersect),
  `touch` (cuts into a city but leaves its centre free: the centre's zone
  value is in [1.1^2, 1.35^2]) and `free` (clear of every city by >= 0.1);
  about a quarter each of overlap and touch (at least one of each for M >= 3);
* every city centre is outside every zone (zone value >= 1.1^2), so no city
  is contained in a zone and the vehicle can dwell at the centre;
* depot: a random point of the region outside every zone and city (zone value
  >= 1.5^2), reachable; vmax = umax = 1;
* validation: cities pairwise disjoint, centres and depot free, every centre
  reachable from the depot in the visibility graph around the zones.

    python3 bench/gen_fcemtspfn.py            # writes bench/data/fcemtspfn_family/*.json
    python3 bench/gen_fcemtspfn.py --check    # re-validates the committed files
    python3 bench/gen_fcemtspfn.py --out /tmp/held --instances 40:16:31,80:20:32 --tau 1,2
                                              # a held-out set (long dwells)

Files are named n{N}_z{M}_s{seed}.json.
"""

import argparse
import glob
import json
import math
import os
import random
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from fcem_geometry import VisGraph, ell_gap, ell_value  # noqa: E402

OUT_DIR = os.path.join(HERE, "data", "fcemtspfn_family")

# (N, M, seed): one sparse and one cluttered per N (160: one cluttered).
FAMILY = [
    (11, 3, 1), (11, 26, 2),
    (20, 4, 3), (20, 24, 4),
    (40, 5, 5), (40, 28, 6),
    (80, 8, 7), (80, 30, 8),
    (160, 24, 9),
]

CENTRE_FREE = 1.1 ** 2  # zone value at every city centre
DEPOT_FREE = 1.5 ** 2


def r2(x):
    return round(x, 2)


def make(n, m, seed, tau=(0.1, 2.0)):
    rng = random.Random(1000 * n + seed)
    L = 10.0 * math.sqrt(n / 11.0)
    cities = []  # (c, ax, ang)
    tries = 0
    while len(cities) < n:
        tries += 1
        if tries > 500000:
            raise SystemExit(f"n{n} s{seed}: could not place the cities")
        a = r2(rng.uniform(0.3, 0.6))
        b = r2(rng.uniform(0.2, a))
        c = (r2(rng.uniform(0.6, L - 0.6)), r2(rng.uniform(0.6, L - 0.6)))
        e = (c, (a, b), r2(rng.uniform(0.0, math.pi)))
        if any(math.hypot(c[0] - q[0][0], c[1] - q[0][1]) < a + q[1][0] + 0.15 for q in cities):
            continue
        cities.append(e)
    taus = [r2(rng.uniform(*tau)) for _ in range(n)]

    n_over = max(1, round(0.25 * m)) if m >= 2 else 0
    n_touch = max(1, round(0.25 * m)) if m >= 3 else (1 if m == 2 else 0)
    kinds = ["touch"] * n_touch + ["overlap"] * n_over
    kinds += ["free"] * (m - len(kinds))
    # free zones first so overlaps have something to cross
    kinds = sorted(kinds, key=lambda k: {"free": 0, "touch": 1, "overlap": 2}[k])
    if kinds and kinds[0] == "overlap":
        kinds[0] = "free"
    zones, zkind = [], []
    for kind in kinds:
        for _ in range(200000):
            a = r2(rng.uniform(0.4, 1.2))
            b = r2(rng.uniform(0.25, min(a, 0.7)))
            ang = r2(rng.uniform(0.0, math.pi))
            if kind == "free":
                c = (r2(rng.uniform(0.5, L - 0.5)), r2(rng.uniform(0.5, L - 0.5)))
            elif kind == "overlap":
                o = rng.choice([z for z, k in zip(zones, zkind) if k != "touch"] or zones)
                phi = rng.uniform(0, 2 * math.pi)
                rr = rng.uniform(0.5, 0.9) * (o[1][0] + a)
                c = (r2(o[0][0] + rr * math.cos(phi)), r2(o[0][1] + rr * math.sin(phi)))
            else:  # touch: put a city centre at zone value in [1.1^2, 1.35^2]
                q = rng.choice(cities)
                phi = rng.uniform(0, 2 * math.pi)
                rr = rng.uniform(1.12, 1.3)
                e1, e2 = rr * a * math.cos(phi), rr * b * math.sin(phi)
                cs, sn = math.cos(ang), math.sin(ang)
                c = (r2(q[0][0] - (cs * e1 - sn * e2)), r2(q[0][1] - (sn * e1 + cs * e2)))
            z = (c, (a, b), ang)
            if not (0.0 <= c[0] <= L and 0.0 <= c[1] <= L):
                continue
            if any(ell_value(q[0], *z) < CENTRE_FREE for q in cities):
                continue
            if kind == "free" and any(ell_gap(z, (q[0], (q[1][0] + 0.1, q[1][1] + 0.1), q[2]), n=180) < 1.0
                                      for q in cities):
                continue
            if kind == "free" and any(ell_gap(z, w, n=180) < 1.0 for w in zones):
                continue
            if kind == "touch" and not any(ell_gap(z, q, n=360) < 1.0 for q in cities):
                continue
            if kind == "overlap" and not any(ell_gap(z, w, n=360) < 1.0 for w in zones):
                continue
            zones.append(z)
            zkind.append(kind)
            break
        else:
            raise SystemExit(f"n{n} m{m} s{seed}: could not place a {kind} zone")

    for _ in range(100000):
        dp = (r2(rng.uniform(0.0, L)), r2(rng.uniform(0.0, L)))
        if all(ell_value(dp, *z) >= DEPOT_FREE for z in zones) and all(ell_value(dp, *q) > 1.5 ** 2 for q in cities):
            break
    else:
        raise SystemExit(f"n{n} m{m} s{seed}: no free depot")
    d = {
        "center": [list(q[0]) for q in cities],
        "axes": [list(q[1]) for q in cities],
        "angle": [q[2] for q in cities],
        "tau": taus,
        "obs_center": [list(z[0]) for z in zones],
        "obs_axes": [list(z[1]) for z in zones],
        "obs_angle": [z[2] for z in zones],
        "depot": list(dp),
        "vmax": 1,
        "umax": 1,
    }
    return d, L, zkind


def validate(d):
    """Raise SystemExit on a broken instance; return a summary dict."""
    n, m = len(d["center"]), len(d["obs_center"])
    cities = [(d["center"][i], d["axes"][i], d["angle"][i]) for i in range(n)]
    zones = [(d["obs_center"][k], d["obs_axes"][k], d["obs_angle"][k]) for k in range(m)]
    errs = []
    if not all(0.1 <= t <= 2.0 for t in d["tau"]):
        errs.append("tau outside [0.1, 2]")
    for i in range(n):
        if d["axes"][i][1] > d["axes"][i][0] or d["axes"][i][1] <= 0:
            errs.append(f"city {i + 1}: bad axes")
        for j in range(i + 1, n):
            if ell_gap(cities[i], cities[j]) < 1.0:
                errs.append(f"cities {i + 1} and {j + 1} overlap")
        for k in range(m):
            if ell_value(cities[i][0], *zones[k]) < CENTRE_FREE * 0.999:
                errs.append(f"city {i + 1}'s centre inside (or too close to) zone {k + 1}")
    for k in range(m):
        if ell_value(d["depot"], *zones[k]) < DEPOT_FREE * 0.999:
            errs.append(f"depot inside (or too close to) zone {k + 1}")
    touching = sum(1 for k in range(m) if any(ell_gap(zones[k], q, n=360) < 1.0 for q in cities))
    overlapping = sum(1 for k in range(m) if any(ell_gap(zones[k], zones[l2], n=360) < 1.0
                                                 for l2 in range(m) if l2 != k))
    vg = VisGraph([d["depot"]] + d["center"], zones)
    unreachable = [i for i in range(1, n + 1) if not math.isfinite(vg.dist[0, i])]
    if unreachable:
        errs.append(f"cities {unreachable} unreachable from the depot")
    if errs:
        raise SystemExit("invalid instance: " + "; ".join(errs[:10]))
    return {"touching": touching, "overlapping": overlapping, "sum_tau": sum(d["tau"])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=OUT_DIR)
    ap.add_argument("--check", action="store_true", help="only re-validate the files in --out")
    ap.add_argument("--instances", help="N:M:seed,... instead of the committed family (held-out sets)")
    ap.add_argument("--tau", default="0.1,2.0", help="dwell range LO,HI (default 0.1,2.0)")
    a = ap.parse_args()
    if a.check:
        for p in sorted(glob.glob(os.path.join(a.out, "*.json"))):
            with open(p) as f:
                d = json.load(f)
            s = validate(d)
            print(f"{os.path.basename(p)}: ok, {len(d['center'])} cities, {len(d['obs_center'])} zones "
                  f"({s['overlapping']} overlapping another, {s['touching']} touching a city), "
                  f"sum tau {s['sum_tau']:.2f}")
        return 0
    os.makedirs(a.out, exist_ok=True)
    family = FAMILY
    if a.instances:
        family = [tuple(int(v) for v in x.split(":")) for x in a.instances.split(",")]
    tau = tuple(float(v) for v in a.tau.split(","))
    for n, m, seed in family:
        d, L, kinds = make(n, m, seed, tau)
        s = validate(d)
        name = f"n{n}_z{m}_s{seed}.json"
        with open(os.path.join(a.out, name), "w") as f:
            f.write(compact_json(d))
        print(f"{name}: region [0, {L:.2f}]^2, {n} cities, {m} zones ({s['overlapping']} overlapping another, "
              f"{s['touching']} touching a city), sum tau {s['sum_tau']:.2f}, depot {d['depot']}")
    return 0


def compact_json(d):
    """One key per line, arrays on one line: small diffs, small files."""
    lines = ["{"]
    keys = list(d.keys())
    for i, k in enumerate(keys):
        lines.append(f' "{k}": {json.dumps(d[k], separators=(",", ":"))}' + ("," if i + 1 < len(keys) else ""))
    lines.append("}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
