//! Exact geometry tests for city disjointness and containment at a fixed time.
//!
//! Shapes are closed sets in `R^n`. Every answer is backed by a certificate
//! computed in floating point with a relative tolerance [`TOL`]; a case that
//! neither certificate settles is reported as [`Relation::Touching`] (the sets
//! meet only on their boundaries, up to rounding) or [`Inside::Unknown`].
//!
//! * ball–ball, box–box, ball–box: closed forms.
//! * ellipsoid–ellipsoid: `μ* = min_x max(q1(x), q2(x)) = max_{s∈[0,1]} F(s)`
//!   with `F(s) = s(1-s) dᵀ (s Σ1 + (1-s) Σ2)⁻¹ d` (`Σ = A⁻¹` the shape
//!   matrices, `d = c2 - c1`), concave in `s`, maximised by golden section.
//!   `F(s) > 1` for some `s` certifies disjointness; a point strictly inside
//!   both (the minimiser of `(1-s) q1 + s q2`) certifies overlap.
//! * ellipsoid–box: projected coordinate descent on `q` over the box; the
//!   Frank–Wolfe gap gives a lower bound on `min q` (disjointness certificate),
//!   the iterate itself an overlap certificate.
//! * containment `inner ⊆ outer` for balls, ellipsoids and boxes: support
//!   functions (anything in a box), corners (a box in a convex set) and the
//!   S-lemma (an ellipsoid in an ellipsoid: `inner ⊆ outer` iff
//!   `max_λ φ(λ) ≥ 0`, `φ` concave, see [`ellipsoid_in_ellipsoid`]).

/// Relative tolerance of the certificates.
pub const TOL: f64 = 1e-9;

/// A closed set in `R^n`.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// `{x : |x - center| <= radius}`.
    Ball { center: Vec<f64>, radius: f64 },
    /// `{x : (x - c)ᵀ Σ⁻¹ (x - c) <= 1}` with `sigma = Σ` symmetric positive
    /// definite, row-major `n × n`.
    Ellipsoid { center: Vec<f64>, sigma: Vec<f64> },
    /// `{x : lo <= x <= hi}` componentwise.
    Box { lo: Vec<f64>, hi: Vec<f64> },
}

impl Shape {
    pub fn dim(&self) -> usize {
        match self {
            Shape::Ball { center, .. } | Shape::Ellipsoid { center, .. } => center.len(),
            Shape::Box { lo, .. } => lo.len(),
        }
    }

    /// A 2-D ellipse with semi-axes `a`, `b` (along the rotated x and y axes)
    /// and rotation `angle` (radians, counter-clockwise).
    pub fn ellipse(center: [f64; 2], a: f64, b: f64, angle: f64) -> Shape {
        let (s, c) = angle.sin_cos();
        // Σ = R diag(a², b²) Rᵀ
        let (a2, b2) = (a * a, b * b);
        let sxx = c * c * a2 + s * s * b2;
        let syy = s * s * a2 + c * c * b2;
        let sxy = c * s * (a2 - b2);
        Shape::Ellipsoid {
            center: center.to_vec(),
            sigma: vec![sxx, sxy, sxy, syy],
        }
    }

    /// An axis-aligned ellipsoid with semi-axes `axes`.
    pub fn axis_ellipsoid(center: Vec<f64>, axes: &[f64]) -> Shape {
        let n = center.len();
        let mut sigma = vec![0.0; n * n];
        for k in 0..n {
            sigma[k * n + k] = axes[k] * axes[k];
        }
        Shape::Ellipsoid { center, sigma }
    }

