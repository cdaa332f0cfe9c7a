//! Exact shapes of set members in the label space, of any dimension, and
//! their decomposition into convex *cells* (docs/SOLVING.md, "Set
//! algebra").
//!
//! A member's [`Shape`] is what the model wrote: a disk / ball / ellipse /
//! ellipsoid, a box, a polygon, a half-space, or a `union` / `intersect` /
//! `minus` of these, evaluated at `t = 0` from the data. The family's set
//! function `phi` (a kernel of the problem) stays the exact judge; shapes
//! feed the order search, the guesses and the smooth rows the sequenced
//! strategy holds a dwell with:
//!
//! * [`cells`] writes a shape as a union of cells, each an intersection of
//!   convex primitives ([`Cell::inside`]) and of complements of ellipsoids
//!   ([`Cell::outside`], only outside the plane). `A minus B` for a convex
//!   polygon or box `B` becomes one cell per edge of `B` (`A` on the outer
//!   side of that edge); in the plane an ellipse's complement is the union
//!   of the outer half-planes of a circumscribed polygon, so every plane
//!   cell is convex. A visit to the member is a visit to one cell.
//! * [`Cell::polygon`] is a convex polygon inside a plane cell (ellipses
//!   replaced by inscribed polygons), the geometry the tour search sees.

use crate::tgraph::Geometry;

/// The exact shape of one member at `t = 0`.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// `Σ_k (R (p − center))_k² / axes_k² ≤ 1`; `angle` rotates in the
    /// plane only (0 otherwise). A disk / ball has equal axes.
    Ellipse {
        center: Vec<f64>,
        axes: Vec<f64>,
        angle: f64,
    },
    /// `lo ≤ p ≤ hi` componentwise.
    Box {
        lo: Vec<f64>,
        hi: Vec<f64>,
    },
    /// A convex polygon in the plane (either orientation).
    Polygon {
        vertices: Vec<[f64; 2]>,
    },
    /// `normal · p ≤ offset`.
    HalfSpace {
        normal: Vec<f64>,
        offset: f64,
    },
    Union(Box<Shape>, Box<Shape>),
    Intersect(Box<Shape>, Box<Shape>),
    Minus(Box<Shape>, Box<Shape>),
}

/// One convex piece of a shape: the points inside every `inside` primitive
/// and outside every `outside` ellipsoid.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// Convex primitives (never a combination).
    pub inside: Vec<Shape>,
    /// Ellipsoids the cell lies outside of (dimension ≠ 2 only).
    pub outside: Vec<Shape>,
}

/// Most cells a shape may decompose into before the decomposition gives up.
pub const MAX_CELLS: usize = 256;

/// Sides of the polygon that stands for an ellipse in the plane (inscribed
/// for a cell's polygon, circumscribed for the complement).
const ELLIPSE_SIDES: usize = 24;

impl Shape {
    /// The label dimension the shape lives in (`None` if its parts differ).
    pub fn dim(&self) -> Option<usize> {
        match self {
            Shape::Ellipse { center, axes, .. } => {
                (center.len() == axes.len()).then_some(center.len())
            }
            Shape::Box { lo, hi } => (lo.len() == hi.len()).then_some(lo.len()),
            Shape::Polygon { .. } => Some(2),
            Shape::HalfSpace { normal, .. } => Some(normal.len()),
            Shape::Union(a, b) | Shape::Intersect(a, b) | Shape::Minus(a, b) => {
                let (da, db) = (a.dim()?, b.dim()?);
                (da == db).then_some(da)
            }
        }
    }

    /// Whether this is a convex primitive (not a combination).
    pub fn is_primitive(&self) -> bool {
        !matches!(
            self,
            Shape::Union(..) | Shape::Intersect(..) | Shape::Minus(..)
        )
    }

    /// The plane geometry of a primitive in two dimensions (what plots,
    /// tours and the presolve's tests take), or `None`.
    pub fn plane(&self) -> Option<Geometry> {
        match self {
            Shape::Ellipse {
                center,
                axes,
                angle,
            } if center.len() == 2 && axes.len() == 2 => Some(Geometry::Ellipse {
                center: [center[0], center[1]],
                axes: [axes[0], axes[1]],
                angle: *angle,
            }),
            Shape::Box { lo, hi } if lo.len() == 2 && hi.len() == 2 => Some(Geometry::Box {
                lo: [lo[0], lo[1]],
                hi: [hi[0], hi[1]],
            }),
            Shape::Polygon { vertices } => Some(Geometry::Polygon {
                vertices: vertices.clone(),
            }),
            _ => None,
        }
    }

