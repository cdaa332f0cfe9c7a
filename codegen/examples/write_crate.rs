//! `cargo run -p tgx-codegen --example write_crate -- MODEL.tgx DIR [--force]`:
//! what `tgxc build` does, without building the CLI (for measurements).

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let t = std::time::Instant::now();
    let code = tgx_codegen::cli_build(&args_with_out(args));
    eprintln!("generated in {:?}", t.elapsed());
    std::process::ExitCode::from(code as u8)
}

/// `MODEL DIR [--force]` → `MODEL -o DIR [--force]`.
fn args_with_out(args: Vec<String>) -> Vec<String> {
    let mut out = Vec::new();
    let mut positional = 0;
    for a in args {
        if !a.starts_with('-') {
            positional += 1;
            if positional == 2 {
                out.push("-o".to_string());
            }
        }
        out.push(a);
    }
    out
}
