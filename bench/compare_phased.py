#!/usr/bin/env python3
"""fastCEMTSPFN-2 as a phased problem: CasADi + IPOPT (+ LKH-3) vs `tgxc solve`.

The anchor of issue 5. For a data file in the form of
examples/data/fast_cemtspfn_2.json (keys center, axes, angle, tau,
obs_center, obs_axes, obs_angle, depot, vmax, umax) this script

(a) takes a visiting order from LKH-3 (the `elkai` package) on the Euclidean
    distances between the depot and the city centres. The surrogate ignores
    the obstacles (SOLVING.md §1 used shortest grid paths around them; this
    one does not);
(b) solves the multi-phase problem of examples/fast_cemtspfn_2.tgx for that
    order in CasADi Opti + IPOPT (MUMPS, exact Hessian): 2K+1 phases (travel,
    then one dwell phase per visit, then the travel home), each with free
    duration and a fixed number of intervals; piecewise-constant controls per
    interval with the exact double-integrator step
        x_{k+1} = x_k + h v_k + h^2/2 u_k,   v_{k+1} = v_k + h u_k;
    |u_k| <= umax per interval, |v| <= vmax at the nodes (v is linear inside
    an interval, so this holds everywhere); in a dwell phase every node lies
    inside the city's ellipse and the duration is >= tau; every node of every
    phase lies outside every forbidden ellipse; start and end at rest at the
    depot; minimise tf = sum of the phase durations;
(c) runs `tgxc solve examples/fast_cemtspfn_2.tgx --data FILE` and, when its
    solution.json has an order different from LKH's, solves CasADi on that
    order too; then prints order, tf, wall time and the ratio tgxc / CasADi.

Every CasADi solution is re-checked here on a fine sub-grid of each interval
(positions are exact quadratics in t): time spent inside each city (the exact
T[C[i]], total over all passes) against tau, the smallest normalised obstacle
value (must be >= 1), the largest |v| and |u|.

    python3 bench/compare_phased.py                       # the 11-city example
    python3 bench/compare_phased.py --data bench/data/fcemtspfn/fc40.json
    python3 bench/compare_phased.py --no-tgxc             # CasADi only
    python3 bench/compare_phased.py --write               # append to bench/results/phased.md
    python3 bench/compare_phased.py --make-instances      # (re)write fc40.json, fc80.json

Wall times: "LKH" = elkai; "build" = building the Opti problem; "IPOPT" =
the solve call; "CasADi total" = LKH + build + IPOPT (the whole pipeline as
a user runs it). tgxc's wall is the whole process (`tgxc solve`, order search
included).
"""

import argparse
import datetime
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

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODEL = os.path.join(ROOT, "examples", "fast_cemtspfn_2.tgx")
DEFAULT_DATA = os.path.join(ROOT, "examples", "data", "fast_cemtspfn_2.json")
RESULTS = os.path.join(HERE, "results", "phased.md")
INST_DIR = os.path.join(HERE, "data", "fcemtspfn")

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


# ----------------------------------------------------------------- order


def lkh_order(d, runs):
    """LKH-3 (elkai) on centre distances, depot = node 0. 1-based city order."""
    import elkai

    pts = [d["depot"]] + d["center"]
    n = len(pts)
    mat = [[math.hypot(pts[i][0] - pts[j][0], pts[i][1] - pts[j][1]) for j in range(n)] for i in range(n)]
    t = time.perf_counter()
    if n <= 3:
        tour = list(range(n)) + [0]
    else:
        tour = elkai.DistanceMatrix(mat).solve_tsp(runs=runs)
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