    /// Checks that the parameters describe a non-empty set with finite
    /// numbers; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            Shape::Ball { center, radius } => {
                if !finite(center) || !radius.is_finite() {
                    return Err("non-finite parameter".into());
                }
                if *radius <= 0.0 {
                    return Err(format!("radius {radius} is not positive"));
                }
            }
            Shape::Ellipsoid { center, sigma } => {
                if !finite(center) || !finite(sigma) {
                    return Err("non-finite parameter".into());
                }
                if cholesky(center.len(), sigma).is_none() {
                    return Err("axes must be positive".into());
                }
            }
            Shape::Box { lo, hi } => {
                if !finite(lo) || !finite(hi) {
                    return Err("non-finite parameter".into());
                }
                if let Some(k) = (0..lo.len()).find(|&k| lo[k] > hi[k]) {
                    return Err(format!(
                        "lower corner {} exceeds upper corner {} in coordinate {}",
                        lo[k],
                        hi[k],
                        k + 1
                    ));
                }
                // The set function is scaled by the half-widths (a point
                // box made the solve write NaN into the endpoint).
                if let Some(k) = (0..lo.len()).find(|&k| lo[k] == hi[k]) {
                    return Err(format!(
                        "the box has no width in coordinate {} (both corners at {}); \
                         for a point, use a small disk or ball around it",
                        k + 1,
                        lo[k]
                    ));
                }
            }
        }
        Ok(())
    }

    fn as_ellipsoid(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        match self {
            Shape::Ball { center, radius } => {
                let n = center.len();
                let mut sigma = vec![0.0; n * n];
                for k in 0..n {
                    sigma[k * n + k] = radius * radius;
                }
                Some((center.clone(), sigma))
            }
            Shape::Ellipsoid { center, sigma } => Some((center.clone(), sigma.clone())),
            Shape::Box { .. } => None,
        }
    }

    fn scale(&self) -> f64 {
        let m = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        match self {
            Shape::Ball { center, radius } => m(center).max(radius.abs()),
            Shape::Ellipsoid { center, sigma } => m(center).max(m(sigma).sqrt()),
            Shape::Box { lo, hi } => m(lo).max(m(hi)),
        }
        .max(1.0)
    }
}

/// How two closed sets relate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relation {
    /// Certified: no common point.
    Disjoint,
    /// Neither certificate holds: the sets meet at most on their boundaries
    /// (tangent, up to a relative [`TOL`]).
    Touching,
    /// Certified: a common point strictly inside both.
    Overlap,
}

/// Whether `inner ⊆ outer`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inside {
    /// Certified (up to a relative [`TOL`]).
    Yes,
    /// Certified by a point of `inner` outside `outer`.
    No,
    /// Not settled.
    Unknown,
}

/// The relation between two shapes of the same dimension. Shapes of
/// different dimensions are reported as [`Relation::Touching`] (nothing is
/// certified).
pub fn relation(a: &Shape, b: &Shape) -> Relation {
    if a.dim() != b.dim() {
        return Relation::Touching;
    }
    let tol = TOL * a.scale().max(b.scale());
    match (a, b) {
        (
            Shape::Ball {
                center: c1,
                radius: r1,
            },
            Shape::Ball {
                center: c2,
                radius: r2,
            },
        ) => {
            let d = dist(c1, c2);
            classify(d - (r1 + r2), tol)
        }
        (Shape::Box { lo: l1, hi: h1 }, Shape::Box { lo: l2, hi: h2 }) => {
            // the largest per-coordinate gap decides
            let gap = (0..l1.len())
                .map(|k| (l1[k] - h2[k]).max(l2[k] - h1[k]))
                .fold(f64::NEG_INFINITY, f64::max);
            classify(gap, tol)
        }
        (Shape::Ball { center, radius }, Shape::Box { lo, hi })
        | (Shape::Box { lo, hi }, Shape::Ball { center, radius }) => {
            let nearest: Vec<f64> = (0..lo.len())
                .map(|k| center[k].clamp(lo[k], hi[k]))
                .collect();
            classify(dist(center, &nearest) - radius, tol)
        }
        (Shape::Box { lo, hi }, e) | (e, Shape::Box { lo, hi }) => {
            let Some((c, sigma)) = e.as_ellipsoid() else {
                return Relation::Touching;
            };
            ellipsoid_box(&c, &sigma, lo, hi)
        }
        _ => {
            let (Some((c1, s1)), Some((c2, s2))) = (a.as_ellipsoid(), b.as_ellipsoid()) else {
                return Relation::Touching;
            };
            ellipsoid_ellipsoid(&c1, &s1, &c2, &s2)
        }
    }
}

