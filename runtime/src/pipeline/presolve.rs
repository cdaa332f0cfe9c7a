//! Infeasibility that the data proves before any solve, named by the data:
//! contradictory bounds, a dwell longer than its city's time window or
//! than the horizon, a start or end point inside a forbidden set, dwell
//! times of pairwise-disjoint cities that add up to more than the horizon.
//!
//! Every test is exact (a proof of infeasibility), never a heuristic: a
//! problem it passes may still be infeasible, one it rejects is.

use crate::tgraph::{FunctionalKind, Geometry, Hints, Problem, SetRole};

/// The first provable infeasibility of `p`, as a sentence naming the data.
pub fn presolve(p: &Problem, hints: &Hints) -> Option<String> {
    bounds(p)
        .or_else(|| dwell_windows(p, hints))
        .or_else(|| endpoints_in_forbidden(p, hints))
        .or_else(|| disjoint_dwells(p, hints))
}

/// A variable or time range with `lo > hi`.
fn bounds(p: &Problem) -> Option<String> {
    let vars = p
        .states
        .iter()
        .map(|v| ("state", v))
        .chain(p.controls.iter().map(|v| ("control", v)))
        .chain(p.statics.iter().map(|v| ("static parameter", v)));
    for (what, v) in vars {
        if v.lo > v.hi {
            return Some(format!(
                "the bounds of {what} {} are contradictory: lower {} > upper {}",
                v.name, v.lo, v.hi
            ));
        }
    }
    for (name, (lo, hi)) in [("initial time", p.t0), ("final time", p.tf)] {
        if lo > hi {
            return Some(format!("the range of the {name} is empty: [{lo}, {hi}]"));
        }
    }
    if p.tf.1 < p.t0.0 {
        return Some(format!(
            "the final time's upper bound {} is before the initial time's lower bound {}",
            p.tf.1, p.t0.0
        ));
    }
    None
}

/// The horizon's largest length.
fn horizon(p: &Problem) -> f64 {
    p.tf.1 - p.t0.0
}

/// A dwell `T ≥ τ` longer than its member's time window or the horizon.
fn dwell_windows(p: &Problem, hints: &Hints) -> Option<String> {
    for (f, lb) in p.functionals.iter().zip(&hints.lower_bounds) {
        let (Some(lb), FunctionalKind::TimeOnTask) = (lb, &f.kind) else {
            continue;
        };
        let m = &p.sets[f.family].members[f.member];
        if let Some((a, b)) = m.window {
            if *lb > b - a {
                return Some(format!(
                    "{} must be at least {lb} but the time window of {} is [{a}, {b}], only {} long",
                    f.name,
                    p.member_name(f.family, f.member),
                    b - a
                ));
            }
            // The part of the window inside the horizon [t0, tf ≤ hi].
            let (from, to) = (a.max(p.t0.0), b.min(p.tf.1));
            if *lb > to - from {
                return Some(format!(
                    "{} must be at least {lb} but the time window of {} is [{a}, {b}] and the horizon is [{}, {}]: {} of the window lies inside it",
                    f.name,
                    p.member_name(f.family, f.member),
                    p.t0.0,
                    p.tf.1,
                    (to - from).max(0.0)
                ));
            }
        }
        let h = horizon(p);
        if *lb > h {
            return Some(format!(
                "{} must be at least {lb} but the time horizon is only {h}",
                f.name
            ));
        }
    }
    None
}

/// Whether `q` lies strictly inside `g` (the boundary is allowed: the set
/// function is `≤ 0` inside, and a forbidden set is entered when `< 0`).
pub fn strictly_inside(g: &Geometry, q: [f64; 2]) -> bool {
    crate::strategy::order::phi(g, q) < -1e-9
}

/// The start (at `t0`) or end (at every final time) point strictly inside
/// a forbidden member active then.
fn endpoints_in_forbidden(p: &Problem, hints: &Hints) -> Option<String> {
    let points = [
        ("start", hints.start, (p.t0.0, p.t0.1)),
        ("end", hints.end, (p.tf.0, p.tf.1)),
    ];
    for (what, q, (ta, tb)) in points {
        let Some(q) = q else { continue };
        for (fi, fam) in p.sets.iter().enumerate() {
            if fam.role != SetRole::Forbidden || fam.coords.len() > 2 {
                continue;
            }
            // Shapes are of t = 0: a moving set is judged at the start only.
            let moving = crate::tgraph::reads_time(&*fam.phi);
            if moving && what == "end" {
                continue;
            }
            for (mi, m) in fam.members.iter().enumerate() {
                // Active at every possible time of the point.
                let active = m.window.is_none_or(|(a, b)| a <= ta && tb <= b);
                if !active {
                    continue;
                }
                let inside = match (&m.geometry, &m.shape) {
                    (Some(g), _) => strictly_inside(g, q),
                    (None, Some(s)) if s.dim() == Some(2) => s.phi(&q) < -1e-9,
                    _ => false,
                };
                if inside {
                    return Some(format!(
                        "the {what} point ({}, {}) lies inside the forbidden set {}",
                        q[0],
                        q[1],
                        p.member_name(fi, mi)
                    ));
                }
            }
        }
    }
    None
}

