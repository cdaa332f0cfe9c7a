//! Checks that need the data: city disjointness and cities inside forbidden
//! sets, with the exact tests of [`crate::geom`] at a fixed time (`t0`).
//!
//! Members are compared with a sort-and-sweep over their bounding boxes, so
//! a 50 000-city instance costs `O(N log N)` plus the pairs whose boxes meet.

use crate::diag::Diagnostic;
use crate::geom::{self, Inside, Relation, Shape};
use crate::ir::*;
use crate::span::Span;
use tgx_sym::Node;

/// Report at most this many overlapping pairs individually.
const MAX_REPORTED: usize = 10;

struct Member {
    set: SetId,
    value: i64,
    shape: Shape,
    lo: Vec<f64>,
    hi: Vec<f64>,
    window: Option<(f64, f64)>,
}

/// Geometry diagnostics (E0114, E0115, W0150, W0151) for a complete instance.
pub fn check_geometry(m: &Model, inst: &Instance, set_spans: &[Span]) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let mut g = m.graph.clone();
    let t0 = match &m.time.t0 {
        TimeEnd::Fixed(k) => inst
            .params(&k.params, &[])
            .and_then(|p| crate::sub::eval(&g, k.expr, &[], &p))
            .unwrap_or(0.0),
        TimeEnd::Free { .. } => 0.0,
    };
    // canonical coordinates: labels replaced by an explicit connexion
    let canon = |g: &mut Graph, e: ExprId| -> ExprId {
        match &m.label.connexion {
            Connexion::Explicit(hs) if hs.iter().all(|h| h.params.is_empty()) => {
                let nv = m.layout.nv() as u32;
                let hs: Vec<ExprId> = hs.iter().map(|h| h.expr).collect();
                g.substitute(&[e], |_, n| match n {
                    Node::Var(s) if *s >= nv => hs.get((*s - nv) as usize).copied(),
                    _ => None,
                })[0]
            }
            _ => e,
        }
    };
    let mut groups: Vec<(Vec<ExprId>, Vec<Member>, Vec<Member>)> = Vec::new();
    let mut loop_values = vec![0i64; m.loops.len()];
    let mut vars = vec![0.0; m.layout.n_slots()];
    if let Some(v) = vars.get_mut(m.layout.time() as usize) {
        *v = t0;
    }
    for (sid, s) in m.sets.iter().enumerate() {
        if s.role == Role::Region {
            continue;
        }
        let span = set_spans.get(sid).copied().unwrap_or(s.span);
        let coords: Vec<ExprId> = s.coords.iter().map(|&c| canon(&mut g, c)).collect();
        let (lo, hi) = match s.index {
            Some(l) => (inst.size_expr(m.loops[l].lo), inst.size_expr(m.loops[l].hi)),
            None => (0, 0),
        };
        let mut unknown = false;
        let mut members = Vec::new();
        let mut poly_diags: Vec<Diagnostic> = Vec::new();
        let mut poly_more = 0usize;
        // one tape for every number the shape and window need
        let mut outs = s.shape.exprs();
        if let Some((a, b)) = s.window {
            outs.extend([a, b]);
        }
        let pos: std::collections::HashMap<ExprId, usize> =
            outs.iter().enumerate().map(|(k, e)| (*e, k)).collect();
        let small = crate::sub::extract(&g, &outs);
        let tape = tgx_sym::Tape::compile(&small.graph, &small.roots);
        let mut ws = tgx_sym::Workspace::new();
        let mut vals = vec![0.0; outs.len()];
        for v in lo..=hi {
            if let Some(l) = s.index {
                loop_values[l] = v;
            }
            let params = inst.params(&s.params, &loop_values);
            // polygons first: a data-sized vertex table needs no kernel
            // params (its kernel's vertex loop is not open here)
            if poly_diags.len() <= MAX_POLYGON_REPORTS {
                let pev = |e: &ExprId| crate::sub::eval(&g, *e, &vars, params.as_ref()?);
                let what = format!("the polygon of `{}`", member_name(m, sid, v));
                for pv in data_polygons(&s.shape, &g, &pev, inst, &loop_values) {
                    if let Some(d) = polygon_diagnostic(&pv, span, &what, false) {
                        poly_diags
                            .push(d.with_note(format!("with this data, at t = {}", fmt_num(t0))));
                    }
                }
            } else {
                poly_more += 1;
            }
            let Some(params) = params else {
                continue;
            };
            let fast = match tape.eval(&mut ws, &vars, &params, &mut vals) {
                Ok(_) => true,
                // An overflow or a domain error in the shape's numbers is
                // the data's (a literal one is E0126 at check).
                Err(
                    e @ (tgx_sym::EvalError::NonFinite { .. } | tgx_sym::EvalError::Domain { .. }),
                ) => {
                    out.push(
                        Diagnostic::error(
                            "E0116",
                            format!(
                                "invalid shape for {}: its parameters cannot be computed ({})",
                                member_name(m, sid, v),
                                strip_node(&e.to_string())
                            ),
                            span,
                            "with this data",
                        )
                        .with_note(format!("evaluated at t = {}", fmt_num(t0)))
                        .with_help("check the data values this set uses: they overflow or leave a function's domain"),
                    );
                    continue;
                }
                Err(_) => false,
            };
            let ev = |e: &ExprId| -> Option<f64> {
                match (fast, pos.get(e)) {
                    (true, Some(&k)) => Some(vals[k]),
                    _ => crate::sub::eval(&g, *e, &vars, &params),
                }
            };
            let shape = match to_shape(&s.shape, &ev) {
                Some(Ok(sh)) => sh,
                Some(Err(msg)) => {
                    out.push(
                        Diagnostic::error(
                            "E0116",
                            format!("invalid shape for {}: {msg}", member_name(m, sid, v)),
                            span,
                            "with this data",
                        )
                        .with_note(format!("evaluated at t = {}", fmt_num(t0))),
                    );
                    continue;
                }
                None => {
                    // keep going: the polygon checks above need every member
                    unknown = true;
                    continue;
                }
            };
            let window = s.window.and_then(|(a, b)| Some((ev(&a)?, ev(&b)?)));
            if let Some((a, b)) = window.filter(|(a, b)| a > b) {
                out.push(
                    Diagnostic::error(
                        "E0116",
                        format!(
                            "invalid time window for {}: it opens at {} after it closes at {}",
                            member_name(m, sid, v),
                            fmt_num(a),
                            fmt_num(b)
                        ),
                        span,
                        "with this data",
                    )
                    .with_help("write `during [open, close]` with open <= close"),
                );
                continue;
            }
            let (blo, bhi) = bbox(&shape);
            members.push(Member {
                set: sid,
                value: v,
                shape,
                lo: blo,
                hi: bhi,
                window,
            });
        }
        if poly_more > 0 {
            if let Some(d) = poly_diags.pop() {
                poly_diags.push(d.with_note(format!(
                    "and possibly more among the other {poly_more} members of `{}`",
                    s.name
                )));
            }
        }
        out.extend(poly_diags);
        // (A lone city has nothing to be disjoint from.)
        let lone = s.index.is_none() && m.sets.iter().filter(|x| x.role == Role::City).count() == 1;
        if unknown && s.role == Role::City && !lone {
            out.push(
                Diagnostic::warning(
                    "W0150",
                    // A single city has no members to compare: what is not
                    // checked is its overlap with the other cities.
                    if s.index.is_none() {
                        format!("cannot prove that `{}` is disjoint from the other cities", s.name)
                    } else {
                        format!("cannot prove that the cities of `{}` are disjoint", s.name)
                    },
                    span,
                    "shape not checked",
                )
                .with_note("disjointness is proven for disks, balls, ellipses and boxes (not set algebra); the paper requires disjoint cities"),
            );
            continue;
        }
        if s.moving && s.role == Role::City && !lone {
            out.push(Diagnostic::warning(
                "W0150",
                format!(
                    "`{}` moves with time: disjointness is checked at t = {} only",
                    s.name,
                    fmt_num(t0)
                ),
                span,
                "moving set",
            ));
        }
        let gi = match groups.iter().position(|(c, _, _)| *c == coords) {
            Some(k) => k,
            None => {
                groups.push((coords, Vec::new(), Vec::new()));
                groups.len() - 1
            }
        };
        match s.role {
            Role::City => groups[gi].1.extend(members),
            _ => groups[gi].2.extend(members),
        }
    }
    let city_groups = groups.iter().filter(|(_, c, _)| !c.is_empty()).count();
    if city_groups > 1 {
        if let Some(s) = m.sets.iter().position(|s| s.role == Role::City) {
            out.push(Diagnostic::warning(
                "W0150",
                "cannot prove that cities on different coordinates are disjoint",
                set_spans.get(s).copied().unwrap_or_default(),
                "cities use different `on` coordinates",
            ));
        }
    }
    for (_, cities, forbids) in &mut groups {
        pairwise(m, cities, set_spans, &mut out);
        containment(m, cities, forbids, set_spans, &mut out);
    }
    out
}

