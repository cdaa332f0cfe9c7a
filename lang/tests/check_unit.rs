//! Small end-to-end checks of the semantic pass on inline models.

use tgx_lang::driver::check_bytes;
use tgx_lang::lower::{did_you_mean, edit_distance};

#[test]
fn edit_distance_and_suggestions() {
    assert_eq!(edit_distance("kitten", "sitting"), 3);
    assert_eq!(edit_distance("", "ab"), 2);
    assert_eq!(did_you_mean("radus", ["radius", "center"]), Some("radius"));
    assert_eq!(did_you_mean("zzz", ["radius", "center"]), None);
}

const BASE: &str = "problem p\ntime t in [0, tf], tf free\nstate x1, x2\ncontrol u1, u2\nlabel l[2] = (x1, x2)\ndynamics { x1' = u1; x2' = u2 }\n";

fn codes(src: &str, data: Option<&str>) -> Vec<&'static str> {
    let out = check_bytes("m.tgx", src.as_bytes(), data.map(|d| ("d.json", d)));
    out.diags
        .iter()
        .chain(&out.data_diags)
        .map(|d| d.code)
        .collect()
}

#[test]
fn inline_defaults_are_checked_without_a_data_file() {
    let src = format!(
        "{BASE}data c[N][2] = [[0, 0], [1, 0]], r[N] = [0.6, 0.6]\ncity C[i in 1..N] = disk(c[i], r[i])\nminimize tf - t0\n"
    );
    assert_eq!(codes(&src, None), ["E0114"]);
    // a data file overrides the defaults
    assert!(codes(&src, Some(r#"{"c": [[0, 0], [3, 0]], "r": [1, 1]}"#)).is_empty());
}

#[test]
fn explicit_size_must_agree() {
    let src = format!(
        "{BASE}data c[N][2], r[N]\ncity C[i in 1..N] = disk(c[i], r[i])\nminimize tf - t0\n"
    );
    let out = check_bytes(
        "m.tgx",
        src.as_bytes(),
        Some(("d.json", r#"{"N": 3, "c": [[0, 0], [5, 0]], "r": [1, 1]}"#)),
    );
    let text = out.render();
    assert!(
        text.contains("error[E0110]: data `c` has the wrong shape: expected [3][2], got [2][2]"),
        "{text}"
    );
    assert!(text.contains("= note: N = 3 is given explicitly"), "{text}");
}

#[test]
fn size_must_be_an_integer() {
    let src = format!("{BASE}data c[N][2]\nminimize tf - t0\n");
    assert_eq!(
        codes(&src, Some(r#"{"N": 2.5, "c": [[0, 0], [5, 0]]}"#)),
        ["E0116"]
    );
}

#[test]
fn good_model_summary_counts() {
    let src = format!(
        "{BASE}path {{ u1^2 + u2^2 <= 1 }}\ndata c[N][2], r[N], tau[N]\ncity C[i in 1..N] = disk(c[i], r[i])\nforbid F = box((10, 10), (11, 11))\nsubject to {{ T[C[i]] >= tau[i] for i in 1..N; l(t0) = 0; l(tf) = l(t0) }}\nminimize tf - t0\n"
    );
    let out = check_bytes(
        "m.tgx",
        src.as_bytes(),
        Some((
            "d.json",
            r#"{"c": [[0, 0], [5, 0], [0, 5]], "r": [1, 1, 1], "tau": [1, 1, 1]}"#,
        )),
    );
    assert!(!out.has_errors(), "{}", out.render());
    let s = out.summary.expect("summary");
    assert_eq!((s.nx, s.nu, s.np, s.nl), (2, 2, 0, 2));
    assert_eq!(
        (s.city_sets, s.cities, s.forbid_sets, s.forbids),
        (1, Some(3), 1, Some(1))
    );
    assert_eq!(s.functionals, 1);
    assert_eq!(
        (s.path, s.constraints, s.constraint_instances),
        (1, 5, Some(7))
    );
    assert_eq!(s.objective, "minimize tf - t0");
    // f = (u1, u2): 2 nonzeros; [f; g] adds d(u1^2 + u2^2)/du: 4
    assert_eq!((s.dyn_jac_nnz, s.cont_jac_nnz), (2, 4));
    // Hessian of λ g: diagonal in u1, u2
    assert_eq!(s.hess_nnz, 2);
}

#[test]
fn no_panic_on_odd_inputs() {
    for src in [
        "problem p\n",
        "problem p\nminimize x\n",
        "problem p\ntime t in [0, 1]\nstate x\ndynamics { x' = x' }\nminimize x(tf)\n",
        "problem p\ntime t in [0, 1]\nstate x\ndynamics { x' = 1 }\nlet f(a) = f(a)\nminimize f(1)\n",
        "problem p\ntime t in [0, 1]\nstate x[0]\nminimize 0\n",
        "problem p\ntime t in [0, 1]\ndata d[N]\nstate x\ndynamics { x' = sum(i in 1..N, d[i]) }\nminimize x(tf)\n",
    ] {
        let out = check_bytes("m.tgx", src.as_bytes(), None);
        let _ = out.render();
    }
}

#[test]
fn many_cities_check_quickly() {
    // 50 000 disjoint disks on a grid, as inline data
    let n = 50_000;
    let mut c = String::from("[");
    let mut r = String::from("[");
    for k in 0..n {
        if k > 0 {
            c.push(',');
            r.push(',');
        }
        c.push_str(&format!("[{}, {}]", (k % 250) * 3, (k / 250) * 3));
        r.push('1');
    }
    c.push(']');
    r.push(']');
    let data = format!("{{\"c\": {c}, \"r\": {r}}}");
    let src = format!(
        "{BASE}data c[N][2], r[N]\ncity C[i in 1..N] = disk(c[i], r[i])\nminimize tf - t0\n"
    );
    let t = std::time::Instant::now();
    let out = check_bytes("m.tgx", src.as_bytes(), Some(("d.json", &data)));
    assert!(!out.has_errors(), "{}", out.render());
    assert_eq!(out.summary.expect("summary").cities, Some(n));
    assert!(t.elapsed().as_secs_f64() < 20.0, "{:?}", t.elapsed());
}
