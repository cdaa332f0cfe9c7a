//! Collocation schemes: node positions, defect rows, quadrature weights,
//! Legendre–Gauss–Radau points, and interpolation of a solution.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use crate::{PhaseSolution, Scheme};

/// One group of `nx` defect rows: `Σ a·x_node − h Σ b·f(v_node) = 0`
/// (`h = tf − t0`, the same coefficients for every state component).
#[derive(Clone, Debug)]
pub(crate) struct Defect {
    pub a: Vec<(usize, f64)>,
    pub b: Vec<(usize, f64)>,
}

/// The discretisation of one phase.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    /// Node positions in `[0, 1]`.
    pub tau: Vec<f64>,
    /// Whether the continuous function is evaluated at a node (collocation,
    /// path constraints, quadrature).
    pub eval: Vec<bool>,
    pub defects: Vec<Defect>,
    /// `(node, w)` with `Σ w = 1`: `Q ≈ h Σ w q(v_node)`.
    pub quad: Vec<(usize, f64)>,
    /// Node at which each mesh interval starts, plus the last node.
    pub interval_nodes: Vec<usize>,
    /// Per node: the state slot it reads. Nodes of one slot share their
    /// state variables (piecewise-constant controls evaluate the dynamics at
    /// both ends of an interval with that interval's control, so the node
    /// closing interval `i` and the node opening interval `i + 1` are two
    /// evaluation points of one state).
    pub x_slot: Vec<usize>,
    /// Per node: the control slot it reads (`usize::MAX` without control).
    pub u_slot: Vec<usize>,
    pub n_xslots: usize,
    pub n_uslots: usize,
}

/// Legendre polynomial `P_n(x)` and its derivative.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    if n == 0 {
        return (1.0, 0.0);
    }
    let (mut p0, mut p1) = (1.0, x);
    let (mut d0, mut d1) = (0.0, 1.0);
    for k in 1..n {
        let kf = k as f64;
        let p2 = ((2.0 * kf + 1.0) * x * p1 - kf * p0) / (kf + 1.0);
        let d2 = d0 + (2.0 * kf + 1.0) * p1;
        p0 = p1;
        p1 = p2;
        d0 = d1;
        d1 = d2;
    }
    (p1, d1)
}

