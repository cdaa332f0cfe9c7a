#!/usr/bin/env python3
"""Run the public benchmark sets through `tgxc convert` + `tgxc solve` (issue 6).

    python3 bench/run_benchmarks.py cetsp|op|ktsp|all [--subset NAMES] [--time-limit S]
                                    [--tgxc PATH] [--jobs J] [--write]

Sets (data in bench/data, copied from ../shared/benchmarks):
* cetsp — the 20 files of cetsp/2D and the six cetsp/RND/team{1..6}_* files
  with the published radii (not the *rdmRad variants), model
  examples/cetsp_time.tgx (the smooth min-time form of examples/cetsp.tgx,
  same optimum); best known = best-known-2D10.txt; our value = the
  objective (tour length = tf at unit speed); gap % = (ours - best) / best.
* op — every budget of op/chao64 and op/chao66, model examples/op.tgx; best
  known = the maximum over the published methods of op/results/*.log for that
  set and budget; our value = the objective (total score); gap % =
  (best - ours) / best (shortfall); budget used = tf - t0 (wmax = 1, so time
  = length bound) against the budget tmax.
* ktsp — the 15 Tsiligirides files of ktsp/, model examples/ktsp.tgx; no
  published values (they are reported so they can be compared): our value =
  the tour duration tf.

Each instance: `tgxc convert FILE --kind K -o data.json`, then
`tgxc solve MODEL --data data.json --out DIR --time-limit S -q` with a
subprocess timeout of S + max(15, S/4) seconds; a killed run is a row
"timeout". Work files go to --workdir (default /tmp/tgxc-bench/runs/SET/NAME).

Independent checks from DIR/solution.json (column "check"; "ok" when all
agree), computed on the sampled trajectory (>= 1000 points, a polyline):
* cetsp: polyline length of the label vs the objective (flag when the
  polyline is more than 0.5 % longer: it cuts corners, so shorter is
  expected); every disk within radius + tol of the polyline (tol = 1e-3 ·
  radius + 1e-6 + half the longest sample segment next to the nearest
  point, the room for a kink between samples; flags misses); start and end
  at the depot;
* op: score recomputed from the points within 1.5 r + wmax·dt/2 of the
  polyline (dt = sample step: room for a hairpin between samples) vs the
  objective; tf - t0 <= tmax and polyline length <= tmax (budget violation);
  start and finish;
* ktsp: every point within 1.5 r of the polyline; max |v| over the samples
  <= vmax (1 + 1e-3); closure p(tf) = p(t0).
The sampled polyline cuts corners by at most about spacing² · curvature / 8,
hence the tolerances; a flag means "look at this run", not a proof.

--subset takes comma-separated instance names or shell patterns
(`rotatingDiamonds*,bubbles1`). --write writes bench/results/SET.md (one
table per set, with the summary, command, date, machine and commit);
without it the tables are only printed.
"""

import argparse
import concurrent.futures
import datetime
import fnmatch
import json
import math
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(HERE, "data")
RESULTS = os.path.join(HERE, "results")

MODELS = {
    # The smooth minimum-time form of the CETSP (same optimum as the paper's
    # `cetsp.tgx`, whose ∫‖w‖ on [0, 1] is nonsmooth at w = 0 and invariant
    # under re-timing; see the model's header). `--model` picks another.
    "cetsp": os.path.join(ROOT, "examples", "cetsp_time.tgx"),
    "op": os.path.join(ROOT, "examples", "op.tgx"),
    "ktsp": os.path.join(ROOT, "examples", "ktsp.tgx"),
}
DEFAULT_LIMIT = {"cetsp": 45.0, "op": 30.0, "ktsp": 60.0}


# ----------------------------------------------------------------- instances


def list_txt(d):
    return sorted(os.path.join(d, f) for f in os.listdir(d) if f.endswith(".txt"))


def stem(p):
    return os.path.splitext(os.path.basename(p))[0]


def read_best_cetsp():
    best = {}
    with open(os.path.join(DATA, "cetsp", "best-known-2D10.txt")) as f:
        for line in f:
            t = line.split()
            if len(t) == 2:
                try:
                    best[t[0]] = float(t[1])
                except ValueError:
                    pass
    return best


OP_SETS = {"chao64": "Chao diamond-shaped Set", "chao66": "Chao squared-shaped Set"}


