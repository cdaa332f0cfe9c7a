"""Reference optima of the textbook problems in tests/models/ocp whose
optimum has no closed form (orbit raising, Zermelo's river, Rayleigh):
CasADi + IPOPT on a fine trapezoidal mesh, at N and 2N intervals (the
difference shows the discretisation error left).

    python3 bench/ocp_reference.py          # all problems
    python3 bench/ocp_reference.py zermelo  # one

Each .tgx file cites the value printed here.
"""

import sys

import casadi as ca


def trapezoidal(n, nx, nu, f, cost, bounds, guess, tf_free=None, tf=1.0, final=None, running=None):
    """Minimise cost(x0, xf, tf) + ∫ running(x, u, t) on n trapezoidal intervals."""
    opti = ca.Opti()
    X = opti.variable(nx, n + 1)
    U = opti.variable(nu, n + 1)
    T = opti.variable() if tf_free else tf
    if tf_free:
        opti.subject_to(opti.bounded(tf_free[0], T, tf_free[1]))
        opti.set_initial(T, tf_free[2])
    h = T / n
    J = 0
    for k in range(n):
        tk, tk1 = k * h, (k + 1) * h
        fk = f(X[:, k], U[:, k], tk)
        fk1 = f(X[:, k + 1], U[:, k + 1], tk1)
        opti.subject_to(X[:, k + 1] == X[:, k] + h / 2 * (ca.vertcat(*fk) + ca.vertcat(*fk1)))
        if running is not None:
            J += h / 2 * (running(X[:, k], U[:, k], tk) + running(X[:, k + 1], U[:, k + 1], tk1))
    J += cost(X[:, 0], X[:, n], T)
    for (i, lo, hi) in bounds.get("u", []):
        opti.subject_to(opti.bounded(lo, U[i, :], hi))
    for (i, lo, hi) in bounds.get("x", []):
        opti.subject_to(opti.bounded(lo, X[i, :], hi))
    for (i, v) in bounds.get("x0", []):
        opti.subject_to(X[i, 0] == v)
    if final is not None:
        for g in final(X[:, n]):
            opti.subject_to(g == 0)
    xg, ug = guess
    for k in range(n + 1):
        s = k / n
        opti.set_initial(X[:, k], xg(s))
        opti.set_initial(U[:, k], ug(s))
    opti.minimize(J)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-10, "max_iter": 3000})
    sol = opti.solve()
    return float(sol.value(J))


def orbit_raising(n):
    T, mdot = 0.1405, 0.0749

    def f(x, u, t):
        r, th, vr, vt = x[0], x[1], x[2], x[3]
        m = 1 - mdot * t
        return [vr, vt / r, vt**2 / r - 1 / r**2 + T * ca.sin(u[0]) / m,
                -vr * vt / r + T * ca.cos(u[0]) / m]

    return -trapezoidal(
        n, 4, 1, f, lambda x0, xf, tf: -xf[0],
        {"x0": [(0, 1), (1, 0), (2, 0), (3, 1)], "x": [(0, 0.5, 5), (3, 0.1, 5)]},
        (lambda s: [1 + 0.5 * s, 3 * s, 0, 1 - 0.2 * s], lambda s: [0.5 if s < 0.5 else -0.5]),
        tf=3.32, final=lambda xf: [xf[2], xf[3] * ca.sqrt(xf[0]) - 1])


def zermelo(n):
    def f(x, u, t):
        return [ca.cos(u[0]) + x[1], ca.sin(u[0])]

    return trapezoidal(
        n, 2, 1, f, lambda x0, xf, tf: tf, {"x0": [(0, 0), (1, 0)]},
        (lambda s: [0, s], lambda s: [1.5]), tf_free=(0.1, 20, 1.0),
        final=lambda xf: [xf[0], xf[1] - 1])


def rayleigh(n):
    def f(x, u, t):
        return [x[1], -x[0] + x[1] * (1.4 - 0.14 * x[1] ** 2) + 4 * u[0]]

    return trapezoidal(
        n, 2, 1, f, lambda x0, xf, tf: 0, {"x0": [(0, -5), (1, -5)], "u": [(0, -1, 1)]},
        (lambda s: [-5, -5], lambda s: [0]), tf=4.5,
        running=lambda x, u, t: u[0] ** 2 + x[0] ** 2)


PROBLEMS = {"orbit_raising": orbit_raising, "zermelo": zermelo, "rayleigh": rayleigh}

if __name__ == "__main__":
    names = sys.argv[1:] or list(PROBLEMS)
    for name in names:
        a, b = PROBLEMS[name](1000), PROBLEMS[name](2000)
        print(f"{name}: {b:.9f} (N = 2000), {a:.9f} (N = 1000), difference {abs(a - b):.1e}")
