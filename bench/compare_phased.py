#!/usr/bin/env python3
"""fastCEMTSPFN as a phased problem: CasADi + IPOPT + LKH-3 vs `tgxc solve` (issues 5, 20).

For data files in the form of examples/data/fast_cemtspfn_2.json (keys
center, axes, angle, tau, obs_center, obs_axes, obs_angle, depot, vmax,
umax) this script runs, per instance and one after the other,

(1) `tgxc solve examples/fast_cemtspfn_2.tgx --data FILE` with tgxc's
    defaults (wall = the whole process), and an independent check of its
    trajectory.csv (below);
(2) the reference pipeline a competent CasADi user would build:
    (a) leg costs = shortest paths between the depot and the city centres
        around the forbidden zones (visibility graph on circumscribed
        polygons of the zones grown by 3 %, Dijkstra; bench/fcem_geometry.py);
    (b) a visiting order from LKH-3 (the `elkai` package) on those costs;
    (c) the multi-phase problem of the model for that order in CasADi Opti +
        IPOPT (MUMPS, exact Hessian, tol 1e-8): 2K+1 phases (travel, then one
        dwell phase per visit, then the travel home), each with free
        duration and a fixed number of intervals (about one per 0.1 s of the
        guess); piecewise-constant controls per interval with the exact
        double-integrator step
            x_{k+1} = x_k + h v_k + h^2/2 u_k,   v_{k+1} = v_k + h u_k;
        |u_k| <= umax per interval, |v| <= vmax at the nodes (v is linear
        inside an interval, so this holds everywhere; l2 or, with --linf,
        per component); in a dwell phase every node lies inside the city's
        ellipse and the duration is >= tau; every node lies outside the
        zones near the phase (zones found violated after a solve are added
        and the problem re-solved); start and end at rest at the depot;
        minimise tf = sum of the phase durations. Guess: the shortest
        polyline of each leg with a rest-to-rest speed profile;
    (d) first-improvement local search over the order: 2-opt reversals and
        or-opt moves of 1-3 cities, tried cheapest surrogate delta first,
        each re-solved by (c) warm-started from the stored solutions of the
        legs it shares (reversed legs time-reversed) until the wall-time
        budget (--budget, default 1.5 s per city in [30, 240]) is spent or
        no neighbour improves;
(3) optionally (--cross) the reference's phased solve on tgxc's order.

Every trajectory (the reference's, and tgxc's exact discrete solution in
solution.json `discrete.phases`, zero-order-hold controls) is re-checked on a dense sub-grid (40
points per interval, exact quadratic positions): outside every zone, time
inside each city (the exact T[C[i]], summed over passes) >= tau, |v|, |u|,
dynamics, boundary conditions.

    python3 bench/compare_phased.py --family                   # every file of bench/data/fcemtspfn_family
    python3 bench/compare_phased.py --family F1.json F2.json --family-out bench/results/fcemtspfn_family.md
    python3 bench/compare_phased.py --data FILE                # one instance
    python3 bench/compare_phased.py --data FILE --order 3,1,2  # one phased solve on a given order
    python3 bench/compare_phased.py --make-instances           # (re)write fc40.json, fc80.json

Instances of the family: bench/gen_fcemtspfn.py.

"""

import argparse
import datetime
import glob
import json
import math
import os
import platform
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fcem_geometry import VisGraph, ell_values  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODEL = os.path.join(ROOT, "examples", "fast_cemtspfn_2.tgx")
MODEL_LINF = os.path.join(ROOT, "examples", "fast_cemtspfn_1.tgx")
DEFAULT_DATA = os.path.join(ROOT, "examples", "data", "fast_cemtspfn_2.json")
RESULTS = os.path.join(HERE, "results", "phased.md")
INST_DIR = os.path.join(HERE, "data", "fcemtspfn")
FAMILY_DIR = os.path.join(HERE, "data", "fcemtspfn_family")

KEYS = ["center", "axes", "angle", "tau", "obs_center", "obs_axes", "obs_angle", "depot", "vmax", "umax"]


# ----------------------------------------------------------------- data


def load_data(path):
    with open(path) as f:
        d = json.load(f)
    missing = [k for k in KEYS if k not in d]
    if missing:
        raise SystemExit(f"{path}: missing data item(s) {', '.join(missing)}")
    n = len(d["center"])
    for k in ["axes", "angle", "tau"]:
        if len(d[k]) != n:
            raise SystemExit(f"{path}: `{k}` has {len(d[k])} entries, `center` has {n}")
    m = len(d["obs_center"])
    for k in ["obs_axes", "obs_angle"]:
        if len(d[k]) != m:
            raise SystemExit(f"{path}: `{k}` has {len(d[k])} entries, `obs_center` has {m}")
    return d


def ell_value(p, c, ax, ang):
    """(x - c)^T Sigma^-1 (x - c) for the ellipse (c, axes, angle): <= 1 inside."""
    ca_, sa = math.cos(ang), math.sin(ang)
    dx, dy = p[0] - c[0], p[1] - c[1]
    e1 = ca_ * dx + sa * dy
    e2 = -sa * dx + ca_ * dy
    return (e1 / ax[0]) ** 2 + (e2 / ax[1]) ** 2


# ----------------------------------------------------------------- instances


