//! `solve-catalog MODEL DATA.json [options]`: the generated solver binary
//! of `tgxc build` for any catalog model compiled into this crate
//! (`MODEL` as in [`tgx_codegen_demo::catalog::JOBS`], e.g.
//! `examples/op.tgx`). The same `tgx_runtime::pipeline::binary_run` that
//! every generated `main.rs` calls; one binary so the workspace build
//! compiles the generated code of the whole catalog once.

use std::process::ExitCode;
use tgx_codegen_demo::catalog::JOBS;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(model) = args.next() else {
        eprintln!("usage: solve-catalog MODEL DATA.json [options]");
        return ExitCode::from(2);
    };
    let Some(&(_, job)) = JOBS.iter().find(|(m, _)| *m == model) else {
        eprintln!("error: `{model}` is not a generated catalog model");
        return ExitCode::from(2);
    };
    ExitCode::from(tgx_runtime::pipeline::binary_run(args, job))
}
