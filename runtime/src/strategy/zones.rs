//! Which forbidden members each phase of the sequenced strategy holds.
//!
//! A phase of a tour among many forbidden zones passes near a few of them;
//! the others are farther away than the vehicle can stray within the
//! phase. Holding every member at every node made the NLP of an
//! 11-city tour among 26 zones 90 % forbidden-zone rows. A phase holds
//! the members within [`reach`] of where its guess (and, on a re-solve,
//! the previous solution) goes; a member the verifier finds entered is
//! held in every phase from then on. The exact verifier judges every
//! member, so the selection can cost a re-solve, never a wrong answer.

use std::collections::BTreeSet;

use crate::tgraph::{Problem, SetRole};

/// One forbidden member the selection can leave out: static in time, with
/// its plane cells' bounding box.
struct Zone {
    member: (usize, usize),
    lo: [f64; 2],
    hi: [f64; 2],
}

/// The forbidden members of `problem` over the plane position `pos`:
/// `(selectable, always)`, where `always` are the members without a
/// static plane geometry (moving, windowed, implicit, not on the position):
/// every phase holds those.
fn zones(problem: &Problem, pos: [usize; 2]) -> (Vec<Zone>, Vec<(usize, usize)>) {
    let (mut sel, mut always) = (Vec::new(), Vec::new());
    for (f, fam) in problem.sets.iter().enumerate() {
        if fam.role != SetRole::Forbidden {
            continue;
        }
        let fixed = super::rows::static_columns(problem, &pos, f).is_some();
        for (m, mem) in fam.members.iter().enumerate() {
            let cells = super::guess::plane_cells(mem);
            if !fixed || mem.window.is_some() || cells.is_empty() {
                always.push((f, m));
                continue;
            }
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for g in &cells {
                let (a, b) = super::order::bbox(g);
                for d in 0..2 {
                    lo[d] = lo[d].min(a[d]);
                    hi[d] = hi[d].max(b[d]);
                }
            }
            sel.push(Zone {
                member: (f, m),
                lo,
                hi,
            });
        }
    }
    (sel, always)
}

/// Distance from `p` to the box `[lo, hi]` (0 inside).
fn box_distance(p: [f64; 2], lo: [f64; 2], hi: [f64; 2]) -> f64 {
    let dx = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0);
    let dy = (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0);
    dx.hypot(dy)
}

/// How far from a phase's sampled path a member is still held: a twentieth
/// of the scene's diagonal, or a third of the phase's own path length when
/// that is more (a long leg's optimum may bow far from its guess).
pub(crate) fn reach(scene_diagonal: f64, path_length: f64) -> f64 {
    (0.05 * scene_diagonal).max(path_length / 3.0)
}

fn polyline_length(p: &[[f64; 2]]) -> f64 {
    p.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// Per phase, the forbidden members held: those within [`reach`] of the
/// phase's sampled positions `paths[k]`, the members without a static
/// plane geometry, and every member of `sticky`. `None` when the problem
/// has no member the selection could leave out.
pub(crate) fn select(
    problem: &Problem,
    pos: [usize; 2],
    paths: &[Vec<[f64; 2]>],
    sticky: &BTreeSet<(usize, usize)>,
) -> Option<Vec<BTreeSet<(usize, usize)>>> {
    let (sel, always) = zones(problem, pos);
    if sel.is_empty() {
        return None;
    }
    // The scene: every sampled position and every zone.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in paths.iter().flatten() {
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    for z in &sel {
        for d in 0..2 {
            lo[d] = lo[d].min(z.lo[d]);
            hi[d] = hi[d].max(z.hi[d]);
        }
    }
    let diagonal = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    if !diagonal.is_finite() {
        return None;
    }
    Some(
        paths
            .iter()
            .map(|path| {
                let r = reach(diagonal, polyline_length(path));
                let mut held: BTreeSet<(usize, usize)> = always.iter().copied().collect();
                held.extend(sticky.iter().copied());
                for z in &sel {
                    if path.iter().any(|&p| box_distance(p, z.lo, z.hi) <= r) {
                        held.insert(z.member);
                    }
                }
                held
            })
            .collect(),
    )
}

/// Whether `g`'s bounding box lies within `r` of `p` (for tests).
#[cfg(test)]
fn near(g: &crate::tgraph::Geometry, p: [f64; 2], r: f64) -> bool {
    let (lo, hi) = super::order::bbox(g);
    box_distance(p, lo, hi) <= r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tgraph::Geometry;

    #[test]
    fn box_distance_is_zero_inside_and_euclidean_outside() {
        assert_eq!(box_distance([0.5, 0.5], [0.0, 0.0], [1.0, 1.0]), 0.0);
        assert!((box_distance([4.0, 5.0], [0.0, 0.0], [1.0, 1.0]) - 5.0).abs() < 1e-12);
        assert!((box_distance([0.5, -2.0], [0.0, 0.0], [1.0, 1.0]) - 2.0).abs() < 1e-12);
        let e = Geometry::Ellipse {
            center: [10.0, 0.0],
            axes: [1.0, 0.5],
            angle: 0.3,
        };
        assert!(near(&e, [8.5, 0.0], 0.6));
        assert!(!near(&e, [8.5, 0.0], 0.4));
    }

    #[test]
    fn reach_grows_with_the_leg() {
        assert_eq!(reach(20.0, 1.0), 1.0);
        assert_eq!(reach(20.0, 6.0), 2.0);
    }
}
