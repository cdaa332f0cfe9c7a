//! Every catalog model parses; AST snapshots; targeted AST shape checks.

use std::path::{Path, PathBuf};
use tgx_lang::ast::{self, ExprKind, ItemKind, StmtKind};
use tgx_lang::parse::parse_str;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tgx_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "tgx"))
        .collect();
    v.sort();
    v
}

fn parse_ok(src: &str, name: &str) -> ast::File {
    match parse_str(src) {
        Ok(f) => f,
        Err(d) => panic!("{name}:\n{}", tgx_lang::diag::render(&d, name, src)),
    }
}

const CATALOG: &[&str] = &[
    "battery",
    "cetsp",
    "dtsp",
    "dynamic_tsp",
    "fast_cemtspfn_1",
    "fast_cemtspfn_2",
    "fast_tsp_dwell",
    "itsp",
    "ktsp",
    "op",
    "op_nbd",
    "unicycle_camera",
];

#[test]
fn catalog_is_complete_and_in_sync() {
    for name in CATALOG {
        let ex = root().join("examples").join(format!("{name}.tgx"));
        let ok = root().join("tests/models/ok").join(format!("{name}.tgx"));
        let a = std::fs::read_to_string(&ex).unwrap_or_else(|e| panic!("{}: {e}", ex.display()));
        let b = std::fs::read_to_string(&ok).unwrap_or_else(|e| panic!("{}: {e}", ok.display()));
        assert_eq!(a, b, "{name}: examples/ and tests/models/ok/ differ");
        let data = root().join("examples/data").join(format!("{name}.json"));
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&data).unwrap_or_else(|e| panic!("{}: {e}", data.display())),
        )
        .unwrap();
        assert!(v.is_object(), "{name}.json must be an object");
    }
}

#[test]
fn every_ok_model_parses_snapshot() {
    let files = tgx_files(&root().join("tests/models/ok"));
    assert!(files.len() >= CATALOG.len());
    for f in files {
        let src = std::fs::read_to_string(&f).unwrap();
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        let file = parse_ok(&src, &name);
        assert_eq!(
            file.name.name, name,
            "problem name should match the file name"
        );
        // Snapshots for the catalog; other ok models (added with semantic
        // tests) only have to parse.
        if CATALOG.contains(&name.as_str()) {
            insta::assert_snapshot!(format!("ast_{name}"), ast::dump(&file));
        }
    }
}

#[test]
fn example_data_keys_are_declared_data() {
    // The data file of each example provides exactly the declared data names
    // (sizes such as N are implied by array lengths).
    for name in CATALOG {
        let src = std::fs::read_to_string(root().join(format!("examples/{name}.tgx"))).unwrap();
        let file = parse_ok(&src, name);
        let mut declared: Vec<String> = file
            .items
            .iter()
            .filter_map(|it| match &it.kind {
                ItemKind::Data(ds) => Some(ds.iter().map(|d| d.name.name.clone())),
                _ => None,
            })
            .flatten()
            .collect();
        declared.sort();
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(root().join(format!("examples/data/{name}.json"))).unwrap(),
        )
        .unwrap();
        let mut keys: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        keys.sort();
        assert_eq!(keys, declared, "{name}");
    }
}

fn objective(src: &str) -> String {
    let f = parse_ok(&format!("problem p\nminimize {src}\n"), src);
    match &f.items[0].kind {
        ItemKind::Objective(o) => ast::sx(&o.expr),
        k => panic!("{k:?}"),
    }
}