def make_instance(n, m, box, seed):
    """n non-overlapping random elliptic cities in [0, box]^2 and m obstacles
    disjoint from every city, the depot at the origin (outside everything).
    Sizes and dwell times are drawn from the ranges of the 11-city example.
    Overlap is tested on the circumscribed circles (conservative)."""
    rng = random.Random(seed)
    depot = [0.0, 0.0]
    cities = []  # (cx, cy, a, b, ang, tau)
    tries = 0
    while len(cities) < n:
        tries += 1
        if tries > 200000:
            raise SystemExit(f"could not place {n} cities in a box of {box}")
        a = round(rng.uniform(0.40, 0.60), 2)
        b = round(rng.uniform(0.26, min(a, 0.40)), 2)
        cx = round(rng.uniform(1.0, box - 1.0), 2)
        cy = round(rng.uniform(1.0, box - 1.0), 2)
        if math.hypot(cx - depot[0], cy - depot[1]) < a + 1.0:
            continue
        if any(math.hypot(cx - q[0], cy - q[1]) < a + q[2] + 0.3 for q in cities):
            continue
        ang = round(rng.uniform(0.0, math.pi), 2)
        tau = round(rng.uniform(0.20, 0.50), 2)
        cities.append((cx, cy, a, b, ang, tau))
    obs = []
    tries = 0
    while len(obs) < m:
        tries += 1
        if tries > 200000:
            raise SystemExit(f"could not place {m} obstacles")
        a = round(rng.uniform(0.5, 0.9), 2)
        b = round(rng.uniform(0.3, min(a, 0.6)), 2)
        cx = round(rng.uniform(1.5, box - 1.5), 2)
        cy = round(rng.uniform(1.5, box - 1.5), 2)
        if math.hypot(cx - depot[0], cy - depot[1]) < a + 1.5:
            continue
        if any(math.hypot(cx - q[0], cy - q[1]) < a + q[2] + 0.3 for q in cities):
            continue
        if any(math.hypot(cx - q[0], cy - q[1]) < a + q[2] + 0.5 for q in obs):
            continue
        obs.append((cx, cy, a, b, round(rng.uniform(0.0, math.pi), 2)))
    return {
        "center": [[c[0], c[1]] for c in cities],
        "axes": [[c[2], c[3]] for c in cities],
        "angle": [c[4] for c in cities],
        "tau": [c[5] for c in cities],
        "obs_center": [[o[0], o[1]] for o in obs],
        "obs_axes": [[o[2], o[3]] for o in obs],
        "obs_angle": [o[4] for o in obs],
        "depot": depot,
        "vmax": 1,
        "umax": 1,
    }


# Density of the 11-city example (11 cities in a 10 x 10 box) kept roughly.
INSTANCES = [("fc40.json", 40, 4, 19.0, 40), ("fc80.json", 80, 6, 27.0, 80)]


def write_instances():
    os.makedirs(INST_DIR, exist_ok=True)
    for name, n, m, box, seed in INSTANCES:
        d = make_instance(n, m, box, seed)
        path = os.path.join(INST_DIR, name)
        with open(path, "w") as f:
            json.dump(d, f, indent=1)
            f.write("\n")
        print(f"wrote {os.path.relpath(path, ROOT)}: {n} cities, {m} obstacles, box [0, {box:g}]^2, seed {seed}")


# ----------------------------------------------------------------- leg costs and order


def leg_graph(d):
    """Visibility graph around the zones; terminal 0 = depot, i = city i."""
    zones = list(zip(d["obs_center"], d["obs_axes"], d["obs_angle"]))
    return VisGraph([d["depot"]] + d["center"], zones)


def lkh_order(d, runs, mat=None):
    """LKH-3 (elkai) on `mat` (default: centre distances), depot = node 0.
    1-based city order. Costs are scaled to integers (x 1000) for LKH."""
    import elkai

    pts = [d["depot"]] + d["center"]
    n = len(pts)
    if mat is None:
        mat = [[math.hypot(pts[i][0] - pts[j][0], pts[i][1] - pts[j][1]) for j in range(n)] for i in range(n)]
    big = 1000.0 * max(float(x) for row in mat for x in row if math.isfinite(x)) * 4 + 1000.0
    imat = [[int(round(1000.0 * x)) if math.isfinite(x) else int(big) for x in row] for row in mat]
    t = time.perf_counter()
    if n <= 3:
        tour = list(range(n)) + [0]
    else:
        tour = elkai.DistanceMatrix(imat).solve_tsp(runs=runs)
    wall = time.perf_counter() - t
    if tour[-1] == tour[0]:
        tour = tour[:-1]
    k = tour.index(0)
    tour = tour[k:] + tour[:k]
    return tour[1:], wall


# ----------------------------------------------------------------- CasADi


def stop_to_stop(dist, vmax, umax):
    if dist >= vmax * vmax / umax:
        return dist / vmax + vmax / umax
    return 2.0 * math.sqrt(dist / umax)


def polyline_guess(poly, tg, n, vmax, umax):
    """Nodes (4 x n+1) and controls (2 x n) following the polyline with a
    rest-to-rest trapezoidal speed profile over tg (velocity along the
    polyline's tangent; corners are not smoothed: it is a guess)."""
    P = np.asarray(poly, dtype=float)
    seg = np.hypot(*(P[1:] - P[:-1]).T)
    Ltot = float(seg.sum())
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    ta = min(vmax / umax, tg / 2.0)
    vpk = Ltot / max(tg - ta, 1e-9)  # peak speed so that the area is Ltot

    def s_of(t):
        if t <= ta:
            return 0.5 * vpk / ta * t * t, vpk * t / ta
        if t >= tg - ta:
            r = tg - t
            return Ltot - 0.5 * vpk / ta * r * r, vpk * r / ta
        return 0.5 * vpk * ta + vpk * (t - ta), vpk

    xs = np.zeros((4, n + 1))
    for k in range(n + 1):
        s, sd = s_of(tg * k / n)
        s = min(max(s, 0.0), Ltot)
        j = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        j = max(j, 0)
        dirv = (P[j + 1] - P[j]) / seg[j] if seg[j] > 0 else np.zeros(2)
        pos = P[j] + dirv * (s - cum[j])
        xs[:, k] = [pos[0], pos[1], sd * dirv[0], sd * dirv[1]]
    h = tg / n
    us = (xs[2:4, 1:] - xs[2:4, :-1]) / h
    nrm = np.maximum(np.hypot(us[0], us[1]) / umax, 1.0)
    return xs, us / nrm


def reverse_phase(ph):
    """Time reversal of a double-integrator phase: x(T - t), -v, u reversed."""
    x, u, T = ph
    xr = x[:, ::-1].copy()
    xr[2:4] *= -1
    return xr, u[:, ::-1].copy(), T


class LegStore:
    """Solutions of travel legs (a, b) and dwells (c,) from every solve, used
    as the initial guess of the same (or reversed) leg in later solves."""

    def __init__(self):
        self.legs = {}

    def put(self, key, ph):
        self.legs[key] = ph

    def get(self, key):
        if key in self.legs:
            return self.legs[key]
        if len(key) == 2 and (key[1], key[0]) in self.legs:
            return reverse_phase(self.legs[(key[1], key[0])])
        return None


