//! `tgxc`: the T-graph model compiler.
//!
//! `tgxc check FILE [--data FILE] [--message-format human|json]` checks a
//! model (exit 0 when fine, 1 with errors); `tgxc ast FILE` and `tgxc ir
//! FILE` print the syntax tree and the lowered IR for debugging; `tgxc solve
//! FILE [--data DATA] --out DIR` solves and verifies a model for a data set
//! through `tgx_runtime::pipeline` and writes `solution.json`,
//! `trajectory.csv` and `route.svg` (exit codes: [`SOLVE_EXIT_CODES`]);
//! `tgxc build FILE -o DIR` writes a crate of generated Rust.

use clap::{Parser, Subcommand, ValueEnum};
use std::io::Write;
use std::process::ExitCode;
use tgx_lang::driver;

mod solve;

#[derive(Parser)]
#[command(
    name = "tgxc",
    version,
    about = "Compiler for the T-graph modeling language (.tgx)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MessageFormat {
    Human,
    Json,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FormatKind {
    Cetsp,
    Op,
    Ktsp,
}

#[derive(Subcommand)]
enum Command {
    /// Check a model: diagnostics, then a summary of the problem.
    Check {
        /// The model file (.tgx).
        file: String,
        /// A JSON data file: keys are data names, values numbers or arrays.
        #[arg(long)]
        data: Option<String>,
        /// How to print diagnostics.
        #[arg(long, value_enum, default_value = "human")]
        message_format: MessageFormat,
    },
    /// Print the syntax tree (debugging).
    Ast { file: String },
    /// Print the lowered IR (debugging).
    Ir {
        file: String,
        #[arg(long)]
        data: Option<String>,
    },
    /// Solve a model for a data set, verify the answer exactly and write
    /// DIR/solution.json, DIR/trajectory.csv and DIR/route.svg.
    #[command(after_help = SOLVE_EXIT_CODES)]
    Solve {
        /// The model file (.tgx).
        file: String,
        /// The JSON data file (not needed for a model without data).
        #[arg(long)]
        data: Option<String>,
        /// The directory for the solution files (created if missing).
        #[arg(long, default_value = "solution")]
        out: String,
        #[arg(long, value_enum, default_value = "auto")]
        strategy: solve::Strategy,
        /// Mesh step in time units (about one collocation interval per step).
        #[arg(long)]
        step: Option<f64>,
        /// Collocation scheme (default: piecewise-constant; trapezoidal for
        /// the direct strategy on models with cities).
        #[arg(long, value_enum)]
        scheme: Option<solve::SchemeArg>,
        /// SQP step acceptance.
        #[arg(long, value_enum, default_value = "filter")]
        line_search: solve::LineSearchArg,
        /// NLP algorithm: auto (interior point, SQP fallback), SQP
        /// (clarabel QPs) or interior point.
        #[arg(long, value_enum, default_value = "auto")]
        nlp: solve::NlpArg,
        /// Wall-clock limit in seconds (default: 300 for the sequenced
        /// strategy, 120 for the direct one).
        #[arg(long)]
        time_limit: Option<f64>,
        /// Mesh tolerance of models without cities (textbook optimal
        /// control): refine until every interval's relative ODE defect and
        /// integral quadrature error are at most this (default 1e-6).
        #[arg(long)]
        mesh_tol: Option<f64>,
        /// After the first verified route, spend up to this many seconds
        /// re-solving neighbouring visiting orders (2-opt and single-visit
        /// moves, shortest first) and keep the best verified one. Default:
        /// up to 2 times the first solve's NLP iterations (at least 200),
        /// stopping after 8 re-solves in a row without improvement: the
        /// order search's other first order (cities with dwells), then
        /// neighbours up to 24 visits (not with --order); 0: no order
        /// moves.
        #[arg(long, value_name = "SECONDS")]
        improve: Option<f64>,
        /// Visit the cities in this order (sequenced strategy): city
        /// members by name, comma-separated, e.g. `C[3],C[1],C[2]`; cities
        /// left out are not visited as dwell phases.
        #[arg(long, value_name = "NAMES")]
        order: Option<String>,
        /// After the sequenced strategy, polish its verified route with the
        /// direct strategy (one phase, smoothed functionals at the last
        /// width), which may split a dwell across passes; kept when it
        /// verifies better.
        #[arg(long)]
        polish: bool,
        /// Print the SQP iteration log.
        #[arg(long)]
        log: bool,
        /// Print nothing but errors.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Convert a public benchmark instance (CETSP, orienteering, kinematic
    /// TSP) into the data JSON of its example model.
    Convert {
        /// The instance file.
        file: String,
        /// The format; guessed from the path when omitted.
        #[arg(long, value_enum)]
        kind: Option<FormatKind>,
        /// Write the data here instead of standard output.
        #[arg(short, long)]
        out: Option<String>,
    },
    /// Write a Cargo crate of generated Rust for the model (tgx-codegen).
    Build {
        /// The model file (.tgx).
        file: String,
        /// The directory to write the crate into.
        #[arg(short, long)]
        out: String,
        /// Write into a non-empty directory.
        #[arg(long)]
        force: bool,
        /// Depend on the tgx-runtime crate in this directory and on
        /// tgx-problem beside it (`DIR/../problem`), written as paths
        /// relative to the crate; default: this workspace's crates when
        /// found, else the registry versions.
        #[arg(long, value_name = "DIR", conflicts_with = "runtime_version")]
        runtime_path: Option<String>,
        /// Depend on this registry version of tgx-problem and tgx-runtime.
        #[arg(long, value_name = "VER")]
        runtime_version: Option<String>,
    },
}

/// The exit codes of `tgxc solve` and of generated solver binaries
/// (`tgx_runtime::pipeline`).
const SOLVE_EXIT_CODES: &str = "Exit codes:
  0  the NLP converged (optimal or acceptable) and the exact verification passed
  1  model, data or file error (nothing solved)
  2  usage error
  3  finished without a verified answer (infeasible, failed checks, infeasible before solving)
  4  the solve stopped with an error (unsupported construct, evaluation error)
  5  verified answer from an iteration or time limit: feasible, not shown optimal
  6  the objective diverges: the problem looks unbounded";

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check {
            file,
            data,
            message_format,
        } => check(&file, data.as_deref(), message_format),
        Command::Ast { file } => ast(&file),
        Command::Ir { file, data } => ir(&file, data.as_deref()),
        Command::Solve {
            file,
            data,
            out,
            strategy,
            step,
            scheme,
            line_search,
            nlp,
            time_limit,
            mesh_tol,
            improve,
            order,
            polish,
            log,
            quiet,
        } => solve::run(&solve::Args {
            file: &file,
            data: data.as_deref(),
            out: &out,
            strategy,
            step,
            scheme,
            line_search,
            nlp,
            time_limit,
            mesh_tol,
            improve,
            order: order.as_deref(),
            polish,
            log,
            quiet,
        }),
        Command::Convert { file, kind, out } => convert(&file, kind, out.as_deref()),
        Command::Build {
            file,
            out,
            force,
            runtime_path,
            runtime_version,
        } => {
            let mut args = vec![file, "-o".to_string(), out];
            if force {
                args.push("--force".to_string());
            }
            if let Some(p) = runtime_path {
                args.extend(["--runtime-path".to_string(), p]);
            }
            if let Some(v) = runtime_version {
                args.extend(["--runtime-version".to_string(), v]);
            }
            ExitCode::from(tgx_codegen::cli_build(&args) as u8)
        }
    }
}

