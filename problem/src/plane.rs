//! Plane geometry of a set member ([`Geometry`]: ellipse, box, convex
//! polygon): a normalised set function, containment, orientation, a point
//! inside and a bounding box. Shared by the shapes ([`crate::shape`]) and the
//! runtime's order and tour search.

use crate::tgraph::Geometry;

/// Whether `p` is inside the geometry (boundary included).
pub fn contains(g: &Geometry, p: [f64; 2]) -> bool {
    phi(g, p) <= 0.0
}

/// The frame in which an ellipse (centre, semi-axes, angle) is the unit
/// disk: one `sin_cos` for any number of points.
#[derive(Clone, Copy, Debug)]
pub struct EllipseFrame {
    center: [f64; 2],
    axes: [f64; 2],
    sin: f64,
    cos: f64,
}

impl EllipseFrame {
    pub fn new(center: [f64; 2], axes: [f64; 2], angle: f64) -> Self {
        let (sin, cos) = angle.sin_cos();
        EllipseFrame {
            center,
            axes,
            sin,
            cos,
        }
    }

    /// `p` in unit-disk coordinates (inside iff its norm is at most 1).
    pub fn to_unit(&self, p: [f64; 2]) -> [f64; 2] {
        let (dx, dy) = (p[0] - self.center[0], p[1] - self.center[1]);
        [
            (self.cos * dx + self.sin * dy) / self.axes[0],
            (-self.sin * dx + self.cos * dy) / self.axes[1],
        ]
    }

    /// `v` rotated by the ellipse's angle: a direction, neither scaled nor
    /// moved.
    pub fn rotate(&self, v: [f64; 2]) -> [f64; 2] {
        [
            self.cos * v[0] - self.sin * v[1],
            self.sin * v[0] + self.cos * v[1],
        ]
    }

    /// The plane point of unit-disk coordinates `u`.
    pub fn from_unit(&self, u: [f64; 2]) -> [f64; 2] {
        let (x, y) = (u[0] * self.axes[0], u[1] * self.axes[1]);
        [
            self.center[0] + self.cos * x - self.sin * y,
            self.center[1] + self.sin * x + self.cos * y,
        ]
    }
}

/// A normalised set function of the geometry: `<= 0` inside.
pub fn phi(g: &Geometry, p: [f64; 2]) -> f64 {
    match g {
        Geometry::Ellipse {
            center,
            axes,
            angle,
        } => {
            let q = EllipseFrame::new(*center, *axes, *angle).to_unit(p);
            q[0].powi(2) + q[1].powi(2) - 1.0
        }
        Geometry::Box { lo, hi } => {
            let m = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
            let h = [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0];
            ((p[0] - m[0]).abs() / h[0]).max((p[1] - m[1]).abs() / h[1]) - 1.0
        }
        Geometry::Polygon { vertices } => {
            // Convex polygon, either orientation: inside iff on the same side
            // of every edge. Returns the worst signed edge distance.
            let n = vertices.len();
            if n < 3 {
                return f64::INFINITY;
            }
            let sign = orientation(vertices);
            (0..n)
                .map(|i| {
                    let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let len = ex.hypot(ey).max(1e-300);
                    -sign * (ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / len
                })
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }
}

/// `1` for a counter-clockwise polygon, `-1` for a clockwise one (the sign
/// of its shoelace area).
pub fn orientation(vertices: &[[f64; 2]]) -> f64 {
    let n = vertices.len();
    let area: f64 = (0..n)
        .map(|i| {
            let (a, b) = (vertices[i], vertices[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    if area >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// A point surely inside the geometry.
pub fn center(g: &Geometry) -> [f64; 2] {
    match g {
        Geometry::Ellipse { center, .. } => *center,
        Geometry::Box { lo, hi } => [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0],
        Geometry::Polygon { vertices } => {
            let n = vertices.len().max(1) as f64;
            let sx: f64 = vertices.iter().map(|v| v[0]).sum();
            let sy: f64 = vertices.iter().map(|v| v[1]).sum();
            [sx / n, sy / n]
        }
    }
}

/// An axis-aligned bounding box of the geometry.
pub fn bbox(g: &Geometry) -> ([f64; 2], [f64; 2]) {
    match g {
        Geometry::Ellipse { center, axes, .. } => {
            let r = axes[0].max(axes[1]);
            (
                [center[0] - r, center[1] - r],
                [center[0] + r, center[1] + r],
            )
        }
        Geometry::Box { lo, hi } => (*lo, *hi),
        Geometry::Polygon { vertices } => {
            let mut lo = [f64::INFINITY; 2];
            let mut hi = [f64::NEG_INFINITY; 2];
            for v in vertices {
                for k in 0..2 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            (lo, hi)
        }
    }
}