/// Polygon members of one set checked one by one; the rest are counted.
const MAX_POLYGON_REPORTS: usize = 3;

/// The vertex lists, with this data, of the polygons in `shape` whose
/// vertices come from data (literal ones are checked when lowering).
fn data_polygons(
    shape: &SetShape,
    g: &Graph,
    ev: &dyn Fn(&ExprId) -> Option<f64>,
    inst: &Instance,
    loop_values: &[i64],
) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::new();
    match shape {
        SetShape::Polygon { vertices } => {
            let literal = vertices
                .iter()
                .all(|[x, y]| g.as_const(*x).is_some() && g.as_const(*y).is_some());
            if !literal {
                let v: Option<Vec<[f64; 2]>> = vertices
                    .iter()
                    .map(|[x, y]| Some([ev(x)?, ev(y)?]))
                    .collect();
                out.extend(v);
            }
        }
        SetShape::PolygonTable {
            data,
            prefix,
            vertex,
        } => {
            let Some(n) = inst.data.get(*data).and_then(|d| d.shape.get(prefix.len())) else {
                return out;
            };
            let refs: Vec<ParamRef> = (0..*n as i64)
                .flat_map(|k| {
                    (0..2).map(move |c| {
                        let mut index = prefix.clone();
                        index.push(IndexTerm {
                            var: None,
                            size: None,
                            offset: k,
                        });
                        index.push(IndexTerm::constant(c));
                        ParamRef::Data { data: *data, index }
                    })
                })
                .collect();
            let _ = vertex;
            if let Some(vals) = inst.params(&refs, loop_values) {
                out.push(vals.chunks(2).map(|p| [p[0], p[1]]).collect());
            }
        }
        SetShape::Union(a, b) | SetShape::Intersect(a, b) | SetShape::Minus(a, b) => {
            out.extend(data_polygons(a, g, ev, inst, loop_values));
            out.extend(data_polygons(b, g, ev, inst, loop_values));
        }
        _ => {}
    }
    out
}