fn print_diags(out: &driver::Outcome) {
    let text = out.render();
    if !text.is_empty() {
        let _ = write!(std::io::stderr(), "{text}");
    }
}

fn check(file: &str, data: Option<&str>, fmt: MessageFormat) -> ExitCode {
    let out = driver::check_files(file, data);
    let ok = !out.has_errors();
    match fmt {
        MessageFormat::Human => {
            print_diags(&out);
            if let Some(s) = &out.summary {
                print!("{}", s.render());
            } else {
                let n = out
                    .diags
                    .iter()
                    .chain(&out.data_diags)
                    .filter(|d| d.is_error())
                    .count();
                let _ = writeln!(
                    std::io::stderr(),
                    "error: could not check `{file}` due to {n} previous error{}",
                    if n == 1 { "" } else { "s" }
                );
            }
        }
        MessageFormat::Json => {
            // docs/SYNTAX.md: one array of diagnostics (`[]` for a good model).
            println!("{}", out.to_json());
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

fn ast(file: &str) -> ExitCode {
    let bytes = match std::fs::read(file) {
        Ok(b) => b,
        Err(e) => {
            let _ = writeln!(
                std::io::stderr(),
                "error[{}]: cannot read `{file}`: {e}",
                driver::E_IO
            );
            return ExitCode::from(1);
        }
    };
    match tgx_lang::parse::parse_bytes(&bytes) {
        Ok(f) => {
            println!("{f:#?}");
            ExitCode::SUCCESS
        }
        Err(d) => {
            let text = String::from_utf8_lossy(&bytes);
            let _ = write!(
                std::io::stderr(),
                "{}",
                tgx_lang::diag::render(&d, file, &text)
            );
            ExitCode::from(1)
        }
    }
}

fn ir(file: &str, data: Option<&str>) -> ExitCode {
    let out = driver::check_files(file, data);
    print_diags(&out);
    match &out.model {
        Some(m) => {
            print!("{}", m.pretty());
            ExitCode::SUCCESS
        }
        None => ExitCode::from(1),
    }
}

fn convert(file: &str, kind: Option<FormatKind>, out: Option<&str>) -> ExitCode {
    use tgx_formats::Kind;
    let path = std::path::Path::new(file);
    let kind = match kind {
        Some(FormatKind::Cetsp) => Kind::Cetsp,
        Some(FormatKind::Op) => Kind::Op,
        Some(FormatKind::Ktsp) => Kind::Ktsp,
        None => match Kind::of_path(path) {
            Some(k) => k,
            None => {
                let _ = writeln!(
                    std::io::stderr(),
                    "error: cannot tell the format of `{file}` from its path\n  = help: pass --kind cetsp|op|ktsp"
                );
                return ExitCode::from(1);
            }
        },
    };
    let inst = match tgx_formats::read(kind, path) {
        Ok(i) => i,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            return ExitCode::from(1);
        }
    };
    for n in &inst.notes {
        let _ = writeln!(std::io::stderr(), "note: {n}");
    }
    let text = inst.data_json();
    match out {
        Some(o) => {
            if let Err(e) = std::fs::write(o, &text) {
                let _ = writeln!(std::io::stderr(), "error: cannot write `{o}`: {e}");
                return ExitCode::from(1);
            }
            let _ = writeln!(
                std::io::stderr(),
                "{}: {} instance, size {}, model {}",
                inst.name,
                kind.name(),
                inst.size,
                kind.model_path()
            );
        }
        None => print!("{text}"),
    }
    ExitCode::SUCCESS
}
