//! Checks one model file (and data file) like `tgxc check`, without
//! building the CLI: `cargo run -p tgx-lang --example check_file -- M [D]`.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(model) = args.first() else {
        eprintln!("usage: check_file MODEL [DATA]");
        std::process::exit(2);
    };
    let t = std::time::Instant::now();
    let out = tgx_lang::driver::check_files(model, args.get(1).map(|s| s.as_str()));
    let dt = t.elapsed();
    eprint!("{}", out.render());
    if let Some(s) = &out.summary {
        print!("{}", s.render());
    }
    eprintln!("checked in {:.3} s", dt.as_secs_f64());
    std::process::exit(if out.has_errors() { 1 } else { 0 });
}
