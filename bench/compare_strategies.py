#!/usr/bin/env python3
"""Direct vs sequenced strategy on every catalog example (issue 5).

    python3 bench/compare_strategies.py [--tgxc PATH] [--time-limit S]
                                        [--only NAME,...] [--write FILE]

Runs `tgxc solve examples/NAME.tgx --data examples/data/NAME.json
--strategy direct|sequenced --time-limit S -q` for every example with a data
file and prints, per example and strategy: exit code, status, verified,
objective, SQP iterations and wall time (the solver's own `solver.wall_s`
and the process wall). Both strategies run one after the other on the same
machine; the table says which one verifies and what it reaches. `--write`
writes the markdown table to FILE (e.g. bench/results/strategies.md).
"""

import argparse
import datetime
import glob
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def run(tgxc, name, strategy, limit, work, extra=()):
    out = os.path.join(work, f"{name}-{strategy}{'-'.join(('',) + tuple(extra))}")
    cmd = [tgxc, "solve", os.path.join(ROOT, "examples", f"{name}.tgx"),
           "--data", os.path.join(ROOT, "examples", "data", f"{name}.json"),
           "--out", out, "--strategy", strategy, "--time-limit", str(limit), "-q", *extra]
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=limit + max(15, limit / 4))
        code = p.returncode
        err = (p.stderr or "").strip().splitlines()
    except subprocess.TimeoutExpired:
        return {"code": "killed", "wall": time.monotonic() - t0}
    wall = time.monotonic() - t0
    row = {"code": code, "wall": wall, "msg": err[-1] if err else ""}
    try:
        with open(os.path.join(out, "solution.json")) as f:
            sol = json.load(f)
        row.update(status=sol.get("status"), verified=sol.get("verified"),
                   objective=sol.get("objective"),
                   iters=(sol.get("solver") or {}).get("iterations"),
                   solve_s=(sol.get("solver") or {}).get("wall_s"))
    except (OSError, ValueError):
        pass
    return row


def cell(r):
    if r.get("code") == "killed":
        return ["killed", "-", "-", "-", f"{r['wall']:.1f}"]
    if "status" not in r:
        msg = r.get("msg", "")[:110].replace("|", "/")
        return [f"error ({msg})", "-", "-", "-", f"{r['wall']:.1f}"]
    obj = r.get("objective")
    return [r["status"], "yes" if r.get("verified") else "no",
            "-" if obj is None else f"{obj:.6g}", str(r.get("iters", "-")), f"{r['wall']:.1f}"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tgxc", default=os.path.join(ROOT, "target", "release", "tgxc"))
    ap.add_argument("--time-limit", type=float, default=60)
    ap.add_argument("--only", default="")
    ap.add_argument("--write", default="")
    ap.add_argument("--polish", action="store_true", help="also run sequenced followed by the direct polish")
    a = ap.parse_args()
    names = sorted(os.path.basename(p)[:-4] for p in glob.glob(os.path.join(ROOT, "examples", "*.tgx")))
    names = [n for n in names if os.path.exists(os.path.join(ROOT, "examples", "data", f"{n}.json"))]
    if a.only:
        keep = set(a.only.split(","))
        names = [n for n in names if n in keep]
    work = tempfile.mkdtemp(prefix="tgxc-strategies-")
    start = datetime.datetime.now(datetime.timezone.utc)
    rows = []
    for n in names:
        d = run(a.tgxc, n, "direct", a.time_limit, work)
        s = run(a.tgxc, n, "sequenced", a.time_limit, work)
        p = run(a.tgxc, n, "sequenced", a.time_limit, work, ("--polish",)) if a.polish else None
        rows.append((n, d, s, p))
        print(n, "direct:", cell(d), "sequenced:", cell(s), *(("polish:", cell(p)) if p else ()), flush=True)
    end = datetime.datetime.now(datetime.timezone.utc)
    grp = "| {0} status | verified | objective | it | wall s "
    hdr = ("| example " + grp.format("direct") + grp.format("sequenced")
           + (grp.format("sequenced + polish") if a.polish else "") + "|\n"
           + "|---" * (1 + 5 * (3 if a.polish else 2)) + "|\n")
    body = "".join("| " + " | ".join([n] + cell(d) + cell(s) + (cell(p) if p else [])) + " |\n"
                   for n, d, s, p in rows)
    nd = sum(1 for _, d, _, _ in rows if d.get("verified"))
    ns = sum(1 for _, _, s, _ in rows if s.get("verified"))
    npol = sum(1 for *_, p in rows if p and p.get("verified"))
    load = os.getloadavg()
    text = (f"# Direct vs sequenced on the catalog examples\n\n"
            f"Command: `python3 bench/compare_strategies.py --time-limit {a.time_limit:g}"
            f"{' --only ' + a.only if a.only else ''}{' --polish' if a.polish else ''}`  \n"
            f"Run {start:%Y-%m-%d %H:%M} – {end:%H:%M} UTC on {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores; load average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
            f"(shared machine: walls are noisy).\n\n"
            f"Verified: direct {nd} / {len(rows)}, sequenced {ns} / {len(rows)}"
            + (f", sequenced + polish {npol} / {len(rows)} (the polish is kept only when it verifies "
               f"with a smaller objective; `tgxc solve` prints whether it was)" if a.polish else "")
            + ".\n\n" + hdr + body)
    print(text)
    if a.write:
        with open(a.write, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
