//! The converted data feeds the example models: the front end checks it and
//! the tape backend builds a problem from it.

mod common;

use common::{benchmarks, root};
use std::path::Path;
use tgx_codegen::tape;
use tgx_formats::*;
use tgx_runtime::tgraph::{Geometry, SetRole};

fn model_text(kind: Kind) -> String {
    let p = root().join(kind.model_path());
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Error codes (and the rendered text) of checking the example model of
/// `inst` against its converted data.
fn check(inst: &Instance) -> (Vec<String>, String) {
    let src = model_text(inst.kind);
    let json = inst.data_json();
    let out = tgx_lang::driver::check_bytes(
        inst.kind.model_path(),
        src.as_bytes(),
        Some((&format!("{}.json", inst.name), &json)),
    );
    let codes = out
        .diags
        .iter()
        .chain(&out.data_diags)
        .filter(|d| d.is_error())
        .map(|d| d.code.to_string())
        .collect();
    (codes, out.render())
}

/// What the tape problem looks like.
#[derive(Debug)]
struct Built {
    name: String,
    cities: usize,
    tf: (f64, f64),
    first_city: Option<Geometry>,
    nx: usize,
    nu: usize,
}

/// Builds the tape problem of the example model for the converted data.
/// The model is checked without data (so the data-dependent geometry
/// checks of the front end do not run) and the data go to the runtime.
fn tape_problem(inst: &Instance) -> Result<Built, String> {
    let src = model_text(inst.kind);
    let out = tgx_lang::driver::check_bytes(inst.kind.model_path(), src.as_bytes(), None);
    let Some(m) = out.model else {
        return Err(out.render());
    };
    let file = tgx_lang::data::parse_data("data.json", &inst.data_json()).map_err(|e| e.message)?;
    let p = tape::problem_from_data(&m, &tape::data_of_file(&file)).map_err(|e| e.to_string())?;
    Ok(Built {
        name: p.name.clone(),
        cities: p
            .sets
            .iter()
            .filter(|s| matches!(s.role, SetRole::City))
            .map(|s| s.members.len())
            .sum(),
        tf: p.tf,
        first_city: p
            .sets
            .iter()
            .find(|s| matches!(s.role, SetRole::City))
            .and_then(|s| s.members.first())
            .and_then(|m| m.geometry.clone()),
        nx: p.nx(),
        nu: p.nu(),
    })
}

fn read(kind: Kind, rel: &str) -> Instance {
    let p = benchmarks().join(rel);
    let r = match kind {
        Kind::Cetsp => read_cetsp(&p),
        Kind::Op => read_op(&p),
        Kind::Ktsp => read_ktsp(&p),
    };
    r.unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn op_and_ktsp_data_check_and_build() {
    for (kind, rel) in [
        (Kind::Op, "op/chao64/chao_set_64_1_15.txt"),
        (Kind::Op, "op/chao66/chao_set_66_1_130.txt"),
        (Kind::Ktsp, "ktsp/Tsiligirides2_025.txt"),
        (Kind::Ktsp, "ktsp/Tsiligirides3_400.txt"),
    ] {
        let inst = read(kind, rel);
        let (codes, text) = check(&inst);
        assert!(codes.is_empty(), "{rel}:\n{text}");
        let b = tape_problem(&inst).unwrap_or_else(|e| panic!("{rel}: {e}"));
        assert_eq!(b.name, kind.name());
        assert_eq!(b.cities, inst.size, "{rel}");
        match kind {
            Kind::Op => {
                assert_eq!((b.nx, b.nu), (2, 2));
                assert_eq!(b.tf.0, f64::NEG_INFINITY);
            }
            _ => {
                assert_eq!((b.nx, b.nu), (4, 2));
                assert_eq!(b.tf, (0.0, inst.data["tfmax"].as_f64().unwrap_or(-1.0)));
            }
        }
    }
}

#[test]
fn cetsp_data_checks_with_overlapping_disks_allowed() {
    for rel in [
        "cetsp/2D/rotatingDiamonds1.txt",
        "cetsp/RND/team1_100.txt",
        "cetsp/2D/bubbles9.txt",
    ] {
        let inst = read(Kind::Cetsp, rel);
        // Neighbouring disks overlap in every CETSP file; the I-TSP only
        // asks that each disk be visited (W = 1), so the front end warns
        // (W0153) instead of rejecting the overlap (E0114).
        let (codes, text) = check(&inst);
        assert!(codes.is_empty(), "{rel}: errors\n{text}");
        let b = tape_problem(&inst).unwrap_or_else(|e| panic!("{rel}: {e}"));
        assert_eq!(b.name, "cetsp");
        assert_eq!(b.cities, inst.size, "{rel}");
        // Two controls plus the epigraph control of ∫‖w‖.
        assert_eq!((b.nx, b.nu), (2, 3));
        assert_eq!(b.tf, (1.0, 1.0));
        let c = &inst.data["center"][0];
        let r = inst.data["radius"][0].as_f64().unwrap_or(f64::NAN);
        let want = Geometry::Ellipse {
            center: [
                c[0].as_f64().unwrap_or(f64::NAN),
                c[1].as_f64().unwrap_or(f64::NAN),
            ],
            axes: [r, r],
            angle: 0.0,
        };
        assert_eq!(b.first_city, Some(want), "{rel}");
    }
}

#[test]
fn cetsp_radius_zero_targets_are_rejected_by_the_front_end() {
    // pcb442rdmRad has 28 targets of radius 0 (rat195rdmRad 2): converted
    // faithfully, rejected by the front end with E0116.
    let inst = read(Kind::Cetsp, "cetsp/RND/pcb442rdmRad.txt");
    let (codes, text) = check(&inst);
    assert!(codes.iter().any(|c| c == "E0116"), "{text}");
    assert!(codes.iter().all(|c| c == "E0116"), "{text}");
    assert!(text.contains("error[E0116]: invalid shape for C[3]: radius 0 is not positive"));
    let b = tape_problem(&inst);
    eprintln!("pcb442rdmRad tape: {b:?}");
    assert!(
        b.is_ok(),
        "the runtime does not look at radii when instantiating"
    );
}

#[test]
fn example_data_files_are_in_the_converter_format() {
    // The example data take exactly the names the converter writes, and
    // check cleanly with their model.
    for (kind, rel) in [
        (Kind::Cetsp, "cetsp/2D/rotatingDiamonds1.txt"),
        (Kind::Op, "op/chao64/chao_set_64_1_15.txt"),
        (Kind::Ktsp, "ktsp/Tsiligirides1_100.txt"),
    ] {
        let inst = read(kind, rel);
        let path = root().join(format!("examples/data/{}.json", kind.name()));
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
        let keys = |v: &serde_json::Value| -> Vec<String> {
            let mut k: Vec<String> = v
                .as_object()
                .map(|m| m.keys().cloned().collect())
                .unwrap_or_default();
            k.sort();
            k
        };
        assert_eq!(keys(&v), keys(&inst.data), "{}", path.display());
        let ex = Instance {
            name: kind.name().into(),
            kind,
            data: v,
            best_known: None,
            size: 0,
            notes: Vec::new(),
        };
        let (codes, out) = check(&ex);
        assert!(codes.is_empty(), "{}:\n{out}", path.display());
        assert!(tape_problem(&ex).is_ok(), "{}", path.display());
    }
}

#[test]
fn examples_and_test_copies_agree() {
    for kind in [Kind::Cetsp, Kind::Op, Kind::Ktsp] {
        let a = model_text(kind);
        let b =
            std::fs::read_to_string(root().join(format!("tests/models/ok/{}.tgx", kind.name())))
                .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(a, b, "{}", kind.name());
    }
    assert!(Path::new(&root().join("examples/cetsp.tgx")).is_file());
}