def near_zones(pts, zones, reach):
    """Indices of the zones whose centre is within (major axis + reach) of
    any point of the polyline / node set `pts` (n x 2)."""
    out = []
    P = np.asarray(pts, dtype=float)
    if len(P) >= 2:  # densify so that long straight segments count
        dense = [P[:1]]
        for a, b in zip(P[:-1], P[1:]):
            m = max(1, int(math.ceil(np.hypot(*(b - a)) / 0.25)))
            dense.append(a + (b - a) * (np.arange(1, m + 1)[:, None] / m))
        P = np.concatenate(dense)
    for k, (c, ax, ang) in enumerate(zones):
        if np.hypot(P[:, 0] - c[0], P[:, 1] - c[1]).min() <= max(ax) + reach:
            out.append(k)
    return out


def solve_phased(d, order, vg=None, store=None, step=0.1, obs_margin=0.003, city_margin=0.002, tol=1e-8,
                 max_iter=3000, max_wall=None, linf=False, reach=1.0, verbose=False):
    """The 2K+1-phase problem for `order` in CasADi Opti + IPOPT.

    Guess per travel leg: the stored solution of the same leg (`store`),
    else the shortest polyline of the visibility graph `vg` (else the
    straight segment) with a rest-to-rest speed profile. Zone constraints per
    phase for the zones near its guess; after the solve every node is checked
    against every zone and violated (zone, phase) pairs are added, then the
    problem is solved again from the solution; a dwell found short by the
    independent check (the quadratic between two nodes on the city's
    boundary can bulge out) gets its lower bound raised by the deficit and is
    solved again the same way; a zone cut between two nodes (sub-samples
    inside an interval) gets extra constraints at 1/4, 1/2, 3/4 of every
    interval of that phase (up to 5 rounds in all)."""
    import casadi as ca

    t_all = time.perf_counter()
    vmax, umax = float(d["vmax"]), float(d["umax"])
    depot = [float(x) for x in d["depot"]]
    K = len(order)
    obstacles = list(zip(d["obs_center"], d["obs_axes"], d["obs_angle"]))
    term = [0] + list(order) + [0]
    pts = [depot] + d["center"]

    phases = []  # dict(kind, key, city, n, guess=(x, u, T))
    for j in range(K + 1):
        a, b = term[j], term[j + 1]
        key = (a, b)
        g = store.get(key) if store else None
        if g is None:
            poly = vg.path(a, b) if vg is not None else [pts[a], pts[b]]
            L = float(np.hypot(*(np.diff(np.asarray(poly), axis=0)).T).sum())
            tg = max(stop_to_stop(L, vmax, umax), 0.2)
            n = max(2, math.ceil(tg / step))
            xg, ug = polyline_guess(poly, tg, n, vmax, umax)
            g = (xg, ug, tg)
        else:
            poly = g[0][0:2].T
        phases.append({"kind": "travel", "key": key, "city": None, "n": g[1].shape[1], "guess": g,
                       "zones": near_zones(poly, obstacles, reach), "mid": set()})
        if j < K:
            c = order[j]
            g = store.get((c,)) if store else None
            if g is None:
                tau = float(d["tau"][c - 1])
                td = max(tau, 0.05)
                n = max(2, math.ceil(td / step))
                cc = d["center"][c - 1]
                g = (np.array([[cc[0]] * (n + 1), [cc[1]] * (n + 1), [0.0] * (n + 1), [0.0] * (n + 1)]),
                     np.zeros((2, n)), td)
            phases.append({"kind": "dwell", "key": (c,), "city": c, "n": g[1].shape[1], "guess": g,
                           "zones": near_zones(g[0][0:2].T, obstacles, reach), "mid": set()})

    rounds = []
    res = None
    extra = {}  # city -> added dwell bound (repairs)
    for rnd in range(5):
        t_build = time.perf_counter()
        opti = ca.Opti()
        X, U, T = [], [], []
        for p, ph in enumerate(phases):
            n = ph["n"]
            x = opti.variable(4, n + 1)
            u = opti.variable(2, n)
            Tp = opti.variable()
            X.append(x)
            U.append(u)
            T.append(Tp)
            h = Tp / n
            opti.subject_to(x[0:2, 1:] == x[0:2, :-1] + h * x[2:4, :-1] + (h * h / 2) * u)
            opti.subject_to(x[2:4, 1:] == x[2:4, :-1] + h * u)
            if linf:
                opti.subject_to(opti.bounded(-umax, ca.vec(u), umax))
                opti.subject_to(opti.bounded(-vmax, ca.vec(x[2:4, :]), vmax))
            else:
                opti.subject_to(u[0, :] ** 2 + u[1, :] ** 2 <= umax * umax)
                opti.subject_to(x[2, :] ** 2 + x[3, :] ** 2 <= vmax * vmax)
            for k in ph["zones"]:
                oc, oa, oang = obstacles[k]
                cs, sn = math.cos(oang), math.sin(oang)
                pts_k = [(x[0, :], x[1, :])]
                if k in ph["mid"]:  # repair: also at 1/4, 1/2, 3/4 of every interval
                    for fr in (0.25, 0.5, 0.75):
                        sh = fr * h
                        pts_k.append((x[0, :-1] + sh * x[2, :-1] + (sh * sh / 2) * u[0, :],
                                      x[1, :-1] + sh * x[3, :-1] + (sh * sh / 2) * u[1, :]))
                for (px_, py_) in pts_k:
                    dx, dy = px_ - oc[0], py_ - oc[1]
                    e1, e2 = cs * dx + sn * dy, -sn * dx + cs * dy
                    opti.subject_to((e1 / (oa[0] + obs_margin)) ** 2 + (e2 / (oa[1] + obs_margin)) ** 2 >= 1)
            if ph["kind"] == "dwell":
                c = ph["city"]
                cc, ax, ang, tau = d["center"][c - 1], d["axes"][c - 1], d["angle"][c - 1], float(d["tau"][c - 1])
                cs, sn = math.cos(ang), math.sin(ang)
                dx, dy = x[0, :] - cc[0], x[1, :] - cc[1]
                e1, e2 = cs * dx + sn * dy, -sn * dx + cs * dy
                opti.subject_to((e1 / (ax[0] - city_margin)) ** 2 + (e2 / (ax[1] - city_margin)) ** 2 <= 1)
                opti.subject_to(Tp >= tau + extra.get(c, 0.0))
            else:
                opti.subject_to(Tp >= 1e-3)
            opti.subject_to(Tp <= 1000)
            if p > 0:
                opti.subject_to(x[:, 0] == X[p - 1][:, -1])
            xg, ug, tg = ph["guess"]
            opti.set_initial(x, ca.DM(xg))
            opti.set_initial(u, ca.DM(ug))
            opti.set_initial(Tp, float(tg))
        opti.subject_to(X[0][:, 0] == ca.DM([depot[0], depot[1], 0, 0]))
        opti.subject_to(X[-1][:, -1] == ca.DM([depot[0], depot[1], 0, 0]))
        opti.minimize(sum(T))
        ip = {"print_level": 5 if verbose else 0, "tol": tol, "max_iter": max_iter, "linear_solver": "mumps",
              "sb": "yes"}
        if max_wall is not None:
            ip["max_wall_time"] = max(1.0, float(max_wall - (time.perf_counter() - t_all)))
        opti.solver("ipopt", {"print_time": False, "ipopt": ip})
        build_s = time.perf_counter() - t_build
        t_solve = time.perf_counter()
        try:
            sol = opti.solve()
            val = sol.value
            ok = True
        except RuntimeError:
            val = opti.debug.value
            ok = False
        solve_s = time.perf_counter() - t_solve
        stats = opti.stats()
        sol_ph = []
        for p, ph in enumerate(phases):
            xv = np.array(val(X[p])).reshape(4, -1)
            uv = np.array(val(U[p])).reshape(2, -1)
            sol_ph.append((xv, uv, float(val(T[p]))))
        rounds.append({"status": stats.get("return_status", "?"), "iterations": int(stats.get("iter_count", -1)),
                       "build_s": build_s, "solve_s": solve_s, "nvar": int(opti.nx), "ncon": int(opti.ng)})
        res = {"ok": ok, "phases": sol_ph}
        # zones missed by the selection (or cut between nodes): add them, at
        # the nodes and inside the intervals, where a sub-sample violates them
        added = 0
        fr = (np.arange(10) + 0.5) / 10
        for p, ph in enumerate(phases):
            xv, uv, Tv = sol_ph[p]
            S = (Tv / ph["n"]) * fr[None, :]
            sx = xv[0, :-1, None] + S * xv[2, :-1, None] + S * S / 2 * uv[0, :, None]
            sy = xv[1, :-1, None] + S * xv[3, :-1, None] + S * S / 2 * uv[1, :, None]
            xy = np.concatenate([xv[0:2].T, np.stack([sx.ravel(), sy.ravel()], axis=1)])
            for k, (oc, oa, oang) in enumerate(obstacles):
                if k in ph["mid"]:
                    continue
                if ell_values(xy, oc, oa, oang).min() < 1.0:
                    if k in ph["zones"]:
                        ph["mid"].add(k)
                    else:
                        ph["zones"].append(k)
                    added += 1
            ph["guess"] = sol_ph[p]
        check = check_phases(d, [(ph["n"], *sp) for ph, sp in zip(phases, sol_ph)], linf=linf)
        short = [i + 1 for i, sl in enumerate(check["slack"]) if sl < -check["tol_T"]]
        if ok and added == 0 and short:
            for c in short:
                extra[c] = extra.get(c, 0.0) + (-check["slack"][c - 1]) + 2e-3
        elif added == 0 or not ok:
            break
        if max_wall is not None and time.perf_counter() - t_all > max_wall:
            break
    check = check_phases(d, [(ph["n"], *sp) for ph, sp in zip(phases, res["phases"])], linf=linf)
    if res["ok"] and store is not None:
        for ph, sp in zip(phases, res["phases"]):
            store.put(ph["key"], sp)
    Ts = [sp[2] for sp in res["phases"]]
    return {
        "ok": res["ok"],
        "status": rounds[-1]["status"],
        "iterations": sum(r["iterations"] for r in rounds),
        "rounds": len(rounds),
        "tf": sum(Ts),
        "build_s": sum(r["build_s"] for r in rounds),
        "solve_s": sum(r["solve_s"] for r in rounds),
        "wall_s": time.perf_counter() - t_all,
        "nvar": rounds[-1]["nvar"],
        "ncon": rounds[-1]["ncon"],
        "intervals": sum(ph["n"] for ph in phases),
        "zone_rows": sum(len(ph["zones"]) * (ph["n"] + 1) for ph in phases),
        "check": check,
        "order": list(order),
        "repaired_dwells": sorted(extra),
        "repaired_zone_phases": sum(len(ph["mid"]) for ph in phases),
        "phase_info": [(ph["kind"], ph["key"], ph["n"]) for ph in phases],
        "phases": res["phases"],
    }


