//! The emitter: snapshots of the generated code for the catalog models,
//! code size independent of the data, `build_crate` behaviour.

mod common;

use tgx_codegen::emit;
use tgx_codegen::scaffold::check_source;

fn model(name: &str) -> tgx_lang::ir::Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(name);
    let src = std::fs::read_to_string(&path).expect("model file");
    check_source(&src).unwrap_or_else(|d| panic!("{name}: {d:?}"))
}

#[test]
fn snapshots_of_generated_code() {
    for name in [
        "fast_cemtspfn_1",
        "fast_cemtspfn_2",
        "dtsp",
        "itsp",
        "op",
        "battery",
        "unicycle_camera",
        "fast_tsp_dwell",
        "op_nbd",
        "cetsp",
        "ktsp",
        "dynamic_tsp",
    ] {
        let file = format!("examples/{name}.tgx");
        let m = model(&file);
        let src = emit::model_source(&m).unwrap_or_else(|e| panic!("{file}: {e}"));
        // The text parses as Rust and contains no unsafe code.
        assert!(syn::parse_file(&src).is_ok(), "{file}");
        assert!(!src.contains("unsafe"), "{file}");
        insta::assert_snapshot!(name, src);
    }
}

#[test]
fn code_size_does_not_depend_on_the_data() {
    // The emitter never sees the data: the same source serves 11 and 80
    // cities; the data is read and families are iterated at run time.
    let m = model("examples/fast_cemtspfn_2.tgx");
    let t = std::time::Instant::now();
    let a = emit::model_source(&m).expect("emit");
    let dt = t.elapsed();
    let lines = a.lines().count();
    eprintln!("fast_cemtspfn_2: {lines} lines of generated code, emitted in {dt:?}");
    let b = emit::model_source(&m).expect("emit");
    assert_eq!(a, b, "emission is deterministic");
    assert!(lines > 100 && lines < 20_000, "{lines}");
}

#[test]
fn module_names_are_sanitised() {
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/models/keywords.tgx"),
    )
    .expect("model");
    let m = check_source(&src).expect("checks");
    assert_eq!(emit::module_name(&m), "type_");
    let code = emit::model_source(&m).expect("emit");
    assert!(code.contains("pub mod type_ {"));
    assert!(syn::parse_file(&code).is_ok());
}

#[test]
fn build_crate_writes_only_into_its_directory_and_refuses_non_empty() {
    let base = std::env::temp_dir().join(format!("tgx-codegen-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let dir = base.join("crate");
    let model =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/fast_cemtspfn_2.tgx");
    tgx_codegen::build_crate(&model, &dir, false).expect("first build");
    for f in ["Cargo.toml", "src/lib.rs", "src/main.rs", "model.tgx"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let entries: Vec<_> = std::fs::read_dir(&base).expect("base").collect();
    assert_eq!(entries.len(), 1, "nothing written next to the crate");
    let err = tgx_codegen::build_crate(&model, &dir, false).expect_err("non-empty");
    assert!(matches!(err, tgx_codegen::Error::NotEmpty(_)), "{err}");
    tgx_codegen::build_crate(&model, &dir, true).expect("overwrite");
    let lib = std::fs::read_to_string(dir.join("src/lib.rs")).expect("lib");
    assert!(lib.contains("pub use fast_cemtspfn_2::*;"));
    let _ = std::fs::remove_dir_all(&base);
}
