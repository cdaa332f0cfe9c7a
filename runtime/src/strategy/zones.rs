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

/// The forbidden members of a problem over the plane position, built once
/// per solve: those a phase may leave out (static plane zones, with their
/// boxes) and those every phase holds (moving, windowed, implicit, not on
/// the position).
pub(crate) struct Zones {
    sel: Vec<Zone>,
    always: Vec<(usize, usize)>,
    /// Bounding box of every selectable zone (the scene, with the paths).
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Zones {
    /// `None` when the problem has no member the selection could leave out.
    pub(crate) fn of(problem: &Problem, pos: [usize; 2]) -> Option<Zones> {
        let (mut sel, mut always) = (Vec::new(), Vec::new());
        for (f, fam) in problem.sets.iter().enumerate() {
            if fam.role != SetRole::Forbidden {
                continue;
            }
            let fixed = super::rows::static_shift(problem, &pos, f).is_some();
            for (m, mem) in fam.members.iter().enumerate() {
                let cells = super::guess::plane_cells(mem);
                if !fixed || mem.window.is_some() || cells.is_empty() {
                    always.push((f, m));
                    continue;
                }
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for g in &cells {
                    let (a, b) = super::order::bbox(g);
                    grow(&mut lo, &mut hi, a);
                    grow(&mut lo, &mut hi, b);
                }
                sel.push(Zone {
                    member: (f, m),
                    lo,
                    hi,
                });
            }
        }
        if sel.is_empty() {
            return None;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for z in &sel {
            grow(&mut lo, &mut hi, z.lo);
            grow(&mut lo, &mut hi, z.hi);
        }
        Some(Zones {
            sel,
            always,
            lo,
            hi,
        })
    }

    /// Per phase, the forbidden members held: those within [`reach`] of the
    /// phase's sampled positions `paths[k]`, the members every phase holds,
    /// and every member of `sticky`.
    pub(crate) fn held(
        &self,
        paths: &[Vec<[f64; 2]>],
        sticky: &BTreeSet<(usize, usize)>,
    ) -> Vec<BTreeSet<(usize, usize)>> {
        let (mut lo, mut hi) = (self.lo, self.hi);
        for &p in paths.iter().flatten() {
            grow(&mut lo, &mut hi, p);
        }
        let diagonal = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
        paths
            .iter()
            .map(|path| {
                let r = reach(diagonal, super::tour::polyline_length(path));
                let mut held: BTreeSet<(usize, usize)> = self.always.iter().copied().collect();
                held.extend(sticky.iter().copied());
                for z in &self.sel {
                    // A non-finite scene (a NaN position) holds everything.
                    if !r.is_finite() || path.iter().any(|&p| box_distance(p, z.lo, z.hi) <= r) {
                        held.insert(z.member);
                    }
                }
                held
            })
            .collect()
    }
}

/// Widens the box `[lo, hi]` to contain `p`.
fn grow(lo: &mut [f64; 2], hi: &mut [f64; 2], p: [f64; 2]) {
    for d in 0..2 {
        lo[d] = lo[d].min(p[d]);
        hi[d] = hi[d].max(p[d]);
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tgraph::Geometry;

    /// Whether `g`'s bounding box lies within `r` of `p`.
    fn near(g: &Geometry, p: [f64; 2], r: f64) -> bool {
        let (lo, hi) = super::super::order::bbox(g);
        box_distance(p, lo, hi) <= r
    }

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