def check_phases(d, phases, linf=False, sub=40):
    """Independent check of a piecewise-constant-control trajectory given as
    [(n, x 4 x n+1, u 2 x n, T)] per phase: dense resampling (sub points per
    interval, exact quadratic positions) outside every zone; time inside each
    city (the exact T[C[i]] summed over all passes) >= tau; |v|, |u| bounds;
    node-to-node dynamics; continuity between phases; boundary conditions."""
    segs = []
    for n, x, u, T in phases:
        h = T / n
        segs.append((np.full(n, h), x[0:2, :-1].T, x[2:4, :-1].T, u.T, x[:, 1:].T))
    return check_segments(d, segs, [ph[1] for ph in phases], linf=linf, sub=sub)


def check_segments(d, segs, xs_list=None, linf=False, sub=40):
    vmax, umax = float(d["vmax"]), float(d["umax"])
    H = np.concatenate([s[0] for s in segs])
    P0 = np.concatenate([s[1] for s in segs])
    V0 = np.concatenate([s[2] for s in segs])
    Uk = np.concatenate([s[3] for s in segs])
    X1 = np.concatenate([s[4] for s in segs])
    # dynamics: exact step vs the next node
    p1 = P0 + H[:, None] * V0 + (H[:, None] ** 2 / 2) * Uk
    v1 = V0 + H[:, None] * Uk
    dyn = float(max(np.abs(p1 - X1[:, 0:2]).max(), np.abs(v1 - X1[:, 2:4]).max())) if len(H) else 0.0
    frac = (np.arange(sub) + 0.5) / sub
    S = H[:, None] * frac[None, :]  # m x sub
    px = P0[:, 0:1] + S * V0[:, 0:1] + S * S / 2 * Uk[:, 0:1]
    py = P0[:, 1:2] + S * V0[:, 1:2] + S * S / 2 * Uk[:, 1:2]
    vx = V0[:, 0:1] + S * Uk[:, 0:1]
    vy = V0[:, 1:2] + S * Uk[:, 1:2]
    pts = np.stack([px.ravel(), py.ravel()], axis=1)
    wts = np.repeat(H / sub, sub)
    if linf:
        max_v = float(max(np.abs(vx).max(), np.abs(vy).max()))
        max_u = float(np.abs(Uk).max())
    else:
        max_v = float(np.hypot(vx, vy).max())
        max_u = float(np.hypot(Uk[:, 0], Uk[:, 1]).max())
    n_c = len(d["center"])
    slack = []
    for i in range(n_c):
        ins = ell_values(pts, d["center"][i], d["axes"][i], d["angle"][i]) <= 1.0
        slack.append(float(wts[ins].sum()) - float(d["tau"][i]))
    min_obs = math.inf
    worst_zone = None
    for k, (oc, oa, oang) in enumerate(zip(d["obs_center"], d["obs_axes"], d["obs_angle"])):
        v = float(ell_values(pts, oc, oa, oang).min())
        if v < min_obs:
            min_obs, worst_zone = v, k + 1
    cont = 0.0
    if xs_list is not None:
        for a, b in zip(xs_list[:-1], xs_list[1:]):
            cont = max(cont, float(np.abs(a[:, -1] - b[:, 0]).max()))
        first, last = xs_list[0][:, 0], xs_list[-1][:, -1]
    else:
        first = np.concatenate([P0[0], V0[0]])
        last = X1[-1]
    depot = d["depot"]
    bc = float(max(np.abs(first - np.array([depot[0], depot[1], 0, 0])).max(),
                   np.abs(last - np.array([depot[0], depot[1], 0, 0])).max()))
    tol_T = 2.0 * float(H.max()) / sub
    worst_city = int(np.argmin(slack)) + 1
    holds = (min(slack) >= -tol_T and (min_obs >= 1.0 - 1e-6 if math.isfinite(min_obs) else True)
             and max_v <= vmax * (1 + 1e-6) + 1e-9 and max_u <= umax * (1 + 1e-6) + 1e-9
             and dyn <= 1e-6 and cont <= 1e-6 and bc <= 1e-6)
    return {"slack": slack, "min_T_slack": min(slack), "worst_city": worst_city, "tol_T": tol_T, "min_obs": min_obs,
            "worst_zone": worst_zone, "max_v": max_v, "max_u": max_u, "dyn_err": max(dyn, cont), "bc_err": bc,
            "holds": holds}