def solve_phased(d, order, step=0.1, obs_margin=0.003, city_margin=0.001, tol=1e-8, max_iter=3000, verbose=False):
    import casadi as ca

    t_build = time.perf_counter()
    vmax, umax = float(d["vmax"]), float(d["umax"])
    depot = [float(x) for x in d["depot"]]
    K = len(order)
    cities = [(d["center"][i - 1], d["axes"][i - 1], d["angle"][i - 1], d["tau"][i - 1]) for i in order]
    obstacles = list(zip(d["obs_center"], d["obs_axes"], d["obs_angle"]))

    # phases: travel 0, dwell 1, travel 1, ..., dwell K, travel K
    waypoints = [depot] + [c[0] for c in cities] + [depot]
    phases = []  # (kind, city index in `cities` or None, guess duration, n intervals, A, B)
    for j in range(K + 1):
        a, b = waypoints[j], waypoints[j + 1]
        dist = math.hypot(b[0] - a[0], b[1] - a[1])
        tg = max(stop_to_stop(dist, vmax, umax), 0.2)
        phases.append(("travel", None, tg, max(2, math.ceil(tg / step)), a, b))
        if j < K:
            tau = cities[j][3]
            td = max(tau, 0.05)
            phases.append(("dwell", j, td, max(2, math.ceil(td / step)), b, b))

    opti = ca.Opti()
    X, U, T = [], [], []
    J = 0
    for p, (kind, ci, tg, n, A, B) in enumerate(phases):
        x = opti.variable(4, n + 1)
        u = opti.variable(2, n)
        Tp = opti.variable()
        X.append(x)
        U.append(u)
        T.append(Tp)
        J = J + Tp
        h = Tp / n
        for k in range(n):
            xk = x[:, k]
            uk = u[:, k]
            opti.subject_to(x[0:2, k + 1] == xk[0:2] + h * xk[2:4] + (h * h / 2) * uk)
            opti.subject_to(x[2:4, k + 1] == xk[2:4] + h * uk)
            opti.subject_to(ca.sumsqr(uk) <= umax * umax)
        for k in range(n + 1):
            opti.subject_to(ca.sumsqr(x[2:4, k]) <= vmax * vmax)
            for (oc, oa, oang) in obstacles:
                cs, sn = math.cos(oang), math.sin(oang)
                dx, dy = x[0, k] - oc[0], x[1, k] - oc[1]
                e1, e2 = cs * dx + sn * dy, -sn * dx + cs * dy
                opti.subject_to((e1 / (oa[0] + obs_margin)) ** 2 + (e2 / (oa[1] + obs_margin)) ** 2 >= 1)
        if kind == "dwell":
            c, ax, ang, tau = cities[ci]
            cs, sn = math.cos(ang), math.sin(ang)
            for k in range(n + 1):
                dx, dy = x[0, k] - c[0], x[1, k] - c[1]
                e1, e2 = cs * dx + sn * dy, -sn * dx + cs * dy
                opti.subject_to((e1 / (ax[0] - city_margin)) ** 2 + (e2 / (ax[1] - city_margin)) ** 2 <= 1)
            opti.subject_to(Tp >= tau)
        else:
            opti.subject_to(Tp >= 1e-3)
        opti.subject_to(Tp <= 1000)
        if p > 0:
            opti.subject_to(x[:, 0] == X[p - 1][:, -1])
        # initial guess: smoothstep A -> B over the guess duration
        xs = []
        for k in range(n + 1):
            s = k / n
            f = 3 * s * s - 2 * s ** 3
            fd = (6 * s - 6 * s * s) / tg
            xs.append([A[0] + (B[0] - A[0]) * f, A[1] + (B[1] - A[1]) * f, (B[0] - A[0]) * fd, (B[1] - A[1]) * fd])
        opti.set_initial(x, ca.DM(xs).T)
        us = []
        for k in range(n):
            dv = [(xs[k + 1][2] - xs[k][2]) / (tg / n), (xs[k + 1][3] - xs[k][3]) / (tg / n)]
            us.append(dv)
        opti.set_initial(u, ca.DM(us).T)
        opti.set_initial(Tp, tg)
    opti.subject_to(X[0][:, 0] == ca.DM([depot[0], depot[1], 0, 0]))
    opti.subject_to(X[-1][:, -1] == ca.DM([depot[0], depot[1], 0, 0]))
    opti.minimize(J)
    opts = {"print_time": False, "ipopt": {"print_level": 5 if verbose else 0, "tol": tol, "max_iter": max_iter,
                                           "linear_solver": "mumps", "sb": "yes"}}
    opti.solver("ipopt", opts)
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
    Ts = [float(val(Tp)) for Tp in T]
    xs = [val(x).reshape(4, -1) if hasattr(val(x), "reshape") else val(x) for x in X]
    us = [val(u) for u in U]
    import numpy as np

    xs = [np.array(x).reshape(4, -1) for x in xs]
    us = [np.array(u).reshape(2, -1) for u in us]
    check = exact_check(d, phases, Ts, xs, us)
    return {
        "ok": ok,
        "status": stats.get("return_status", "?"),
        "iterations": int(stats.get("iter_count", -1)),
        "tf": sum(Ts),
        "build_s": build_s,
        "solve_s": solve_s,
        "nvar": int(opti.nx),
        "ncon": int(opti.ng),
        "intervals": sum(ph[3] for ph in phases),
        "check": check,
    }


