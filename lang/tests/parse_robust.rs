//! Bad input: whatever bytes arrive, the parser returns a model or at least
//! one diagnostic with a span inside the input — never a panic, a stack
//! overflow or a hang.

use proptest::prelude::*;
use std::time::{Duration, Instant};
use tgx_lang::diag::{render, Diagnostic};
use tgx_lang::parse::{parse_bytes, parse_str, MAX_NESTING};

/// Parse and check the contract; returns the diagnostics (empty on success).
fn check(src: &[u8]) -> Vec<Diagnostic> {
    match parse_bytes(src) {
        Ok(_) => Vec::new(),
        Err(diags) => {
            assert!(!diags.is_empty(), "Err without diagnostics");
            for d in &diags {
                let s = d.span();
                assert!(
                    s.start <= s.end && s.end <= src.len(),
                    "span {s:?} outside input of {} bytes: {d:?}",
                    src.len()
                );
            }
            // Rendering must not panic either.
            let text = render(&diags, "f.tgx", &String::from_utf8_lossy(src));
            assert!(text.contains(diags[0].code));
            diags
        }
    }
}

fn codes(d: &[Diagnostic]) -> Vec<&'static str> {
    d.iter().map(|d| d.code).collect()
}

#[test]
fn empty_and_blank_files() {
    assert_eq!(codes(&check(b"")), ["E0012"]);
    assert_eq!(codes(&check(b"  \n\t\r\n")), ["E0012"]);
    assert_eq!(codes(&check(b"// only a comment")), ["E0012"]);
    assert_eq!(codes(&check(b"\xEF\xBB\xBF")), ["E0012"]); // a BOM alone
}

#[test]
fn invalid_utf8_reports_the_byte_offset() {
    let d = check(b"problem p\nstate x\xff\xfe\n");
    assert_eq!(codes(&d), ["E0001"]);
    assert_eq!(d[0].span().start, 17);
    assert!(d[0].message.contains("byte offset 17"), "{}", d[0].message);
    // truncated multi-byte sequence at the end
    let d = check(b"problem p \xe2\x89");
    assert_eq!(d[0].span().start, 10);
    assert_eq!(d[0].span().end, 12);
}

#[test]
fn nul_and_control_bytes() {
    let d = check(b"problem p\0\nstate x\x07\n");
    assert_eq!(codes(&d), ["E0002", "E0002"]);
    assert_eq!(d[0].span().start, 9);
    assert!(d[0].message.contains("NUL"));
    // inside a comment a NUL is harmless
    assert!(check(b"problem p // \0\n").is_empty());
    // many of them: bounded number of diagnostics
    let many = [b"problem p ".as_slice(), &[0u8; 10_000]].concat();
    let d = check(&many);
    assert!(d.len() <= 10, "{}", d.len());
}

fn nested(open: &str, close: &str, n: usize) -> String {
    format!(
        "problem p\nminimize {}x{}\n",
        open.repeat(n),
        close.repeat(n)
    )
}

#[test]
fn deep_nesting_is_diagnosed() {
    for (o, c) in [
        ("(", ")"),
        ("[", "]"),
        ("{", "}"),
        ("|", "|"),
        ("‖", "‖"),
        ("(|", "|)"),
    ] {
        let d = check(nested(o, c, 100_000).as_bytes());
        assert_eq!(codes(&d), ["E0003"], "{o}");
    }
    let braces = format!(
        "problem p\npath {}{}\n",
        "{".repeat(100_000),
        "}".repeat(100_000)
    );
    assert_eq!(codes(&check(braces.as_bytes())), ["E0003"]);
    // unbalanced too
    let open_only = format!("problem p\nminimize {}", "(".repeat(100_000));
    assert_eq!(codes(&check(open_only.as_bytes())), ["E0003"]);
    let close_only = format!("problem p\nminimize x{}", ")".repeat(100_000));
    assert_eq!(codes(&check(close_only.as_bytes())), ["E0006"]);
}

