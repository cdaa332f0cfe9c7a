//! `route.svg`: cities, forbidden sets and the route drawn with plotters
//! (see the parent module's docs for what the picture shows).

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::*;

/// Outline of a geometry as a closed polygon (ellipses with 64 points).
pub fn outline(g: &Geometry) -> Vec<(f64, f64)> {
    match g {
        Geometry::Ellipse {
            center,
            axes,
            angle,
        } => {
            let frame = tgx_problem::plane::EllipseFrame::new(*center, *axes, *angle);
            (0..64)
                .map(|k| {
                    let th = 2.0 * std::f64::consts::PI * k as f64 / 64.0;
                    let p = frame.from_unit([th.cos(), th.sin()]);
                    (p[0], p[1])
                })
                .collect()
        }
        Geometry::Box { lo, hi } => vec![
            (lo[0], lo[1]),
            (hi[0], lo[1]),
            (hi[0], hi[1]),
            (lo[0], hi[1]),
        ],
        Geometry::Polygon { vertices } => vertices.iter().map(|v| (v[0], v[1])).collect(),
    }
}

/// Outlines of a plane shape that is a combination (set algebra): the
/// parts of a `union`, the cells of an `intersect`, and for `A minus B`
/// the parts of `A` with those of `B` as holes (`true`).
fn combination_outlines(s: &crate::shape::Shape) -> Vec<(Vec<(f64, f64)>, bool)> {
    use crate::shape::Shape as S;
    match s {
        S::Union(a, b) => {
            let mut v = combination_outlines(a);
            v.extend(combination_outlines(b));
            v
        }
        S::Minus(a, b) => {
            let mut v = combination_outlines(a);
            v.extend(combination_outlines(b).into_iter().map(|(p, h)| (p, !h)));
            v
        }
        S::Intersect(..) => crate::shape::cells(s)
            .unwrap_or_default()
            .iter()
            .filter_map(|c| c.polygon())
            .map(|v| (v.iter().map(|p| (p[0], p[1])).collect(), false))
            .collect(),
        prim => prim
            .plane()
            .map(|g| vec![(outline(&g), false)])
            .unwrap_or_default(),
    }
}

fn geometry_center(g: &Geometry) -> (f64, f64) {
    match g {
        Geometry::Ellipse { center, .. } => (center[0], center[1]),
        Geometry::Box { lo, hi } => (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])),
        Geometry::Polygon { vertices } => {
            let n = vertices.len().max(1) as f64;
            let (sx, sy) = vertices
                .iter()
                .fold((0.0, 0.0), |(a, b), v| (a + v[0], b + v[1]));
            (sx / n, sy / n)
        }
    }
}

/// Where the plane point comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum PlaneSource {
    Labels(usize, usize),
    States(usize, usize),
}

fn plane_source(problem: &Problem) -> Option<PlaneSource> {
    let nl = problem.label_names.len();
    if let Some(f) = problem.sets.first() {
        if f.coords.len() >= 2 && f.coords[0] < nl && f.coords[1] < nl {
            return Some(PlaneSource::Labels(f.coords[0], f.coords[1]));
        }
    }
    if let Some([a, b]) = problem.hints.position {
        if a < problem.nx() && b < problem.nx() {
            return Some(PlaneSource::States(a, b));
        }
    }
    (nl >= 2).then_some(PlaneSource::Labels(0, 1))
}

/// Plot layout with equal axis scaling.
#[derive(Clone, Debug, PartialEq)]
struct Layout {
    x: (f64, f64),
    y: (f64, f64),
    /// Plotting area in pixels.
    pw: u32,
    ph: u32,
}

const PLOT_W: u32 = 640;
const MARGIN: u32 = 16;
const XLAB: u32 = 36;
const YLAB: u32 = 56;
const TITLE_H: u32 = 44;
const LEGEND_W: u32 = 300;