fn classify(gap: f64, tol: f64) -> Relation {
    if gap > tol {
        Relation::Disjoint
    } else if gap < -tol {
        Relation::Overlap
    } else {
        Relation::Touching
    }
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// `(x - c)ᵀ A (x - c)` with `A` given as a matrix.
fn quad(a: &[f64], c: &[f64], x: &[f64]) -> f64 {
    let n = c.len();
    let mut s = 0.0;
    for i in 0..n {
        for j in 0..n {
            s += (x[i] - c[i]) * a[i * n + j] * (x[j] - c[j]);
        }
    }
    s
}

/// Golden-section maximisation of a concave function on `[lo, hi]`;
/// returns the best argument seen.
fn golden_max(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..200 {
        if f1 < f2 {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        } else {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        }
        if hi - lo <= 1e-15 * (1.0 + hi.abs()) {
            break;
        }
    }
    if f1 >= f2 {
        x1
    } else {
        x2
    }
}

/// Exact overlap test of two ellipsoids `{(x-ci)ᵀ Σi⁻¹ (x-ci) <= 1}`.
pub fn ellipsoid_ellipsoid(c1: &[f64], s1: &[f64], c2: &[f64], s2: &[f64]) -> Relation {
    let n = c1.len();
    let d: Vec<f64> = (0..n).map(|k| c2[k] - c1[k]).collect();
    // F(s) = s(1-s) dᵀ (s Σ1 + (1-s) Σ2)⁻¹ d, concave on [0, 1].
    let f = |s: f64| -> f64 {
        let m: Vec<f64> = (0..n * n).map(|k| s * s1[k] + (1.0 - s) * s2[k]).collect();
        match solve(n, &m, &d) {
            Some(y) => s * (1.0 - s) * dot(&d, &y),
            None => f64::NEG_INFINITY,
        }
    };
    let s = golden_max(0.0, 1.0, f);
    let mu = f(s);
    if mu > 1.0 + TOL {
        return Relation::Disjoint;
    }
    // Overlap certificate: x = ((1-s) A1 + s A2)⁻¹ ((1-s) A1 c1 + s A2 c2).
    let (Some(a1), Some(a2)) = (inverse(n, s1), inverse(n, s2)) else {
        return Relation::Touching;
    };
    let m: Vec<f64> = (0..n * n).map(|k| (1.0 - s) * a1[k] + s * a2[k]).collect();
    let rhs: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (1.0 - s) * a1[i * n + j] * c1[j] + s * a2[i * n + j] * c2[j])
                .sum()
        })
        .collect();
    if let Some(x) = solve(n, &m, &rhs) {
        if quad(&a1, c1, &x) < 1.0 - TOL && quad(&a2, c2, &x) < 1.0 - TOL {
            return Relation::Overlap;
        }
    }
    // Concentric or nested ellipsoids: the centres themselves.
    for c in [c1, c2] {
        if quad(&a1, c1, c) < 1.0 - TOL && quad(&a2, c2, c) < 1.0 - TOL {
            return Relation::Overlap;
        }
    }
    Relation::Touching
}

/// Exact overlap test of an ellipsoid and a box.
pub fn ellipsoid_box(c: &[f64], sigma: &[f64], lo: &[f64], hi: &[f64]) -> Relation {
    let n = c.len();
    let Some(a) = inverse(n, sigma) else {
        return Relation::Touching;
    };
    let mut x: Vec<f64> = (0..n).map(|k| c[k].clamp(lo[k], hi[k])).collect();
    for _ in 0..2000 {
        let mut moved = 0.0f64;
        for k in 0..n {
            let akk = a[k * n + k];
            let off: f64 = (0..n)
                .filter(|&j| j != k)
                .map(|j| a[k * n + j] * (x[j] - c[j]))
                .sum();
            let xk = (c[k] - off / akk).clamp(lo[k], hi[k]);
            moved = moved.max((xk - x[k]).abs());
            x[k] = xk;
        }
        if moved <= 1e-16 * (1.0 + x.iter().fold(0.0f64, |m, v| m.max(v.abs()))) {
            break;
        }
    }
    let q = quad(&a, c, &x);
    if q < 1.0 - TOL {
        return Relation::Overlap;
    }
    // Frank–Wolfe lower bound: min q >= q(x) + min_{y ∈ box} ∇q(x)ᵀ (y - x).
    let mut lb = q;
    for k in 0..n {
        let g: f64 = 2.0 * (0..n).map(|j| a[k * n + j] * (x[j] - c[j])).sum::<f64>();
        lb += (g * (lo[k] - x[k])).min(g * (hi[k] - x[k]));
    }
    if lb > 1.0 + TOL {
        Relation::Disjoint
    } else {
        Relation::Touching
    }
}

