//! Set checks (issue 18). Polygons: `polygon(V)` is convex with its vertices
//! counter-clockwise (docs/SYNTAX.md). Literal vertices are checked when
//! lowering — a clockwise list is reversed with a warning (W0154) — and
//! vertices from data when the data is known (W0154 for clockwise: the
//! solver turns the edges around). Not
//! convex: E0121; degenerate: E0122. A functional on a forbidden set: E0124.

use tgx_lang::driver::{check_bytes, Outcome};
use tgx_lang::ir::SetShape;

fn model(data: &str, city: &str) -> String {
    format!(
        "problem p\n{data}time t in [0, tf], tf free in [0, 10]\nstate x, y\n\
         control u in [-1, 1], v in [-1, 1]\nlabel l = (x, y)\n\
         dynamics {{ x' = u; y' = v }}\n{city}\n\
         subject to {{ l(tf) = l(t0) }}\nminimize tf - t0\n"
    )
}

fn check(src: &str) -> Outcome {
    check_bytes("m.tgx", src.as_bytes(), None)
}

/// The codes, without W0150 ("cannot prove that the cities are disjoint",
/// which every polygon city gets today).
fn codes(out: &Outcome) -> Vec<&str> {
    out.diags
        .iter()
        .map(|d| d.code)
        .filter(|c| *c != "W0150")
        .collect()
}

fn first(out: &Outcome) -> String {
    tgx_lang::diag::render(&out.diags[..1], "m.tgx", &out.model_source.text)
}

#[test]
fn clockwise_literal_polygon_is_reversed_with_a_warning() {
    let src = model("", "city A = polygon([[0, 0], [0, 1], [1, 1], [1, 0]])");
    let out = check(&src);
    assert_eq!(codes(&out), ["W0154"], "{}", out.render());
    let d = &out.diags[0];
    let list = "[[0, 0], [0, 1], [1, 1], [1, 0]]";
    let at = src.find(list).expect("list");
    assert_eq!((d.span().start, d.span().end), (at, at + list.len()));
    assert_eq!(
        first(&out),
        "warning[W0154]: the vertices of this polygon are clockwise; they are used in reverse order\n \
         --> m.tgx:7:18\n  |\n\
         7 | city A = polygon([[0, 0], [0, 1], [1, 1], [1, 0]])\n  \
         |                  ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ clockwise\n  |\n  \
         = note: `polygon(V)` takes its vertices counter-clockwise: clockwise, it would be an empty set\n  \
         = help: list them counter-clockwise: `polygon([[1, 0], [1, 1], [0, 1], [0, 0]])`\n"
    );
    // the lowered polygon is counter-clockwise: it is no longer empty
    let m = out.model.as_ref().expect("model");
    let SetShape::Polygon { vertices } = &m.sets[0].shape else {
        panic!("{:?}", m.sets[0].shape);
    };
    let v: Vec<[f64; 2]> = vertices
        .iter()
        .map(|[x, y]| {
            [
                m.graph.as_const(*x).unwrap_or(f64::NAN),
                m.graph.as_const(*y).unwrap_or(f64::NAN),
            ]
        })
        .collect();
    assert_eq!(v, [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]);
    assert_eq!(
        tgx_lang::geom::polygon_kind(&v),
        tgx_lang::geom::PolygonKind::Ccw
    );
}

#[test]
fn counter_clockwise_literal_polygon_passes() {
    let out = check(&model(
        "",
        "city A = polygon([[0, 0], [1, 0], [1, 1], [0, 1]])",
    ));
    assert!(codes(&out).is_empty(), "{}", out.render());
    assert!(out.model.is_some());
}

#[test]
fn non_convex_literal_polygon_is_an_error_with_its_hull() {
    let src = model("", "city A = polygon([[0, 0], [2, 0], [1, 0.5], [1, 2]])");
    let out = check(&src);
    assert_eq!(codes(&out), ["E0121"], "{}", out.render());
    assert!(out.model.is_none());
    assert_eq!(
        first(&out),
        "error[E0121]: this polygon is not convex\n \
         --> m.tgx:7:18\n  |\n\
         7 | city A = polygon([[0, 0], [2, 0], [1, 0.5], [1, 2]])\n  \
         |                  ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^ turns the other way at vertex 3 (1, 0.5)\n  |\n  \
         = note: `polygon(V)` must be convex (its membership test is one half-plane per edge)\n  \
         = help: write it as a union of convex parts (`polygon(A) union polygon(B)`), or use its convex hull `polygon([[0, 0], [2, 0], [1, 2]])`\n"
    );
}

