#!/usr/bin/env python3
"""tgx-runtime vs CasADi + IPOPT (MUMPS) on the validation problems, side by side.

Both sides solve the same transcription (bench/casadi_ocp.py mirrors
nlp/src/problems and the runtime's collocation), on the same mesh, from the
same initial guess, with tolerance 1e-8. Wall times are the best of --repeat
runs: for CasADi the IPOPT call alone (NLP construction excluded), for tgxc the
whole `tgx_runtime::solve` (transcription, patterns and SQP included).

    python3 bench/compare_runtime.py [--repeat 3] [--only NAME] [--write bench/results/runtime.md]
        [--algorithm sqp|ipm]

`--algorithm ipm` runs the runtime's interior-point algorithm instead of the SQP.

For the SQP the table also has the time to its first step (setup, the first
QP, which clarabel solves from cold, and the evaluation at the new point;
read off the `--verbose` log, best of the repeats) and that time over
IPOPT's whole solve: where it is above 0.5, no later speed-up of the SQP's
warm-started iterations can reach the ratio target.

Prints per run: status, iterations, objective and wall time of both, the
ratio tgxc / CasADi and the relative objective difference.
"""

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

import casadi  # noqa: E402

import casadi_ocp  # noqa: E402
from ocp_problems import PROBLEMS  # noqa: E402

# (problem, scheme, N, glider tf guess)
RUNS = [
    ("double_integrator", "trap", 100, 1.0),
    ("brachistochrone", "trap", 100, 1.0),
    ("bryson_denham", "trap", 100, 1.0),
    ("goddard", "trap", 400, 1.0),
    ("robot", "trap", 200, 1.0),
    ("steering", "trap", 200, 1.0),
    ("glider", "trap", 100, 1.0),
    ("catalyst", "trap", 100, 1.0),
    ("inconsistent", "trap", 100, 1.0),
    ("infeasible", "trap", 100, 1.0),
    ("brachistochrone", "hs", 100, 1.0),
    ("bryson_denham", "hs", 100, 1.0),
    ("goddard", "hs", 400, 1.0),
    ("robot", "hs", 200, 1.0),
    ("steering", "hs", 200, 1.0),
    ("glider", "hs", 100, 100.0),
    ("goddard", "lgr3", 100, 1.0),
    ("robot", "lgr3", 50, 1.0),
]


def rust(problem, scheme, n, glider_tf, repeat, algorithm="sqp"):
    cmd = ["cargo", "run", "--release", "-q", "-p", "tgx-nlp", "--example", "bench_problems", "--",
           "--json", "--problem", problem, "--scheme", scheme, "--n", str(n), "--glider-tf", str(glider_tf),
           "--repeat", str(repeat), "--algorithm", algorithm] + (["--verbose"] if algorithm == "sqp" else [])
    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", os.path.join(ROOT, "target-rt"))
    try:
        p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        return {"status": "Timeout(600s)", "iterations": None, "objective": float("nan"), "wall": float("nan")}
    try:
        out = json.loads(p.stdout)[0]
        out["first_step"] = first_step(p.stderr)
        return out
    except (json.JSONDecodeError, IndexError):
        tail = (p.stderr or "").strip().splitlines()[-1:] or ["no output"]
        return {"status": "Crash: " + tail[0][:60], "iterations": None, "objective": float("nan"),
                "wall": float("nan")}


def first_step(log):
    """Smallest elapsed time on an iteration-1 line of the SQP's verbose logs."""
    times = []
    for ln in (log or "").splitlines():
        tok = ln.split()
        if len(tok) >= 9 and re.fullmatch(r"1[A-Za-z]?", tok[0]):
            try:
                times.append(float(tok[-1]))
            except ValueError:
                pass
    return min(times) if times else float("nan")


def casadi_run(problem, scheme, n, glider_tf, repeat):
    PROBLEMS["glider"].tf_guess = glider_tf
    best = None
    for _ in range(repeat):
        r = casadi_ocp.solve(problem, scheme, n)
        if best is None or r["wall"] < best["wall"]:
            best = r
    return best