/// Whether `inner ⊆ outer`, for balls, ellipsoids and boxes.
pub fn inside(inner: &Shape, outer: &Shape) -> Inside {
    if inner.dim() != outer.dim() {
        return Inside::Unknown;
    }
    let tol = TOL * inner.scale().max(outer.scale());
    let n = inner.dim();
    match (inner, outer) {
        (Shape::Box { lo: li, hi: hi_i }, Shape::Box { lo: lo_o, hi: hi_o }) => {
            let worst = (0..n)
                .map(|k| (lo_o[k] - li[k]).max(hi_i[k] - hi_o[k]))
                .fold(f64::NEG_INFINITY, f64::max);
            yes_no(worst, tol)
        }
        (e, Shape::Box { lo, hi }) => {
            // support function along each axis: c_k ± sqrt(Σ_kk)
            let Some((c, sigma)) = e.as_ellipsoid() else {
                return Inside::Unknown;
            };
            let worst = (0..n)
                .map(|k| {
                    let h = sigma[k * n + k].sqrt();
                    (lo[k] - (c[k] - h)).max(c[k] + h - hi[k])
                })
                .fold(f64::NEG_INFINITY, f64::max);
            yes_no(worst, tol)
        }
        (Shape::Box { lo, hi }, e) => {
            // a convex set contains a box iff it contains its corners
            if n > 16 {
                return Inside::Unknown;
            }
            let Some((c, sigma)) = e.as_ellipsoid() else {
                return Inside::Unknown;
            };
            let Some(a) = inverse(n, &sigma) else {
                return Inside::Unknown;
            };
            let mut worst = f64::NEG_INFINITY;
            for mask in 0u32..(1u32 << n) {
                let corner: Vec<f64> = (0..n)
                    .map(|k| if mask & (1 << k) != 0 { hi[k] } else { lo[k] })
                    .collect();
                worst = worst.max(quad(&a, &c, &corner) - 1.0);
            }
            yes_no(worst, TOL)
        }
        (
            Shape::Ball {
                center: c1,
                radius: r1,
            },
            Shape::Ball {
                center: c2,
                radius: r2,
            },
        ) => yes_no(dist(c1, c2) + r1 - r2, tol),
        _ => {
            let (Some((ci, si)), Some((co, so))) = (inner.as_ellipsoid(), outer.as_ellipsoid())
            else {
                return Inside::Unknown;
            };
            ellipsoid_in_ellipsoid(&ci, &si, &co, &so)
        }
    }
}

fn yes_no(worst: f64, tol: f64) -> Inside {
    if worst <= tol {
        Inside::Yes
    } else {
        Inside::No
    }
}