#[test]
fn degenerate_literal_polygons_are_errors() {
    let out = check(&model(
        "",
        "city A = polygon([[0, 0], [1, 0], [0, 0], [0, 1]])",
    ));
    assert_eq!(codes(&out), ["E0122"], "{}", out.render());
    assert_eq!(
        out.diags[0].message,
        "this polygon is degenerate: vertex 3 repeats vertex 1 (0, 0)"
    );
    let out = check(&model("", "city A = polygon([[0, 0], [1, 1], [2, 2]])"));
    assert_eq!(codes(&out), ["E0122"], "{}", out.render());
    assert_eq!(
        out.diags[0].message,
        "this polygon is degenerate: its area is zero (the vertices are collinear)"
    );
    assert_eq!(
        out.diags[0].help.as_deref(),
        Some("a polygon needs at least 3 distinct vertices enclosing an area, listed counter-clockwise")
    );
}

#[test]
fn polygon_in_set_algebra_is_checked_too() {
    let out = check(&model(
        "",
        "city A = polygon([[0, 0], [1, 0], [1, 1], [0, 1]]) minus polygon([[0, 0], [0, 1], [1, 0]])",
    ));
    assert_eq!(codes(&out), ["W0154"], "{}", out.render());
}

#[test]
fn clockwise_polygon_family_from_data_is_turned_around_with_a_warning() {
    let src = model(
        "data verts[N][3][2] = [[[0, 0], [1, 0], [0, 1]], [[5, 5], [5, 6], [6, 5]]]\n",
        "city P[i in 1..N] = polygon(verts[i])",
    );
    let out = check(&src);
    assert_eq!(codes(&out), ["W0154"], "{}", out.render());
    let d = &out.diags[0];
    assert_eq!(
        d.message,
        "the vertices of the polygon of `P[2]` are clockwise; they are used in reverse order"
    );
    // the set's name (the IR keeps no span of the shape)
    let at = src.find("city P[").expect("decl") + 5;
    assert_eq!((d.span().start, d.span().end), (at, at + 1));
    assert_eq!(d.notes[1], "with this data, at t = 0");
    assert_eq!(
        d.help.as_deref(),
        Some("list them counter-clockwise in the data: [[6, 5], [5, 6], [5, 5]]")
    );
    assert!(out.model.is_some(), "a warning: the model is built");
}

#[test]
fn non_convex_polygon_from_a_table_is_an_error() {
    let src = model(
        "data quad[4][2] = [[0, 0], [2, 0], [1, 0.5], [1, 2]]\n",
        "city Q = polygon(quad)",
    );
    let out = check(&src);
    assert_eq!(codes(&out), ["E0121"], "{}", out.render());
    assert_eq!(out.diags[0].message, "the polygon of `Q` is not convex");
    assert_eq!(
        out.diags[0].primary.message,
        "turns the other way at vertex 3 (1, 0.5)"
    );
}

#[test]
fn good_polygons_from_data_pass() {
    let src = model(
        "data verts[N][3][2] = [[[0, 0], [1, 0], [0, 1]], [[5, 5], [6, 5], [5, 6]]]\n",
        "city P[i in 1..N] = polygon(verts[i])",
    );
    let out = check(&src);
    assert!(
        out.diags
            .iter()
            .all(|d| !d.code.starts_with("E01") && d.code != "W0154"),
        "{}",
        out.render()
    );
    assert!(out.model.is_some(), "{}", out.render());
}

#[test]
fn clockwise_polygon_in_a_data_file_is_turned_around_with_a_warning() {
    let src = model(
        "data verts[N][3][2]\n",
        "forbid F[k in 1..N] = polygon(verts[k])",
    );
    let data = r#"{"verts": [[[0, 0], [0, 1], [1, 0]]]}"#;
    let out = check_bytes("m.tgx", src.as_bytes(), Some(("d.json", data)));
    assert_eq!(codes(&out), ["W0154"], "{}", out.render());
    assert_eq!(
        out.diags[0].message,
        "the vertices of the polygon of `F[1]` are clockwise; they are used in reverse order"
    );
    // without data nothing is known yet
    let out = check(&src);
    assert!(codes(&out).is_empty(), "{}", out.render());
}

// ------------------------------------------------- functionals on forbid sets