def read_best_op():
    """set -> budget -> (max score, methods reaching it)."""
    best = {s: {} for s in OP_SETS}
    rd = os.path.join(DATA, "op", "results")
    for fn in sorted(os.listdir(rd)):
        if not fn.endswith(".log"):
            continue
        with open(os.path.join(rd, fn)) as f:
            for line in f:
                fields = dict(kv.split(":", 1) for kv in line.strip().split(";") if ":" in kv)
                for s, nm in OP_SETS.items():
                    if fields.get("NAME", "").strip() == nm:
                        b = int(fields["BUDGET"])
                        r = float(fields["REWARDS"])
                        cur = best[s].get(b)
                        if cur is None or r > cur[0]:
                            best[s][b] = (r, [fields.get("METHOD", "?")])
                        elif r == cur[0]:
                            cur[1].append(fields.get("METHOD", "?"))
    return best


def instances(which):
    if which == "cetsp":
        best = read_best_cetsp()
        files = list_txt(os.path.join(DATA, "cetsp", "2D"))
        files += [p for p in list_txt(os.path.join(DATA, "cetsp", "RND"))
                  if stem(p).startswith("team") and "rdmRad" not in stem(p)]
        return [{"set": "cetsp", "name": stem(p), "file": p, "best": best.get(stem(p))} for p in files]
    if which == "op":
        out = []
        for s in ["chao64", "chao66"]:
            for p in list_txt(os.path.join(DATA, "op", s)):
                out.append({"set": "op", "name": stem(p), "file": p, "opset": s})
        return out
    if which == "ktsp":
        return [{"set": "ktsp", "name": stem(p), "file": p, "best": None} for p in list_txt(os.path.join(DATA, "ktsp"))]
    raise SystemExit(f"unknown set {which}")


# ----------------------------------------------------------------- geometry


def seg_dist(p, a, b):
    ax, ay = b[0] - a[0], b[1] - a[1]
    L = ax * ax + ay * ay
    if L == 0.0:
        return math.hypot(p[0] - a[0], p[1] - a[1])
    s = max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / L))
    return math.hypot(p[0] - a[0] - s * ax, p[1] - a[1] - s * ay)


def poly_dist(p, pts):
    """Distance from p to the polyline pts (list of (x, y)), and the sampling's
    own resolution there: the longest of the nearest segment and its two
    neighbours (a kink of the true path between samples can sit half of
    either adjacent segment away from the chord)."""
    best, at = math.inf, -1
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        # cheap reject on the bounding box
        if (min(a[0], b[0]) - best > p[0] or max(a[0], b[0]) + best < p[0]
                or min(a[1], b[1]) - best > p[1] or max(a[1], b[1]) + best < p[1]):
            continue
        dd = seg_dist(p, a, b)
        if dd < best:
            best, at = dd, i
    seg = 0.0
    for i in (at - 1, at, at + 1):
        if 0 <= i < len(pts) - 1:
            a, b = pts[i], pts[i + 1]
            seg = max(seg, math.hypot(b[0] - a[0], b[1] - a[1]))
    return best, seg


def reached(p, pts, r):
    """p within r of the label path, allowing for the samples cutting a corner
    of a kinked path (a tour touching a disk at a kink): the polyline can
    pass at most half a segment away from the true path's corner."""
    dd, seg = poly_dist(p, pts)
    return dd <= r * (1 + 1e-3) + 1e-6 + seg / 2, dd - r


def poly_len(pts):
    return sum(math.hypot(pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]) for i in range(len(pts) - 1))


def position(sol):
    tr = sol.get("trajectory") or {}
    for group in ("labels", "states"):
        g = tr.get(group) or {}
        for a, b in (("l[1]", "l[2]"), ("p[1]", "p[2]")):
            if a in g and b in g:
                xs, ys = g[a], g[b]
                if all(isinstance(v, (int, float)) for v in xs + ys):
                    return list(zip(xs, ys))
    return None


def num_or_none(x):
    return x if isinstance(x, (int, float)) and math.isfinite(x) else None


# ----------------------------------------------------------------- checks