fn member_name(m: &Model, sid: SetId, v: i64) -> String {
    let s = &m.sets[sid];
    if s.index.is_some() {
        format!("{}[{v}]", s.name)
    } else {
        s.name.clone()
    }
}

fn describe(s: &Shape) -> String {
    let v = |x: &[f64]| {
        let p: Vec<String> = x.iter().map(|a| fmt_num(*a)).collect();
        format!("({})", p.join(", "))
    };
    match s {
        Shape::Ball { center, radius } => format!("disk({}, {})", v(center), fmt_num(*radius)),
        Shape::Ellipsoid { center, .. } => format!("ellipse centred at {}", v(center)),
        Shape::Box { lo, hi } => format!("box({}, {})", v(lo), v(hi)),
    }
}

fn pairwise(m: &Model, cities: &mut [Member], spans: &[Span], out: &mut Vec<Diagnostic>) {
    cities.sort_by(|a, b| {
        a.lo.first()
            .unwrap_or(&0.0)
            .total_cmp(b.lo.first().unwrap_or(&0.0))
    });
    let mut reported = 0usize;
    let mut extra = 0usize;
    let mut touching = 0usize;
    // Overlap is harmless when every functional on both sets only asks
    // whether the city was visited (`W`): the CETSP and OP benchmarks have
    // overlapping neighbourhoods.
    let walk_only = |set: usize| {
        let mut on = m.functionals.iter().filter(|f| f.set == set).peekable();
        on.peek().is_some() && on.all(|f| f.kind == crate::ir::FunctionalKind::Walk)
    };
    let mut allowed: Vec<(String, String)> = Vec::new();
    for i in 0..cities.len() {
        for j in i + 1..cities.len() {
            let (a, b) = (&cities[i], &cities[j]);
            if b.lo.first()
                > a.hi
                    .first()
                    .map(|h| h + geom::TOL * (1.0 + h.abs()))
                    .as_ref()
            {
                break;
            }
            if !boxes_meet(a, b) {
                continue;
            }
            if let (Some((a0, a1)), Some((b0, b1))) = (a.window, b.window) {
                if a1 < b0 || b1 < a0 {
                    continue; // disjoint time windows: the augmented sets are disjoint
                }
            }
            match geom::relation(&a.shape, &b.shape) {
                Relation::Disjoint => {}
                Relation::Overlap if walk_only(a.set) && walk_only(b.set) => {
                    allowed.push((
                        member_name(m, a.set, a.value),
                        member_name(m, b.set, b.value),
                    ));
                }
                Relation::Overlap => {
                    if reported >= MAX_REPORTED {
                        extra += 1;
                        continue;
                    }
                    reported += 1;
                    let (na, nb) = (
                        member_name(m, a.set, a.value),
                        member_name(m, b.set, b.value),
                    );
                    let mut d = Diagnostic::error(
                        "E0114",
                        format!("cities {na} and {nb} overlap"),
                        spans.get(a.set).copied().unwrap_or_default(),
                        "overlapping cities",
                    )
                    .with_note(format!(
                        "{na} = {}, {nb} = {}",
                        describe(&a.shape),
                        describe(&b.shape)
                    ))
                    .with_help(
                        "the T-graph formulation needs disjoint cities: shrink or move one of them",
                    );
                    if a.set != b.set {
                        d = d.with_secondary(
                            spans.get(b.set).copied().unwrap_or_default(),
                            "the other city",
                        );
                    }
                    out.push(d);
                }
                Relation::Touching if walk_only(a.set) && walk_only(b.set) => {}
                Relation::Touching => {
                    touching += 1;
                    if touching <= MAX_REPORTED {
                        let (na, nb) = (
                            member_name(m, a.set, a.value),
                            member_name(m, b.set, b.value),
                        );
                        out.push(
                            Diagnostic::warning(
                                "W0151",
                                format!("cities {na} and {nb} touch"),
                                spans.get(a.set).copied().unwrap_or_default(),
                                "cities meet on their boundaries",
                            )
                            .with_note(format!(
                                "{na} = {}, {nb} = {}",
                                describe(&a.shape),
                                describe(&b.shape)
                            )),
                        );
                    }
                }
            }
        }
    }
    if let Some((na, nb)) = allowed.first() {
        let n = allowed.len();
        let set = cities
            .iter()
            .find(|c| &member_name(m, c.set, c.value) == na)
            .map_or(0, |c| c.set);
        let mut d = Diagnostic::warning(
            "W0153",
            if n == 1 {
                format!("cities {na} and {nb} overlap")
            } else {
                format!("{n} pairs of cities overlap, e.g. {na} and {nb}")
            },
            spans.get(set).copied().unwrap_or_default(),
            "overlapping cities",
        )
        .with_note(
            "allowed: the model only asks whether each city is visited (`W`), \
             so one pass through an overlap can visit both",
        );
        if n > 1 {
            let more: Vec<String> = allowed
                .iter()
                .skip(1)
                .take(MAX_REPORTED)
                .map(|(a, b)| format!("{a}/{b}"))
                .collect();
            d = d.with_note(format!(
                "also {}{}",
                more.join(", "),
                if n - 1 > MAX_REPORTED { ", …" } else { "" }
            ));
        }
        out.push(d);
    }
    if extra > 0 {
        if let Some(last) = out.iter_mut().rev().find(|d| d.code == "E0114") {
            last.notes
                .push(format!("{extra} more overlapping pairs are not shown"));
        }
    }
}

