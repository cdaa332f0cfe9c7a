#!/usr/bin/env python3
"""Direct collocation of the validation problems in CasADi, solved by IPOPT
(MUMPS, exact Hessian), mirroring tgx-runtime's transcription:

* decision variables: node states and controls, t0, tf, integrals Q, statics p;
* trapezoidal: x_{i+1} - x_i = h/2 (f_i + f_{i+1});
* Hermite-Simpson, separated: the interval midpoint is a node with its own
  state and control; x_m = (x_i + x_{i+1})/2 + h/8 (f_i - f_{i+1}) and
  x_{i+1} - x_i = h/6 (f_i + 4 f_m + f_{i+1}); path constraints at midpoints;
* Radau (LGR) of degree K: K collocation points per interval including its
  start, plus the non-collocated interval end; the phase's last node carries
  no control;
* integrals: Q - (tf - t0) * sum_j w_j q(v_j) = 0.

Usage: casadi_ocp.py PROBLEM [--scheme trap|hs|lgrK] [--n N] [--tol 1e-8] [--json]
"""

import argparse
import json
import math
import sys
import time

import casadi as ca
import numpy as np

from ocp_problems import PROBLEMS


def lgr_points(k):
    """LGR points on [0, 1): include 0, exclude 1 (mirror of CasADi's 'radau')."""
    if k == 1:
        return [0.0]
    r = ca.collocation_points(k, "radau")  # flipped LGR on (0, 1], includes 1
    return sorted(1.0 - np.array(r))


def lagrange_diff(s):
    """D[i][j] = l_j'(s_i) for the Lagrange basis on points s."""
    n = len(s)
    D = np.zeros((n, n))
    for j in range(n):
        coeffs = np.poly1d([1.0])
        for m in range(n):
            if m != j:
                coeffs *= np.poly1d([1.0, -s[m]]) / (s[j] - s[m])
        d = np.polyder(coeffs)
        for i in range(n):
            D[i, j] = d(s[i])
    return D


def lagrange_weights(s, a=0.0, b=1.0):
    """Quadrature weights of the interpolant on points s over [a, b]."""
    n = len(s)
    w = np.zeros(n)
    for j in range(n):
        coeffs = np.poly1d([1.0])
        for m in range(n):
            if m != j:
                coeffs *= np.poly1d([1.0, -s[m]]) / (s[j] - s[m])
        P = np.polyint(coeffs)
        w[j] = P(b) - P(a)
    return w


