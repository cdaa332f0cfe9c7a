"""The validation problems of nlp/src/problems, in CasADi.

Each problem mirrors its Rust twin exactly (same layout, bounds, constants and
initial guess as a function of the normalised time tau in [0, 1]):

    continuous(v) -> [f; g; q]   with v = [x, u, p, t]
    endpoint(e)   -> [J; b]      with e = [t0, x0, tf, xf, Q, p]

so that both sides solve the same NLP. Keep the two in step when editing.
"""

import math

import casadi as ca

INF = math.inf
PI = math.pi


class Problem:
    name = ""
    nx = nu = npath = nint = np = 0
    nb = 0
    # literature value and sign (model objective = sign * literature)
    literature = math.nan
    sign = 1.0

    def static_bounds(self):
        return [], []

    def endpoint_bounds(self):
        return [], []

    def path_bounds(self):
        return [], []

    def guess_statics(self):
        return []


def _fix(vals, lo):
    return [(-INF if lo else INF) if v is None else v for v in vals]


class DoubleIntegrator(Problem):
    name = "double_integrator"
    nx, nu = 2, 1
    literature = 2.0

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, INF), x_lo=[-INF, -INF], x_hi=[INF, INF],
                    x0=[0.0, 0.0], xf=[1.0, 0.0], u_lo=[-1.0], u_hi=[1.0])

    def continuous(self, v):
        return [v[1], v[2]]

    def endpoint(self, e):
        return [e[1 + self.nx]]

    def guess(self):
        return 1.0, lambda tau: ([tau, 1.0], [0.0])


class Brachistochrone(Problem):
    name = "brachistochrone"
    nx, nu = 3, 1
    literature = 0.8247591
    g, xf_, yf_ = 9.8, 2.0, 2.0

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, 10.0), x_lo=[0, 0, -20.0], x_hi=[10.0, 10.0, 20.0],
                    x0=[0.0, 0.0, 0.0], xf=[self.xf_, self.yf_, None], u_lo=[0.0], u_hi=[PI])

    def continuous(self, v):
        s, th = v[2], v[3]
        return [s * ca.sin(th), s * ca.cos(th), self.g * ca.cos(th)]

    def endpoint(self, e):
        return [e[1 + self.nx]]

    def guess(self):
        vf = math.sqrt(2 * self.g * self.yf_)
        return 1.0, lambda tau: ([self.xf_ * tau, self.yf_ * tau, vf * tau], [PI / 4])


class BrysonDenham(Problem):
    name = "bryson_denham"
    nx, nu, nint = 2, 1, 1
    literature = 4.0
    l = 1.0 / 9.0

    def bounds(self):
        return dict(t0=(0, 0), tf=(1.0, 1.0), x_lo=[-INF, -INF], x_hi=[self.l, INF],
                    x0=[0.0, 1.0], xf=[0.0, -1.0], u_lo=[-INF], u_hi=[INF])

    def continuous(self, v):
        return [v[1], v[2], 0.5 * v[2] ** 2]

    def endpoint(self, e):
        return [e[2 + 2 * self.nx]]

    def guess(self):
        return 1.0, lambda tau: ([0.0, 1.0 - 2.0 * tau], [-2.0])


class Goddard(Problem):
    name = "goddard"
    nx, nu = 3, 1
    literature, sign = 1.01283, -1.0
    h0, v0, m0, g0, Tc, hc, vc, mc = 1.0, 0.0, 1.0, 1.0, 3.5, 500.0, 620.0, 0.6

    @property
    def c(self):
        return 0.5 * math.sqrt(self.g0 * self.h0)

    @property
    def mf(self):
        return self.mc * self.m0

    @property
    def Dc(self):
        return 0.5 * self.vc * self.m0 / self.g0

    @property
    def Tmax(self):
        return self.Tc * self.m0 * self.g0

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, INF), x_lo=[self.h0, 0.0, self.mf], x_hi=[INF, INF, self.m0],
                    x0=[self.h0, self.v0, self.m0], xf=[None, None, self.mf],
                    u_lo=[0.0], u_hi=[self.Tmax])

    def continuous(self, v):
        h, vel, m, T = v[0], v[1], v[2], v[3]
        D = self.Dc * vel ** 2 * ca.exp(-self.hc * (h - self.h0) / self.h0)
        g = self.g0 * (self.h0 / h) ** 2
        return [vel, (T - D - m * g) / m, -T / self.c]

    def endpoint(self, e):
        return [-e[2 + self.nx]]

    def guess(self):
        return 1.0, lambda tau: ([1.0, tau * (1 - tau), (self.mf - self.m0) * tau + self.m0], [self.Tmax / 2])


class Robot(Problem):
    name = "robot"
    nx, nu = 6, 3
    literature = 9.14138
    L, rho0, phi0, thef = 5.0, 4.5, PI / 4, 2 * PI / 3

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, INF), x_lo=[0.0, -PI, 0.0, -INF, -INF, -INF],
                    x_hi=[self.L, PI, PI, INF, INF, INF],
                    x0=[self.rho0, 0.0, self.phi0, 0.0, 0.0, 0.0],
                    xf=[self.rho0, self.thef, self.phi0, 0.0, 0.0, 0.0],
                    u_lo=[-1.0] * 3, u_hi=[1.0] * 3)

    def continuous(self, v):
        rho, phi = v[0], v[2]
        inertia = ((self.L - rho) ** 3 + rho ** 3) / 3.0
        i_the = inertia * ca.sin(phi) ** 2
        return [v[3], v[4], v[5], v[6] / self.L, v[7] / i_the, v[8] / inertia]

    def endpoint(self, e):
        return [e[1 + self.nx]]

    def guess(self):
        return 1.0, lambda tau: ([self.rho0, self.thef * tau * tau, self.phi0, 0.0, 2 * self.thef * tau, 0.0],
                                 [0.0, 0.0, 0.0])