def check_tgxc_trajectory(d, out_dir, linf=False, sub=40):
    """The same independent check on tgxc's exact discrete solution
    (solution.json `discrete.phases`: nodes t, x and zero-order-hold
    controls u per phase). None if missing or in another format."""
    try:
        with open(os.path.join(out_dir, "solution.json")) as f:
            disc = json.load(f).get("discrete") or {}
    except (OSError, ValueError):
        return None
    if disc.get("scheme") != "piecewise_constant" or disc.get("state_names") != ["x1", "x2", "x3", "x4"]:
        return None
    segs, xs = [], []
    try:
        for ph in disc["phases"]:
            t = np.asarray(ph["t"], dtype=float)
            x = np.asarray(ph["x"], dtype=float)  # (n+1) x 4
            u = np.asarray(ph["u"], dtype=float)  # n x 2
            if len(t) < 2:
                continue
            segs.append((np.diff(t), x[:-1, 0:2], x[:-1, 2:4], u, x[1:]))
            xs.append(x.T)
    except (KeyError, ValueError, IndexError):
        return None
    if not segs:
        return None
    return check_segments(d, segs, xs, linf=linf, sub=sub)


# ----------------------------------------------------------------- local search


def tour_moves(order, cost):
    """2-opt (segment reversal) and or-opt (move a segment of 1-3 cities,
    either orientation) neighbours of `order`, with their surrogate deltas
    on `cost` (depot = 0 at both ends), cheapest first."""
    p = [0] + list(order) + [0]
    K = len(order)
    c = cost
    out = []
    for i in range(1, K + 1):
        for j in range(i + 1, K + 1):
            dlt = c[p[i - 1]][p[j]] + c[p[i]][p[j + 1]] - c[p[i - 1]][p[i]] - c[p[j]][p[j + 1]]
            out.append((dlt, "2opt", i, j))
    for s in (1, 2, 3):
        for i in range(1, K - s + 2):
            a, b = p[i], p[i + s - 1]
            rem = c[p[i - 1]][p[i + s]] - c[p[i - 1]][a] - c[b][p[i + s]]
            for k in range(0, K + 1):
                if i - 1 <= k <= i + s - 1:
                    continue
                ins_f = c[p[k]][a] + c[b][p[k + 1]] - c[p[k]][p[k + 1]]
                ins_r = c[p[k]][b] + c[a][p[k + 1]] - c[p[k]][p[k + 1]]
                out.append((rem + ins_f, "oropt", i, s, k, False))
                if s > 1:
                    out.append((rem + ins_r, "oropt", i, s, k, True))
    out.sort(key=lambda m: m[0])
    return out


def apply_move(order, mv):
    p = [0] + list(order) + [0]
    if mv[1] == "2opt":
        i, j = mv[2], mv[3]
        q = p[:i] + p[i:j + 1][::-1] + p[j + 1:]
    else:
        i, s, k, rev = mv[2], mv[3], mv[4], mv[5]
        segm = p[i:i + s]
        if rev:
            segm = segm[::-1]
        rest = p[:i] + p[i + s:]
        kk = k if k < i else k - s
        q = rest[:kk + 1] + segm + rest[kk + 1:]
    return q[1:-1]