#[test]
fn functional_on_a_forbidden_set_is_an_error() {
    let src = "problem p\ndata c[M][2] = [[3, 3]]\ntime t in [0, tf], tf free in [0, 10]\n\
               state x, y\ncontrol u in [-1, 1], v in [-1, 1]\nlabel l = (x, y)\n\
               dynamics { x' = u; y' = v }\ncity A = disk([1, 1], 0.5)\n\
               forbid F[k in 1..M] = disk(c[k], 1)\n\
               subject to { W[A] = 1; T[F[k]] <= 0 for k in 1..M; l(tf) = l(t0) }\n\
               minimize tf - t0\n";
    let out = check(src);
    assert_eq!(codes(&out), ["E0124"], "{}", out.render());
    assert!(out.model.is_none());
    assert_eq!(
        first(&out),
        "error[E0124]: `T[F[..]]`: functionals are not supported on a forbidden set\n  \
         --> m.tgx:10:26\n   |\n \
         9 | forbid F[k in 1..M] = disk(c[k], 1)\n   \
         |        - declared here\n\
         10 | subject to { W[A] = 1; T[F[k]] <= 0 for k in 1..M; l(tf) = l(t0) }\n   \
         |                          ^^^^ declared with `forbid`\n   |\n   \
         = note: a `forbid` set is never entered, so it has no time on task, degree, visit, return or score\n   \
         = help: to measure visits, declare it as a city: `city F = ...`; to keep out of it, drop `T[..]`\n"
    );
}

#[test]
fn clockwise_member_of_a_sized_vertex_table_is_an_error() {
    // `verts[N][V][2]`: the data-sized vertex table the solver loops over
    let src = model(
        "data verts[N][V][2]\n",
        "city C[i in 1..N] = polygon(verts[i])",
    );
    let ok = r#"{"verts": [[[0, 0], [1, 0], [1, 1], [0, 1]], [[5, 5], [6, 5], [6, 6], [5, 6]]]}"#;
    let out = check_bytes("m.tgx", src.as_bytes(), Some(("d.json", ok)));
    assert!(codes(&out).is_empty(), "{}", out.render());
    assert!(out.model.is_some());
    let m = out.model.as_ref().expect("model");
    assert!(matches!(m.sets[0].shape, SetShape::PolygonTable { .. }));
    let bad = r#"{"verts": [[[0, 0], [1, 0], [1, 1], [0, 1]], [[5, 5], [5, 6], [6, 6], [6, 5]]]}"#;
    let out = check_bytes("m.tgx", src.as_bytes(), Some(("d.json", bad)));
    assert_eq!(codes(&out), ["W0154"], "{}", out.render());
    assert_eq!(
        out.diags[0].message,
        "the vertices of the polygon of `C[2]` are clockwise; they are used in reverse order"
    );
    assert_eq!(
        out.diags[0].help.as_deref(),
        Some("list them counter-clockwise in the data: [[6, 5], [6, 6], [5, 6], [5, 5]]")
    );
    let dart = r#"{"verts": [[[0, 0], [2, 0], [1, 0.5], [1, 2]]]}"#;
    let out = check_bytes("m.tgx", src.as_bytes(), Some(("d.json", dart)));
    assert_eq!(codes(&out), ["E0121"], "{}", out.render());
}

#[test]
fn a_shape_whose_data_overflows_is_an_error_at_the_set() {
    // Literal overflows are E0126; one through data values reached the
    // problem build as a 301-digit "cannot build the problem" line.
    let src = model(
        "data r = 1e300\ndata s = 1e300\n",
        "city C = disk([3, 0], r * s)",
    );
    let out = check(&src);
    assert_eq!(codes(&out), ["E0116"], "{}", out.render());
    let d = &out.diags[0];
    assert_eq!(
        d.message,
        "invalid shape for C: its parameters cannot be computed (non-finite value inf from `mul` applied to (1e300, 1e300))"
    );
    let at = src.find("city C").expect("decl") + 5;
    assert_eq!((d.span().start, d.span().end), (at, at + 1));
    assert_eq!(
        d.help.as_deref(),
        Some("check the data values this set uses: they overflow or leave a function's domain")
    );
}

#[test]
fn a_lone_moving_city_gets_no_disjointness_warning() {
    // Nothing to be disjoint from; two moving cities still get W0150.
    let out = check(&model("", "city C = disk([5 - 0.5 * t, 0], 1)"));
    assert!(out.diags.is_empty(), "{}", out.render());
    let out = check(&model(
        "",
        "city C = disk([5 - 0.5 * t, 0], 1)\ncity D = disk([-5, 0], 1)",
    ));
    let w: Vec<&str> = out.diags.iter().map(|d| d.code).collect();
    assert_eq!(w, ["W0150"], "{}", out.render());
    assert!(out.diags[0].message.contains("moves with time"));
}
