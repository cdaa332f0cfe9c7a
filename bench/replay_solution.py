#!/usr/bin/env python3
"""Replay the exact discrete solution of a tgxc `solution.json`.

Reads only the file's "discrete" section (docs/SOLUTION_FORMAT.md),
integrates the controls with fixed-step RK4 (SUBSTEPS steps per mesh
interval, the control evaluated from the interval's Lagrange supports) and
prints, per phase and overall, the largest difference between the replayed
states and the written node states. Standard library only.

The dynamics are given as one Python expression per state, separated by
`;`, in the order of `discrete.state_names`, over the names of the states,
controls and statics, `t` and the functions of `math`:

    # the planar double integrator of examples/fast_cemtspfn_1.tgx
    python3 bench/replay_solution.py out/solution.json --dynamics 'x3; x4; u1; u2'

    # a one-dimensional double integrator with states (x, v), control u
    python3 bench/replay_solution.py out/solution.json --dynamics 'v; u'

Controls are clamped as the file says (`clamp`, to `u_lo`/`u_hi` per
interval); `--no-clamp` replays the bare polynomials through the supports.

Exit status 0 when the mismatch is at most --tol (default 1e-8), 1 when it
is larger, 2 on a malformed file.
"""

import argparse
import json
import math
import sys


def control(tu, u, nu, t, lo=None, hi=None):
    """The polynomial through the supports tu with values u (support-major),
    each component clamped to [lo, hi] when given."""
    m = len(tu)
    out = [0.0] * nu
    for j in range(m):
        w = 1.0
        for l in range(m):
            if l != j:
                w *= (t - tu[l]) / (tu[j] - tu[l])
        for c in range(nu):
            out[c] += w * u[j * nu + c]
    if lo is not None:
        for c in range(nu):
            out[c] = min(max(out[c], lo[c]), hi[c])
    return out


def make_dynamics(text, names):
    exprs = [e.strip() for e in text.split(";") if e.strip()]
    code = [compile(e, "<dynamics>", "eval") for e in exprs]
    env = {k: getattr(math, k) for k in dir(math) if not k.startswith("_")}

    def f(v):
        scope = dict(env)
        scope.update(zip(names, v))
        return [eval(c, {"__builtins__": {}}, scope) for c in code]

    return f, len(exprs)


def replay_phase(ph, d, f, substeps, use_clamp):
    nx, nu = len(d["state_names"]), len(d["control_names"])
    p = d["statics"]
    t, xs, tu, us = ph["t"], ph["x"], ph["tu"], ph["u"]
    clamp = ph["clamp"] and use_clamp
    lo = ph["u_lo"] if clamp else [None] * len(tu)
    hi = ph["u_hi"] if clamp else [None] * len(tu)
    x = list(xs[0])
    worst = 0.0
    for i in range(len(t) - 1):
        a, b = t[i], t[i + 1]
        h = (b - a) / substeps

        def rhs(y, s):
            return f(y + control(tu[i], us[i], nu, s, lo[i], hi[i]) + p + [s])

        for k in range(substeps):
            s = a + k * h
            k1 = rhs(x, s)
            k2 = rhs([x[j] + 0.5 * h * k1[j] for j in range(nx)], s + 0.5 * h)
            k3 = rhs([x[j] + 0.5 * h * k2[j] for j in range(nx)], s + 0.5 * h)
            k4 = rhs([x[j] + h * k3[j] for j in range(nx)], s + h)
            x = [x[j] + h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]) for j in range(nx)]
        worst = max(worst, max(abs(x[j] - xs[i + 1][j]) for j in range(nx)))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("solution", help="path of solution.json")
    ap.add_argument("--dynamics", required=True, help="x' per state, ';'-separated")
    ap.add_argument("--substeps", type=int, default=8, help="RK4 steps per interval")
    ap.add_argument("--tol", type=float, default=1e-8, help="accepted node mismatch")
    ap.add_argument(
        "--no-clamp",
        action="store_true",
        help="ignore the phases' clamp (replay the bare polynomials; a diagnostic)",
    )
    a = ap.parse_args()
    try:
        with open(a.solution) as fh:
            d = json.load(fh)["discrete"]
        names = d["state_names"] + d["control_names"] + d["static_names"] + ["t"]
        f, n = make_dynamics(a.dynamics, names)
        if n != len(d["state_names"]):
            raise ValueError(f"{n} dynamics expressions for {len(d['state_names'])} states")
    except (OSError, KeyError, ValueError, SyntaxError) as e:
        print(f"replay_solution: {e}", file=sys.stderr)
        return 2
    worst = 0.0
    for k, ph in enumerate(d["phases"]):
        w = replay_phase(ph, d, f, a.substeps, not a.no_clamp)
        print(
            f"phase {k}: {ph['scheme']} ({ph['control']} controls), "
            f"{len(ph['t']) - 1} intervals on [{ph['t0']:.6g}, {ph['tf']:.6g}]: "
            f"max |replay - x| at the nodes = {w:.3e}"
        )
        worst = max(worst, w)
    print(f"overall: {worst:.3e} (tol {a.tol:.1e})")
    return 0 if worst <= a.tol else 1


if __name__ == "__main__":
    sys.exit(main())