def reference(d, budget, lkh_runs=10, step=0.1, linf=False, log=print):
    """The reference pipeline: visibility-graph leg costs, LKH-3 order, the
    phased solve, then first-improvement 2-opt / or-opt re-solves (cheapest
    surrogate delta first, warm-started from the stored legs) until the
    wall-time budget is spent or no neighbour improves."""
    t0 = time.perf_counter()
    vg = leg_graph(d)
    vg_s = time.perf_counter() - t0
    cost = vg.dist.tolist()
    order, lkh_s = lkh_order(d, lkh_runs, cost)
    store = LegStore()
    first = solve_phased(d, order, vg=vg, store=store, step=step, linf=linf, max_wall=max(3 * budget, 600))
    log(f"  reference: graph {vg_s:.2f} s ({len(vg.pts)} nodes), LKH {lkh_s:.2f} s, first solve "
        f"{first['status']} tf {first['tf']:.4f} check {'holds' if first['check']['holds'] else 'FAILS'} "
        f"({first['wall_s']:.1f} s, {first['intervals']} intervals, {first['rounds']} round(s))")
    best = first if first["ok"] and first["check"]["holds"] else None
    seen = {tuple(order)}
    n_solves, n_better, n_failed = 1, 0, 0 if first["ok"] else 1
    exhausted = False
    inc_order = order
    while best is not None and time.perf_counter() - t0 < budget:
        improved = False
        for mv in tour_moves(inc_order, cost):
            if time.perf_counter() - t0 >= budget:
                break
            cand = apply_move(inc_order, mv)
            if tuple(cand) in seen:
                continue
            seen.add(tuple(cand))
            left = budget - (time.perf_counter() - t0)
            r = solve_phased(d, cand, vg=vg, store=store, step=step, linf=linf, max_wall=left)
            n_solves += 1
            if not r["ok"]:
                n_failed += 1
            if r["ok"] and r["check"]["holds"] and r["tf"] < best["tf"] - 1e-6:
                log(f"    re-solve {n_solves} ({mv[1]}): tf {best['tf']:.4f} -> {r['tf']:.4f} "
                    f"({r['wall_s']:.1f} s, t = {time.perf_counter() - t0:.0f} s)")
                best, inc_order, improved = r, cand, True
                n_better += 1
                break
        if not improved:
            exhausted = time.perf_counter() - t0 < budget
            break
    wall = time.perf_counter() - t0
    out = best if best is not None else first
    return {"first": first, "best": out, "ok": best is not None, "wall": wall, "vg_s": vg_s, "lkh_s": lkh_s,
            "lkh_order": order, "solves": n_solves, "better": n_better, "failed": n_failed,
            "exhausted": exhausted, "budget": budget}


def default_budget(n):
    """30 s at 11 cities to 240 s at 160 (about 1.5 s per city)."""
    return float(min(240.0, max(30.0, 1.5 * n)))


# ----------------------------------------------------------------- tgxc


def run_tgxc(tgxc, data_path, time_limit, strategy, grace, model=MODEL, kill_after=None):
    """`tgxc solve` with its defaults (plus --time-limit / --strategy when
    given); killed after time_limit + grace, or after kill_after when no
    time limit is given."""
    out = tempfile.mkdtemp(prefix="tgxc-phased-")
    cmd = [tgxc, "solve", model, "--data", data_path, "--out", out]
    if time_limit is not None:
        cmd += ["--time-limit", str(time_limit)]
    if strategy:
        cmd += ["--strategy", strategy]
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    timeout = kill_after if time_limit is None else time_limit + grace
    try:
        so, se = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        so, se = proc.communicate()
        rc = "timeout"
    wall = time.perf_counter() - t
    mt = datetime.datetime.fromtimestamp(os.stat(tgxc).st_mtime, datetime.timezone.utc)
    se = (se or "").strip()
    summary = [ln for ln in (so or "").splitlines() if ln.strip() and not ln.startswith("wrote ")][:1]
    res = {"binary": f"`{tgxc}` (modified {mt:%Y-%m-%d %H:%M} UTC)", "cmd": " ".join(cmd), "rc": rc, "wall": wall,
           "stderr": se[-600:], "summary": " / ".join(summary), "out": out}
    sp = os.path.join(out, "solution.json")
    if rc != "timeout" and os.path.exists(sp):
        try:
            with open(sp) as f:
                s = json.load(f)
            res.update({
                "status": s.get("status"), "verified": s.get("verified"), "tf": s.get("tf"),
                "objective": s.get("objective"), "order": s.get("order") or [], "strategy": s.get("strategy"),
                "iterations": (s.get("solver") or {}).get("iterations"),
                "solver_wall": (s.get("solver") or {}).get("wall_s"), "message": s.get("message"),
            })
        except (OSError, ValueError) as e:
            res["status"] = f"bad solution.json: {e}"
    return res


# ----------------------------------------------------------------- report


def fmt(x, nd=4):
    if x is None:
        return "-"
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        return f"{x:.{nd}f}"
    return str(x)


def machine():
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores ({platform.system()} {platform.release()})"


def loadavg():
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "?"


def git_commit():
    try:
        return subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip() or "?"
    except (OSError, subprocess.SubprocessError):
        return "?"


def find_tgxc(path):
    if os.path.isfile(path) and os.access(path, os.X_OK):
        return path
    w = shutil.which(path)
    if not w:
        raise SystemExit(f"tgxc binary not found: {path} (use --tgxc PATH or --no-tgxc)")
    return w


def chk_str(ch):
    if ch is None:
        return "no trajectory"
    return (f"{'holds' if ch['holds'] else 'FAILS'} (min T - tau {ch['min_T_slack']:.2e} at city {ch['worst_city']}, "
            f"min zone value {ch['min_obs']:.4f} (zone {ch['worst_zone']}), max |v| {ch['max_v']:.6f}, "
            f"max |u| {ch['max_u']:.6f}, dynamics {ch['dyn_err']:.1e}, boundary {ch['bc_err']:.1e})")