def check_cetsp(data, sol, row):
    flags = []
    pts = position(sol)
    obj = num_or_none(sol.get("objective"))
    if pts is None:
        return ["no trajectory"]
    L = poly_len(pts)
    row["recomputed"] = L
    # One-sided: the polyline through the samples cuts the route's corners
    # (shorter), and in the minimum-time form tf >= length (speed <= 1), so
    # only a sampled route longer than the reported value is suspect.
    if obj is not None and L > obj * (1 + 5e-3) + 1e-9:
        flags.append(f"sampled length {L:.4f} vs objective {obj:.4f}")
    miss = 0
    worst = 0.0
    for c, r in zip(data["center"], data["radius"]):
        ok, ex = reached(c, pts, r)
        if not ok:
            miss += 1
            worst = max(worst, ex)
    if miss:
        flags.append(f"{miss} disk(s) not reached (worst by {worst:.3g})")
    dep = data["depot"]
    e = max(math.hypot(pts[0][0] - dep[0], pts[0][1] - dep[1]), math.hypot(pts[-1][0] - dep[0], pts[-1][1] - dep[1]))
    if e > 1e-3:
        flags.append(f"ends {e:.3g} from the depot")
    return flags


def check_op(data, sol, row):
    flags = []
    pts = position(sol)
    obj = num_or_none(sol.get("objective"))
    t0, tf = num_or_none(sol.get("t0")), num_or_none(sol.get("tf"))
    tmax = float(data["tmax"])
    if t0 is not None and tf is not None:
        row["used"] = tf - t0
        if tf - t0 > tmax * (1 + 1e-6) + 1e-9:
            flags.append(f"budget violated: tf - t0 = {tf - t0:.4f} > {tmax:g}")
    if pts is None:
        return flags + ["no trajectory"]
    L = poly_len(pts)
    row["length"] = L
    if L > tmax * (1 + 1e-6) + 1e-9:
        flags.append(f"budget violated: path length {L:.4f} > {tmax:g}")
    r = float(data.get("r", 0.01))
    # A walk at speed <= wmax can make a hairpin excursion to a point between
    # two samples dt apart and come back: allow wmax * dt / 2 on top of r.
    ts = (sol.get("trajectory") or {}).get("t") or []
    dt = max((ts[i + 1] - ts[i] for i in range(len(ts) - 1)), default=0.0)
    tol = 1.5 * r + float(data.get("wmax", 1.0)) * dt / 2
    score = 0.0
    for c, s in zip(data["center"], data["sigma"]):
        if reached(c, pts, tol)[0]:
            score += s
    row["recomputed"] = score
    if obj is not None and abs(score - obj) > 1e-6:
        flags.append(f"score recomputed {score:g} vs objective {obj:g}")
    # The model's points are disks of radius r; Chao's OP visits the points
    # themselves. The straight path start -> visited points (in tgxc's order)
    # -> finish is the shortest point-exact walk in that order.
    order = sol.get("order") or []
    if order and all(isinstance(i, int) and 1 <= i <= len(data["center"]) for i in order):
        ps = [data["start"]] + [data["center"][i - 1] for i in order] + [data["finish"]]
        cp = sum(math.hypot(ps[i + 1][0] - ps[i][0], ps[i + 1][1] - ps[i][1]) for i in range(len(ps) - 1))
        row["point_path"] = cp
        if cp > tmax * (1 + 1e-9):
            row["r_only"] = True
            flags.append(f"within budget only thanks to r = {r:g}: the path through the points themselves "
                         f"is {cp:.4f} > {tmax:g}")
    for nm, key, i in (("start", "start", 0), ("finish", "finish", -1)):
        q = data[key]
        e = math.hypot(pts[i][0] - q[0], pts[i][1] - q[1])
        if e > 1e-3:
            flags.append(f"{nm} off by {e:.3g}")
    return flags


def tsp_length(pts):
    """Closed-tour length of LKH-3 (elkai) through pts; None without elkai."""
    try:
        import elkai
    except ImportError:
        return None
    n = len(pts)
    if n < 3:
        return 2 * math.dist(pts[0], pts[-1])
    mat = [[math.dist(pts[i], pts[j]) for j in range(n)] for i in range(n)]
    tour = elkai.DistanceMatrix(mat).solve_tsp(runs=10)
    return sum(mat[tour[i]][tour[i + 1]] for i in range(len(tour) - 1))