    /// A normalised set function, `<= 0` exactly on the shape (min over a
    /// union, max over an intersection, as the language defines them).
    pub fn phi(&self, p: &[f64]) -> f64 {
        match self {
            Shape::Ellipse {
                center,
                axes,
                angle,
            } => {
                let mut d: Vec<f64> = p.iter().zip(center).map(|(x, c)| x - c).collect();
                if d.len() == 2 && *angle != 0.0 {
                    let (s, c) = angle.sin_cos();
                    d = vec![c * d[0] + s * d[1], -s * d[0] + c * d[1]];
                }
                d.iter()
                    .zip(axes)
                    .map(|(x, a)| (x / a).powi(2))
                    .sum::<f64>()
                    - 1.0
            }
            Shape::Box { lo, hi } => {
                lo.iter()
                    .zip(hi)
                    .zip(p)
                    .map(|((l, h), x)| (x - 0.5 * (l + h)).abs() / (0.5 * (h - l)))
                    .fold(f64::NEG_INFINITY, f64::max)
                    - 1.0
            }
            Shape::Polygon { vertices } => crate::plane::phi(
                &Geometry::Polygon {
                    vertices: vertices.clone(),
                },
                [p[0], p[1]],
            ),
            Shape::HalfSpace { normal, offset } => {
                let n = normal.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-300);
                (normal.iter().zip(p).map(|(a, x)| a * x).sum::<f64>() - offset) / n
            }
            Shape::Union(a, b) => a.phi(p).min(b.phi(p)),
            Shape::Intersect(a, b) => a.phi(p).max(b.phi(p)),
            Shape::Minus(a, b) => a.phi(p).max(-b.phi(p)),
        }
    }

    /// Whether `p` is on the shape (boundary included).
    pub fn contains(&self, p: &[f64]) -> bool {
        self.phi(p) <= 0.0
    }

    /// An axis-aligned box around the shape (`None` when unbounded).
    pub fn bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        match self {
            Shape::Ellipse { center, axes, .. } => {
                let r = axes.iter().fold(0.0f64, |m, a| m.max(a.abs()));
                Some((
                    center.iter().map(|c| c - r).collect(),
                    center.iter().map(|c| c + r).collect(),
                ))
            }
            Shape::Box { lo, hi } => Some((lo.clone(), hi.clone())),
            Shape::Polygon { vertices } => {
                let mut lo = vec![f64::INFINITY; 2];
                let mut hi = vec![f64::NEG_INFINITY; 2];
                for v in vertices {
                    for k in 0..2 {
                        lo[k] = lo[k].min(v[k]);
                        hi[k] = hi[k].max(v[k]);
                    }
                }
                Some((lo, hi))
            }
            Shape::HalfSpace { .. } => None,
            Shape::Union(a, b) => {
                let ((la, ha), (lb, hb)) = (a.bounds()?, b.bounds()?);
                Some((
                    la.iter().zip(&lb).map(|(x, y)| x.min(*y)).collect(),
                    ha.iter().zip(&hb).map(|(x, y)| x.max(*y)).collect(),
                ))
            }
            Shape::Intersect(a, b) => match (a.bounds(), b.bounds()) {
                (Some((la, ha)), Some((lb, hb))) => Some((
                    la.iter().zip(&lb).map(|(x, y)| x.max(*y)).collect(),
                    ha.iter().zip(&hb).map(|(x, y)| x.min(*y)).collect(),
                )),
                (Some(x), None) | (None, Some(x)) => Some(x),
                (None, None) => None,
            },
            Shape::Minus(a, _) => a.bounds(),
        }
    }
}

/// The shape as a union of cells (at most [`MAX_CELLS`]; `None` beyond, or
/// when the parts' dimensions differ). Cells that are evidently empty in
/// the plane (their polygon has no area) are dropped.
pub fn cells(shape: &Shape) -> Option<Vec<Cell>> {
    let dim = shape.dim()?;
    let out = dnf(shape, dim)?;
    if dim == 2 {
        Some(out.into_iter().filter(|c| c.polygon().is_some()).collect())
    } else {
        Some(out)
    }
}