/// `E_i ⊆ E_o` by the S-lemma. With `x = ci + L z` (`L Lᵀ = Σi`, `|z| <= 1`)
/// the outer form is `zᵀ H z + 2 gᵀ z + k`; containment holds iff some
/// `λ > λmax(H)` has `φ(λ) = 1 - k - λ - gᵀ (λI - H)⁻¹ g >= 0`, and `φ` is
/// concave there. A point of the inner boundary outside the outer ellipsoid
/// certifies non-containment.
pub fn ellipsoid_in_ellipsoid(ci: &[f64], si: &[f64], co: &[f64], so: &[f64]) -> Inside {
    let n = ci.len();
    let (Some(l), Some(ao)) = (cholesky(n, si), inverse(n, so)) else {
        return Inside::Unknown;
    };
    // H = Lᵀ Ao L, g = Lᵀ Ao d, k = dᵀ Ao d with d = ci - co.
    let d: Vec<f64> = (0..n).map(|k| ci[k] - co[k]).collect();
    let mut al = vec![0.0; n * n]; // Ao L
    for i in 0..n {
        for j in 0..n {
            al[i * n + j] = (0..n).map(|m| ao[i * n + m] * l[m * n + j]).sum();
        }
    }
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|m| l[m * n + i] * al[m * n + j]).sum();
        }
    }
    let g: Vec<f64> = (0..n)
        .map(|j| (0..n).map(|m| al[m * n + j] * d[m]).sum())
        .collect();
    let k = quad(&ao, co, ci);
    let (evals, evecs) = jacobi_eigen(n, &h);
    let hmax = evals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    // candidate boundary points for the "no" certificate
    let outer_at = |z: &[f64]| -> f64 {
        let x: Vec<f64> = (0..n)
            .map(|i| ci[i] + (0..n).map(|j| l[i * n + j] * z[j]).sum::<f64>())
            .collect();
        quad(&ao, co, &x)
    };
    let phi = |lam: f64| -> f64 {
        let m: Vec<f64> = (0..n * n)
            .map(|idx| {
                let (i, j) = (idx / n, idx % n);
                (if i == j { lam } else { 0.0 }) - h[idx]
            })
            .collect();
        match solve(n, &m, &g) {
            Some(y) => 1.0 - k - lam - dot(&g, &y),
            None => f64::NEG_INFINITY,
        }
    };
    let upper = 1.0 - k;
    let mut best_phi = f64::NEG_INFINITY;
    let mut best_lam = hmax;
    if upper > hmax {
        let span = upper - hmax;
        best_lam = golden_max(hmax + 1e-300_f64.max(span * 1e-16), upper, phi);
        best_phi = phi(best_lam);
    }
    // the "hard case": g has no component along the top eigenvectors, so φ
    // extends continuously to λ = λmax (e.g. concentric, internally tangent)
    let top_tol = 1e-12 * (1.0 + hmax.abs());
    let mut g_top = 0.0;
    let mut rest = 0.0;
    for e in 0..n {
        let gv: f64 = (0..n).map(|i| g[i] * evecs[i * n + e]).sum();
        if hmax - evals[e] <= top_tol {
            g_top += gv * gv;
        } else {
            rest += gv * gv / (hmax - evals[e]);
        }
    }
    if g_top <= 1e-24 * (1.0 + dot(&g, &g)) {
        best_phi = best_phi.max(1.0 - k - hmax - rest);
    }
    if best_phi >= -TOL {
        return Inside::Yes;
    }
    let mut cands: Vec<Vec<f64>> = Vec::new();
    for e in 0..n {
        let v: Vec<f64> = (0..n).map(|i| evecs[i * n + e]).collect();
        cands.push(v.iter().map(|x| -x).collect());
        cands.push(v);
    }
    let gn = dot(&g, &g).sqrt();
    if gn > 0.0 {
        cands.push(g.iter().map(|x| x / gn).collect());
    }
    let m: Vec<f64> = (0..n * n)
        .map(|idx| {
            let (i, j) = (idx / n, idx % n);
            (if i == j {
                best_lam.max(hmax * (1.0 + 1e-12) + 1e-300)
            } else {
                0.0
            }) - h[idx]
        })
        .collect();
    if let Some(z) = solve(n, &m, &g) {
        let zn = dot(&z, &z).sqrt();
        if zn > 0.0 {
            cands.push(z.iter().map(|x| x / zn).collect());
        }
    }
    if cands.iter().any(|z| outer_at(z) > 1.0 + TOL) {
        Inside::No
    } else {
        Inside::Unknown
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves `M y = b` (row-major `n × n`) by Gaussian elimination with partial
/// pivoting; `None` when singular.
fn solve(n: usize, m: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let mut a = m.to_vec();
    let mut y = b.to_vec();
    let scale = a.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return None;
    }
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if a[piv * n + col].abs() <= 1e-300 + scale * 1e-15 {
            return None;
        }
        if piv != col {
            for j in 0..n {
                a.swap(piv * n + j, col * n + j);
            }
            y.swap(piv, col);
        }
        for i in col + 1..n {
            let f = a[i * n + col] / a[col * n + col];
            for j in col..n {
                a[i * n + j] -= f * a[col * n + j];
            }
            y[i] -= f * y[col];
        }
    }
    for col in (0..n).rev() {
        let s: f64 = (col + 1..n).map(|j| a[col * n + j] * y[j]).sum();
        y[col] = (y[col] - s) / a[col * n + col];
    }
    Some(y)
}

fn inverse(n: usize, m: &[f64]) -> Option<Vec<f64>> {
    let mut inv = vec![0.0; n * n];
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        let col = solve(n, m, &e)?;
        for i in 0..n {
            inv[i * n + j] = col[i];
        }
    }
    Some(inv)
}