fn boxes_meet(a: &Member, b: &Member) -> bool {
    (0..a.lo.len()).all(|k| {
        let tol = geom::TOL * (1.0 + a.hi[k].abs().max(b.hi[k].abs()));
        a.lo[k] <= b.hi[k] + tol && b.lo[k] <= a.hi[k] + tol
    })
}

fn containment(
    m: &Model,
    cities: &[Member],
    forbids: &[Member],
    spans: &[Span],
    out: &mut Vec<Diagnostic>,
) {
    let mut reported = 0usize;
    let mut pairs = 0usize;
    for c in cities {
        for f in forbids {
            pairs += 1;
            if pairs > 10_000_000 || reported >= MAX_REPORTED {
                return;
            }
            let inside_box =
                (0..c.lo.len()).all(|k| f.lo[k] <= c.lo[k] + 1e-9 && c.hi[k] <= f.hi[k] + 1e-9);
            if !inside_box {
                continue;
            }
            if let (Some((a0, a1)), Some((b0, b1))) = (c.window, f.window) {
                if !(b0 <= a0 && a1 <= b1) {
                    continue;
                }
            }
            if geom::inside(&c.shape, &f.shape) == Inside::Yes {
                reported += 1;
                let (nc, nf) = (
                    member_name(m, c.set, c.value),
                    member_name(m, f.set, f.value),
                );
                out.push(
                    Diagnostic::error(
                        "E0115",
                        format!("city {nc} lies entirely inside the forbidden set {nf}"),
                        spans.get(c.set).copied().unwrap_or_default(),
                        "this city cannot be visited",
                    )
                    .with_secondary(
                        spans.get(f.set).copied().unwrap_or_default(),
                        "the forbidden set",
                    )
                    .with_note(format!(
                        "{nc} = {}, {nf} = {}",
                        describe(&c.shape),
                        describe(&f.shape)
                    )),
                );
            }
        }
    }
}