/// Axis-aligned bounding box `[x0, y0, x1, y1]` of a geometry, when finite.
fn bbox(g: &Geometry) -> Option<[f64; 4]> {
    let (lo, hi) = crate::strategy::order::bbox(g);
    let b = [lo[0], lo[1], hi[0], hi[1]];
    b.iter().all(|x| x.is_finite()).then_some(b)
}

fn overlap(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

/// Dwell lower bounds of cities whose bounding boxes are pairwise disjoint
/// (so are the cities, and so are the times spent in them) that add up to
/// more than the horizon. Greedy, largest dwell first, with a uniform grid
/// of the chosen boxes: O(n log n) for cities of similar size.
fn disjoint_dwells(p: &Problem, hints: &Hints) -> Option<String> {
    let h = horizon(p);
    // (dwell, family, member, box), one per member: its largest dwell.
    let mut cand: std::collections::HashMap<(usize, usize), (f64, [f64; 4])> =
        std::collections::HashMap::new();
    for (f, lb) in p.functionals.iter().zip(&hints.lower_bounds) {
        let (Some(lb), FunctionalKind::TimeOnTask) = (lb, &f.kind) else {
            continue;
        };
        let fam = &p.sets[f.family];
        if fam.role != SetRole::City || fam.coords.len() > 2 || *lb <= 0.0 {
            continue;
        }
        let Some(b) = fam.members[f.member].geometry.as_ref().and_then(bbox) else {
            continue;
        };
        let e = cand.entry((f.family, f.member)).or_insert((*lb, b));
        e.0 = e.0.max(*lb);
    }
    let total: f64 = cand.values().map(|c| c.0).sum();
    if total <= h {
        return None;
    }
    let mut c: Vec<((usize, usize), f64, [f64; 4])> =
        cand.into_iter().map(|(k, (d, b))| (k, d, b)).collect();
    c.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    // Grid cell: the median box extent.
    let mut ext: Vec<f64> = c
        .iter()
        .map(|x| (x.2[2] - x.2[0]).max(x.2[3] - x.2[1]))
        .collect();
    ext.sort_by(f64::total_cmp);
    let cell = ext[ext.len() / 2].max(1e-9);
    let key = |x: f64| (x / cell).floor() as i64;
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> =
        std::collections::HashMap::new();
    let mut big: Vec<usize> = Vec::new();
    let mut chosen: Vec<usize> = Vec::new();
    let mut sum = 0.0;
    for (k, (_, d, b)) in c.iter().enumerate() {
        let (x0, y0, x1, y1) = (key(b[0]), key(b[1]), key(b[2]), key(b[3]));
        let cells = (x1 - x0 + 1).saturating_mul(y1 - y0 + 1);
        let clash = big.iter().any(|&j| overlap(&c[j].2, b))
            || if cells > 64 {
                chosen.iter().any(|&j| overlap(&c[j].2, b))
            } else {
                (x0..=x1).any(|i| {
                    (y0..=y1).any(|j| {
                        grid.get(&(i, j))
                            .is_some_and(|v| v.iter().any(|&q| overlap(&c[q].2, b)))
                    })
                })
            };
        if clash {
            continue;
        }
        chosen.push(k);
        sum += d;
        if cells > 64 {
            big.push(k);
        } else {
            for i in x0..=x1 {
                for j in y0..=y1 {
                    grid.entry((i, j)).or_default().push(k);
                }
            }
        }
        if sum > h * (1.0 + 1e-12) + 1e-12 {
            let names: Vec<String> = chosen
                .iter()
                .take(6)
                .map(|&q| p.member_name(c[q].0 .0, c[q].0 .1))
                .collect();
            let more = if chosen.len() > 6 {
                format!(", … ({} in all)", chosen.len())
            } else {
                String::new()
            };
            return Some(format!(
                "the dwell times of {} pairwise-disjoint cities ({}{more}) add up to {sum}, more than the time horizon's largest length {h}",
                chosen.len(),
                names.join(", ")
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_tests_are_strict_and_orientation_free() {
        let e = Geometry::Ellipse {
            center: [1.0, 1.0],
            axes: [2.0, 1.0],
            angle: std::f64::consts::FRAC_PI_2,
        };
        assert!(strictly_inside(&e, [1.0, 2.5]));
        assert!(!strictly_inside(&e, [2.5, 1.0]));
        assert!(!strictly_inside(&e, [1.0, 3.0]), "the boundary is outside");
        let sq = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let mut cw = sq.clone();
        cw.reverse();
        for v in [sq, cw] {
            let g = Geometry::Polygon { vertices: v };
            assert!(strictly_inside(&g, [0.5, 0.5]));
            assert!(!strictly_inside(&g, [1.0, 0.5]));
            assert!(!strictly_inside(&g, [1.5, 0.5]));
        }
        let b = Geometry::Box {
            lo: [0.0, 0.0],
            hi: [2.0, 1.0],
        };
        assert!(strictly_inside(&b, [1.9, 0.1]));
        assert!(!strictly_inside(&b, [2.0, 0.5]));
    }
}