fn dnf(s: &Shape, dim: usize) -> Option<Vec<Cell>> {
    let out = match s {
        Shape::Union(a, b) => {
            let mut v = dnf(a, dim)?;
            v.extend(dnf(b, dim)?);
            v
        }
        Shape::Intersect(a, b) => product(dnf(a, dim)?, dnf(b, dim)?)?,
        Shape::Minus(a, b) => product(dnf(a, dim)?, complement(b, dim)?)?,
        prim => vec![Cell {
            inside: vec![prim.clone()],
            outside: Vec::new(),
        }],
    };
    (out.len() <= MAX_CELLS).then_some(out)
}

/// The complement of a shape as a union of cells.
fn complement(s: &Shape, dim: usize) -> Option<Vec<Cell>> {
    let half = |normal: Vec<f64>, offset: f64| Cell {
        inside: vec![Shape::HalfSpace { normal, offset }],
        outside: Vec::new(),
    };
    let out = match s {
        Shape::Union(a, b) => product(complement(a, dim)?, complement(b, dim)?)?,
        Shape::Intersect(a, b) => {
            let mut v = complement(a, dim)?;
            v.extend(complement(b, dim)?);
            v
        }
        // not (a and not b) = not a, or b
        Shape::Minus(a, b) => {
            let mut v = complement(a, dim)?;
            v.extend(dnf(b, dim)?);
            v
        }
        Shape::HalfSpace { normal, offset } => {
            vec![half(normal.iter().map(|a| -a).collect(), -offset)]
        }
        Shape::Box { lo, hi } => {
            // outside iff beyond one face: x_k <= lo_k or x_k >= hi_k
            let mut v = Vec::with_capacity(2 * lo.len());
            for k in 0..lo.len() {
                let mut e = vec![0.0; lo.len()];
                e[k] = 1.0;
                v.push(half(e.clone(), lo[k]));
                e[k] = -1.0;
                v.push(half(e, -hi[k]));
            }
            v
        }
        Shape::Polygon { vertices } => edges_outward(vertices)
            .into_iter()
            .map(|(n, b)| half(vec![-n[0], -n[1]], -b))
            .collect(),
        Shape::Ellipse { .. } if dim == 2 => {
            let g = s.plane()?;
            edges_outward(&ellipse_polygon(&g, false))
                .into_iter()
                .map(|(n, b)| half(vec![-n[0], -n[1]], -b))
                .collect()
        }
        Shape::Ellipse { .. } => vec![Cell {
            inside: Vec::new(),
            outside: vec![s.clone()],
        }],
    };
    (out.len() <= MAX_CELLS).then_some(out)
}

fn product(a: Vec<Cell>, b: Vec<Cell>) -> Option<Vec<Cell>> {
    if a.len().saturating_mul(b.len()) > MAX_CELLS {
        return None;
    }
    let mut out = Vec::with_capacity(a.len() * b.len());
    for x in &a {
        for y in &b {
            let mut c = x.clone();
            c.inside.extend(y.inside.iter().cloned());
            c.outside.extend(y.outside.iter().cloned());
            out.push(c);
        }
    }
    Some(out)
}