/// Numeric shape from IR shape (`None` when the kind is not analysable).
/// An evaluation error's text without its graph node (meaningless to a
/// user).
fn strip_node(msg: &str) -> String {
    match msg.rfind(" (node ") {
        Some(k) if msg.ends_with(')') => msg[..k].to_string(),
        _ => msg.to_string(),
    }
}

fn to_shape(s: &SetShape, ev: &dyn Fn(&ExprId) -> Option<f64>) -> Option<Result<Shape, String>> {
    let vec = |xs: &[ExprId]| -> Option<Vec<f64>> { xs.iter().map(ev).collect() };
    let sh = match s {
        SetShape::Ball { center, radius } => Shape::Ball {
            center: vec(center)?,
            radius: ev(radius)?,
        },
        SetShape::Ellipse {
            center,
            axes,
            angle,
        } => {
            let c = vec(center)?;
            let a = vec(axes)?;
            if a.iter().any(|x| *x <= 0.0) {
                return Some(Err(format!("ellipse axes must be positive, got {a:?}")));
            }
            match (angle, c.len()) {
                (Some(an), 2) => Shape::ellipse([c[0], c[1]], a[0], a[1], ev(an)?),
                _ => Shape::axis_ellipsoid(c, &a),
            }
        }
        SetShape::Box { lo, hi } => Shape::Box {
            lo: vec(lo)?,
            hi: vec(hi)?,
        },
        _ => return None,
    };
    Some(sh.validate().map(|_| sh))
}

