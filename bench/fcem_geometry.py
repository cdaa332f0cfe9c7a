"""Ellipse geometry for the fastCEMTSPFN benchmarks (bench/gen_fcemtspfn.py,
bench/compare_phased.py): ellipse values, a sampled ellipse-ellipse overlap
test, and a visibility graph around the forbidden ellipses with shortest
paths between the depot and the city centres (obstacle-aware leg costs).

Needs numpy and scipy (scipy.sparse.csgraph.dijkstra).
"""

import math

import numpy as np


def ell_value(p, c, ax, ang):
    """(x - c)^T Sigma^-1 (x - c) for the ellipse (c, axes, angle): <= 1 inside."""
    ca_, sa = math.cos(ang), math.sin(ang)
    dx, dy = p[0] - c[0], p[1] - c[1]
    e1 = ca_ * dx + sa * dy
    e2 = -sa * dx + ca_ * dy
    return (e1 / ax[0]) ** 2 + (e2 / ax[1]) ** 2


def ell_boundary(c, ax, ang, n=720, scale=1.0):
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    ca_, sa = math.cos(ang), math.sin(ang)
    e1 = scale * ax[0] * np.cos(t)
    e2 = scale * ax[1] * np.sin(t)
    return np.stack([c[0] + ca_ * e1 - sa * e2, c[1] + sa * e1 + ca_ * e2], axis=1)


def ell_values(pts, c, ax, ang):
    """Vectorised ell_value for an (n, 2) array."""
    ca_, sa = math.cos(ang), math.sin(ang)
    dx, dy = pts[:, 0] - c[0], pts[:, 1] - c[1]
    e1 = ca_ * dx + sa * dy
    e2 = -sa * dx + ca_ * dy
    return (e1 / ax[0]) ** 2 + (e2 / ax[1]) ** 2


def ell_gap(e, f, n=720):
    """Sampled clearance test between two ellipses e, f = (c, axes, angle):
    the smallest value of f on e's boundary and of e on f's boundary (both
    >= 1 and no centre inside the other <=> disjoint, up to the sampling)."""
    be = ell_boundary(*e, n=n)
    bf = ell_boundary(*f, n=n)
    return min(float(ell_values(be, *f).min()), float(ell_values(bf, *e).min()),
               ell_value(e[0], *f), ell_value(f[0], *e))


def ell_overlap(e, f, n=720):
    return ell_gap(e, f, n) < 1.0


# ----------------------------------------------------------------- visibility graph


class VisGraph:
    """Visibility graph between terminals (depot, city centres) and the
    vertices of circumscribed polygons of the forbidden ellipses grown by
    `grow` (relative). Edges are straight segments that do not enter any
    grown ellipse; weights are Euclidean lengths. `paths(i, j)` is the
    shortest polyline between terminals i and j, `dist` the matrix of lengths
    (inf if unreachable)."""

    def __init__(self, terminals, zones, grow=0.03, nv=20):
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        self.zones = [(tuple(c), (ax[0] * (1 + grow), ax[1] * (1 + grow)), ang) for (c, ax, ang) in zones]
        term = np.asarray(terminals, dtype=float).reshape(-1, 2)
        verts = []
        rho = 1.005 / math.cos(math.pi / nv)
        for z in self.zones:
            for p in ell_boundary(*z, n=nv, scale=rho):
                if all(ell_value(p, *w) >= 1.0 for w in self.zones):
                    verts.append(p)
        verts = np.asarray(verts, dtype=float).reshape(-1, 2)
        pts = np.concatenate([term, verts], axis=0)
        self.pts = pts
        self.nt = len(term)
        n = len(pts)
        ii, jj = np.triu_indices(n, 1)
        ok = np.ones(len(ii), dtype=bool)
        P, Q = pts[ii], pts[jj]
        for (c, ax, ang) in self.zones:
            ca_, sa = math.cos(ang), math.sin(ang)

            def norm(X):
                dx, dy = X[:, 0] - c[0], X[:, 1] - c[1]
                return np.stack([(ca_ * dx + sa * dy) / ax[0], (-sa * dx + ca_ * dy) / ax[1]], axis=1)

            p, q = norm(P), norm(Q)
            dvec = q - p
            dd = (dvec ** 2).sum(axis=1)
            t = np.clip(-(p * dvec).sum(axis=1) / np.maximum(dd, 1e-300), 0.0, 1.0)
            m = p + t[:, None] * dvec
            ok &= (m ** 2).sum(axis=1) >= 1.0 - 1e-9
        w = np.hypot(*(P[ok] - Q[ok]).T)
        a, b = ii[ok], jj[ok]
        g = csr_matrix((np.concatenate([w, w]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(n, n))
        self.dist_all, self.pred = dijkstra(g, directed=False, indices=np.arange(self.nt), return_predecessors=True)
        self.dist = self.dist_all[:, : self.nt]

    def path(self, i, j):
        """Polyline (list of points) from terminal i to terminal j."""
        if not math.isfinite(self.dist[i, j]):
            return [self.pts[i].tolist(), self.pts[j].tolist()]
        seq = [j]
        k = j
        while k != i:
            k = int(self.pred[i, k])
            if k < 0:
                return [self.pts[i].tolist(), self.pts[j].tolist()]
            seq.append(k)
        return [self.pts[k].tolist() for k in reversed(seq)]
