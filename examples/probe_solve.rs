//! Development probe until `tgxc solve` exists (issue 5): solve a catalog
//! model with the seeded direct strategy through the tape backend and print
//! the stages and the exact verification.
//!
//! `cargo run --release --example probe_solve -- MODEL.tgx DATA.json [STEP] [verbose]`
use tgx_runtime::strategy::sequenced::{solve_sequenced, SequencedOptions};
use tgx_runtime::strategy::{solve_direct_seeded, DirectOptions};
use tgx_runtime::tgraph::Data;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: probe_solve MODEL.tgx DATA.json [STEP] [verbose]".into());
    }
    let src = std::fs::read_to_string(&args[1])?;
    let m = tgx_codegen::scaffold::check_source(&src)
        .map_err(|d| format!("{}: {} diagnostics; run `tgxc check`", args[1], d.len()))?;
    let spec = tgx_codegen::tape::spec(&m)?;
    let data = Data::from_json_str(&std::fs::read_to_string(&args[2])?)?;
    let p = spec.instantiate(&data)?;
    let step: f64 = match args.get(3) {
        Some(s) => s.parse()?,
        None => 0.1,
    };
    let mut opts = DirectOptions::default();
    opts.solve.verbose = args.get(4).is_some();
    opts.solve.scheme = tgx_runtime::Scheme::Trapezoidal;
    let t = std::time::Instant::now();
    let (out, order) = if std::env::var("TGX_STRATEGY").as_deref() == Ok("sequenced") {
        let mut so = SequencedOptions {
            step,
            ..SequencedOptions::default()
        };
        so.solve.verbose = opts.solve.verbose;
        if std::env::var("TGX_SCHEME").as_deref() == Ok("trap") {
            so.solve.scheme = tgx_runtime::Scheme::Trapezoidal;
        }
        let r = solve_sequenced(&p, &so)?;
        (r.outcome, r.order)
    } else {
        solve_direct_seeded(&p, &opts, step, 0.7)?
    };
    eprintln!("order {order:?}");
    for s in &out.stages {
        eprintln!("{s:?}");
    }
    eprintln!(
        "tf = {} verified = {} wall = {:?}",
        out.solution.phases.last().map_or(f64::NAN, |p| p.tf),
        out.report.verified,
        t.elapsed()
    );
    for c in out.report.failures() {
        eprintln!("FAIL {c:?}");
    }
    Ok(())
}