#[test]
fn operator_precedence_and_associativity() {
    assert_eq!(objective("-x^2"), "(- (^ x 2))");
    assert_eq!(objective("a - b - c"), "(- (- a b) c)");
    assert_eq!(objective("2^3^2"), "(^ 2 (^ 3 2))");
    assert_eq!(objective("2**-x"), "(^ 2 (- x))");
    assert_eq!(objective("a + b * c / d"), "(+ a (/ (* b c) d))");
    assert_eq!(objective("x'^2"), "(^ (' x) 2)");
    assert_eq!(objective("p[1]'"), "(' (idx p 1))");
    assert_eq!(objective("R[C[i]](r)"), "(call (idx R (idx C i)) r)");
    assert_eq!(objective("c[i][2]"), "(idx (idx c i) 2)");
    assert_eq!(objective("c[i, 2]"), "(idx c i 2)");
    assert_eq!(objective("(a)"), "a");
    assert_eq!(objective("(a,)"), "(tuple a)");
    assert_eq!(objective("(a, b)"), "(tuple a b)");
    assert_eq!(objective("[[1, 2], []]"), "[[1 2] []]");
    assert_eq!(objective("|a - |b||"), "(abs (- a (abs b)))");
    assert_eq!(objective("‖w‖ + |x|"), "(+ (norm w) (abs x))");
    assert_eq!(
        objective("∫(f) - integral(g)"),
        "(- (integral f) (integral g))"
    );
    assert_eq!(
        objective("sum(i in 1..N, j in 1..M, a[i, j])"),
        "(sum [i in 1..N, j in 1..M] (idx a i j))"
    );
    assert_eq!(objective("1.5e3 + 7"), "(+ 1500.0 7)");
    assert_eq!(objective("18446744073709551616"), "1.8446744073709552e19");
}

#[test]
fn chained_relations_and_quantifiers() {
    let src = "problem p\npath { -1 <= x3 ≤ 1; y >= 0 for i in 1..N, j in 2..3; x == 1 }\n";
    let f = parse_ok(src, "p");
    let ItemKind::Path(b) = &f.items[0].kind else {
        panic!()
    };
    assert_eq!(b.stmts.len(), 3);
    match &b.stmts[0].kind {
        StmtKind::Rel { first, rest } => {
            assert_eq!(ast::sx(first), "(- 1)");
            assert_eq!(rest.len(), 2);
            assert_eq!(&src[rest[1].op_span.start..rest[1].op_span.end], "≤");
        }
        k => panic!("{k:?}"),
    }
    match &b.stmts[1].kind {
        StmtKind::For { bindings, body } => {
            assert_eq!(bindings.len(), 2);
            assert_eq!(body.len(), 1);
            // the For covers the written statement, the body only the relation
            assert_eq!(
                &src[b.stmts[1].span.start..b.stmts[1].span.end],
                "y >= 0 for i in 1..N, j in 2..3"
            );
            assert_eq!(&src[body[0].span.start..body[0].span.end], "y >= 0");
        }
        k => panic!("{k:?}"),
    }
}

#[test]
fn spans_cover_exactly_the_node_text() {
    let src = "problem p // name\ndata center[N][2] = [[0, 1]],   // trailing comment\n  vmax = 2 /* c */\nstate x in [-1, 1]\n";
    let f = parse_ok(src, "p");
    let text = |s: tgx_lang::Span| &src[s.start..s.end];
    assert_eq!(text(f.name.span), "p");
    let ItemKind::Data(ds) = &f.items[0].kind else {
        panic!()
    };
    assert_eq!(
        text(f.items[0].span),
        "data center[N][2] = [[0, 1]],   // trailing comment\n  vmax = 2"
    );
    assert_eq!(text(ds[0].span), "center[N][2] = [[0, 1]]");
    assert_eq!(text(ds[1].span), "vmax = 2");
    let d0 = ds[0].default.as_ref().unwrap();
    assert_eq!(text(d0.span), "[[0, 1]]");
    let ItemKind::Vars { vars, .. } = &f.items[1].kind else {
        panic!()
    };
    let b = vars[0].bounds.as_ref().unwrap();
    assert_eq!(text(b.span), "in [-1, 1]");
    assert_eq!(text(b.lo.span), "-1");
    match &b.lo.kind {
        ExprKind::Unary { arg, .. } => assert_eq!(text(arg.span), "1"),
        k => panic!("{k:?}"),
    }
}