def fmt(x, spec):
    try:
        return format(x, spec)
    except (TypeError, ValueError):
        return str(x)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default=None)
    ap.add_argument("--write", default=None, help="write a markdown table to this file")
    ap.add_argument("--algorithm", default="sqp", choices=["sqp", "ipm"],
                    help="runtime algorithm: sqp (default) or ipm (interior point)")
    a = ap.parse_args()
    build = subprocess.run(["cargo", "build", "--release", "-q", "-p", "tgx-nlp", "--example", "bench_problems"],
                           cwd=ROOT, env={**os.environ, "CARGO_TARGET_DIR": os.environ.get(
                               "CARGO_TARGET_DIR", os.path.join(ROOT, "target-rt"))})
    if build.returncode != 0:
        sys.exit("cargo build failed")
    sqp = a.algorithm == "sqp"
    header = ("| problem | scheme | N | tgxc status | it | tgxc J | tgxc s | IPOPT status | it | IPOPT J | IPOPT s "
              "| ratio | rel. ΔJ |" + (" 1st step s | 1st / IPOPT |" if sqp else ""))
    lines = [header, "|" + "---|" * (15 if sqp else 13)]
    firsts = []
    print(header)
    print(lines[1])
    for problem, scheme, n, gtf in RUNS:
        if a.only and problem != a.only:
            continue
        r = rust(problem, scheme, n, gtf, a.repeat, a.algorithm)
        c = casadi_run(problem, scheme, n, gtf, a.repeat)
        ratio = r["wall"] / c["wall"] if c["wall"] else float("nan")
        try:
            dj = abs(r["objective"] - c["objective"]) / max(abs(c["objective"]), 1e-12)
        except TypeError:
            dj = float("nan")
        name = problem + (" (tf0=100)" if problem == "glider" and gtf != 1.0 else "")
        row = (f"| {name} | {scheme} | {n} | {r['status']} | {r.get('iterations')} | {fmt(r['objective'], '.9g')} "
               f"| {fmt(r['wall'], '.4f')} | {c['status']} | {c['iterations']} | {c['objective']:.9g} "
               f"| {c['wall']:.4f} | {fmt(ratio, '.2f')} | {fmt(dj, '.1e')} |")
        if sqp:
            fs = r.get("first_step", float("nan"))
            fr = fs / c["wall"] if c["wall"] else float("nan")
            firsts.append(fr)
            row += f" {fmt(fs, '.4f')} | {fmt(fr, '.2f')} |"
        print(row, flush=True)
        lines.append(row)
    over = sum(1 for x in firsts if x > 0.5)
    if firsts:
        print(f"first SQP step alone above half of IPOPT's solve: {over} of {len(firsts)} runs")
    if a.write:
        cpu = "unknown"
        try:
            with open("/proc/cpuinfo") as f:
                cpu = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
        except (OSError, StopIteration):
            pass
        with open(a.write, "w") as f:
            f.write("# tgx-runtime vs CasADi + IPOPT\n\n")
            f.write(f"Run {datetime.datetime.utcnow():%Y-%m-%d %H:%M} UTC on {cpu}, {os.cpu_count()} cores "
                    f"({platform.system()} {platform.release()}), CasADi {casadi.__version__}, "
                    f"best of {a.repeat}.\n\n")
            f.write("Command: `python3 bench/compare_runtime.py --repeat %d --algorithm %s --write %s`\n\n"
                    % (a.repeat, a.algorithm, a.write))
            f.write("Wall: CasADi = the IPOPT call only; tgxc = the whole `solve` (transcription included). "
                    "ratio = tgxc / CasADi (target <= 0.5).\n\n")
            f.write("\n".join(lines) + "\n")
            if firsts:
                f.write(f"\nFirst SQP step alone above half of IPOPT's whole solve: {over} of {len(firsts)} runs.\n")


if __name__ == "__main__":
    main()