fn layout(points: &[(f64, f64)]) -> Layout {
    let mut lo = (f64::INFINITY, f64::INFINITY);
    let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for &(x, y) in points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
        lo = (lo.0.min(x), lo.1.min(y));
        hi = (hi.0.max(x), hi.1.max(y));
    }
    if lo.0 > hi.0 || lo.1 > hi.1 {
        lo = (-1.0, -1.0);
        hi = (1.0, 1.0);
    }
    let span = (hi.0 - lo.0).max(hi.1 - lo.1).max(1e-9);
    let pad = 0.05 * span;
    let (mut dx, mut dy) = (hi.0 - lo.0 + 2.0 * pad, hi.1 - lo.1 + 2.0 * pad);
    let ph = ((PLOT_W as f64 * dy / dx).round() as u32).clamp(320, 900);
    let ratio = ph as f64 / PLOT_W as f64;
    if dy / dx < ratio {
        dy = dx * ratio;
    } else {
        dx = dy / ratio;
    }
    let (cx, cy) = (0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1));
    Layout {
        x: (cx - 0.5 * dx, cx + 0.5 * dx),
        y: (cy - 0.5 * dy, cy + 0.5 * dy),
        pw: PLOT_W,
        ph,
    }
}

const ROUTE: RGBColor = RGBColor(0, 90, 200);
const CITY: RGBColor = RGBColor(40, 160, 70);
const FORBIDDEN: RGBColor = RGBColor(210, 50, 40);
const ENTER: RGBColor = RGBColor(0, 130, 0);
const EXIT: RGBColor = RGBColor(150, 0, 150);

fn plot_err<E: std::fmt::Debug>(e: E) -> OutputError {
    OutputError::Plot(format!("{e:?}"))
}

/// Draws `route.svg` (see the module docs).
pub fn route_svg(
    problem: &Problem,
    solution: &Solution,
    report: &Report,
    info: &RunInfo,
) -> Result<String, OutputError> {
    render(problem, solution, report, info).map(|(s, _)| s)
}