def exact_check(d, phases, Ts, xs, us, sub=40):
    """Fine re-evaluation of a piecewise-constant-control solution."""
    vmax, umax = float(d["vmax"]), float(d["umax"])
    n_c = len(d["center"])
    inside_t = [0.0] * n_c
    min_obs = math.inf
    max_v = 0.0
    max_u = 0.0
    dyn_err = 0.0
    prev_end = None
    for p, ph in enumerate(phases):
        n = ph[3]
        h = Ts[p] / n
        x, u = xs[p], us[p]
        if prev_end is not None:
            dyn_err = max(dyn_err, max(abs(x[i, 0] - prev_end[i]) for i in range(4)))
        for k in range(n):
            p0, v0, uk = x[0:2, k], x[2:4, k], u[:, k]
            max_u = max(max_u, math.hypot(uk[0], uk[1]))
            # exact propagation vs the next node
            p1 = p0 + h * v0 + h * h / 2 * uk
            v1 = v0 + h * uk
            dyn_err = max(dyn_err, float(max(abs(p1 - x[0:2, k + 1]).max(), abs(v1 - x[2:4, k + 1]).max())))
            for j in range(sub):
                s = (j + 0.5) / sub * h
                pt = p0 + s * v0 + s * s / 2 * uk
                vt = v0 + s * uk
                max_v = max(max_v, math.hypot(vt[0], vt[1]))
                for i in range(n_c):
                    if ell_value(pt, d["center"][i], d["axes"][i], d["angle"][i]) <= 1.0:
                        inside_t[i] += h / sub
                for (oc, oa, oang) in zip(d["obs_center"], d["obs_axes"], d["obs_angle"]):
                    min_obs = min(min_obs, ell_value(pt, oc, oa, oang))
        prev_end = x[:, -1]
    slack = [inside_t[i] - d["tau"][i] for i in range(n_c)]
    depot = d["depot"]
    e0 = max(abs(xs[0][0, 0] - depot[0]), abs(xs[0][1, 0] - depot[1]), abs(xs[0][2, 0]), abs(xs[0][3, 0]))
    e1 = max(abs(xs[-1][0, -1] - depot[0]), abs(xs[-1][1, -1] - depot[1]), abs(xs[-1][2, -1]), abs(xs[-1][3, -1]))
    # sub-grid sampling resolves T to about h / sub; call it held within that.
    h_min = min(Ts[p] / phases[p][3] for p in range(len(phases)))
    tol_T = 2.0 * max(Ts[p] / phases[p][3] for p in range(len(phases))) / sub
    holds = (
        min(slack) >= -tol_T
        and (min_obs >= 1.0 - 1e-6 if math.isfinite(min_obs) else True)
        and max_v <= vmax * (1 + 1e-6) + 1e-9
        and max_u <= umax * (1 + 1e-6) + 1e-9
        and dyn_err <= 1e-6
        and max(e0, e1) <= 1e-6
    )
    return {"min_T_slack": min(slack), "tol_T": tol_T, "min_obs": min_obs, "max_v": max_v, "max_u": max_u,
            "dyn_err": dyn_err, "bc_err": max(e0, e1), "h_min": h_min, "holds": holds}


# ----------------------------------------------------------------- tgxc