#[test]
fn nesting_just_under_the_limit_parses() {
    // Runs on the test harness's thread (2 MiB stack): the limit must be
    // safe there, in debug builds, for pest and the AST builder alike.
    let n = MAX_NESTING - 1;
    assert!(check(nested("(", ")", n).as_bytes()).is_empty());
    assert!(check(nested("[", "]", n).as_bytes()).is_empty());
    assert!(check(nested("|", "|", n).as_bytes()).is_empty());
    assert!(check(nested("sin(", ")", n).as_bytes()).is_empty());
    let sets = format!(
        "problem p\ncity C = {}disk(c, 1){}\n",
        "(".repeat(n),
        ")".repeat(n)
    );
    assert!(check(sets.as_bytes()).is_empty());
    let implicit = format!(
        "problem p\ncity C = {}x <= 1{}\n",
        "{ (0, 0) in ".repeat(n / 2),
        " }".repeat(n / 2)
    );
    // `{ (0,0) in { ... } }` nests implicit sets and tuples
    let _ = check(implicit.as_bytes());
    assert!(!check(nested("(", ")", MAX_NESTING + 1).as_bytes()).is_empty());
}

#[test]
fn long_operator_chains() {
    let n = 200_000;
    let neg = format!("problem p\nminimize {}x\n", "-".repeat(n));
    assert_eq!(codes(&check(neg.as_bytes())), ["E0009"]);
    let pow = format!("problem p\nminimize x{}\n", "^x".repeat(n));
    assert_eq!(codes(&check(pow.as_bytes())), ["E0009"]);
    let primes = format!("problem p\nminimize x{}\n", "'".repeat(n));
    assert_eq!(codes(&check(primes.as_bytes())), ["E0009"]);
    let sum = format!("problem p\nminimize x{}\n", " + x".repeat(n));
    assert_eq!(codes(&check(sum.as_bytes())), ["E0009"]);
    let union = format!("problem p\ncity C = A{}\n", " union A".repeat(n / 4));
    assert_eq!(codes(&check(union.as_bytes())), ["E0009"]);
    // a few hundred terms are fine
    let ok = format!("problem p\nminimize x{}\n", " + x^2".repeat(500));
    assert!(check(ok.as_bytes()).is_empty());
}

#[test]
fn a_line_with_200k_names() {
    let names: Vec<String> = (0..200_000).map(|i| format!("x{i}")).collect();
    let src = format!("problem p\nstate {}\n", names.join(", "));
    let t = Instant::now();
    let f = parse_str(&src).expect("parses");
    let el = t.elapsed();
    match &f.items[0].kind {
        tgx_lang::ast::ItemKind::Vars { vars, .. } => assert_eq!(vars.len(), 200_000),
        k => panic!("{k:?}"),
    }
    assert!(el < Duration::from_secs(20), "{el:?}");
    // the same names as one bad line: one diagnostic
    let bad = format!("problem p\nstate {}\n", names.join(" "));
    assert_eq!(codes(&check(bad.as_bytes())), ["E0004"]);
}

#[test]
fn numbers_that_overflow() {
    let d = check(b"problem p\ndata a = 1e309, b = 1e308, c = 1e-400\n");
    assert_eq!(codes(&d), ["E0007"]);
    assert_eq!(d[0].span(), tgx_lang::Span::new(19, 24));
    let digits = format!("problem p\ndata a = {}\n", "9".repeat(400));
    assert_eq!(codes(&check(digits.as_bytes())), ["E0007"]);
    // big integers that still fit a float are fine
    assert!(check(b"problem p\ndata a = 99999999999999999999999\n").is_empty());
}

#[test]
fn unterminated_constructs() {
    assert_eq!(codes(&check(b"problem p\ndynamics {\n")), ["E0005"]);
    assert_eq!(codes(&check(b"problem p\nminimize f(x")), ["E0005"]);
    assert_eq!(codes(&check(b"problem p\n/* no end")), ["E0010"]);
    assert_eq!(codes(&check(b"problem p\nminimize |x")), ["E0004"]);
    assert_eq!(codes(&check(b"problem p\nminimize")), ["E0004"]);
    assert_eq!(codes(&check(b"problem")), ["E0004"]);
}