/// LGR points on `[-1, 1)` (the first is −1) and their quadrature weights.
pub fn lgr(k: usize) -> (Vec<f64>, Vec<f64>) {
    let kf = k as f64;
    let mut r = vec![-1.0; k];
    for (j, rj) in r.iter_mut().enumerate().skip(1) {
        let mut x = -(2.0 * std::f64::consts::PI * j as f64 / (2.0 * kf - 1.0)).cos();
        for _ in 0..100 {
            let (pa, da) = legendre(k - 1, x);
            let (pb, db) = legendre(k, x);
            let dx = (pa + pb) / (da + db);
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        *rj = x;
    }
    r.sort_by(f64::total_cmp);
    let w = r
        .iter()
        .enumerate()
        .map(|(j, &x)| {
            if j == 0 {
                2.0 / (kf * kf)
            } else {
                let (p, _) = legendre(k - 1, x);
                (1.0 - x) / (kf * kf * p * p)
            }
        })
        .collect();
    (r, w)
}

/// Barycentric weights of the support points `s`.
fn bary(s: &[f64]) -> Vec<f64> {
    (0..s.len())
        .map(|l| {
            let mut p = 1.0;
            for (m, &sm) in s.iter().enumerate() {
                if m != l {
                    p *= s[l] - sm;
                }
            }
            1.0 / p
        })
        .collect()
}

/// Differentiation matrix rows `D[j][l] = L_l'(s_j)` for the first `rows`
/// support points.
pub fn diff_matrix(s: &[f64], rows: usize) -> Vec<Vec<f64>> {
    let w = bary(s);
    (0..rows)
        .map(|j| {
            let mut row = vec![0.0; s.len()];
            let mut diag = 0.0;
            for l in 0..s.len() {
                if l != j {
                    row[l] = (w[l] / w[j]) / (s[j] - s[l]);
                    diag -= row[l];
                }
            }
            row[j] = diag;
            row
        })
        .collect()
}

/// Lagrange interpolation of `vals[l]` (vectors) at support points `s`, at `x`.
fn lagrange(s: &[f64], vals: &[&[f64]], x: f64, out: &mut [f64]) {
    out.iter_mut().for_each(|o| *o = 0.0);
    for l in 0..s.len() {
        let mut b = 1.0;
        for (m, &sm) in s.iter().enumerate() {
            if m != l {
                b *= (x - sm) / (s[l] - sm);
            }
        }
        for (o, v) in out.iter_mut().zip(vals[l]) {
            *o += b * v;
        }
    }
}

/// Quadrature weights of one mesh interval of unit length, by node offset
/// from the interval's first node: what each scheme's integrals `Q` use
/// (trapezoidal and piecewise-constant ½, ½; Hermite–Simpson ⅙, ⅔, ⅙;
/// LGR its Radau weights, none at the interval's end).
pub fn interval_weights(scheme: Scheme) -> Vec<f64> {
    match scheme {
        Scheme::Trapezoidal | Scheme::PiecewiseConstant => vec![0.5, 0.5],
        Scheme::HermiteSimpson => vec![1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0],
        Scheme::Radau { degree } => lgr(degree.max(1)).1.iter().map(|w| 0.5 * w).collect(),
    }
}

pub(crate) fn grid(scheme: Scheme, intervals: &[f64]) -> Grid {
    let n = intervals.len();
    let mut tau = Vec::new();
    let mut defects = Vec::new();
    let mut quad: Vec<(usize, f64)> = Vec::new();
    let mut interval_nodes = Vec::with_capacity(n + 1);
    let mut t = 0.0;
    match scheme {
        Scheme::Trapezoidal => {
            tau.push(0.0);
            for (i, &s) in intervals.iter().enumerate() {
                interval_nodes.push(i);
                t += s;
                tau.push(t);
                defects.push(Defect {
                    a: vec![(i, -1.0), (i + 1, 1.0)],
                    b: vec![(i, 0.5 * s), (i + 1, 0.5 * s)],
                });
                quad.push((i, 0.5 * s));
                quad.push((i + 1, 0.5 * s));
            }
            interval_nodes.push(n);
        }
        Scheme::HermiteSimpson => {
            tau.push(0.0);
            for (i, &s) in intervals.iter().enumerate() {
                let (a, m, b) = (2 * i, 2 * i + 1, 2 * i + 2);
                interval_nodes.push(a);
                tau.push(t + 0.5 * s);
                t += s;
                tau.push(t);
                defects.push(Defect {
                    a: vec![(a, -0.5), (m, 1.0), (b, -0.5)],
                    b: vec![(a, s / 8.0), (b, -s / 8.0)],
                });
                defects.push(Defect {
                    a: vec![(a, -1.0), (b, 1.0)],
                    b: vec![(a, s / 6.0), (m, 4.0 * s / 6.0), (b, s / 6.0)],
                });
                quad.push((a, s / 6.0));
                quad.push((m, 4.0 * s / 6.0));
                quad.push((b, s / 6.0));
            }
            interval_nodes.push(2 * n);
        }
        Scheme::PiecewiseConstant => {
            // Interval i: node 2i = (x_i, u_i), node 2i+1 = (x_{i+1}, u_i).
            for (i, &s) in intervals.iter().enumerate() {
                let (a, b) = (2 * i, 2 * i + 1);
                interval_nodes.push(a);
                tau.push(t);
                t += s;
                tau.push(t);
                defects.push(Defect {
                    a: vec![(a, -1.0), (b, 1.0)],
                    b: vec![(a, 0.5 * s), (b, 0.5 * s)],
                });
                quad.push((a, 0.5 * s));
                quad.push((b, 0.5 * s));
            }
            interval_nodes.push(2 * n - 1);
        }
        Scheme::Radau { degree } => {
            let k = degree.max(1);
            let (r, w) = lgr(k);
            let mut sup = r.clone();
            sup.push(1.0);
            let d = diff_matrix(&sup, k);
            for (i, &s) in intervals.iter().enumerate() {
                let n0 = i * k;
                interval_nodes.push(n0);
                for &rj in &r {
                    tau.push(t + s * (rj + 1.0) / 2.0);
                }
                for (j, drow) in d.iter().enumerate() {
                    defects.push(Defect {
                        a: drow.iter().enumerate().map(|(l, &c)| (n0 + l, c)).collect(),
                        b: vec![(n0 + j, 0.5 * s)],
                    });
                    quad.push((n0 + j, 0.5 * s * w[j]));
                }
                t += s;
            }
            tau.push(t);
            interval_nodes.push(n * k);
        }
    }
    // Merge quadrature weights per node.
    let nn = tau.len();
    let mut qw = vec![0.0; nn];
    for &(j, w) in &quad {
        qw[j] += w;
    }
    let quad = qw
        .iter()
        .enumerate()
        .filter(|(_, &w)| w != 0.0)
        .map(|(j, &w)| (j, w))
        .collect();
    // Pin the end exactly at 1.
    if let Some(last) = tau.last_mut() {
        *last = 1.0;
    }
    let radau = matches!(scheme, Scheme::Radau { .. });
    let mut has_u = vec![true; nn];
    let mut eval = vec![true; nn];
    if radau {
        has_u[nn - 1] = false;
        eval[nn - 1] = false;
    }
    let (x_slot, u_slot, n_xslots, n_uslots) = if scheme == Scheme::PiecewiseConstant {
        (
            (0..nn).map(|j| j.div_ceil(2)).collect(),
            (0..nn).map(|j| j / 2).collect(),
            n + 1,
            n,
        )
    } else {
        let u_slot = (0..nn)
            .map(|j| if has_u[j] { j } else { usize::MAX })
            .collect();
        ((0..nn).collect(), u_slot, nn, nn)
    };
    Grid {
        tau,
        eval,
        defects,
        quad,
        interval_nodes,
        x_slot,
        u_slot,
        n_xslots,
        n_uslots,
    }
}

/// Radau: the final node's control extrapolated from the last interval.
pub(crate) fn radau_extrapolate_u(t: &[f64], u: &mut [Vec<f64>], a: usize, b: usize) {
    if b <= a || u.is_empty() {
        return;
    }
    let s: Vec<f64> = t[a..b].to_vec();
    let vals: Vec<&[f64]> = u[a..b].iter().map(|v| v.as_slice()).collect();
    let mut out = vec![0.0; u[a].len()];
    if s.len() == 1 {
        out.copy_from_slice(vals[0]);
    } else {
        lagrange(&s, &vals, t[b], &mut out);
    }
    u[b] = out;
}

pub(crate) fn interpolate(ps: &PhaseSolution, t: f64) -> (Vec<f64>, Vec<f64>) {
    let nn = ps.t.len();
    if nn == 0 {
        return (Vec::new(), Vec::new());
    }
    let nx = ps.x[0].len();
    let nu = ps.u.first().map_or(0, |v| v.len());
    if nn == 1 || ps.interval_nodes.len() < 2 {
        return (ps.x[0].clone(), ps.u[0].clone());
    }
    let t = t.clamp(ps.t[0].min(ps.t[nn - 1]), ps.t[0].max(ps.t[nn - 1]));
    // Find the interval.
    let iv = &ps.interval_nodes;
    let mut k = 0;
    while k + 2 < iv.len() && ps.t[iv[k + 1]] <= t {
        k += 1;
    }
    let a = iv[k];
    // Piecewise-constant controls: interval `k` is the node pair (2k, 2k+1).
    let b = if ps.scheme == Scheme::PiecewiseConstant {
        (a + 1).min(nn - 1)
    } else {
        iv[k + 1]
    };
    let mut x = vec![0.0; nx];
    let mut u = vec![0.0; nu];
    let (ta, tb) = (ps.t[a], ps.t[b]);
    let h = tb - ta;
    if h.abs() < 1e-300 {
        return (ps.x[a].clone(), ps.u[a].clone());
    }
    match ps.scheme {
        Scheme::Trapezoidal => {
            let th = (t - ta) / h;
            // States: the quadratic consistent with the trapezoidal rule
            // (x' linear between the node derivatives), so integrating the
            // interpolated controls reproduces it.
            let dt = t - ta;
            for i in 0..nx {
                x[i] = match (ps.xdot.get(a), ps.xdot.get(b)) {
                    (Some(fa), Some(fb)) if fa.len() == nx && fb.len() == nx => {
                        ps.x[a][i] + fa[i] * dt + (fb[i] - fa[i]) * dt * dt / (2.0 * h)
                    }
                    _ => (1.0 - th) * ps.x[a][i] + th * ps.x[b][i],
                };
            }
            for i in 0..nu {
                u[i] = (1.0 - th) * ps.u[a][i] + th * ps.u[b][i];
            }
        }
        Scheme::PiecewiseConstant => {
            // x' linear between f(x_a, u_a) and f(x_b, u_a); u constant.
            let dt = t - ta;
            for i in 0..nx {
                x[i] = match (ps.xdot.get(a), ps.xdot.get(b)) {
                    (Some(fa), Some(fb)) if fa.len() == nx && fb.len() == nx => {
                        ps.x[a][i] + fa[i] * dt + (fb[i] - fa[i]) * dt * dt / (2.0 * h)
                    }
                    _ => ps.x[a][i] + (ps.x[b][i] - ps.x[a][i]) * dt / h,
                };
            }
            u.copy_from_slice(&ps.u[a]);
        }
        Scheme::HermiteSimpson => {
            let s = (t - ta) / h;
            let h00 = 2.0 * s * s * s - 3.0 * s * s + 1.0;
            let h10 = s * s * s - 2.0 * s * s + s;
            let h01 = -2.0 * s * s * s + 3.0 * s * s;
            let h11 = s * s * s - s * s;
            for i in 0..nx {
                x[i] = h00 * ps.x[a][i]
                    + h10 * h * ps.xdot[a][i]
                    + h01 * ps.x[b][i]
                    + h11 * h * ps.xdot[b][i];
            }
            let sp = [ta, ps.t[a + 1], tb];
            let vals = [&ps.u[a][..], &ps.u[a + 1][..], &ps.u[b][..]];
            lagrange(&sp, &vals, t, &mut u);
            clip_to_nodes(&mut u, &vals);
        }
        Scheme::Radau { .. } => {
            let sp: Vec<f64> = ps.t[a..=b].to_vec();
            let vals: Vec<&[f64]> = ps.x[a..=b].iter().map(|v| v.as_slice()).collect();
            lagrange(&sp, &vals, t, &mut x);
            let su: Vec<f64> = ps.t[a..b].to_vec();
            let uv: Vec<&[f64]> = ps.u[a..b].iter().map(|v| v.as_slice()).collect();
            if su.len() == 1 {
                u.copy_from_slice(uv[0]);
            } else {
                lagrange(&su, &uv, t, &mut u);
                // The last LGR point lies before the interval's end: the
                // range includes the control there (the next interval's
                // first value, extrapolated on the last interval), or a
                // monotone control would be held flat from that point on.
                let mut range = uv.clone();
                range.push(&ps.u[b][..]);
                clip_to_nodes(&mut u, &range);
            }
        }
    }
    (x, u)
}

/// Clips a polynomial control interpolant to the range of the interval's
/// node values, component by component. The NLP constrains controls only
/// at the nodes; the quadratic of Hermite–Simpson through `1, 1, 0` peaks
/// at 1.125 between them, outside a bound `|u| ≤ 1` that every node holds.
/// The clipped polynomial is the control these schemes represent: it
/// holds every bound the nodes hold, equals the polynomial wherever that
/// stays inside the nodes' range, and is what the verifier integrates and
/// the output writes.
fn clip_to_nodes(u: &mut [f64], nodes: &[&[f64]]) {
    for (i, ui) in u.iter_mut().enumerate() {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for n in nodes {
            if let Some(&v) = n.get(i) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if lo <= hi {
            *ui = ui.clamp(lo, hi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_weights_are_the_grids_quadrature_per_interval() {
        let lengths = [0.3, 0.5, 0.2];
        for scheme in [
            Scheme::Trapezoidal,
            Scheme::HermiteSimpson,
            Scheme::PiecewiseConstant,
            Scheme::Radau { degree: 3 },
        ] {
            let g = grid(scheme, &lengths);
            let w = interval_weights(scheme);
            // Rebuild the merged node weights from the per-interval ones.
            let mut want = vec![0.0; g.tau.len()];
            for (k, &s) in lengths.iter().enumerate() {
                for (l, wl) in w.iter().enumerate() {
                    want[g.interval_nodes[k] + l] += s * wl;
                }
            }
            for &(j, q) in &g.quad {
                assert!(
                    (q - want[j]).abs() < 1e-15,
                    "{scheme:?} node {j}: {q} vs {}",
                    want[j]
                );
            }
            let total: f64 = g.quad.iter().map(|q| q.1).sum();
            assert!((total - 1.0).abs() < 1e-14, "{scheme:?}");
        }
    }

    #[test]
    fn lgr_quadrature_is_exact_to_degree_2k_minus_2() {
        for k in 1..=8 {
            let (r, w) = lgr(k);
            assert_eq!(r[0], -1.0);
            for deg in 0..=(2 * k - 2) {
                let q: f64 = r.iter().zip(&w).map(|(x, w)| w * x.powi(deg as i32)).sum();
                let exact = if deg % 2 == 0 {
                    2.0 / (deg as f64 + 1.0)
                } else {
                    0.0
                };
                assert!((q - exact).abs() < 1e-12, "k={k} deg={deg} q={q}");
            }
        }
    }

    #[test]
    fn radau_differentiation_is_exact_on_polynomials() {
        let k = 4;
        let (r, _) = lgr(k);
        let mut s = r.clone();
        s.push(1.0);
        let d = diff_matrix(&s, k);
        // p(x) = x^4 - 2x + 1 (degree k), p' = 4x^3 - 2
        for (j, row) in d.iter().enumerate() {
            let dp: f64 = row
                .iter()
                .zip(&s)
                .map(|(c, x)| c * (x.powi(4) - 2.0 * x + 1.0))
                .sum();
            let exact = 4.0 * s[j].powi(3) - 2.0;
            assert!((dp - exact).abs() < 1e-11);
        }
    }

    #[test]
    fn grids_have_unit_quadrature() {
        for scheme in [
            Scheme::Trapezoidal,
            Scheme::HermiteSimpson,
            Scheme::Radau { degree: 3 },
        ] {
            let g = grid(scheme, &[0.25, 0.5, 0.25]);
            let w: f64 = g.quad.iter().map(|q| q.1).sum();
            assert!((w - 1.0).abs() < 1e-14);
            assert_eq!(*g.tau.last().unwrap(), 1.0);
            assert_eq!(g.interval_nodes.len(), 4);
        }
    }
}
