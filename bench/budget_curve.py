#!/usr/bin/env python3
"""How tf improves with the time budget (issue 5).

    python3 bench/budget_curve.py [--tgxc PATH] [--budgets 0,10,30,60]
                                  [--data FILE ...] [--write FILE]

For each data set (default: the 11-city example and the 40- and 80-city
fastCEMTSPFN sets) runs `tgxc solve examples/fast_cemtspfn_2.tgx --data D
--improve B` for every budget B (0 = no order moves) and records tf,
verified, the accepted order moves (time and tf of each, printed by tgxc)
and the wall time. One run at budget max(budgets) already traces the whole
curve through its accepted moves; the separate runs check it (the search is
deterministic, so a run with budget B should end where the long run stood at
time B, up to timing noise of the re-solves). `--write` writes a markdown
table (e.g. bench/results/budget.md).
"""

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODEL = os.path.join(ROOT, "examples", "fast_cemtspfn_2.tgx")
DEFAULT_DATA = [
    os.path.join(ROOT, "examples", "data", "fast_cemtspfn_2.json"),
    os.path.join(ROOT, "bench", "data", "fcemtspfn", "fc40.json"),
    os.path.join(ROOT, "bench", "data", "fcemtspfn", "fc80.json"),
]
MOVE = re.compile(r"order moves: objective ([0-9.eE+-]+) after ([0-9.]+) s")
SUMMARY = re.compile(r"order moves: (\d+) neighbouring order\(s\) re-solved .*?, (\d+) verified, (\d+) improvement")


def run(tgxc, data, budget, work):
    out = os.path.join(work, f"{os.path.basename(data)}-{budget}")
    cmd = [tgxc, "solve", MODEL, "--data", data, "--out", out]
    if budget > 0:
        cmd += ["--improve", str(budget)]
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600 + 2 * budget)
    wall = time.monotonic() - t0
    row = {"data": os.path.basename(data), "budget": budget, "code": p.returncode, "wall": wall}
    try:
        with open(os.path.join(out, "solution.json")) as f:
            sol = json.load(f)
        row["tf"] = sol.get("objective")
        row["verified"] = sol.get("verified")
    except (OSError, ValueError):
        row["tf"], row["verified"] = None, False
    row["moves"] = [(float(t), float(v)) for v, t in MOVE.findall(p.stdout)]
    m = SUMMARY.search(p.stdout)
    row["tried"], row["ok"] = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tgxc", default=os.environ.get("TGXC", "/tmp/tgxc-bench/tgxc"))
    ap.add_argument("--budgets", default="0,10,30,60")
    ap.add_argument("--data", nargs="*", default=DEFAULT_DATA)
    ap.add_argument("--write")
    a = ap.parse_args()
    budgets = [float(b) for b in a.budgets.split(",")]
    work = tempfile.mkdtemp(prefix="tgxc-budget-")
    rows = []
    start = datetime.datetime.now(datetime.timezone.utc)
    load0 = os.getloadavg()
    for d in a.data:
        for b in budgets:
            r = run(a.tgxc, d, b, work)
            rows.append(r)
            moves = "; ".join(f"{v:.4f} at {t:.1f} s" for t, v in r["moves"]) or "-"
            print(f"{r['data']:<24} budget {b:>5.0f} s  tf {r['tf']}  verified {r['verified']}  "
                  f"wall {r['wall']:.1f} s  re-solved {r['tried']} ({r['ok']} verified)  moves: {moves}", flush=True)
    if a.write:
        lines = [
            "# tf against the time budget for order moves (`tgxc solve --improve B`)",
            "",
            f"Command: `python3 bench/budget_curve.py --budgets {a.budgets} --write {a.write}`  ",
            f"Run {start:%Y-%m-%d %H:%M} UTC; machine: {platform.processor() or platform.machine()}, "
            f"`nproc` = {os.cpu_count()}; load average at start {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
            f"at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}; model `examples/fast_cemtspfn_2.tgx`, "
            "default strategy and NLP (sequenced, auto).",
            "",
            "B = 0 is the first verified route (order from the close-enough search, then the phased solve); "
            "B > 0 adds re-solves of neighbouring orders (2-opt and single-visit moves, shortest close-enough "
            "length first) for up to B seconds and keeps the best verified route. "
            "\"moves\" lists each accepted improvement: tf, and the time into the move phase when it was found.",
            "",
            "| data | budget B (s) | tf | verified | wall (s) | orders re-solved (verified) | accepted moves |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            moves = "; ".join(f"{v:.4f} at {t:.1f} s" for t, v in r["moves"]) or "-"
            tf = f"{r['tf']:.4f}" if isinstance(r["tf"], (int, float)) else "-"
            lines.append(f"| {r['data']} | {r['budget']:.0f} | {tf} | {'yes' if r['verified'] else 'no'} | "
                         f"{r['wall']:.1f} | {r['tried']} ({r['ok']}) | {moves} |")
        with open(a.write, "w") as f:
            f.write("\n".join(lines) + "\n")
        print(f"wrote {a.write}")


if __name__ == "__main__":
    main()