/// A model with `n` cities given inline.
pub fn big_model(n: usize) -> String {
    let mut s = String::from("problem big\ndata center[N][2] = [");
    for i in 0..n {
        let (x, y) = (
            (i * 7919 % 10007) as f64 * 0.1,
            (i * 104729 % 10009) as f64 * 0.1,
        );
        s.push_str(&format!("[{x:.3}, {y:.3}], "));
    }
    s.push_str("]\ndata radius[N] = [");
    for i in 0..n {
        s.push_str(&format!("{:.3}, ", 0.01 + (i % 7) as f64 * 0.001));
    }
    s.push_str(
        "]\ntime t in [0, tf], tf free\nstate p[2]\ncontrol w[2]\nlabel l[2] = p\n\
         dynamics { p' = w }\npath { norm2(w) <= 1 }\n\
         city C[i in 1..N] = disk(center[i], radius[i])\n\
         subject to { W[C[i]] = 1 for i in 1..N; l(tf) = l(t0) }\nminimize tf - t0\n",
    );
    s
}

#[test]
fn fifty_thousand_cities() {
    let src = big_model(50_000);
    let t = Instant::now();
    let f = parse_str(&src).expect("parses");
    let el = t.elapsed();
    match &f.items[0].kind {
        tgx_lang::ast::ItemKind::Data(ds) => match &ds[0].default.as_ref().unwrap().kind {
            tgx_lang::ast::ExprKind::Array(rows) => assert_eq!(rows.len(), 50_000),
            k => panic!("{k:?}"),
        },
        k => panic!("{k:?}"),
    }
    // Release builds take ~0.1-0.3 s (see the bench); this bound only
    // catches a complexity blow-up in the (slower) test profile.
    assert!(el < Duration::from_secs(20), "{el:?}");
}

// ---------------------------------------------------------------- proptest

const TOKENS: &[&str] = &[
    "problem",
    "p",
    "time",
    "t",
    "in",
    "[",
    "]",
    "(",
    ")",
    "{",
    "}",
    ",",
    ";",
    "tf",
    "free",
    "state",
    "control",
    "static",
    "data",
    "label",
    "let",
    "dynamics",
    "path",
    "subject",
    "to",
    "city",
    "forbid",
    "minimize",
    "maximize",
    "for",
    "on",
    "during",
    "where",
    "sum",
    "integral",
    "∫",
    "union",
    "intersect",
    "minus",
    "\\",
    "x",
    "x1",
    "T",
    "C",
    "i",
    "N",
    "1",
    "2.5",
    "1e400",
    "..",
    "'",
    "=",
    "<=",
    ">=",
    "<",
    ">",
    "≤",
    "+",
    "-",
    "*",
    "/",
    "^",
    "|",
    "‖",
    "//",
    "/*",
    "*/",
    "\n",
    " ",
    "\0",
    "disk",
    "∈",
];

fn token_soup() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(TOKENS), 0..80).prop_map(|v| v.join(" "))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        check(&bytes);
    }

    #[test]
    fn random_token_sequences_never_panic(src in token_soup()) {
        check(src.as_bytes());
        // and with a valid header, so the parser gets further
        check(format!("problem p\n{src}").as_bytes());
    }

    #[test]
    fn mutated_catalog_models_never_panic(
        which in 0usize..3,
        cut in 0usize..2000,
        insert in prop::sample::select(TOKENS),
    ) {
        let name = ["fast_cemtspfn_1", "unicycle_camera", "op_nbd"][which];
        let path = format!("{}/../examples/{name}.tgx", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(path).unwrap();
        let mut at = cut.min(src.len());
        while !src.is_char_boundary(at) {
            at -= 1;
        }
        let mutated = format!("{}{insert}{}", &src[..at], &src[at..]);
        check(mutated.as_bytes());
        // truncation
        check(&src.as_bytes()[..at]);
    }
}