/// Lower Cholesky factor of a symmetric positive definite matrix.
fn cholesky(n: usize, m: &[f64]) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                let v = m[i * n + i] - s;
                if v <= 0.0 || !v.is_finite() {
                    return None;
                }
                l[i * n + i] = v.sqrt();
            } else {
                l[i * n + j] = (m[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Eigenvalues and eigenvectors (columns) of a small symmetric matrix by
/// cyclic Jacobi rotations.
fn jacobi_eigen(n: usize, m: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut a = m.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _ in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        if off <= 1e-30 * (1.0 + a.iter().map(|x| x * x).sum::<f64>()) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let akp = a[k * n + p];
                    let akq = a[k * n + q];
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let apk = a[p * n + k];
                    let aqk = a[q * n + k];
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// What a polygon's vertex list is, for `polygon(V)` (convex,
/// counter-clockwise, per docs/SYNTAX.md).
#[derive(Clone, Debug, PartialEq)]
pub enum PolygonKind {
    /// Convex, counter-clockwise: fine.
    Ccw,
    /// Convex, clockwise: the same set with the vertices reversed.
    Cw,
    /// Not convex: the turn at vertex `at` (0-based) goes the other way, or
    /// (`at == None`) the boundary winds more than once around.
    NonConvex { at: Option<usize> },
    /// Fewer than 3 vertices, a repeated vertex, or zero area.
    Degenerate(String),
}

/// Classifies a polygon's vertex list (2-D points in order, the last edge
/// closing back to the first). Collinear consecutive vertices are allowed.
pub fn polygon_kind(v: &[[f64; 2]]) -> PolygonKind {
    let n = v.len();
    if n < 3 {
        return PolygonKind::Degenerate(format!("it has {n} vertices, at least 3 are needed"));
    }
    if v.iter().flatten().any(|x| !x.is_finite()) {
        return PolygonKind::Degenerate("a vertex is not a finite number".into());
    }
    // repeated vertices (any two, not only neighbours): sort by coordinates
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        v[a][0]
            .total_cmp(&v[b][0])
            .then(v[a][1].total_cmp(&v[b][1]))
    });
    for w in order.windows(2) {
        if v[w[0]] == v[w[1]] {
            let (a, b) = (w[0].min(w[1]), w[0].max(w[1]));
            return PolygonKind::Degenerate(format!(
                "vertex {} repeats vertex {} ({}, {})",
                b + 1,
                a + 1,
                v[a][0],
                v[a][1]
            ));
        }
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in v {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let scale = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let eps = TOL * scale * scale;
    let edge = |k: usize| {
        let (a, b) = (v[k], v[(k + 1) % n]);
        [b[0] - a[0], b[1] - a[1]]
    };
    let mut area2 = 0.0;
    for k in 0..n {
        let (a, b) = (v[k], v[(k + 1) % n]);
        area2 += a[0] * b[1] - a[1] * b[0];
    }
    if area2.abs() <= eps {
        return PolygonKind::Degenerate("its area is zero (the vertices are collinear)".into());
    }
    let sign = area2.signum();
    let mut turning = 0.0;
    for k in 0..n {
        let (e1, e2) = (edge(k), edge((k + 1) % n));
        let cross = e1[0] * e2[1] - e1[1] * e2[0];
        let dot = e1[0] * e2[0] + e1[1] * e2[1];
        if cross * sign < -eps {
            return PolygonKind::NonConvex {
                at: Some((k + 1) % n),
            };
        }
        turning += cross.atan2(dot);
    }
    // a convex polygon turns once around; a star (pentagram) twice
    if (turning.abs() - 2.0 * std::f64::consts::PI).abs() > 1e-6 {
        return PolygonKind::NonConvex { at: None };
    }
    if sign > 0.0 {
        PolygonKind::Ccw
    } else {
        PolygonKind::Cw
    }
}

/// The convex hull of points, counter-clockwise, without collinear points
/// (Andrew's monotone chain).
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let pts: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in pts {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball(x: f64, y: f64, r: f64) -> Shape {
        Shape::Ball {
            center: vec![x, y],
            radius: r,
        }
    }
    fn bx(lo: [f64; 2], hi: [f64; 2]) -> Shape {
        Shape::Box {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
        }
    }

    #[test]
    fn disks_near_tangency() {
        assert_eq!(
            relation(&ball(0., 0., 1.), &ball(2.0, 0., 1.)),
            Relation::Touching
        );
        assert_eq!(
            relation(&ball(0., 0., 1.), &ball(2.0 + 1e-6, 0., 1.)),
            Relation::Disjoint
        );
        assert_eq!(
            relation(&ball(0., 0., 1.), &ball(2.0 - 1e-6, 0., 1.)),
            Relation::Overlap
        );
        assert_eq!(
            relation(&ball(0., 0., 1.), &ball(0.1, 0.1, 0.1)),
            Relation::Overlap
        );
    }

    #[test]
    fn boxes_near_tangency() {
        let a = bx([0., 0.], [1., 1.]);
        assert_eq!(relation(&a, &bx([1., 0.], [2., 1.])), Relation::Touching);
        assert_eq!(
            relation(&a, &bx([1. + 1e-6, 0.], [2., 1.])),
            Relation::Disjoint
        );
        assert_eq!(
            relation(&a, &bx([1. - 1e-6, 0.5], [2., 3.])),
            Relation::Overlap
        );
        // overlapping in x only
        assert_eq!(relation(&a, &bx([0.5, 2.], [2., 3.])), Relation::Disjoint);
    }

    #[test]
    fn disk_box() {
        let b = bx([0., 0.], [1., 1.]);
        // corner distance sqrt(2) from (2, 2) to (1, 1)
        let r = 2f64.sqrt();
        assert_eq!(relation(&ball(2., 2., r - 1e-6), &b), Relation::Disjoint);
        assert_eq!(relation(&ball(2., 2., r + 1e-6), &b), Relation::Overlap);
        assert_eq!(relation(&b, &ball(2., 2., r)), Relation::Touching);
    }

    #[test]
    fn ellipses_near_tangency() {
        // x-axis semi-axis 2 and 1: centres 3 apart along x are tangent
        let e1 = Shape::ellipse([0., 0.], 2., 1., 0.);
        let e2 = Shape::ellipse([3., 0.], 1., 3., 0.);
        assert_eq!(relation(&e1, &e2), Relation::Touching);
        let e3 = Shape::ellipse([3. + 1e-6, 0.], 1., 3., 0.);
        assert_eq!(relation(&e1, &e3), Relation::Disjoint);
        let e4 = Shape::ellipse([3. - 1e-6, 0.], 1., 3., 0.);
        assert_eq!(relation(&e1, &e4), Relation::Overlap);
        // a thin rotated ellipse that crosses the gap between two disks' bounding
        // boxes: the boxes overlap but the ellipses do not
        let a = Shape::ellipse([0., 0.], 3., 0.2, std::f64::consts::FRAC_PI_4);
        let b = Shape::ellipse([1.5, -1.5], 3., 0.2, std::f64::consts::FRAC_PI_4);
        assert_eq!(relation(&a, &b), Relation::Disjoint);
        let c = Shape::ellipse([0., 0.], 3., 0.2, -std::f64::consts::FRAC_PI_4);
        assert_eq!(relation(&a, &c), Relation::Overlap);
        // nested, concentric
        let big = Shape::ellipse([0., 0.], 5., 4., 0.3);
        let small = Shape::ellipse([0.5, 0.], 0.1, 0.2, 1.0);
        assert_eq!(relation(&big, &small), Relation::Overlap);
    }

    #[test]
    fn rotated_ellipse_tangency_matches_a_disk() {
        // a circle given as an ellipse with equal axes, rotated: same answers as disks
        for &(dx, want) in &[
            (2.5 + 1e-7, Relation::Disjoint),
            (2.5, Relation::Touching),
            (2.5 - 1e-7, Relation::Overlap),
        ] {
            let e1 = Shape::ellipse([0., 0.], 1.5, 1.5, 0.7);
            let d = dx / 2f64.sqrt();
            let e2 = Shape::ellipse([d, d], 1., 1., -0.2);
            assert_eq!(relation(&e1, &e2), want, "dx = {dx}");
        }
    }

    #[test]
    fn ellipse_box() {
        let e = Shape::ellipse([0., 0.], 2., 1., 0.);
        assert_eq!(
            relation(&e, &bx([2. + 1e-6, -1.], [3., 1.])),
            Relation::Disjoint
        );
        assert_eq!(
            relation(&e, &bx([2. - 1e-6, -1.], [3., 1.])),
            Relation::Overlap
        );
        assert_eq!(relation(&e, &bx([2., -1.], [3., 1.])), Relation::Touching);
        // rotated ellipse vs a box near its bounding corner
        let r = Shape::ellipse([0., 0.], 2., 0.1, std::f64::consts::FRAC_PI_4);
        assert_eq!(
            relation(&r, &bx([1.0, -1.5], [1.5, -1.0])),
            Relation::Disjoint
        );
        assert_eq!(relation(&r, &bx([1.0, 1.0], [1.5, 1.5])), Relation::Overlap);
    }

    #[test]
    fn containment() {
        let big = ball(0., 0., 5.);
        assert_eq!(inside(&ball(1., 1., 1.), &big), Inside::Yes);
        assert_eq!(inside(&ball(4., 0., 1.), &big), Inside::Yes); // internally tangent
        assert_eq!(inside(&ball(4. + 1e-6, 0., 1.), &big), Inside::No);
        assert_eq!(inside(&bx([-1., -1.], [1., 1.]), &big), Inside::Yes);
        assert_eq!(inside(&bx([-4., -4.], [4., 4.]), &big), Inside::No);
        let b = bx([0., 0.], [10., 10.]);
        assert_eq!(inside(&ball(5., 5., 5.), &b), Inside::Yes);
        assert_eq!(inside(&ball(5., 5., 5. + 1e-6), &b), Inside::No);
        assert_eq!(inside(&bx([1., 1.], [2., 2.]), &b), Inside::Yes);
        let e = Shape::ellipse([0., 0.], 4., 2., 0.);
        assert_eq!(inside(&ball(0., 0., 2.), &e), Inside::Yes);
        assert_eq!(inside(&ball(0., 0., 2. + 1e-6), &e), Inside::No);
        assert_eq!(inside(&ball(2., 0., 1.), &e), Inside::Yes);
        // (3, 0) radius 1 touches the ellipse from inside at (4, 0)
        assert_eq!(inside(&ball(3., 0., 1.), &e), Inside::Yes);
        assert_eq!(inside(&ball(3.1, 0., 1.), &e), Inside::No);
        assert_eq!(
            inside(&Shape::ellipse([0., 0.], 2., 1., 0.3), &big),
            Inside::Yes
        );
        assert_eq!(
            inside(&Shape::ellipse([0., 0.], 4.1, 1., 0.3), &e),
            Inside::No
        );
        assert_eq!(inside(&big, &ball(0., 0., 1.)), Inside::No);
    }

    #[test]
    fn validation() {
        assert!(ball(0., 0., 0.).validate().is_err());
        assert!(bx([1., 0.], [0., 1.]).validate().is_err());
        assert!(Shape::ellipse([0., 0.], 0., 1., 0.).validate().is_err());
        assert!(Shape::ellipse([0., 0.], 1., 1., 0.).validate().is_ok());
    }

    #[test]
    fn polygon_kinds() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(polygon_kind(&sq), PolygonKind::Ccw);
        let mut cw = sq;
        cw.reverse();
        assert_eq!(polygon_kind(&cw), PolygonKind::Cw);
        // a collinear middle vertex is still convex
        let tri = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]];
        assert_eq!(polygon_kind(&tri), PolygonKind::Ccw);
        let dart = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [1.0, 2.0]];
        assert_eq!(polygon_kind(&dart), PolygonKind::NonConvex { at: Some(2) });
        let star: Vec<[f64; 2]> = (0..5)
            .map(|k| {
                let a = std::f64::consts::PI * 0.8 * k as f64;
                [a.cos(), a.sin()]
            })
            .collect();
        assert_eq!(polygon_kind(&star), PolygonKind::NonConvex { at: None });
        assert!(matches!(
            polygon_kind(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]),
            PolygonKind::Degenerate(m) if m.contains("area is zero")
        ));
        assert_eq!(
            polygon_kind(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]),
            PolygonKind::Degenerate("vertex 3 repeats vertex 1 (0, 0)".into())
        );
        assert!(matches!(
            polygon_kind(&[[0.0, 0.0], [1.0, 0.0]]),
            PolygonKind::Degenerate(_)
        ));
    }

    #[test]
    fn hull_of_a_dart_is_its_triangle() {
        let dart = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.5], [1.0, 2.0]];
        assert_eq!(convex_hull(&dart), vec![[0.0, 0.0], [2.0, 0.0], [1.0, 2.0]]);
    }
}