def transcribe(prob, scheme, n):
    b = prob.bounds()
    nx, nu, nint, npar = prob.nx, prob.nu, prob.nint, prob.np
    nv = nx + nu + npar + 1
    vsym = ca.SX.sym("v", nv)
    cfun = ca.Function("c", [vsym], [ca.vertcat(*prob.continuous(vsym))])

    # grid: node fractions tau, which nodes have controls
    if scheme == "trap":
        tau = [i / n for i in range(n + 1)]
    elif scheme == "hs":
        tau = [i / (2 * n) for i in range(2 * n + 1)]
    elif scheme.startswith("lgr"):
        K = int(scheme[3:])
        pts = lgr_points(K)
        tau = []
        for i in range(n):
            tau += [(i + p) / n for p in pts]
        tau.append(1.0)
    else:
        raise SystemExit(f"unknown scheme {scheme}")
    nn = len(tau)
    radau = scheme.startswith("lgr")

    w = []  # variables
    lbw, ubw, w0 = [], [], []
    g, lbg, ubg = [], [], []
    tf_guess, traj = prob.guess()
    t0v, tfv = ca.SX.sym("t0"), ca.SX.sym("tf")
    X, U = [], []
    for j in range(nn):
        xj = ca.SX.sym(f"x{j}", nx)
        X.append(xj)
        xlo, xhi = list(b["x_lo"]), list(b["x_hi"])
        if j == 0:
            for i, v in enumerate(b["x0"]):
                if v is not None:
                    xlo[i] = xhi[i] = v
        if j == nn - 1:
            for i, v in enumerate(b["xf"]):
                if v is not None:
                    xlo[i] = xhi[i] = v
        gx, gu = traj(tau[j])
        w.append(xj); lbw += xlo; ubw += xhi; w0 += gx
        if radau and j == nn - 1:
            U.append(None)
        else:
            uj = ca.SX.sym(f"u{j}", nu)
            U.append(uj)
            w.append(uj); lbw += list(b["u_lo"]); ubw += list(b["u_hi"]); w0 += gu
    w += [t0v, tfv]
    lbw += [b["t0"][0], b["tf"][0]]
    ubw += [b["t0"][1], b["tf"][1]]
    w0 += [0.0, tf_guess]
    Q = ca.SX.sym("Q", nint)
    if nint:
        w.append(Q); lbw += [-math.inf] * nint; ubw += [math.inf] * nint; w0 += [0.0] * nint
    P = ca.SX.sym("p", npar)
    if npar:
        plo, phi = prob.static_bounds()
        w.append(P); lbw += plo; ubw += phi; w0 += prob.guess_statics()

    T = tfv - t0v
    C = []
    for j in range(nn):
        if U[j] is None:
            C.append(None)
            continue
        tj = t0v + T * tau[j]
        C.append(cfun(ca.vertcat(X[j], U[j], P, tj)))
    F = [c[:nx] if c is not None else None for c in C]

    qsum = ca.SX.zeros(nint)
    if scheme == "trap":
        h = T / n
        for i in range(n):
            g.append(X[i + 1] - X[i] - h / 2 * (F[i] + F[i + 1])); lbg += [0] * nx; ubg += [0] * nx
        wq = [0.5 / n if j in (0, n) else 1.0 / n for j in range(nn)]
    elif scheme == "hs":
        h = T / n
        wq = [0.0] * nn
        for i in range(n):
            a, m, e = 2 * i, 2 * i + 1, 2 * i + 2
            g.append(X[m] - (X[a] + X[e]) / 2 - h / 8 * (F[a] - F[e])); lbg += [0] * nx; ubg += [0] * nx
            g.append(X[e] - X[a] - h / 6 * (F[a] + 4 * F[m] + F[e])); lbg += [0] * nx; ubg += [0] * nx
            wq[a] += 1 / (6 * n); wq[m] += 4 / (6 * n); wq[e] += 1 / (6 * n)
    else:
        K = int(scheme[3:])
        s = list(lgr_points(K)) + [1.0]
        D = lagrange_diff(s)
        wl = lagrange_weights(s[:-1])  # LGR weights on the K collocation points
        h = T / n
        wq = [0.0] * nn
        for i in range(n):
            base = i * K
            for r in range(K):
                dx = sum(D[r, c] * X[base + c] for c in range(K + 1))
                g.append(dx - h * F[base + r]); lbg += [0] * nx; ubg += [0] * nx
                wq[base + r] += wl[r] / n
    if nint:
        for j in range(nn):
            if C[j] is not None and wq[j] != 0.0:
                qsum += wq[j] * C[j][nx + prob.npath:]
        g.append(Q - T * qsum); lbg += [0] * nint; ubg += [0] * nint
    if prob.npath:
        plo, phi = prob.path_bounds()
        for j in range(nn):
            if C[j] is not None:
                g.append(C[j][nx:nx + prob.npath]); lbg += plo; ubg += phi
    g.append(T); lbg.append(0.0); ubg.append(math.inf)
    e = ca.vertcat(t0v, X[0], tfv, X[-1], Q, P)
    eo = prob.endpoint(e)
    J = eo[0]
    if prob.nb:
        blo, bhi = prob.endpoint_bounds()
        g.append(ca.vertcat(*eo[1:])); lbg += blo; ubg += bhi
    nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
    return nlp, dict(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)


def solve(name, scheme, n, tol=1e-8, max_iter=3000, verbose=False):
    prob = PROBLEMS[name]
    t_build = time.perf_counter()
    nlp, args = transcribe(prob, scheme, n)
    opts = {"ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.linear_solver": "mumps",
            "ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes"}
    S = ca.nlpsol("S", "ipopt", nlp, opts)
    t_build = time.perf_counter() - t_build
    t0 = time.perf_counter()
    r = S(**args)
    wall = time.perf_counter() - t0
    st = S.stats()
    return {
        "problem": name, "scheme": scheme, "n": n,
        "status": st["return_status"], "success": bool(st["success"]),
        "iterations": int(st["iter_count"]), "objective": float(r["f"]),
        "literature_objective": float(prob.sign * prob.literature),
        "wall": wall, "build": t_build,
        "nvar": int(nlp["x"].shape[0]), "ncon": int(nlp["g"].shape[0]),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("problem", nargs="?", default="all")
    ap.add_argument("--scheme", default="trap")
    ap.add_argument("--n", type=int, default=None)
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--glider-tf", type=float, default=1.0, help="glider tf guess (COPS: 1)")
    a = ap.parse_args()
    PROBLEMS["glider"].tf_guess = a.glider_tf
    names = list(PROBLEMS) if a.problem == "all" else [a.problem]
    out = []
    for nm in names:
        n = a.n or {"goddard": 400, "robot": 200, "steering": 200}.get(nm, 100)
        res = solve(nm, a.scheme, n, a.tol, verbose=a.verbose)
        out.append(res)
        if not a.json:
            print(f"{nm:18} {a.scheme:5} N={n:<5} {res['status']:28} it={res['iterations']:<5} "
                  f"J={res['objective']:.10g} wall={res['wall']:.4f}s", flush=True)
    if a.json:
        json.dump(out, sys.stdout, indent=1)
        print()


if __name__ == "__main__":
    main()