fn render(
    problem: &Problem,
    solution: &Solution,
    report: &Report,
    info: &RunInfo,
) -> Result<(String, (u32, u32)), OutputError> {
    check_shape(problem, solution)?;
    let tr = SolutionTrajectory { solution };
    let (t0, tf) = (tr.t0(), tr.tf());
    let src = plane_source(problem);
    let mut v = vec![0.0; problem.nv()];
    let mut l = vec![0.0; problem.label_names.len()];
    let mut at = |t: f64| -> Result<(f64, f64), OutputError> {
        tr.point(t, &mut v);
        Ok(match src {
            Some(PlaneSource::Labels(a, b)) => {
                problem.labels(&v, &mut l)?;
                (l[a], l[b])
            }
            Some(PlaneSource::States(a, b)) => (v[a], v[b]),
            None => (f64::NAN, f64::NAN),
        })
    };
    // The route on a fine grid plus the visit boundaries and breakpoints.
    let mut times: Vec<f64> = (0..DEFAULT_SAMPLES)
        .map(|k| t0 + (tf - t0) * k as f64 / (DEFAULT_SAMPLES - 1) as f64)
        .collect();
    times.extend(
        report
            .visits
            .iter()
            .flat_map(|v| [v.enter, v.exit])
            .chain(tr.breakpoints())
            .filter(|t| t.is_finite() && *t > t0 && *t < tf),
    );
    times.sort_by(f64::total_cmp);
    let mut route = Vec::with_capacity(times.len());
    for &t in &times {
        let p = at(t)?;
        if p.0.is_finite() && p.1.is_finite() {
            route.push(p);
        }
    }
    let mut enters = Vec::new();
    let mut exits = Vec::new();
    for vis in &report.visits {
        enters.push(at(vis.enter)?);
        exits.push(at(vis.exit)?);
    }
    let start = problem
        .hints
        .start
        .map(|s| (s[0], s[1]))
        .or(route.first().copied());
    let end = problem
        .hints
        .end
        .map(|s| (s[0], s[1]))
        .or(route.last().copied());

    // Shapes.
    struct Shape {
        pts: Vec<(f64, f64)>,
        city: bool,
        /// Cut out of the member drawn before it (`A minus B`'s `B`).
        hole: bool,
    }
    let mut shapes = Vec::new();
    let mut missing = Vec::new();
    // City names ("C[3]") below the centres.
    let mut city_labels: Vec<((f64, f64), String)> = Vec::new();
    for fam in &problem.sets {
        let mut n = 0;
        for (mi, m) in fam.members.iter().enumerate() {
            match &m.geometry {
                Some(g) => {
                    let pts = outline(g);
                    if pts.len() >= 3 && pts.iter().all(|p| p.0.is_finite() && p.1.is_finite()) {
                        if fam.role == SetRole::City {
                            city_labels.push((geometry_center(g), fam.member_name(mi)));
                        }
                        shapes.push(Shape {
                            pts,
                            city: fam.role == SetRole::City,
                            hole: false,
                        });
                    } else {
                        n += 1;
                    }
                }
                None => {
                    let parts = m
                        .shape
                        .as_ref()
                        .filter(|s| s.dim() == Some(2))
                        .map(combination_outlines)
                        .unwrap_or_default();
                    let good = |p: &Vec<(f64, f64)>| {
                        p.len() >= 3 && p.iter().all(|q| q.0.is_finite() && q.1.is_finite())
                    };
                    if parts.is_empty() || !parts.iter().all(|(p, _)| good(p)) {
                        n += 1;
                        continue;
                    }
                    // Solid parts first, then the holes over them.
                    let mut parts = parts;
                    parts.sort_by_key(|(_, h)| *h);
                    if let (SetRole::City, Some((p, _))) = (fam.role, parts.first()) {
                        let k = p.len() as f64;
                        let c = p
                            .iter()
                            .fold((0.0, 0.0), |a, q| (a.0 + q.0 / k, a.1 + q.1 / k));
                        city_labels.push((c, fam.member_name(mi)));
                    }
                    for (pts, hole) in parts {
                        shapes.push(Shape {
                            pts,
                            city: fam.role == SetRole::City,
                            hole,
                        });
                    }
                }
            }
        }
        if n > 0 {
            missing.push(format!("{} ({n} of {})", fam.name, fam.members.len()));
        }
    }
    // Visiting-order labels at the cities (several numbers for repeats).
    let order = visiting_order(report, info);
    let mut order_labels: Vec<((f64, f64), String)> = Vec::new();
    for (k, &(f, m)) in order.iter().enumerate() {
        let Some(mem) = problem.sets.get(f).and_then(|fam| fam.members.get(m)) else {
            continue;
        };
        let pos = match &mem.geometry {
            Some(g) => Some(geometry_center(g)),
            None => match report
                .visits
                .iter()
                .find(|v| v.family == f && v.member == m)
            {
                Some(v) => Some(at(0.5 * (v.enter + v.exit))?),
                None => None,
            },
        };
        let Some(pos) = pos.filter(|p| p.0.is_finite() && p.1.is_finite()) else {
            continue;
        };
        match order_labels.iter_mut().find(|(p, _)| *p == pos) {
            Some((_, s)) => {
                let _ = write!(s, ",{}", k + 1);
            }
            None => order_labels.push((pos, format!("{}", k + 1))),
        }
    }

    let mut all: Vec<(f64, f64)> = route.clone();
    all.extend(shapes.iter().flat_map(|s| s.pts.iter().copied()));
    all.extend(start);
    all.extend(end);
    let lay = layout(&all);

    let width = YLAB + lay.pw + 2 * MARGIN + LEGEND_W;
    let height = TITLE_H + 2 * MARGIN + lay.ph + XLAB;
    let mut buf = String::new();
    let dims;
    {
        let root = SVGBackend::with_string(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, body) = root.split_vertically(TITLE_H);
        let (plot, legend) = body.split_horizontally(width - LEGEND_W);
        let title = format!(
            "{}: {}, tf = {}, {}{}",
            problem.name,
            status_str(solution.status),
            short(tf),
            if report.verified {
                "verified"
            } else {
                "NOT verified"
            },
            if info.strategy.is_empty() {
                String::new()
            } else {
                format!(" ({})", info.strategy)
            }
        );
        top.draw(&Text::new(
            title,
            (MARGIN as i32, (TITLE_H / 2) as i32),
            ("sans-serif", 22)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&plot)
            .margin(MARGIN)
            .x_label_area_size(XLAB)
            .y_label_area_size(YLAB)
            .build_cartesian_2d(lay.x.0..lay.x.1, lay.y.0..lay.y.1)
            .map_err(plot_err)?;
        dims = chart.plotting_area().dim_in_pixel();
        chart
            .configure_mesh()
            .max_light_lines(1)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(220, 220, 220))
            .draw()
            .map_err(plot_err)?;
        for s in &shapes {
            let col = if s.city { CITY } else { FORBIDDEN };
            let style = if s.hole {
                WHITE.filled()
            } else {
                col.mix(if s.city { 0.35 } else { 0.3 }).filled()
            };
            chart
                .draw_series(std::iter::once(Polygon::new(s.pts.clone(), style)))
                .map_err(plot_err)?;
        }
        if route.len() >= 2 {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    route.clone(),
                    ROUTE.stroke_width(2),
                )))
                .map_err(plot_err)?;
        }
        let marker = |p: (f64, f64), col: RGBColor, filled: bool| {
            let style = if filled {
                col.filled()
            } else {
                col.stroke_width(2)
            };
            EmptyElement::at(p) + Circle::new((0, 0), 4, style)
        };
        chart
            .draw_series(enters.iter().map(|&p| marker(p, ENTER, true)))
            .map_err(plot_err)?;
        chart
            .draw_series(exits.iter().map(|&p| marker(p, EXIT, false)))
            .map_err(plot_err)?;
        let square = |p: (f64, f64), fill: bool| {
            let style = if fill {
                BLACK.filled()
            } else {
                BLACK.stroke_width(2)
            };
            EmptyElement::at(p) + Rectangle::new([(-6, -6), (6, 6)], style)
        };
        if let Some(s) = start {
            chart
                .draw_series(std::iter::once(square(s, true)))
                .map_err(plot_err)?;
        }
        if let (Some(e), Some(s)) = (end, start) {
            if !near(e, s) {
                chart
                    .draw_series(std::iter::once(square(e, false)))
                    .map_err(plot_err)?;
            }
        }
        chart
            .draw_series(city_labels.iter().map(|(p, s)| {
                EmptyElement::at(*p)
                    + Text::new(
                        s.clone(),
                        (0, 16),
                        ("sans-serif", 13)
                            .into_font()
                            .color(&RGBColor(90, 90, 90))
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )
            }))
            .map_err(plot_err)?;
        chart
            .draw_series(order_labels.iter().map(|(p, s)| {
                EmptyElement::at(*p)
                    + Circle::new((0, 0), 9, WHITE.mix(0.75).filled())
                    + Text::new(
                        s.clone(),
                        (0, 0),
                        ("sans-serif", 18)
                            .into_font()
                            .style(FontStyle::Bold)
                            .color(&BLACK)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )
            }))
            .map_err(plot_err)?;

        // Legend (pixel coordinates of the right panel).
        let font = ("sans-serif", 15)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        enum Swatch {
            Bar(RGBColor, f64),
            Dot(RGBColor, bool),
            Square(bool),
            None,
        }
        let mut entries = vec![
            (Swatch::Bar(ROUTE, 1.0), "route".to_string()),
            (Swatch::Bar(CITY, 0.35), "city".into()),
            (Swatch::Bar(FORBIDDEN, 0.3), "forbidden set".into()),
            (Swatch::Dot(ENTER, true), "entry of a visit".into()),
            (Swatch::Dot(EXIT, false), "exit of a visit".into()),
            (Swatch::Square(true), "start (depot)".into()),
        ];
        if matches!((end, start), (Some(e), Some(s)) if !near(e, s)) {
            entries.push((Swatch::Square(false), "end".into()));
        }
        entries.push((Swatch::None, "1, 2, …: visiting order".into()));
        if src.is_none() {
            entries.push((Swatch::None, "no plane coordinates: no route".into()));
        }
        for m in &missing {
            entries.push((Swatch::None, format!("no geometry, not drawn: {m}")));
        }
        if !report.verified {
            let n = report.failures().count();
            entries.push((Swatch::None, format!("{n} verification check(s) fail:")));
            for c in report.failures().take(5) {
                entries.push((Swatch::None, format!("  {}", c.name)));
            }
            if n > 5 {
                entries.push((Swatch::None, "  …".into()));
            }
        }
        let x0 = 8;
        for (k, (sw, text)) in entries.into_iter().enumerate() {
            let y = MARGIN as i32 + 10 + 24 * k as i32;
            match sw {
                Swatch::Bar(col, alpha) => legend.draw(&Rectangle::new(
                    [(x0, y - 6), (x0 + 18, y + 6)],
                    col.mix(alpha).filled(),
                )),
                Swatch::Dot(col, true) => legend.draw(&Circle::new((x0 + 9, y), 4, col.filled())),
                Swatch::Dot(col, false) => {
                    legend.draw(&Circle::new((x0 + 9, y), 4, col.stroke_width(2)))
                }
                Swatch::Square(fill) => legend.draw(&Rectangle::new(
                    [(x0 + 3, y - 6), (x0 + 15, y + 6)],
                    if fill {
                        BLACK.filled()
                    } else {
                        BLACK.stroke_width(2)
                    },
                )),
                Swatch::None => Ok(()),
            }
            .map_err(plot_err)?;
            legend
                .draw(&Text::new(text, (x0 + 26, y), font.clone()))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok((buf, dims))
}

