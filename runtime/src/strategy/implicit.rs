//! A stand-in shape for a city given only by its set function (an
//! implicit set `{ g(l) <= 0 }`), for the order search and the guess: the
//! family's `phi` stays what the dwell rows and the verification use
//! (docs/SOLVING.md, "Implicit sets").
//!
//! From a start point, `phi` is minimised over the position by gradient
//! descent with backtracking; from the interior point found, rays in a
//! fixed fan of directions are bisected to the boundary. In the plane the
//! stand-in is the convex hull of the boundary points (inscribed in a
//! convex set); on a line the interval between them; otherwise the
//! axis-aligned ellipsoid through the axis points.

use crate::shape::Shape;
use crate::tgraph::Problem;

/// The set function of member `m` of family `f` at the label point `p`
/// (the position columns `pos` set to `p`, every other variable at `base`).
pub(super) fn phi_at(
    problem: &Problem,
    f: usize,
    m: usize,
    pos: &[usize],
    base: &[f64],
    p: &[f64],
) -> Option<f64> {
    let fam = &problem.sets[f];
    let mut v = base.to_vec();
    for (&c, &x) in pos.iter().zip(p) {
        v[c] = x;
    }
    let mut out = [0.0];
    fam.phi.eval(&v, &fam.members[m].params, &mut out).ok()?;
    out[0].is_finite().then_some(out[0])
}

/// The stand-in shape of an implicit city member, searched from `from`.
pub fn stand_in(
    problem: &Problem,
    f: usize,
    m: usize,
    pos: &[usize],
    from: &[f64],
) -> Option<Shape> {
    let d = pos.len();
    if d == 0 || from.len() != d || problem.sets[f].phi.nout() != 1 {
        return None;
    }
    let mut base = super::guess::probe_point(problem);
    // At the start of the horizon (a moving set's position then).
    let nv = base.len();
    base[nv - 1] = problem.t0.0;
    let phi = |p: &[f64]| phi_at(problem, f, m, pos, &base, p);
    let (p, fp) = descend(&phi, from, -0.5, 500)?;
    if fp >= 0.0 {
        return None;
    }
    // Rays from p to the boundary.
    let dirs: Vec<Vec<f64>> = match d {
        1 => vec![vec![1.0], vec![-1.0]],
        2 => (0..32)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 32.0;
                vec![a.cos(), a.sin()]
            })
            .collect(),
        _ => (0..d)
            .flat_map(|k| {
                [1.0, -1.0].map(|s| {
                    (0..d)
                        .map(|j| if j == k { s } else { 0.0 })
                        .collect::<Vec<f64>>()
                })
            })
            .collect(),
    };
    let scale = 1.0 + p.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let mut hits = Vec::with_capacity(dirs.len());
    for dir in &dirs {
        let at = |s: f64| -> Vec<f64> { p.iter().zip(dir).map(|(x, u)| x + s * u).collect() };
        let inside = |s: f64| phi(&at(s)).is_some_and(|v| v <= 0.0);
        let (mut lo, mut hi) = (0.0, 1e-3 * scale);
        let mut n = 0;
        while inside(hi) && n < 60 {
            lo = hi;
            hi *= 2.0;
            n += 1;
        }
        if n == 60 {
            return None; // unbounded along this ray
        }
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if inside(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hits.push(lo);
    }
    match d {
        1 => Some(Shape::Box {
            lo: vec![p[0] - hits[1]],
            hi: vec![p[0] + hits[0]],
        }),
        2 => {
            let pts: Vec<[f64; 2]> = dirs
                .iter()
                .zip(&hits)
                .map(|(u, s)| [p[0] + s * u[0], p[1] + s * u[1]])
                .collect();
            let hull = hull(pts);
            (hull.len() >= 3).then_some(Shape::Polygon { vertices: hull })
        }
        _ => {
            // Through the axis points: centre midway, semi-axes half the
            // chord along each axis.
            let mut center = p.clone();
            let mut axes = vec![0.0; d];
            for k in 0..d {
                let (a, b) = (hits[2 * k], hits[2 * k + 1]);
                center[k] = p[k] + 0.5 * (a - b);
                axes[k] = 0.5 * (a + b);
            }
            axes.iter().all(|a| *a > 0.0).then_some(Shape::Ellipse {
                center,
                axes,
                angle: 0.0,
            })
        }
    }
}

/// Minimises `phi` from `from` by gradient descent (central differences)
/// with backtracking, until `phi < stop`, no step decreases it, or after
/// `iters` steps; the point reached and its value.
pub(super) fn descend(
    phi: &dyn Fn(&[f64]) -> Option<f64>,
    from: &[f64],
    stop: f64,
    iters: usize,
) -> Option<(Vec<f64>, f64)> {
    let d = from.len();
    let mut p = from.to_vec();
    let mut fp = phi(&p)?;
    let mut step = 1.0;
    for _ in 0..iters {
        if fp < stop {
            break;
        }
        let h = 1e-6 * (1.0 + p.iter().fold(0.0f64, |a, x| a.max(x.abs())));
        let mut g = vec![0.0; d];
        for k in 0..d {
            let (mut a, mut b) = (p.clone(), p.clone());
            a[k] += h;
            b[k] -= h;
            g[k] = (phi(&a)? - phi(&b)?) / (2.0 * h);
        }
        let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if gn <= 1e-14 {
            break;
        }
        let mut moved = false;
        for _ in 0..60 {
            let q: Vec<f64> = p.iter().zip(&g).map(|(x, gk)| x - step * gk / gn).collect();
            if let Some(fq) = phi(&q) {
                if fq < fp {
                    p = q;
                    fp = fq;
                    step *= 2.0;
                    moved = true;
                    break;
                }
            }
            step *= 0.5;
            if step < 1e-12 {
                break;
            }
        }
        if !moved {
            break;
        }
    }
    Some((p, fp))
}

/// Convex hull, counter-clockwise (monotone chain).
fn hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut h: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = h.len();
        let it: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &q in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

#[cfg(test)]
mod tests {
    use super::hull;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let h = hull(vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [0.5, 0.5],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.2, 0.7],
        ]);
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }
}