def run_instance(path, a, tgxc):
    """One instance: tgxc, then the reference, one after the other."""
    d = load_data(path)
    name = os.path.basename(path)
    K, M = len(d["center"]), len(d["obs_center"])
    budget = a.budget if a.budget is not None else default_budget(K)
    model = MODEL_LINF if a.linf else MODEL
    print(f"== {name}: {K} cities, {M} zones, sum tau {sum(d['tau']):.2f}, budget {budget:g} s", flush=True)
    row = {"name": name, "K": K, "M": M, "sum_tau": sum(d["tau"]), "budget": budget}
    if tgxc:
        tg = run_tgxc(tgxc, os.path.abspath(path), a.time_limit, a.strategy, max(10.0, 0.25 * (a.time_limit or 0)),
                      model=model, kill_after=a.kill_after)
        tg["ind_check"] = check_tgxc_trajectory(d, tg["out"], linf=a.linf) if tg["rc"] != "timeout" else None
        print(f"  tgxc: exit {tg['rc']}, wall {tg['wall']:.2f} s, status {tg.get('status')}, verified "
              f"{tg.get('verified')}, tf {fmt(tg.get('tf'))}, strategy {tg.get('strategy')}", flush=True)
        print(f"    summary: {tg['summary']}")
        print(f"    independent check of solution.json discrete phases: {chk_str(tg['ind_check'])}", flush=True)
        row["tgxc"] = tg
    ref = reference(d, budget, lkh_runs=a.lkh_runs, step=a.step, linf=a.linf,
                    log=lambda s: print(s, flush=True))
    b = ref["best"]
    print(f"  reference: tf {b['tf']:.4f} ({'ok' if ref['ok'] else 'FAILED'}), wall {ref['wall']:.1f} s, "
          f"{ref['solves']} solves ({ref['better']} better, {ref['failed']} failed), "
          f"{'neighbourhood exhausted' if ref['exhausted'] else 'budget spent'}", flush=True)
    print(f"    check: {chk_str(b['check'])}", flush=True)
    row["ref"] = ref
    if tgxc and a.cross and row["tgxc"].get("order") and sorted(row["tgxc"]["order"]) == list(range(1, K + 1)):
        vg = leg_graph(d)
        c2 = solve_phased(d, row["tgxc"]["order"], vg=vg, step=a.step, linf=a.linf, max_wall=max(2 * budget, 300))
        print(f"  CasADi on tgxc's order (not part of the reference): {c2['status']} tf {c2['tf']:.4f}, "
              f"check {'holds' if c2['check']['holds'] else 'FAILS'}, {c2['wall_s']:.1f} s", flush=True)
        row["cross"] = c2
    return row