fn bbox(s: &Shape) -> (Vec<f64>, Vec<f64>) {
    match s {
        Shape::Ball { center, radius } => (
            center.iter().map(|c| c - radius).collect(),
            center.iter().map(|c| c + radius).collect(),
        ),
        Shape::Ellipsoid { center, sigma } => {
            let n = center.len();
            let h: Vec<f64> = (0..n).map(|k| sigma[k * n + k].sqrt()).collect();
            (
                center.iter().zip(&h).map(|(c, h)| c - h).collect(),
                center.iter().zip(&h).map(|(c, h)| c + h).collect(),
            )
        }
        Shape::Box { lo, hi } => (lo.clone(), hi.clone()),
    }
}

/// `[[x1, y1], [x2, y2], ...]` as written in a model.
fn fmt_vertices(v: &[[f64; 2]]) -> String {
    let p: Vec<String> = v
        .iter()
        .map(|[x, y]| format!("[{}, {}]", fmt_num(*x), fmt_num(*y)))
        .collect();
    format!("[{}]", p.join(", "))
}

/// The diagnostic for a polygon's vertex list `v` (docs/SYNTAX.md:
/// `polygon(V)` is convex with its vertices counter-clockwise), if any:
///
/// * `W0154` clockwise: literal vertices (`fixable`) are reversed by the
///   caller; vertices from data have every edge turned around when the
///   problem is built (`codegen::support::apply_max_over`);
/// * `E0121` not convex (with its convex hull in the help);
/// * `E0122` degenerate (a repeated vertex, zero area).
///
/// `what` names it (`this polygon`, `the polygon of `P[2]``).
pub fn polygon_diagnostic(
    v: &[[f64; 2]],
    span: Span,
    what: &str,
    fixable: bool,
) -> Option<Diagnostic> {
    let ccw = || {
        let mut r = v.to_vec();
        r.reverse();
        fmt_vertices(&r)
    };
    match geom::polygon_kind(v) {
        geom::PolygonKind::Ccw => None,
        geom::PolygonKind::Cw if fixable => Some(
            Diagnostic::warning(
                "W0154",
                format!("the vertices of {what} are clockwise; they are used in reverse order"),
                span,
                "clockwise",
            )
            .with_note("`polygon(V)` takes its vertices counter-clockwise: clockwise, it would be an empty set")
            .with_help(format!("list them counter-clockwise: `polygon({})`", ccw())),
        ),
        geom::PolygonKind::Cw => Some(
            Diagnostic::warning(
                "W0154",
                format!("the vertices of {what} are clockwise; they are used in reverse order"),
                span,
                "clockwise with this data",
            )
            .with_note("`polygon(V)` takes its vertices counter-clockwise: the solver turns every edge around")
            .with_help(format!("list them counter-clockwise in the data: {}", ccw())),
        ),
        geom::PolygonKind::NonConvex { at } => {
            let label = match at {
                Some(k) => format!(
                    "turns the other way at vertex {} ({}, {})",
                    k + 1,
                    fmt_num(v[k][0]),
                    fmt_num(v[k][1])
                ),
                None => "its boundary winds around more than once".to_string(),
            };
            let hull = geom::convex_hull(v);
            Some(
                Diagnostic::error("E0121", format!("{what} is not convex"), span, label)
                    .with_note("`polygon(V)` must be convex (its membership test is one half-plane per edge)")
                    .with_help(format!(
                        "write it as a union of convex parts (`polygon(A) union polygon(B)`), or use its convex hull `polygon({})`",
                        fmt_vertices(&hull)
                    )),
            )
        }
        geom::PolygonKind::Degenerate(why) => Some(
            Diagnostic::error("E0122", format!("{what} is degenerate: {why}"), span, "degenerate polygon")
                .with_help("a polygon needs at least 3 distinct vertices enclosing an area, listed counter-clockwise"),
        ),
    }
}
