//! Scratch: solve a catalog model with the direct strategy (lead's probe).
use tgx_runtime::strategy::{solve_direct_seeded, DirectOptions};
use tgx_runtime::tgraph::Data;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let src = std::fs::read_to_string(&args[1]).unwrap();
    let m = match tgx_codegen::scaffold::check_source(&src) {
        Ok(m) => m,
        Err(d) => panic!("{d:?}"),
    };
    let spec = tgx_codegen::tape::spec(&m).unwrap();
    let data = Data::from_json_str(&std::fs::read_to_string(&args[2]).unwrap()).unwrap();
    let p = spec.instantiate(&data).unwrap();
    let hints = tgx_runtime::strategy::guess::infer_hints(&p).unwrap();
    eprintln!("hints {hints:?}");
    let step: f64 = args.get(3).map_or(0.1, |s| s.parse().unwrap());
    let mut opts = DirectOptions::default();
    opts.solve.verbose = args.get(4).is_some();
    opts.solve.scheme = tgx_runtime::Scheme::Trapezoidal;
    let t = std::time::Instant::now();
    let (out, order) = solve_direct_seeded(&p, &opts, step, 0.7).unwrap();
    eprintln!("order {order:?}");
    for s in &out.stages {
        eprintln!("{s:?}");
    }
    eprintln!(
        "tf = {} verified = {} wall = {:?}",
        out.solution.phases[0].tf,
        out.report.verified,
        t.elapsed()
    );
    for c in out.report.failures() {
        eprintln!("FAIL {c:?}");
    }
}