def family_table(rows, a, argv, started):
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    tg0 = next((r["tgxc"] for r in rows if "tgxc" in r), None)
    lines = [
        f"# fastCEMTSPFN-{'1 (l-infinity)' if a.linf else '2 (l2)'} family: tgxc vs CasADi + IPOPT + LKH-3",
        "",
        f"Command: `{argv}`; started {started}, finished {now}; machine: {machine()}, shared with other jobs "
        f"(load average {loadavg()} at the end); commit {git_commit()}"
        + (f"; tgxc binary {tg0['binary']}, run with its defaults"
           + (f" and `--time-limit {a.time_limit:g}`" if a.time_limit is not None else "")
           + (f" (killed after {a.kill_after:g} s)" if a.time_limit is None else "") if tg0 else "") + ".",
        "",
        "Instances: `bench/data/fcemtspfn_family/` (`python3 bench/gen_fcemtspfn.py`). Reference: visibility-graph "
        "shortest paths between the depot and the city centres around the zones -> LKH-3 (elkai) order -> "
        "2K+1-phase CasADi Opti + IPOPT solve (piecewise-constant controls, exact double-integrator step, step "
        f"{a.step:g}, tol 1e-8, MUMPS) -> first-improvement 2-opt / or-opt re-solves (cheapest surrogate delta "
        "first, warm-started from stored legs) until the budget. `ref wall` = the whole pipeline (graph + LKH + "
        "all solves). `ref chk` = the independent check of the reference's best trajectory (40 sub-samples per "
        "interval outside every zone, T[C[i]] >= tau, |v|, |u|, dynamics, boundary); `tgxc ver` = tgxc's own "
        "`verified`, `tgxc chk` = the same independent check on tgxc's exact discrete solution (`solution.json` `discrete.phases`). `ref@tgxc order` = the "
        "reference's single phased solve on tgxc's order (not part of the reference, shows whether a gap is the "
        "order or the NLP).",
        "",
        "| instance | N | zones | Σ τ | tgxc tf | tgxc wall s | tgxc ver / chk | ref tf | ref wall s (budget) | "
        "ref solves (better) | ref chk | tf ratio | wall ratio | ref@tgxc order tf |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        tg = r.get("tgxc") or {}
        ref = r["ref"]
        b = ref["best"]
        ttf = tg.get("tf")
        if tg and tg.get("rc") == "timeout":
            ttf_s = "killed"
        else:
            ttf_s = fmt(ttf, 4) if ttf is not None else "-"
        ch = tg.get("ind_check")
        tver = (f"{'yes' if tg.get('verified') else 'NO'} / {'holds' if ch and ch['holds'] else ('fails' if ch else '-')}"
                if tg else "-")
        rtf = f"{b['tf']:.4f}" if ref["ok"] else f"FAILED ({b['status']}, tf {b['tf']:.3f})"
        ratio_tf = (f"{ttf / b['tf']:.4f}" if ttf is not None and ref["ok"] and tg.get("rc") != "timeout" else "-")
        ratio_w = f"{tg['wall'] / ref['wall']:.3f}" if tg and ref["ok"] and ref["wall"] > 0 else "-"
        cross = r.get("cross")
        cross_s = (f"{cross['tf']:.4f}" + ("" if cross["ok"] and cross["check"]["holds"] else " (fails)")) if cross else "-"
        lines.append(
            f"| {r['name']} | {r['K']} | {r['M']} | {r['sum_tau']:.2f} | {ttf_s} | "
            f"{tg['wall']:.1f} | {tver} | {rtf} | {ref['wall']:.1f} ({ref['budget']:g}) | "
            f"{ref['solves']} ({ref['better']}) | {'holds' if b['check']['holds'] else 'FAILS'} | {ratio_tf} | "
            f"{ratio_w} | {cross_s} |" if tg else
            f"| {r['name']} | {r['K']} | {r['M']} | {r['sum_tau']:.2f} | - | - | - | {rtf} | {ref['wall']:.1f} "
            f"({ref['budget']:g}) | {ref['solves']} ({ref['better']}) | {'holds' if b['check']['holds'] else 'FAILS'}"
            f" | - | - | - |")
    lines.append("")
    lines.append("Orders and details:")
    lines.append("")
    for r in rows:
        tg = r.get("tgxc") or {}
        ref = r["ref"]
        lines.append(f"* {r['name']}: reference first solve tf {ref['first']['tf']:.4f} on the LKH order "
                     f"({ref['first']['wall_s']:.1f} s, {ref['first']['intervals']} intervals), best order "
                     f"{','.join(map(str, ref['best']['order']))}; "
                     f"{'neighbourhood exhausted' if ref['exhausted'] else 'budget spent'}"
                     + (f"; tgxc order {','.join(map(str, tg.get('order') or [])) or '-'}, status {tg.get('status')}"
                        f" (exit {tg.get('rc')}), summary: {tg.get('summary')}" if tg else ""))
    lines.append("")
    return "\n".join(lines)


def strip_row(r):
    """A row without the trajectories (for --rows-out)."""
    out = dict(r)
    ref = dict(r["ref"])
    for k in ("first", "best"):
        ref[k] = {kk: vv for kk, vv in ref[k].items() if kk not in ("phases", "phase_info")}
    out["ref"] = ref
    if "cross" in r:
        out["cross"] = {kk: vv for kk, vv in r["cross"].items() if kk not in ("phases", "phase_info")}
    return out


def jsonable(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=DEFAULT_DATA, help="data JSON in the form of examples/data/fast_cemtspfn_2.json")
    ap.add_argument("--family", nargs="*", default=None,
                    help="instance files (default with no names: bench/data/fcemtspfn_family/*.json); "
                         "run tgxc then the reference per instance and print the table")
    ap.add_argument("--family-out", default=None, help="write the family table to this markdown file")
    ap.add_argument("--rows-out", default=None, help="append each instance's row (JSON lines) to this file")
    ap.add_argument("--render", nargs="+", default=None,
                    help="only render the table from --rows-out files (rows in the given order)")
    ap.add_argument("--budget", type=float, default=None,
                    help="reference wall-time budget in s (default 1.5 s per city, clamped to [30, 240])")
    ap.add_argument("--cross", action="store_true", help="also solve the reference NLP on tgxc's order")
    ap.add_argument("--linf", action="store_true", help="the l-infinity variant (examples/fast_cemtspfn_1.tgx)")
    ap.add_argument("--kill-after", type=float, default=900.0,
                    help="kill tgxc after this many s when no --time-limit is given (default 900)")
    ap.add_argument("--order", help="comma-separated 1-based city order (single phased solve, skips the search)")
    ap.add_argument("--step", type=float, default=0.1, help="target interval length of the guess (default 0.1)")
    ap.add_argument("--lkh-runs", type=int, default=10)
    ap.add_argument("--tgxc", default=os.environ.get("TGXC", "/tmp/tgxc-bench/tgxc"))
    ap.add_argument("--no-tgxc", action="store_true", help="reference only")
    ap.add_argument("--time-limit", type=float, default=None, help="tgxc --time-limit (s); default: none")
    ap.add_argument("--strategy", default=None, help="tgxc --strategy (default: tgxc's own)")
    ap.add_argument("--verbose", action="store_true", help="IPOPT iteration log")
    ap.add_argument("--make-instances", action="store_true", help="write bench/data/fcemtspfn/fc40.json, fc80.json")
    a = ap.parse_args()

    if a.make_instances:
        write_instances()
        return 0
    tgxc = None if a.no_tgxc else find_tgxc(a.tgxc)
    argv = " ".join(["python3", "bench/compare_phased.py"] + sys.argv[1:])
    started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")

    if a.order:
        d = load_data(a.data)
        order = [int(s) for s in a.order.split(",")]
        K = len(d["center"])
        if sorted(order) != list(range(1, K + 1)):
            raise SystemExit(f"the order {order} is not a permutation of 1..{K}")
        r = solve_phased(d, order, vg=leg_graph(d), step=a.step, linf=a.linf, verbose=a.verbose)
        print(f"{r['status']}, tf {r['tf']:.5f}, {r['wall_s']:.1f} s, {r['intervals']} intervals")
        print(f"  check: {chk_str(r['check'])}")
        return 0

    if a.render:
        rows, meta = [], []
        for fn in a.render:
            with open(fn) as f:
                for line in f:
                    if line.strip():
                        r = json.loads(line)
                        meta.append(r.pop("_meta"))
                        rows.append(r)
        idx = sorted(range(len(rows)), key=lambda i: (rows[i]["K"], rows[i]["M"], i))  # stable: by N, zones
        rows, meta = [rows[i] for i in idx], [meta[i] for i in idx]
        cmds = list(dict.fromkeys(m["argv"] for m in meta))
        table = family_table(rows, a, " ; ".join(cmds), min(m["started"] for m in meta))
        if a.family_out:
            with open(a.family_out, "w") as f:
                f.write(table)
        print(table)
        return 0

    paths = [a.data] if a.family is None else (a.family or sorted(glob.glob(os.path.join(FAMILY_DIR, "*.json"))))
    rows = []
    for p in paths:
        rows.append(run_instance(p, a, tgxc))
        if a.rows_out:
            with open(a.rows_out, "a") as f:
                f.write(json.dumps(dict(strip_row(rows[-1]), _meta={"argv": argv, "started": started}),
                                   default=jsonable) + "\n")
        table = family_table(rows, a, argv, started)
        if a.family_out:  # rewritten after every instance so a killed run keeps its rows
            os.makedirs(os.path.dirname(os.path.abspath(a.family_out)), exist_ok=True)
            with open(a.family_out, "w") as f:
                f.write(table)
    print()
    print(family_table(rows, a, argv, started))
    if a.family_out:
        print(f"wrote {a.family_out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