def check_ktsp(data, sol, row):
    flags = []
    L = tsp_length([tuple(p) for p in data["points"]])
    if L is not None:
        # every closed tour through the points is at least the TSP length,
        # flown at most at vmax (minus 2r per point for the radius-r disks)
        n = len(data["points"])
        row["lb"] = max(0.0, L - 2 * float(data.get("r", 0.01)) * n) / float(data.get("vmax", 3))
    pts = position(sol)
    if pts is None:
        return ["no trajectory"]
    r = float(data.get("r", 0.01))
    miss = 0
    for c in data["points"]:
        if not reached(c, pts, 1.5 * r)[0]:
            miss += 1
    if miss:
        flags.append(f"{miss} point(s) not passed")
    st = (sol.get("trajectory") or {}).get("states") or {}
    if "v[1]" in st and "v[2]" in st:
        vm = max(math.hypot(a, b) for a, b in zip(st["v[1]"], st["v[2]"]))
        row["max_v"] = vm
        vmax = float(data.get("vmax", 3))
        if vm > vmax * (1 + 1e-3):
            flags.append(f"max |v| {vm:.4f} > {vmax:g}")
    e = math.hypot(pts[0][0] - pts[-1][0], pts[0][1] - pts[-1][1])
    if e > 1e-3:
        flags.append(f"not closed ({e:.3g})")
    return flags


CHECKS = {"cetsp": check_cetsp, "op": check_op, "ktsp": check_ktsp}


# ----------------------------------------------------------------- running