/// Unit outward normals `n` and offsets `b` (`n · p <= b` inside) of a
/// convex polygon's edges, either orientation; degenerate edges skipped.
pub fn edges_outward(vertices: &[[f64; 2]]) -> Vec<([f64; 2], f64)> {
    let k = vertices.len();
    let sign = crate::plane::orientation(vertices);
    let mut out = Vec::with_capacity(k);
    for i in 0..k {
        let (a, b) = (vertices[i], vertices[(i + 1) % k]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = ex.hypot(ey);
        if len <= 1e-12 {
            continue;
        }
        let n = [sign * ey / len, -sign * ex / len];
        out.push((n, n[0] * a[0] + n[1] * a[1]));
    }
    out
}

/// A polygon for a plane ellipse: inscribed (vertices on the boundary) or
/// circumscribed (edges tangent to it), counter-clockwise.
fn ellipse_polygon(g: &Geometry, inscribed: bool) -> Vec<[f64; 2]> {
    let Geometry::Ellipse {
        center,
        axes,
        angle,
    } = g
    else {
        return Vec::new();
    };
    let n = ELLIPSE_SIDES;
    let grow = if inscribed {
        1.0
    } else {
        1.0 / (std::f64::consts::PI / n as f64).cos()
    };
    let (s, c) = angle.sin_cos();
    (0..n)
        .map(|k| {
            let th =
                std::f64::consts::TAU * (k as f64 + if inscribed { 0.0 } else { 0.5 }) / n as f64;
            let (x, y) = (grow * axes[0] * th.cos(), grow * axes[1] * th.sin());
            [center[0] + c * x - s * y, center[1] + s * x + c * y]
        })
        .collect()
}

/// Clips a convex counter-clockwise polygon to `n · p <= b`.
fn clip(poly: &[[f64; 2]], n: [f64; 2], b: f64) -> Vec<[f64; 2]> {
    let k = poly.len();
    let side = |p: [f64; 2]| n[0] * p[0] + n[1] * p[1] - b;
    let mut out = Vec::with_capacity(k + 1);
    for i in 0..k {
        let (p, q) = (poly[i], poly[(i + 1) % k]);
        let (sp, sq) = (side(p), side(q));
        if sp <= 0.0 {
            out.push(p);
        }
        if (sp < 0.0 && sq > 0.0) || (sp > 0.0 && sq < 0.0) {
            let t = sp / (sp - sq);
            out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
        }
    }
    out
}

/// Signed area of a plane polygon (positive counter-clockwise).
pub fn area(poly: &[[f64; 2]]) -> f64 {
    let k = poly.len();
    0.5 * (0..k)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % k]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

impl Cell {
    /// A convex counter-clockwise polygon inside this plane cell (ellipses
    /// by inscribed polygons), or `None` when it has no area (or the cell
    /// is not in the plane, or unbounded).
    pub fn polygon(&self) -> Option<Vec<[f64; 2]>> {
        if !self.outside.is_empty() {
            return None;
        }
        // Start from a bounded primitive, then clip by every other.
        let start = self
            .inside
            .iter()
            .position(|s| !matches!(s, Shape::HalfSpace { .. }))?;
        let ccw = |v: Vec<[f64; 2]>| {
            if area(&v) < 0.0 {
                v.into_iter().rev().collect()
            } else {
                v
            }
        };
        let outline = |s: &Shape| -> Option<Vec<[f64; 2]>> {
            Some(match s.plane()? {
                g @ Geometry::Ellipse { .. } => ellipse_polygon(&g, true),
                Geometry::Box { lo, hi } => vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]],
                Geometry::Polygon { vertices } => ccw(vertices),
            })
        };
        let mut poly = outline(&self.inside[start])?;
        for (k, s) in self.inside.iter().enumerate() {
            if k == start {
                continue;
            }
            let edges = match s {
                Shape::HalfSpace { normal, offset } if normal.len() == 2 => {
                    let len = normal[0].hypot(normal[1]);
                    if len <= 1e-300 {
                        return None;
                    }
                    vec![([normal[0] / len, normal[1] / len], offset / len)]
                }
                other => edges_outward(&outline(other)?),
            };
            for (n, b) in edges {
                poly = clip(&poly, n, b);
                if poly.len() < 3 {
                    return None;
                }
            }
        }
        let scale = poly
            .iter()
            .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()))
            .max(1.0);
        (area(&poly) > 1e-10 * scale * scale).then_some(poly)
    }

    /// Whether `p` is in the cell (boundary included).
    pub fn contains(&self, p: &[f64]) -> bool {
        self.inside.iter().all(|s| s.phi(p) <= 0.0) && self.outside.iter().all(|s| s.phi(p) >= 0.0)
    }

    /// Whether the cell is one primitive (its set function is then the
    /// primitive's own).
    pub fn is_primitive(&self) -> bool {
        self.inside.len() == 1 && self.outside.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disk(c: [f64; 2], r: f64) -> Shape {
        Shape::Ellipse {
            center: c.to_vec(),
            axes: vec![r, r],
            angle: 0.0,
        }
    }
    fn bx(lo: [f64; 2], hi: [f64; 2]) -> Shape {
        Shape::Box {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
        }
    }

    /// Every point of a grid is in the shape iff it is in one of the cells
    /// (away from the boundaries, where the polygons stand in for ellipses).
    fn agrees(s: &Shape, lo: [f64; 2], hi: [f64; 2]) {
        let cs = cells(s).expect("cells");
        let polys: Vec<Vec<[f64; 2]>> = cs.iter().map(|c| c.polygon().expect("polygon")).collect();
        for i in 0..=60 {
            for j in 0..=60 {
                let p = [
                    lo[0] + (hi[0] - lo[0]) * i as f64 / 60.0,
                    lo[1] + (hi[1] - lo[1]) * j as f64 / 60.0,
                ];
                let phi = s.phi(&p);
                let in_cell = cs.iter().any(|c| c.contains(&p));
                let in_poly = polys.iter().any(|v| {
                    crate::plane::phi(
                        &Geometry::Polygon {
                            vertices: v.clone(),
                        },
                        p,
                    ) <= 0.0
                });
                if phi < -0.05 {
                    assert!(
                        in_cell && in_poly,
                        "{p:?} inside (phi {phi}) but in no cell"
                    );
                }
                if phi > 0.05 {
                    assert!(
                        !in_poly,
                        "{p:?} outside (phi {phi}) but in a cell's polygon"
                    );
                }
                if in_poly {
                    assert!(
                        phi <= 1e-9,
                        "{p:?}: a cell's polygon leaves the shape (phi {phi})"
                    );
                }
            }
        }
    }

    #[test]
    fn union_intersect_minus_cells_cover_the_shape() {
        let a = disk([0.0, 0.0], 2.0);
        let b = bx([1.0, -0.5], [4.0, 0.5]);
        agrees(
            &Shape::Union(Box::new(a.clone()), Box::new(b.clone())),
            [-3.0, -3.0],
            [5.0, 3.0],
        );
        agrees(
            &Shape::Intersect(Box::new(a.clone()), Box::new(b.clone())),
            [-3.0, -3.0],
            [5.0, 3.0],
        );
        agrees(
            &Shape::Minus(Box::new(a.clone()), Box::new(b.clone())),
            [-3.0, -3.0],
            [5.0, 3.0],
        );
        // an annulus: a disk minus a disk
        let ring = Shape::Minus(Box::new(a.clone()), Box::new(disk([0.0, 0.0], 1.0)));
        agrees(&ring, [-3.0, -3.0], [3.0, 3.0]);
        assert_eq!(cells(&ring).unwrap().len(), ELLIPSE_SIDES);
        // A minus C with C a union: outside both of C's parts
        let c = Shape::Union(
            Box::new(disk([-1.5, 0.0], 0.4)),
            Box::new(bx([-0.5, 1.0], [0.5, 3.0])),
        );
        agrees(
            &Shape::Minus(Box::new(a.clone()), Box::new(c.clone())),
            [-3.0, -3.0],
            [3.0, 3.0],
        );
        // (A minus B) minus C multiplies 24 × 96 cells: beyond the cap
        assert!(cells(&Shape::Minus(Box::new(ring), Box::new(c))).is_none());
    }

    #[test]
    fn disjoint_intersection_has_no_cells_and_sizes_are_capped() {
        let a = disk([0.0, 0.0], 1.0);
        let b = disk([5.0, 0.0], 1.0);
        assert!(
            cells(&Shape::Intersect(Box::new(a.clone()), Box::new(b.clone())))
                .unwrap()
                .is_empty()
        );
        // minus of many ellipses multiplies cells: 24^2 > MAX_CELLS
        let s = Shape::Minus(
            Box::new(Shape::Minus(Box::new(disk([0.0, 0.0], 9.0)), Box::new(a))),
            Box::new(b),
        );
        assert!(cells(&s).is_none());
    }

    #[test]
    fn three_dimensional_cells_keep_ellipsoid_complements_exact() {
        let ball = |c: [f64; 3], r: f64| Shape::Ellipse {
            center: c.to_vec(),
            axes: vec![r; 3],
            angle: 0.0,
        };
        let s = Shape::Minus(Box::new(ball([0.0; 3], 2.0)), Box::new(ball([0.0; 3], 1.0)));
        let cs = cells(&s).unwrap();
        assert_eq!(cs.len(), 1);
        assert!(cs[0].contains(&[1.5, 0.0, 0.0]));
        assert!(!cs[0].contains(&[0.5, 0.0, 0.0]));
        assert!(!cs[0].contains(&[2.5, 0.0, 0.0]));
        let u = Shape::Union(
            Box::new(ball([0.0; 3], 1.0)),
            Box::new(Shape::Box {
                lo: vec![3.0, 3.0, 3.0],
                hi: vec![4.0, 4.0, 4.0],
            }),
        );
        assert_eq!(cells(&u).unwrap().len(), 2);
        assert_eq!(u.dim(), Some(3));
    }
}