#[test]
fn sets_and_clauses() {
    let src = "problem p\n\
        city C[i in 1..N] = disk(c[i], r) intersect box(a, b) union { x <= 0 } minus (K[1]) \
        during [ta[i], tb[i]] on (l[1], l[2])\n";
    let f = parse_ok(src, "p");
    let ItemKind::Set(s) = &f.items[0].kind else {
        panic!()
    };
    assert_eq!(
        ast::set_sx(&s.set),
        "(minus (union (intersect (disk (idx c i) r) (box a b)) { x <= 0 }) (idx K 1))"
    );
    assert!(s.on.is_some() && s.during.is_some());
    assert_eq!(s.family.len(), 1);
}

#[test]
fn member_statements_and_labels() {
    let src = "problem p\nlabel l[2] where g(l, x) = 0\nlabel m = footprint(x)\nlabel n[3]\n\
               subject to { l(t0) in C[0]; l(tf) ∈ disk(d, 1) }\nlet f(a, b) = a*b\nlet h = 2\n";
    let f = parse_ok(src, "p");
    let dumped = ast::dump(&f);
    assert!(dumped.contains("label l[2] where"), "{dumped}");
    assert!(dumped.contains("(call g l x) = 0"), "{dumped}");
    assert!(dumped.contains("label m = (call footprint x)"), "{dumped}");
    assert!(dumped.contains("label n[3] @"), "{dumped}");
    assert!(dumped.contains("(call l t0) in (idx C 0)"), "{dumped}");
    assert!(dumped.contains("(call l tf) in (disk d 1)"), "{dumped}");
    assert!(dumped.contains("let f(a, b) = (* a b)"), "{dumped}");
    assert!(dumped.contains("let h = 2 @"), "{dumped}");
}

#[test]
fn top_level_semicolons_are_optional() {
    let a = parse_ok("problem p; state x; control u; minimize x;", "a");
    let b = parse_ok("problem p\nstate x\ncontrol u\nminimize x\n", "b");
    assert_eq!(ast::dump(&a).lines().count(), ast::dump(&b).lines().count());
    assert_eq!(a.items.len(), 3);
}

#[test]
fn number_list_fast_path_matches_general_rules() {
    // The first is one `num_list` token; the comment forces the general
    // `array` rule in the second. Same tree, same spans.
    let fast = "problem p\ndata a = [ 1 , - 2.5,+3e2, 18446744073709551616 ]\n";
    let slow = "problem p\ndata a = [ 1 , - 2.5,+3e2, 18446744073709551616 /**/]\n";
    let get = |src: &str| {
        let f = parse_ok(src, "p");
        let ItemKind::Data(ds) = &f.items[0].kind else {
            panic!()
        };
        ds[0].default.clone().unwrap()
    };
    let (a, b) = (get(fast), get(slow));
    assert_eq!(ast::sx(&a), "[1 (- 2.5) (+ 300.0) 1.8446744073709552e19]");
    assert_eq!(ast::sx(&a), ast::sx(&b));
    let (ExprKind::Array(xa), ExprKind::Array(xb)) = (&a.kind, &b.kind) else {
        panic!()
    };
    for (x, y) in xa.iter().zip(xb) {
        assert_eq!(x.span, y.span);
        assert_eq!(x, y);
    }
    assert_eq!(&fast[xa[1].span.start..xa[1].span.end], "- 2.5");
    assert_eq!(ast::sx(&get("problem p\ndata a = []\n")), "[]");
    // tables: `num_table` token vs the general rule
    let t_fast = get("problem p\ndata a = [[1, -2], [ 3,4 ], []]\n");
    let t_slow = get("problem p\ndata a = [[1, -2], [ 3,4 ], [] /**/]\n");
    assert_eq!(ast::sx(&t_fast), "[[1 (- 2)] [3 4] []]");
    let (ExprKind::Array(ra), ExprKind::Array(rb)) = (&t_fast.kind, &t_slow.kind) else {
        panic!()
    };
    assert_eq!(ra, rb); // rows: same trees and spans (the outer span holds the comment)
                        // overflow is still diagnosed on the fast path
    let d = parse_str("problem p\ndata a = [1, 1e999]\n").unwrap_err();
    assert_eq!(d[0].code, "E0007");
    assert_eq!(d[0].span(), tgx_lang::Span::new(23, 28));
}