class Steering(Problem):
    name = "steering"
    nx, nu = 4, 1
    literature = 0.554577
    a = 100.0

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, INF), x_lo=[-INF] * 4, x_hi=[INF] * 4,
                    x0=[0.0] * 4, xf=[None, 5.0, 45.0, 0.0], u_lo=[-PI / 2], u_hi=[PI / 2])

    def continuous(self, v):
        u = v[4]
        return [v[2], v[3], self.a * ca.cos(u), self.a * ca.sin(u)]

    def endpoint(self, e):
        return [e[1 + self.nx]]

    def guess(self):
        return 1.0, lambda tau: ([0.0, 5.0 * tau, 45.0 * tau, 0.0], [0.0])


class Glider(Problem):
    name = "glider"
    nx, nu = 4, 1
    literature, sign = 1255.05, -1.0
    x0, y0, yf, vx0, vxf, vy0, vyf = 0.0, 1000.0, 900.0, 13.23, 13.23, -1.288, -1.288
    uc, r0, m, g, c0, c1, S, rho, clmin, clmax = 2.5, 100.0, 100.0, 9.81, 0.034, 0.069662, 14.0, 1.13, 0.0, 1.4

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, INF), x_lo=[0.0, -INF, 0.0, -INF], x_hi=[INF] * 4,
                    x0=[self.x0, self.y0, self.vx0, self.vy0], xf=[None, self.yf, self.vxf, self.vyf],
                    u_lo=[self.clmin], u_hi=[self.clmax])

    def continuous(self, v):
        x, vx, vy, cl = v[0], v[2], v[3], v[4]
        r = (x / self.r0 - 2.5) ** 2
        upd = self.uc * (1 - r) * ca.exp(-r)
        w = vy - upd
        sp2 = vx ** 2 + w ** 2
        sp = ca.sqrt(sp2)
        q = 0.5 * self.rho * self.S * sp2
        D = (self.c0 + self.c1 * cl ** 2) * q
        Lf = cl * q
        return [vx, vy, (-Lf * w - D * vx) / (sp * self.m), (Lf * vx - D * w) / (sp * self.m) - self.g]

    def endpoint(self, e):
        return [-e[2 + self.nx]]

    # COPS guesses tf = 1; tf_guess = 100 (near the optimum, ~98.4) is the
    # guess from which IPOPT converges with every scheme.
    tf_guess = 1.0

    def guess(self):
        tf = self.tf_guess
        return tf, lambda tau: ([self.x0 + self.vx0 * tf * tau, self.y0 + tau * (self.yf - self.y0), self.vx0,
                                 self.vy0], [self.clmax / 2])


class Catalyst(Problem):
    name = "catalyst"
    nx, nu = 2, 1
    literature = -0.0480556

    def bounds(self):
        return dict(t0=(0, 0), tf=(1.0, 1.0), x_lo=[-INF, -INF], x_hi=[INF, INF],
                    x0=[1.0, 0.0], xf=[None, None], u_lo=[0.0], u_hi=[1.0])

    def continuous(self, v):
        x1, x2, u = v[0], v[1], v[2]
        return [u * (10 * x2 - x1), u * (x1 - 10 * x2) - (1 - u) * x2]

    def endpoint(self, e):
        return [e[2 + self.nx] + e[3 + self.nx] - 1.0]

    def guess(self):
        return 1.0, lambda tau: ([1.0, 0.0], [0.0])


class Inconsistent(Problem):
    name = "inconsistent"
    nx, nu, np, nb = 2, 1, 1, 2
    literature = 2.0

    def static_bounds(self):
        return [0.25], [1.2]

    def endpoint_bounds(self):
        return [0.0, 1.0], [0.0, 1.0]

    def bounds(self):
        return dict(t0=(0, 0), tf=(0, INF), x_lo=[-INF, -INF], x_hi=[INF, INF],
                    x0=[0.0, 0.0], xf=[None, 0.0], u_lo=[-1.0], u_hi=[1.0])

    def continuous(self, v):
        return [v[1], v[2]]

    def endpoint(self, e):
        p = e[2 + 2 * self.nx]
        return [e[1 + self.nx], e[2 + self.nx] - p, p ** 2]

    def guess(self):
        return 1.0, lambda tau: ([0.25 * tau, 0.25], [0.0])

    def guess_statics(self):
        return [0.25]


class Infeasible(Problem):
    name = "infeasible"
    nx, nu = 2, 1

    def bounds(self):
        return dict(t0=(0, 0), tf=(1.0, 1.0), x_lo=[-INF, -INF], x_hi=[INF, INF],
                    x0=[0.0, 0.0], xf=[1.0, 0.0], u_lo=[-1.0], u_hi=[1.0])

    def continuous(self, v):
        return [v[1], v[2]]

    def endpoint(self, e):
        return [e[1 + self.nx]]

    def guess(self):
        return 1.0, lambda tau: ([tau, 1.0], [0.0])


PROBLEMS = {p.name: p for p in [DoubleIntegrator(), Brachistochrone(), BrysonDenham(), Goddard(), Robot(),
                                Steering(), Glider(), Catalyst(), Inconsistent(), Infeasible()]}