def run(cmd, timeout):
    """(returncode or 'timeout', stdout, stderr, wall). Kills the whole process group on timeout."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        so, se = p.communicate(timeout=timeout)
        rc = p.returncode
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        so, se = p.communicate()
        rc = "timeout"
    return rc, so or "", se or "", time.perf_counter() - t


def last_error(text):
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    errs = [ln for ln in lines if ln.startswith("error") or "panicked" in ln]
    pick = errs[-1] if errs else (lines[-1] if lines else "")
    return pick[:200]


def one(inst, a, best_op):
    wd = os.path.join(a.workdir, inst["set"], inst["name"])
    if os.path.isdir(wd):
        shutil.rmtree(wd)
    os.makedirs(wd)
    dj = os.path.join(wd, "data.json")
    out = os.path.join(wd, "out")
    row = {"name": inst["name"], "set": inst["set"], "best": inst.get("best"), "status": None, "verified": False,
           "ours": None, "wall": None, "flags": []}
    rc, so, se, w = run([a.tgxc, "convert", inst["file"], "--kind", inst["set"], "-o", dj], 60)
    if rc != 0:
        row["status"] = "convert timeout" if rc == "timeout" else f"convert error (exit {rc})"
        row["flags"].append(last_error(se))
        return row
    with open(dj) as f:
        data = json.load(f)
    row["size"] = len(data.get("center") or data.get("points") or [])
    if inst["set"] == "op":
        row["tmax"] = float(data["tmax"])
        b = best_op[inst["opset"]].get(int(round(row["tmax"])))
        row["best"] = b[0] if b else None
    timeout = a.time_limit + max(15.0, a.time_limit / 4)
    cmd = [a.tgxc, "solve", a.model or MODELS[inst["set"]], "--data", dj, "--out", out, "--time-limit", f"{a.time_limit:g}", "-q"]
    if a.strategy:
        cmd += ["--strategy", a.strategy]
    rc, so, se, w = run(cmd, timeout)
    row["wall"] = w
    row["rc"] = rc
    if rc == "timeout":
        row["status"] = "timeout"
        row["flags"].append(f"killed after {timeout:g} s")
        return row
    sp = os.path.join(out, "solution.json")
    if not os.path.exists(sp):
        row["status"] = f"error (exit {rc})"
        row["flags"].append(last_error(se))
        return row
    try:
        with open(sp) as f:
            sol = json.load(f)
    except ValueError as e:
        row["status"] = f"bad solution.json (exit {rc})"
        row["flags"].append(str(e)[:120])
        return row
    row["stderr"] = last_error(se)
    evaluate(row, inst["set"], data, sol)
    return row


def evaluate(row, which, data, sol):
    """Everything taken from solution.json (also used by --rerender)."""
    rc = row.get("rc")
    row["flags"] = []
    row["status"] = str(sol.get("status"))
    row["verified"] = bool(sol.get("verified"))
    # Exit codes (tgxc solve --help): 0 converged + verified, 3 not
    # verified, 5 verified at an iteration / time limit, 6 diverging.
    if rc not in (0, 3, 5):
        row["flags"].append(f"exit {rc}: {row.get('stderr', '')}")
    if (rc in (0, 5)) != row["verified"]:
        row["flags"].append(f"exit {rc} but verified = {row['verified']}")
    if rc == 5:
        row["flags"].append("verified at a limit (exit 5)")
    if which == "ktsp":
        tf, t0 = num_or_none(sol.get("tf")), num_or_none(sol.get("t0"))
        row["ours"] = None if tf is None or t0 is None else tf - t0
    else:
        row["ours"] = num_or_none(sol.get("objective"))
    if not row["verified"] and sol.get("message"):
        row["message"] = str(sol["message"])[:160]
    row["iterations"] = (sol.get("solver") or {}).get("iterations")
    row["strategy"] = sol.get("strategy")
    try:
        row["flags"] += CHECKS[which](data, sol, row)
    except (KeyError, TypeError, ValueError) as e:
        row["flags"].append(f"check failed: {e}")


def violated(row):
    return any("budget violated" in x for x in row.get("flags", []))


def gap(row):
    b, o = row.get("best"), row.get("ours")
    if b is None or o is None or b == 0:
        return None
    if violated(row):  # an over-budget walk has no score
        return None
    if row["set"] == "op":
        return (b - o) / b * 100
    return (o - b) / b * 100


# ----------------------------------------------------------------- tables


def loadavg():
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "?"


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def nproc():
    try:
        return subprocess.run(["nproc"], capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return str(os.cpu_count())


def git_commit():
    try:
        return subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip() or "?"
    except (OSError, subprocess.SubprocessError):
        return "?"


def f(x, nd=4):
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def esc(s):
    return s.replace("|", "\\|")


TITLES = {
    "cetsp": "CETSP (close-enough TSP): 20 `2D` instances + six `RND/team*` (published radii)",
    "op": "Orienteering: every Chao 64 (diamond) and Chao 66 (square) budget",
    "ktsp": "Kinematic TSP: the 15 Tsiligirides point sets (‖v‖ ≤ 3, ‖a‖ ≤ 1.5, closed tour)",
}


def render(which, rows, a, started, finished, n_all, load_end=None):
    g = [gap(r) for r in rows]
    L = [f"# {TITLES[which]}", ""]
    L.append(f"Command: `{a.argv}`  ")
    L.append(f"Run {started} – {finished} UTC; machine: {cpu_model()}, `nproc` = {nproc()} "
             f"({platform.system()} {platform.release()}); commit {getattr(a, 'commit', None) or git_commit()} "
             f"(plus the uncommitted tree the binary was built from); "
             f"tgxc binary {a.tgxc_info}; `--time-limit {a.time_limit:g}` per instance "
             f"(killed after {a.time_limit + max(15.0, a.time_limit / 4):g} s); {a.jobs} job(s) at a time; "
             f"load average (1/5/15 min) {a.load_start} at the start, {load_end or loadavg()} at the end "
             f"(the 2 cores are shared with other sessions' builds, so walls are noisy).  ")
    model = os.path.relpath(getattr(a, "model", None) or MODELS[which], ROOT)
    L.append(f"Model `{model}`, data from `tgxc convert --kind {which}`.")
    if len(rows) < n_all:
        L.append(f"Subset: {len(rows)} of the {n_all} instances of the set (`--subset {a.subset}`).")
    L.append("")
    verified = sum(1 for r in rows if r["verified"])
    timeouts = sum(1 for r in rows if r["status"] == "timeout")
    errors = sum(1 for r in rows if r["status"] and (r["status"].startswith("error") or r["status"].startswith("convert")
                                                      or r["status"].startswith("bad")))
    flagged = sum(1 for r in rows if r["flags"] and r["status"] != "timeout")
    gs = [x for x in g if x is not None]
    gv = [x for x, r in zip(g, rows) if x is not None and r["verified"]]
    L.append("## Summary")
    L.append("")
    L.append(f"* verified: {verified} / {len(rows)} ({100.0 * verified / max(len(rows), 1):.0f} %); "
             f"timeouts: {timeouts}; errors: {errors}; rows with a flag in `check`: {flagged}")
    if which == "cetsp":
        if gs:
            L.append(f"* gap to best known, all {len(gs)} runs with a value, unverified included (those are not "
                     f"valid tours; a negative gap means disks were skipped): median {statistics.median(gs):.2f} %, "
                     f"worst {max(gs):.2f} %, best {min(gs):.2f} % (target: median ≤ 1 %, worst ≤ 3 %, all verified)")
        if gv:
            L.append(f"* verified runs only ({len(gv)}): median {statistics.median(gv):.2f} %, worst {max(gv):.2f} %")
    elif which == "op":
        def reach(r):
            return (r.get("best") is not None and r.get("ours") is not None and not violated(r)
                    and r["ours"] >= r["best"] - 1e-9)
        reached = sum(1 for r in rows if reach(r))
        reached_v = sum(1 for r in rows if reach(r) and r["verified"])
        reached_p = sum(1 for r in rows if reach(r) and r["verified"] and not r.get("r_only"))
        above = [r["name"] for r in rows if reach(r) and r["verified"] and r["ours"] > r["best"] + 1e-9]
        above_p = [r["name"] for r in rows if reach(r) and r["verified"] and r["ours"] > r["best"] + 1e-9
                   and not r.get("r_only")]
        viol = sum(1 for r in rows if violated(r))
        L.append(f"* best known score reached, verified: {reached_v} / {len(rows)} budgets "
                 f"({100.0 * reached_v / max(len(rows), 1):.0f} %; within budget but unverified as well: {reached}) "
                 f"— target ≥ 90 %; budgets violated: {viol} (target 0; their scores are not counted)")
        L.append(f"* the model's points are disks of radius r = 0.01, Chao's are points: verified, at or above best "
                 f"known *and* the straight path through the visited points themselves within the budget: "
                 f"{reached_p} / {len(rows)} ({100.0 * reached_p / max(len(rows), 1):.0f} %)")
        L.append(f"* verified scores above the published best known: {len(above)} ({', '.join(above) or '-'}); "
                 f"of these, with a point-exact path within budget: {len(above_p)} ({', '.join(above_p) or '-'}) — "
                 f"the published values are heuristic, not proven optima")
        if gs:
            L.append(f"* score shortfall vs best known over the {len(gs)} within-budget runs with a value: "
                     f"median {statistics.median(gs):.2f} %, worst {max(gs):.2f} %"
                     + (f"; verified only ({len(gv)}): median {statistics.median(gv):.2f} %, worst {max(gv):.2f} %"
                        if gv else ""))
    else:
        tv = [r["ours"] for r in rows if r["verified"] and r.get("ours") is not None]
        L.append("* no published values for these closed tours; tour durations tf are listed so they can be compared"
                 + (f" (verified: {len(tv)})" if tv else ""))
    walls = [r["wall"] for r in rows if r.get("wall") is not None]
    if walls:
        L.append(f"* wall time per instance: median {statistics.median(walls):.1f} s, max {max(walls):.1f} s, "
                 f"total {sum(walls) / 60:.1f} min")
    L.append("")
    L.append("## Instances")
    L.append("")
    if which == "cetsp":
        L.append("| instance | size | best known | ours (length) | gap % | verified | status | wall s | check |")
        L.append("|---|---|---|---|---|---|---|---|---|")
    elif which == "op":
        L.append("| instance | size | budget | best known | ours (score) | gap % | budget used | path through the points "
                 "| verified | status | wall s | check |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    else:
        L.append("| instance | size | best known | ours (tf) | lower bound | tf / bound | verified | status | wall s | check |")
        L.append("|---|---|---|---|---|---|---|---|---|---|")
    for r, gg in zip(rows, g):
        chk = "ok" if not r["flags"] else "; ".join(esc(x) for x in r["flags"] if x)
        if r["status"] == "timeout":
            chk = esc("; ".join(r["flags"]))
        if r.get("message"):
            chk += f" — tgxc: {esc(r['message'])}"
        ver = "yes" if r["verified"] else "no"
        stat = r["status"] + (f" ({r['strategy']}, {r.get('iterations')} it)" if r.get("strategy") else "")
        gs_ = "-" if gg is None else f"{gg:.2f}"
        if which == "op":
            used = "-" if r.get("used") is None else f"{r['used']:.3f} / {r['tmax']:g}"
            L.append(f"| {r['name']} | {r.get('size', '-')} | {f(r.get('tmax'), 0)} | {f(r.get('best'), 0)} | "
                     f"{f(r.get('ours'), 1)} | {gs_} | {used} | {f(r.get('point_path'), 3)} | {ver} | {stat} | "
                     f"{f(r.get('wall'), 1)} | {chk} |")
        elif which == "ktsp":
            lb, o = r.get("lb"), r.get("ours")
            ratio = "-" if lb is None or o is None or lb <= 0 else f"{o / lb:.3f}"
            L.append(f"| {r['name']} | {r.get('size', '-')} | - | {f(o)} | {f(lb)} | {ratio} | "
                     f"{ver} | {stat} | {f(r.get('wall'), 1)} | {chk} |")
        else:
            L.append(f"| {r['name']} | {r.get('size', '-')} | {f(r.get('best'))} | {f(r.get('ours'))} | {gs_} | "
                     f"{ver} | {stat} | {f(r.get('wall'), 1)} | {chk} |")
    L.append("")
    if which == "op":
        L.append("Gap % for OP is the score shortfall (best - ours) / best (negative = above the published value); "
                 "\"budget used\" is tf - t0 against the budget (travel at wmax = 1); \"path through the points\" is "
                 "the straight path start → visited points in tgxc's order → finish, i.e. the same visits with "
                 "r = 0 (Chao's problem).")
    elif which == "cetsp":
        L.append("Gap % = (ours - best known) / best known; best known from `bench/data/cetsp/best-known-2D10.txt`.")
    if which == "ktsp":
        L.append("Lower bound = (LKH-3 tour length through the points − 2 r per point) / vmax: no closed tour "
                 "through every point (a disk of radius r) at speed ≤ vmax is faster, assuming LKH's tour is "
                 "optimal (near-certain at ≤ 33 points); the true optimum is above it because of the "
                 "acceleration limit.")
    L.append("\"check\" = the independent recomputation from solution.json described in `bench/run_benchmarks.py` "
             "(ok = agrees).")
    L.append("")
    return "\n".join(L)


def main():
    ap = argparse.ArgumentParser(description="run the public benchmark sets through tgxc")
    ap.add_argument("which", choices=["cetsp", "op", "ktsp", "all"])
    ap.add_argument("--subset", help="comma-separated instance names or shell patterns")
    ap.add_argument("--time-limit", type=float, help="tgxc --time-limit per instance (default: cetsp 45, op 30, ktsp 60)")
    ap.add_argument("--tgxc", default=os.environ.get("TGXC", "/tmp/tgxc-bench/tgxc"))
    ap.add_argument("--model", help="model file instead of the set's default example")
    ap.add_argument("--strategy", choices=["direct", "sequenced", "auto"], help="tgxc --strategy (default: tgxc's)")
    ap.add_argument("--jobs", type=int, default=1, help="instances solved at a time (default 1; walls are per run)")
    ap.add_argument("--workdir", default="/tmp/tgxc-bench/runs")
    ap.add_argument("--write", action="store_true", help="write bench/results/SET.md")
    ap.add_argument("--rerender", action="store_true",
                    help="no solving: rebuild the table of the last run in --workdir (checks recomputed)")
    a = ap.parse_args()
    if a.rerender:
        return rerender(a)
    a.argv = " ".join(["python3", "bench/run_benchmarks.py"] + sys.argv[1:])
    tgxc = a.tgxc
    if not (os.path.isfile(tgxc) and os.access(tgxc, os.X_OK)):
        w = shutil.which(tgxc)
        if not w:
            raise SystemExit(f"tgxc binary not found: {tgxc} (--tgxc PATH)")
        tgxc = w
    a.tgxc = os.path.abspath(tgxc)
    st = os.stat(a.tgxc)
    a.tgxc_info = f"`{a.tgxc}` (modified {datetime.datetime.fromtimestamp(st.st_mtime, datetime.timezone.utc):%Y-%m-%d %H:%M} UTC)"
    best_op = read_best_op()
    sets = ["cetsp", "op", "ktsp"] if a.which == "all" else [a.which]
    user_limit = a.time_limit
    for which in sets:
        a.time_limit = user_limit if user_limit is not None else DEFAULT_LIMIT[which]
        allv = instances(which)
        todo = allv
        if a.subset:
            pats = [p.strip() for p in a.subset.split(",") if p.strip()]
            todo = [i for i in allv if any(fnmatch.fnmatchcase(i["name"], p) for p in pats)]
            if not todo:
                print(f"{which}: --subset matches no instance", file=sys.stderr)
                continue
        started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")
        a.load_start = loadavg()
        print(f"== {which}: {len(todo)} instance(s), --time-limit {a.time_limit:g}", flush=True)
        os.makedirs(os.path.join(a.workdir, which), exist_ok=True)
        log = os.path.join(a.workdir, which, "rows.jsonl")
        rows = [None] * len(todo)
        meta = {"argv": a.argv, "time_limit": a.time_limit, "started": started, "load_start": a.load_start,
                "tgxc_info": a.tgxc_info, "jobs": a.jobs, "subset": a.subset, "names": [i["name"] for i in todo],
                "commit": git_commit()}
        a.commit = meta["commit"]
        with open(os.path.join(a.workdir, which, "meta.json"), "w") as mf:
            json.dump(meta, mf)
        with open(log, "w") as lf, concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as ex:
            futs = {ex.submit(one, inst, a, best_op): k for k, inst in enumerate(todo)}
            for fu in concurrent.futures.as_completed(futs):
                k = futs[fu]
                try:
                    r = fu.result()
                except Exception as e:  # keep the table going; the row says what broke
                    r = {"name": todo[k]["name"], "set": which, "status": f"script error: {e}", "verified": False,
                         "flags": [repr(e)[:200]], "best": todo[k].get("best")}
                rows[k] = r
                lf.write(json.dumps(r) + "\n")
                lf.flush()
                gg = gap(r)
                print(f"  {r['name']:<24} {r['status']:<16} verified={str(r['verified']):<5} ours={f(r.get('ours'))} "
                      f"best={f(r.get('best'))} gap={'-' if gg is None else f'{gg:.2f}%'} wall={f(r.get('wall'), 1)}s "
                      f"{'; '.join(x for x in r['flags'] if x)}", flush=True)
        finished = datetime.datetime.now(datetime.timezone.utc).strftime("%H:%M")
        meta["finished"], meta["load_end"] = finished, loadavg()
        with open(os.path.join(a.workdir, which, "meta.json"), "w") as mf:
            json.dump(meta, mf)
        table = render(which, rows, a, started, finished, len(allv))
        if a.write:
            os.makedirs(RESULTS, exist_ok=True)
            path = os.path.join(RESULTS, f"{which}.md")
            with open(path, "w") as fh:
                fh.write(table)
            print(f"wrote {os.path.relpath(path, ROOT)}")
        else:
            print(table)
    return 0


def rerender(a):
    sets = ["cetsp", "op", "ktsp"] if a.which == "all" else [a.which]
    for which in sets:
        d = os.path.join(a.workdir, which)
        try:
            with open(os.path.join(d, "meta.json")) as f:
                meta = json.load(f)
            with open(os.path.join(d, "rows.jsonl")) as f:
                got = {r["name"]: r for r in map(json.loads, f)}
        except (OSError, ValueError) as e:
            print(f"{which}: nothing to rerender in {d}: {e}", file=sys.stderr)
            continue
        rows = []
        for name in meta["names"]:
            r = got.get(name)
            if r is None:
                continue
            sp = os.path.join(d, name, "out", "solution.json")
            if isinstance(r.get("rc"), int) and os.path.exists(sp):
                try:
                    with open(os.path.join(d, name, "data.json")) as f:
                        data = json.load(f)
                    with open(sp) as f:
                        sol = json.load(f)
                    if "stderr" not in r:  # rows of an older run: keep the run-level flag if any
                        r["stderr"] = next((x.split(": ", 1)[-1] for x in r.get("flags", [])
                                            if x.startswith(f"exit {r['rc']}:")), "")
                    evaluate(r, which, data, sol)
                except (OSError, ValueError) as e:
                    r["flags"] = r.get("flags", []) + [f"rerender: {e}"]
            rows.append(r)
        a.argv, a.time_limit, a.load_start = meta["argv"], meta["time_limit"], meta["load_start"]
        a.tgxc_info, a.jobs, a.subset = meta["tgxc_info"], meta["jobs"], meta["subset"]
        a.commit = meta.get("commit")
        table = render(which, rows, a, meta["started"], meta.get("finished", "?"), len(instances(which)),
                       meta.get("load_end"))
        if a.write:
            path = os.path.join(RESULTS, f"{which}.md")
            with open(path, "w") as fh:
                fh.write(table)
            print(f"wrote {os.path.relpath(path, ROOT)} (rerendered)")
        else:
            print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