def run_tgxc(tgxc, data_path, time_limit, strategy, grace):
    out = tempfile.mkdtemp(prefix="tgxc-phased-")
    cmd = [tgxc, "solve", MODEL, "--data", data_path, "--out", out, "-q"]
    if time_limit is not None:
        cmd += ["--time-limit", str(time_limit)]
    if strategy:
        cmd += ["--strategy", strategy]
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    timeout = None if time_limit is None else time_limit + grace
    try:
        so, se = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        so, se = proc.communicate()
        rc = "timeout"
    wall = time.perf_counter() - t
    mt = datetime.datetime.fromtimestamp(os.stat(tgxc).st_mtime, datetime.timezone.utc)
    res = {"binary": f"`{tgxc}` (modified {mt:%Y-%m-%d %H:%M} UTC)", "cmd": " ".join(cmd), "rc": rc, "wall": wall, "stderr": (se or "").strip()[-600:], "out": out}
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=DEFAULT_DATA, help="data JSON in the form of examples/data/fast_cemtspfn_2.json")
    ap.add_argument("--order", help="comma-separated 1-based city order (skips LKH)")
    ap.add_argument("--step", type=float, default=0.1, help="target interval length of the guess (default 0.1)")
    ap.add_argument("--lkh-runs", type=int, default=10)
    ap.add_argument("--tgxc", default=os.environ.get("TGXC", "/tmp/tgxc-bench/tgxc"))
    ap.add_argument("--no-tgxc", action="store_true", help="CasADi only")
    ap.add_argument("--time-limit", type=float, default=60.0, help="tgxc --time-limit (s)")
    ap.add_argument("--strategy", default=None, help="tgxc --strategy (default: tgxc's own)")
    ap.add_argument("--verbose", action="store_true", help="IPOPT iteration log")
    ap.add_argument("--write", action="store_true", help=f"append the table to {os.path.relpath(RESULTS, ROOT)}")
    ap.add_argument("--make-instances", action="store_true", help="write bench/data/fcemtspfn/fc40.json, fc80.json")
    a = ap.parse_args()

    if a.make_instances:
        write_instances()
        return 0

    d = load_data(a.data)
    name = os.path.relpath(os.path.abspath(a.data), ROOT)
    K, M = len(d["center"]), len(d["obs_center"])
    print(f"{name}: {K} cities, {M} obstacles")

    if a.order:
        order = [int(s) for s in a.order.split(",")]
        lkh_s = 0.0
    else:
        order, lkh_s = lkh_order(d, a.lkh_runs)
    if sorted(order) != list(range(1, K + 1)):
        raise SystemExit(f"the order {order} is not a permutation of 1..{K}")
    print(f"LKH order ({lkh_s:.3f} s, centre distances, obstacle-unaware): {order}")

    rows = []
    cas = solve_phased(d, order, step=a.step, verbose=a.verbose)
    cas["order"] = order
    cas["lkh_s"] = lkh_s
    cas["label"] = "LKH"
    rows.append(cas)
    print_cas(cas)

    tg = None
    if not a.no_tgxc:
        tgxc = a.tgxc
        if not (os.path.isfile(tgxc) and os.access(tgxc, os.X_OK)):
            w = shutil.which(tgxc)
            if not w:
                raise SystemExit(f"tgxc binary not found: {tgxc} (use --tgxc PATH or --no-tgxc)")
            tgxc = w
        grace = max(10.0, 0.25 * a.time_limit)
        tg = run_tgxc(tgxc, os.path.abspath(a.data), a.time_limit, a.strategy, grace)
        print(f"tgxc: {tg['cmd']}")
        print(f"  exit {tg['rc']}, wall {tg['wall']:.2f} s, status {tg.get('status')}, verified {tg.get('verified')}, "
              f"tf {fmt(tg.get('tf'))}, strategy {tg.get('strategy')}, iterations {tg.get('iterations')}")
        if tg.get("order"):
            print(f"  order {tg['order']}")
        if tg.get("message"):
            print(f"  message: {tg['message']}")
        if tg["rc"] not in (0, 3) and tg["stderr"]:
            print("  stderr: " + tg["stderr"].replace("\n", "\n    "))
        to = tg.get("order") or []
        if to and to != order and sorted(to) == list(range(1, K + 1)):
            c2 = solve_phased(d, to, step=a.step, verbose=a.verbose)
            c2["order"] = to
            c2["lkh_s"] = 0.0
            c2["label"] = "tgxc's order"
            rows.append(c2)
            print_cas(c2)

    table = render(name, K, M, rows, tg, a)
    print()
    print(table)
    if a.write:
        os.makedirs(os.path.dirname(RESULTS), exist_ok=True)
        new = not os.path.exists(RESULTS)
        with open(RESULTS, "a") as f:
            if new:
                f.write(HEADER)
            f.write(table + "\n")
        print(f"appended to {os.path.relpath(RESULTS, ROOT)}")
    return 0