/// Two plane points that coincide up to rounding.
fn near(a: (f64, f64), b: (f64, f64)) -> bool {
    let scale = 1.0 + a.0.abs().max(a.1.abs()).max(b.0.abs()).max(b.1.abs());
    (a.0 - b.0).abs().max((a.1 - b.1).abs()) <= 1e-9 * scale
}

fn short(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        fmt_num(x)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{problem, report, solution};
    use super::*;

    fn count(hay: &str, needle: &str) -> usize {
        hay.matches(needle).count()
    }

    #[test]
    fn combinations_draw_their_parts_and_holes() {
        use crate::shape::Shape as S;
        let disk = |c: [f64; 2], r: f64| S::Ellipse {
            center: c.to_vec(),
            axes: vec![r, r],
            angle: 0.0,
        };
        let b = || {
            Box::new(S::Box {
                lo: vec![0.0, 0.0],
                hi: vec![2.0, 1.0],
            })
        };
        let ring = S::Minus(
            Box::new(disk([0.0, 0.0], 2.0)),
            Box::new(disk([0.0, 0.0], 1.0)),
        );
        let holes: Vec<bool> = combination_outlines(&ring)
            .iter()
            .map(|(_, h)| *h)
            .collect();
        assert_eq!(holes, vec![false, true]);
        let u = S::Union(Box::new(disk([0.0, 0.0], 1.0)), b());
        assert_eq!(combination_outlines(&u).len(), 2);
        // A lens: one convex cell, inside both.
        let lens = combination_outlines(&S::Intersect(Box::new(disk([0.0, 0.0], 1.0)), b()));
        assert_eq!(lens.len(), 1);
        assert!(lens[0]
            .0
            .iter()
            .all(|p| p.0 >= -1e-9 && p.1 >= -1e-9 && p.0.hypot(p.1) <= 1.0 + 1e-9));
    }

    #[test]
    fn svg_draws_members_route_markers_and_order() {
        let p = problem(0.9);
        let s = solution();
        let r = report(&p, &s);
        let info = RunInfo {
            strategy: "direct",
            ..RunInfo::default()
        };
        let (svg, dims) = render(&p, &s, &r, &info).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..80]);
        assert!(svg.trim_end().ends_with("</svg>"));
        // One filled polygon per member with geometry (2 cities, 2 forbidden).
        assert_eq!(count(&svg, "<polygon"), 4);
        assert_eq!(count(&svg, "fill=\"#28A046\""), 2 + 1); // + legend swatch
        assert_eq!(count(&svg, "fill=\"#D23228\""), 2 + 1);
        // The route: exactly one polyline in the route colour.
        let route: Vec<&str> = svg
            .split('<')
            .filter(|e| e.starts_with("polyline") && e.contains("stroke=\"#005AC8\""))
            .collect();
        assert_eq!(route.len(), 1);
        // Entry (filled) and exit (hollow) markers per visit, + legend.
        assert_eq!(count(&svg, "fill=\"#008200\""), 2 + 1);
        assert_eq!(count(&svg, "stroke=\"#960096\""), 2 + 1);
        // Order numbers at the cities, the legend note and the title.
        assert!(svg.contains(">\n1\n</text>") && svg.contains(">\n2\n</text>"));
        assert!(svg.contains("no geometry, not drawn: C (1 of 3)"));
        assert!(svg.contains(">\nC[2]\n</text>"));
        // Start and end coincide: one square marker (+ its legend swatch),
        // no "end" entry.
        assert!(!svg.contains(">\nend\n</text>"));
        assert!(svg.contains("three_legs: optimal, tf = 6.8284, verified (direct)"));
        // Equal axis scaling: the same units per pixel along x and y.
        let mut all: Vec<(f64, f64)> = vec![(0.0, 0.0), (2.0, 2.0)];
        for m in p.sets.iter().flat_map(|f| &f.members) {
            if let Some(g) = &m.geometry {
                all.extend(outline(g));
            }
        }
        let lay = layout(&all);
        assert_eq!(dims, (lay.pw, lay.ph));
        let sx = (lay.x.1 - lay.x.0) / lay.pw as f64;
        let sy = (lay.y.1 - lay.y.0) / lay.ph as f64;
        assert!((sx - sy).abs() < 1e-12 * sx, "{sx} vs {sy}");
        // The drawn extent contains every shape.
        assert!(lay.x.0 < 0.0 && lay.x.1 > 4.0 && lay.y.0 < -0.5 && lay.y.1 > 3.5);
    }

    #[test]
    fn outlines_follow_the_geometry() {
        let g = Geometry::Ellipse {
            center: [1.0, -2.0],
            axes: [3.0, 1.0],
            angle: 0.7,
        };
        let pts = outline(&g);
        assert_eq!(pts.len(), 64);
        let (s, c) = 0.7f64.sin_cos();
        for (x, y) in pts {
            let (dx, dy) = (x - 1.0, y + 2.0);
            let (a, b) = (c * dx + s * dy, -s * dx + c * dy);
            assert!(((a / 3.0).powi(2) + b.powi(2) - 1.0).abs() < 1e-12);
        }
        // The major axis points along the angle.
        let (x, y) = outline(&g)[0];
        assert!((x - (1.0 + 3.0 * c)).abs() < 1e-12 && (y - (-2.0 + 3.0 * s)).abs() < 1e-12);
        let b = Geometry::Box {
            lo: [0.0, 1.0],
            hi: [2.0, 3.0],
        };
        assert_eq!(
            outline(&b),
            vec![(0.0, 1.0), (2.0, 1.0), (2.0, 3.0), (0.0, 3.0)]
        );
    }
}
