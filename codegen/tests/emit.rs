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

/// Every catalog model (`examples/*.tgx`, discovered from the directory).
fn catalog() -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("examples/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "tgx"))
        .filter_map(|p| Some(p.file_stem()?.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names
}

#[test]
fn snapshots_of_generated_code() {
    let names = catalog();
    assert!(names.len() >= 13, "{names:?}");
    for name in names {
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
    // The emitter never sees the data: one source serves 11 and 80 cities;
    // the data is read and families are iterated at run time by the
    // instantiation tables, which the tape backend shares.
    let m = model("examples/fast_cemtspfn_2.tgx");
    let t = std::time::Instant::now();
    let a = emit::model_source(&m).expect("emit");
    let dt = t.elapsed();
    let lines = a.lines().count();
    eprintln!("fast_cemtspfn_2: {lines} lines of generated code, emitted in {dt:?}");
    let b = emit::model_source(&m).expect("emit");
    assert_eq!(a, b, "emission is deterministic");
    assert!(lines > 100 && lines < 20_000, "{lines}");
    let spec = tgx_codegen::tape::spec(&m).expect("spec");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for (file, cities) in [
        ("examples/data/fast_cemtspfn_2.json", 11),
        ("bench/data/fcemtspfn/fc80.json", 80),
    ] {
        let text = std::fs::read_to_string(root.join(file)).expect("data");
        let data = tgx_runtime::tgraph::Data::from_json_str(&text).expect("json");
        let p = spec.instantiate(&data).expect("instantiates");
        let n: usize = p
            .sets
            .iter()
            .filter(|f| f.role == tgx_runtime::tgraph::SetRole::City)
            .map(|f| f.members.len())
            .sum();
        assert_eq!(n, cities, "{file}");
    }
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