HEADER = """# fastCEMTSPFN-2: CasADi + IPOPT (+ LKH-3) vs tgxc on the phased problem

Written by `bench/compare_phased.py` (see its docstring for the exact
formulation). CasADi side: order from LKH-3 (elkai) on centre distances
(obstacle-unaware), 2K+1 phases with free durations, piecewise-constant
controls with the exact double-integrator step, IPOPT (MUMPS, exact Hessian,
tol 1e-8); its solution is re-checked on a 40-point sub-grid per interval
(`check`: every T[C[i]] >= tau, obstacles, |v|, |u|, dynamics, boundary).
tgxc side: `tgxc solve examples/fast_cemtspfn_2.tgx` with its own order
search; its `verified` is tgxc's exact verification.
CasADi total = LKH + build + IPOPT; tgxc wall = the whole process.

"""


def print_cas(c):
    ch = c["check"]
    print(f"CasADi ({c['label']}): {c['status']}, {c['iterations']} it, tf {c['tf']:.5f}, "
          f"build {c['build_s']:.2f} s, IPOPT {c['solve_s']:.2f} s, {c['intervals']} intervals, "
          f"{c['nvar']} vars, {c['ncon']} constraints")
    print(f"  check: {'holds' if ch['holds'] else 'FAILS'} (min T - tau {ch['min_T_slack']:.2e} (tol {ch['tol_T']:.1e}), "
          f"min obstacle value {ch['min_obs']:.4f}, max |v| {ch['max_v']:.6f}, max |u| {ch['max_u']:.6f}, "
          f"dynamics {ch['dyn_err']:.1e}, boundary {ch['bc_err']:.1e})")


def render(name, K, M, rows, tg, a):
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    argv = " ".join(["python3", "bench/compare_phased.py"] + [x for x in sys.argv[1:]])
    lines = [f"## {name} ({K} cities, {M} obstacles) — {now}", "",
             f"Command: `{argv}`; machine: {machine()}; commit {git_commit()}"
             + (f"; tgxc `--time-limit {a.time_limit:g}`, binary {tg['binary']}" if tg else "")
             + f"; load average {loadavg()} at the end.", "",
             "| solver | order from | status | it | tf | check / verified | LKH s | build s | solve s | total s | order |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in rows:
        tot = c["lkh_s"] + c["build_s"] + c["solve_s"]
        c["total"] = tot
        lines.append(f"| CasADi+IPOPT | {c['label']} | {c['status']} | {c['iterations']} | {c['tf']:.5f} | "
                     f"{'holds' if c['check']['holds'] else 'fails'} | {c['lkh_s']:.3f} | {c['build_s']:.2f} | "
                     f"{c['solve_s']:.2f} | {tot:.2f} | {','.join(map(str, c['order']))} |")
    if tg:
        st = tg.get("status") if tg["rc"] != "timeout" else "timeout"
        lines.append(f"| tgxc | own ({tg.get('strategy') or '-'}) | {st} (exit {tg['rc']}) | {fmt(tg.get('iterations'))} | "
                     f"{fmt(tg.get('tf'), 5)} | {'verified' if tg.get('verified') else 'not verified'} | - | - | "
                     f"{fmt(tg.get('solver_wall'), 2)} | {tg['wall']:.2f} | {','.join(map(str, tg.get('order') or [])) or '-'} |")
        base = rows[0]
        lines.append("")
        r_t = tg["wall"] / base["total"] if base["total"] > 0 else float("nan")
        tf_s = ""
        if tg.get("tf") is not None and tg["rc"] != "timeout":
            tf_s = f", tf tgxc / CasADi(LKH) = {tg['tf'] / base['tf']:.4f}"
            if len(rows) > 1:
                tf_s += f", tf tgxc / CasADi(tgxc's order) = {tg['tf'] / rows[1]['tf']:.4f}"
        lines.append(f"Ratio wall tgxc / CasADi total (LKH order) = {r_t:.2f}{tf_s}.")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
