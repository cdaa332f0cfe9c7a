//! Solution files: `solution.json`, `trajectory.csv` and `route.svg` (issue 5,
//! `tgxc solve --out DIR`).
//!
//! Everything written comes from the solution's interpolant
//! ([`SolutionTrajectory`]) and from the exact verification [`Report`]; the
//! strategy's internal (smoothed) values never appear except in the
//! per-stage log.
//!
//! # `solution.json`
//!
//! ```json
//! {
//!   "problem": "one_city",
//!   "status": "optimal",            // optimal|acceptable|infeasible|iteration_limit|time_limit|failed
//!   "verified": true,
//!   "message": null,                // why it is not verified (null when verified)
//!   "objective": 4.0,               // the exact objective, in the model's sense (see below)
//!   "sense": "minimize",            // or "maximize"
//!   "t0": 0.0, "tf": 4.0,
//!   "strategy": "direct",
//!   "order": [1],                   // 1-based city indices (Member::index), in visiting
//!                                   // order (RunInfo::order, else see visiting_order)
//!   "order_families": ["C"],        // only when there are several city families
//!   "functionals": [{"name": "T[C[1]]", "kind": "T", "family": "C", "city": 1,
//!                    "value": 1.0, "bound": 1.0, "lo": 1.0, "hi": null,
//!                    "holds": true, "check": "T[C[1]] >= 1"}],
//!   "integrals": [{"name": "speed", "value": 4.0}],
//!   "visits": [{"family": "C", "city": 1, "enter": 1.5, "exit": 2.5}],
//!   "solver": {"iterations": 31, "qp_iterations": 280, "wall_s": 0.12,
//!              "residuals": {"primal": 1e-10, "dual": 1e-9, "compl": 1e-10},
//!              "stages": [{"width": 0.5, "status": "optimal", "iterations": 12,
//!                          "objective": 4.1, "exact_objective": 4.0,
//!                          "verified": false, "wall_s": 0.03}],
//!              "timings": {"orders": {"seconds": 0.01, "count": 1},
//!                          "nlp": {"seconds": 0.09, "count": 1}, …}},
//!   "checks": [{"name": "dynamics (…)", "value": 1e-12, "lo": 0.0, "hi": 0.001, "holds": true}],
//!   "trajectory": {"t": [...], "states": {"x1": [...]}, "controls": {"w1": [...]},
//!                  "labels": {"l1": [...]}},
//!   "discrete": {...}               // the exact discrete solution (crate::discrete),
//!                                   // every key: docs/SOLUTION_FORMAT.md
//! }
//! ```
//!
//! [`write_all`] writes the keys in this order ([`to_text`]), each
//! trajectory column on one line.
//!
//! * `objective` is [`Report::objective`] (the exact `J` of the endpoint
//!   kernel, which is always minimised) when [`RunInfo::maximize`] is false,
//!   and `-J` when the model maximises, i.e. the value of the objective as
//!   the model writes it.
//! * A functional's `lo`/`hi` come from endpoint rows that depend on that
//!   functional alone (`c·F_k + b0` between `lo` and `hi`, e.g.
//!   `T[C[i]] >= tau[i]`), converted to bounds on `F_k` by one Newton step
//!   (exact for affine rows). `bound` is `lo` when finite, else `hi`; both are
//!   `null` when no such row exists (e.g. a functional that only enters the
//!   objective or a sum). `holds` is the verification result of those rows
//!   (`true` when there are none); `check` names the row (the last one when
//!   several).
//! * `checks` lists every verification check with its value and bounds.
//! * Non-finite numbers (NaN, ±∞, e.g. an unbounded `lo`) are written as
//!   `null`; in the CSV they are empty fields.
//!
//! # `trajectory.csv`
//! Header `t,<states>,<controls>,<labels>` and the same samples as the JSON
//! (a uniform grid of at least [`MIN_SAMPLES`] points, both ends included).
//!
//! # `route.svg`
//! Cities and forbidden sets from [`Member::geometry`](crate::tgraph::Member)
//! (at `t = 0`; members without geometry are listed in the legend), the
//! route in the cities' label coordinates, visiting-order numbers at the
//! cities, visit entry / exit markers, start and end markers, equal axis
//! scaling and a title with status, `tf` and the verification result.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::{json, Map, Value};

use crate::model::EvalError;
use crate::strategy::Stage;
use crate::tgraph::{FunctionalKind, Geometry, LabelMap, Problem, SetRole};
use crate::verify::{Report, SolutionTrajectory, Trajectory};
use crate::{Solution, Status};

mod svg;
pub use svg::{outline, route_svg};

/// The fewest trajectory samples written.
pub const MIN_SAMPLES: usize = 1000;
/// Samples used by [`write_all`] (1000 uniform intervals).
pub const DEFAULT_SAMPLES: usize = 1001;

/// What the strategy reports besides the solution and its verification.
#[derive(Clone, Debug, Default)]
pub struct RunInfo<'a> {
    /// `"direct"`, `"sequenced"`, ….
    pub strategy: &'a str,
    /// Visiting order as `(family, member)` indices into
    /// [`Problem::sets`]; empty: derived from the report's visits.
    pub order: &'a [(usize, usize)],
    /// End-to-end wall time of the solve, seconds.
    pub wall_s: f64,
    /// Total SQP iterations over all stages.
    pub iterations: usize,
    pub stages: &'a [Stage],
    /// Why the solution is not verified (or another note); when `None` and
    /// the solution is not verified, the failing checks are summarised.
    pub message: Option<String>,
    /// The model maximises: `objective` is written as `-J`.
    pub maximize: bool,
    /// Where the solve's time went (`solver.timings`).
    pub timings: crate::strategy::Timings,
}

/// Paths of the files [`write_all`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Written {
    pub solution_json: PathBuf,
    pub trajectory_csv: PathBuf,
    pub route_svg: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// The solution does not fit the problem (sizes, empty phases, times).
    #[error("solution does not fit the problem: {0}")]
    Shape(String),
    #[error("cannot write {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot draw the route: {0}")]
    Plot(String),
}

/// The status string of `solution.json`.
pub fn status_str(s: Status) -> &'static str {
    match s {
        Status::Optimal => "optimal",
        Status::Acceptable => "acceptable",
        Status::LocallyInfeasible => "infeasible",
        Status::IterationLimit => "iteration_limit",
        Status::TimeLimit => "time_limit",
        Status::NumericalFailure => "failed",
    }
}

/// A JSON number, or `null` when not finite (`-0` is written as `0`).
fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x + 0.0).map_or(Value::Null, Value::Number)
}

/// Keys written first, in this order, wherever they occur; other keys follow
/// in alphabetical order.
const KEY_ORDER: &[&str] = &[
    "problem",
    "status",
    "verified",
    "message",
    "objective",
    "sense",
    "t0",
    "tf",
    "strategy",
    "order",
    "order_families",
    "functionals",
    "integrals",
    "visits",
    "solver",
    "checks",
    "trajectory",
    "name",
    "kind",
    "family",
    "city",
    "value",
    "bound",
    "lo",
    "hi",
    "holds",
    "check",
    "enter",
    "exit",
    "width",
    "iterations",
    "t",
    "states",
    "controls",
    "labels",
];

/// JSON text for people: objects indented with known keys first (summary,
/// then details, the trajectory last),
/// arrays of plain values (the trajectory columns) on one line.
pub fn to_text(v: &Value) -> String {
    let mut out = String::new();
    write_value(&mut out, v, 0);
    out.push('\n');
    out
}

fn write_value(out: &mut String, v: &Value, depth: usize) {
    let pad = |out: &mut String, d: usize| {
        out.push('\n');
        for _ in 0..d {
            out.push_str("  ");
        }
    };
    match v {
        Value::Object(m) if !m.is_empty() => {
            let mut keys: Vec<&String> = m.keys().collect();
            let rank = |k: &str| KEY_ORDER.iter().position(|&o| o == k).unwrap_or(usize::MAX);
            keys.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
            out.push('{');
            for (i, k) in keys.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                pad(out, depth + 1);
                out.push_str(&Value::String((*k).clone()).to_string());
                out.push_str(": ");
                write_value(out, &m[k.as_str()], depth + 1);
            }
            pad(out, depth);
            out.push('}');
        }
        Value::Array(a) if a.iter().any(|x| x.is_array() || x.is_object()) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                pad(out, depth + 1);
                write_value(out, x, depth + 1);
            }
            pad(out, depth);
            out.push(']');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                out.push_str(&x.to_string());
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

fn nums(xs: impl IntoIterator<Item = f64>) -> Value {
    Value::Array(xs.into_iter().map(num).collect())
}

/// Trajectory samples on a uniform grid, rows per time.
#[derive(Clone, Debug, PartialEq)]
pub struct Samples {
    pub t: Vec<f64>,
    /// `x[k]` is the state at `t[k]`.
    pub x: Vec<Vec<f64>>,
    pub u: Vec<Vec<f64>>,
    pub labels: Vec<Vec<f64>>,
}

/// Checks that every phase fits the problem's layout, so that the
/// interpolant can be evaluated without panicking.
fn check_shape(problem: &Problem, solution: &Solution) -> Result<(), OutputError> {
    let (nx, nu, np) = (problem.nx(), problem.nu(), problem.np());
    let bad = |m: String| Err(OutputError::Shape(m));
    if solution.phases.is_empty() {
        return bad("the solution has no phases".into());
    }
    if solution.statics.len() != np {
        return bad(format!(
            "{} statics, the problem has {np}",
            solution.statics.len()
        ));
    }
    for (k, p) in solution.phases.iter().enumerate() {
        if p.t.is_empty() || p.x.len() != p.t.len() || p.u.len() != p.t.len() {
            return bad(format!(
                "phase {k}: {} node times, {} states, {} controls",
                p.t.len(),
                p.x.len(),
                p.u.len()
            ));
        }
        if let Some(j) = p.x.iter().position(|x| x.len() != nx) {
            return bad(format!("phase {k} node {j}: state of length != {nx}"));
        }
        if let Some(j) = p.u.iter().position(|u| u.len() != nu) {
            return bad(format!("phase {k} node {j}: control of length != {nu}"));
        }
        if p.interval_nodes.iter().any(|&i| i >= p.t.len()) {
            return bad(format!("phase {k}: interval node out of range"));
        }
        if !(p.t0.is_finite() && p.tf.is_finite()) {
            return bad(format!("phase {k}: non-finite times {} .. {}", p.t0, p.tf));
        }
    }
    let nl = problem.label_names.len();
    match &problem.label {
        LabelMap::Explicit(b) if b.kernel.nout() != nl || b.kernel.nin() != problem.nv() => {
            return bad(format!(
                "label kernel has {} inputs and {} outputs, expected {} and {nl}",
                b.kernel.nin(),
                b.kernel.nout(),
                problem.nv()
            ));
        }
        LabelMap::Algebraic { first } if first + nl > nu => {
            return bad(format!(
                "algebraic labels at controls {first}..{} of {nu}",
                first + nl
            ));
        }
        _ => {}
    }
    Ok(())
}

/// Samples the solution at `n` (at least [`MIN_SAMPLES`]) uniformly spaced
/// times from `t0` to `tf`, both included.
pub fn sample(problem: &Problem, solution: &Solution, n: usize) -> Result<Samples, OutputError> {
    check_shape(problem, solution)?;
    let tr = SolutionTrajectory { solution };
    let (t0, tf) = (tr.t0(), tr.tf());
    let n = n.max(MIN_SAMPLES);
    let (nx, nu) = (problem.nx(), problem.nu());
    let nl = problem.label_names.len();
    let mut v = vec![0.0; problem.nv()];
    let mut l = vec![0.0; nl];
    let mut s = Samples {
        t: Vec::with_capacity(n),
        x: Vec::with_capacity(n),
        u: Vec::with_capacity(n),
        labels: Vec::with_capacity(n),
    };
    for k in 0..n {
        let t = if k + 1 == n {
            tf
        } else {
            t0 + (tf - t0) * k as f64 / (n - 1) as f64
        };
        tr.point(t, &mut v);
        problem.labels(&v, &mut l)?;
        s.t.push(t);
        s.x.push(v[..nx].to_vec());
        s.u.push(v[nx..nx + nu].to_vec());
        s.labels.push(l.clone());
    }
    Ok(s)
}

fn family_letter(k: &FunctionalKind) -> &'static str {
    match k {
        FunctionalKind::TimeOnTask => "T",
        FunctionalKind::Degree => "D",
        FunctionalKind::Walk => "W",
        FunctionalKind::Return(_) => "R",
    }
}

/// Per functional: `(lo, hi, holds, check name)` from the endpoint rows that
/// depend on that functional alone (see the module docs).
type FunBound = (f64, f64, bool, Option<String>);

fn functional_bounds(
    problem: &Problem,
    solution: &Solution,
    report: &Report,
) -> Result<Vec<FunBound>, OutputError> {
    let nf = problem.functionals.len();
    let mut out: Vec<FunBound> = vec![(f64::NEG_INFINITY, f64::INFINITY, true, None); nf];
    let ep = &problem.endpoint;
    let nb = ep.lo.len();
    let ne = problem.ne();
    if nf == 0 || nb == 0 || report.functionals.len() != nf || ep.f.kernel.nin() != ne {
        return Ok(out);
    }
    // The endpoint input at the solution, with the exact F and Q.
    let tr = SolutionTrajectory { solution };
    let (nx, nu, np) = (problem.nx(), problem.nu(), problem.np());
    let (t0, tf) = (tr.t0(), tr.tf());
    let mut v0 = vec![0.0; problem.nv()];
    let mut v1 = v0.clone();
    tr.point(t0, &mut v0);
    tr.point(tf, &mut v1);
    let mut e = Vec::with_capacity(ne);
    e.push(t0);
    e.extend_from_slice(&v0[..nx]);
    e.push(tf);
    e.extend_from_slice(&v1[..nx]);
    e.extend_from_slice(&report.functionals);
    let mut q = report.integrals.clone();
    q.resize(problem.integrals.len(), 0.0);
    e.extend_from_slice(&q);
    e.extend_from_slice(&v0[nx + nu..nx + nu + np]);
    if e.len() != ne || ep.f.kernel.nout() != nb + 1 {
        return Ok(out);
    }
    let mut b = vec![0.0; nb + 1];
    ep.f.kernel.eval(&e, &ep.f.params, &mut b)?;
    let pat = ep.f.kernel.jac_pattern();
    let mut vals = vec![0.0; pat.nnz()];
    ep.f.kernel.jac(&e, &ep.f.params, &mut vals)?;
    // Non-zero entries per row (dense kernels list structural zeros).
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nb + 1];
    for ((&r, &c), &x) in pat.rows.iter().zip(&pat.cols).zip(&vals) {
        if x != 0.0 && r <= nb {
            match rows[r].iter_mut().find(|(cc, _)| *cc == c) {
                Some(entry) => entry.1 += x,
                None => rows[r].push((c, x)),
            }
        }
    }
    let head = 2 + 2 * nx;
    for r in 0..nb {
        let row = &rows[r + 1];
        if row.len() != 1 || row[0].1 == 0.0 || !row[0].1.is_finite() {
            continue;
        }
        let (c, slope) = row[0];
        if c < head || c >= head + nf {
            continue;
        }
        let k = c - head;
        let f = report.functionals[k];
        let at = |bound: f64| f + (bound - b[r + 1]) / slope;
        let (mut lo, mut hi) = (at(ep.lo[r]), at(ep.hi[r]));
        if slope < 0.0 {
            std::mem::swap(&mut lo, &mut hi);
        }
        let name = ep
            .names
            .get(r)
            .cloned()
            .unwrap_or_else(|| format!("endpoint {r}"));
        let holds = report
            .checks
            .iter()
            .find(|ch| ch.kind == crate::verify::CheckKind::Endpoint { row: r })
            .is_none_or(|ch| ch.holds);
        let o = &mut out[k];
        if lo.is_finite() {
            o.0 = o.0.max(lo);
        }
        if hi.is_finite() {
            o.1 = o.1.min(hi);
        }
        o.2 &= holds;
        o.3 = Some(name);
    }
    Ok(out)
}

/// The visiting order as `(family, member)`: `info.order`, or else each
/// visited city once, ordered by the entry time of its longest visit (a
/// route that merely crosses a city on the way to another does not move it
/// in the order).
pub fn visiting_order(report: &Report, info: &RunInfo) -> Vec<(usize, usize)> {
    if !info.order.is_empty() {
        return info.order.to_vec();
    }
    let mut best: Vec<&crate::verify::Visit> = Vec::new();
    for v in &report.visits {
        match best
            .iter_mut()
            .find(|b| b.family == v.family && b.member == v.member)
        {
            Some(b) => {
                if v.exit - v.enter > b.exit - b.enter {
                    *b = v;
                }
            }
            None => best.push(v),
        }
    }
    best.sort_by(|a, b| a.enter.total_cmp(&b.enter));
    best.iter().map(|v| (v.family, v.member)).collect()
}

fn member_index(problem: &Problem, family: usize, member: usize) -> Value {
    problem
        .sets
        .get(family)
        .and_then(|f| f.members.get(member))
        .map_or(Value::Null, |m| json!(m.index))
}

fn family_name(problem: &Problem, family: usize) -> Value {
    problem
        .sets
        .get(family)
        .map_or(Value::Null, |f| json!(f.name))
}

/// The reason a solution is not verified, from its failing checks.
pub fn failure_summary(report: &Report) -> Option<String> {
    if report.verified {
        return None;
    }
    let f: Vec<String> = report
        .failures()
        .map(|c| {
            format!(
                "{} = {} not in [{}, {}]",
                c.name,
                fmt_num(c.value),
                fmt_num(c.lo),
                fmt_num(c.hi)
            )
        })
        .collect();
    Some(if f.is_empty() {
        "the exact objective is not finite".to_string()
    } else {
        format!("{} check(s) fail: {}", f.len(), f.join("; "))
    })
}

/// A number for messages: 6 significant digits, `inf`/`NaN` spelled out.
fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else if x == 0.0 {
        "0".into()
    } else if (1e-4..1e6).contains(&x.abs()) {
        let digits = (5 - x.abs().log10().floor() as i32).clamp(0, 9) as usize;
        let s = format!("{x:.digits$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        format!("{x:.5e}")
    }
}

/// Builds `solution.json` (see the module docs) with `samples` trajectory
/// points (at least [`MIN_SAMPLES`]).
pub fn solution_json(
    problem: &Problem,
    solution: &Solution,
    report: &Report,
    info: &RunInfo,
    samples: usize,
) -> Result<Value, OutputError> {
    let s = sample(problem, solution, samples)?;
    json_from_samples(problem, solution, report, info, &s)
}

fn json_from_samples(
    problem: &Problem,
    solution: &Solution,
    report: &Report,
    info: &RunInfo,
    s: &Samples,
) -> Result<Value, OutputError> {
    let tr = SolutionTrajectory { solution };
    let column = |rows: &[Vec<f64>], names: &mut dyn Iterator<Item = &String>| {
        let mut m = Map::new();
        for (i, n) in names.enumerate() {
            m.insert(n.clone(), nums(rows.iter().map(|r| r[i])));
        }
        Value::Object(m)
    };
    let trajectory = json!({
        "t": nums(s.t.iter().copied()),
        "states": column(&s.x, &mut problem.states.iter().map(|v| &v.name)),
        "controls": column(&s.u, &mut problem.controls.iter().map(|v| &v.name)),
        "labels": column(&s.labels, &mut problem.label_names.iter()),
    });
    let city_families = problem
        .sets
        .iter()
        .filter(|f| f.role == SetRole::City)
        .count();
    let order = visiting_order(report, info);
    let bounds = functional_bounds(problem, solution, report)?;
    let functionals: Vec<Value> = problem
        .functionals
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let (lo, hi, holds, check) = bounds[k].clone();
            let bound = if lo.is_finite() { lo } else { hi };
            json!({
                "name": f.name,
                "kind": family_letter(&f.kind),
                "family": family_name(problem, f.family),
                "city": member_index(problem, f.family, f.member),
                "value": num(report.functionals.get(k).copied().unwrap_or(f64::NAN)),
                "bound": num(bound),
                "lo": num(lo),
                "hi": num(hi),
                "holds": holds,
                "check": check,
            })
        })
        .collect();
    let integrals: Vec<Value> = problem
        .integrals
        .iter()
        .enumerate()
        .map(|(k, (name, _))| {
            json!({
                "name": name,
                "value": num(report.integrals.get(k).copied().unwrap_or(f64::NAN)),
            })
        })
        .collect();
    let visits: Vec<Value> = report
        .visits
        .iter()
        .map(|v| {
            json!({
                "family": family_name(problem, v.family),
                "city": member_index(problem, v.family, v.member),
                "enter": num(v.enter),
                "exit": num(v.exit),
            })
        })
        .collect();
    let stages: Vec<Value> = info
        .stages
        .iter()
        .map(|st| {
            json!({
                "width": num(st.width),
                "status": status_str(st.status),
                "iterations": st.iterations,
                "objective": num(st.objective),
                "exact_objective": num(st.exact_objective),
                "verified": st.verified,
                "wall_s": num(st.wall.as_secs_f64()),
                "intervals": st.intervals,
                "mesh_error": st.mesh_error.map_or(Value::Null, num),
            })
        })
        .collect();
    let timings: Map<String, Value> = info
        .timings
        .iter()
        .map(|(p, d, n)| {
            (
                p.name().to_string(),
                json!({"seconds": num(d.as_secs_f64()), "count": n}),
            )
        })
        .collect();
    let checks: Vec<Value> = report
        .checks
        .iter()
        .map(|c| {
            json!({
                "name": c.name,
                "value": num(c.value),
                "lo": num(c.lo),
                "hi": num(c.hi),
                "holds": c.holds,
            })
        })
        .collect();
    let message = info.message.clone().or_else(|| failure_summary(report));
    let objective = if info.maximize {
        -report.objective
    } else {
        report.objective
    };
    let r = &solution.residuals;
    let mut doc = Map::new();
    doc.insert("problem".into(), json!(problem.name));
    doc.insert("status".into(), json!(status_str(solution.status)));
    doc.insert("verified".into(), json!(report.verified));
    doc.insert("message".into(), json!(message));
    doc.insert("objective".into(), num(objective));
    doc.insert(
        "sense".into(),
        json!(if info.maximize {
            "maximize"
        } else {
            "minimize"
        }),
    );
    doc.insert("t0".into(), num(tr.t0()));
    doc.insert("tf".into(), num(tr.tf()));
    doc.insert("strategy".into(), json!(info.strategy));
    doc.insert(
        "order".into(),
        Value::Array(
            order
                .iter()
                .map(|&(f, m)| member_index(problem, f, m))
                .collect(),
        ),
    );
    if city_families > 1 {
        doc.insert(
            "order_families".into(),
            Value::Array(
                order
                    .iter()
                    .map(|&(f, _)| family_name(problem, f))
                    .collect(),
            ),
        );
    }
    doc.insert("trajectory".into(), trajectory);
    doc.insert("functionals".into(), Value::Array(functionals));
    doc.insert("integrals".into(), Value::Array(integrals));
    doc.insert("visits".into(), Value::Array(visits));
    doc.insert(
        "solver".into(),
        json!({
            "iterations": info.iterations,
            "qp_iterations": solution.qp_iterations,
            "wall_s": num(info.wall_s),
            "residuals": {"primal": num(r.primal), "dual": num(r.dual), "compl": num(r.compl)},
            "stages": stages,
            "timings": timings,
        }),
    );
    doc.insert("checks".into(), Value::Array(checks));
    doc.insert(
        "discrete".into(),
        crate::discrete::section_or_error(problem, solution),
    );
    Ok(Value::Object(doc))
}

/// A CSV field: shortest round-trip form, exponent form for very small or
/// large magnitudes, empty when not finite.
fn csv_num(out: &mut String, x: f64) {
    if !x.is_finite() {
        return;
    }
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        let _ = write!(out, "{x}");
    } else {
        let _ = write!(out, "{x:e}");
    }
}

fn csv_name(out: &mut String, name: &str) {
    if name.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&name.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(name);
    }
}

/// `trajectory.csv` of the samples: header `t,<states>,<controls>,<labels>`.
pub fn trajectory_csv(problem: &Problem, s: &Samples) -> String {
    let mut out = String::from("t");
    let names = problem
        .states
        .iter()
        .map(|v| &v.name)
        .chain(problem.controls.iter().map(|v| &v.name))
        .chain(&problem.label_names);
    for n in names {
        out.push(',');
        csv_name(&mut out, n);
    }
    out.push('\n');
    for k in 0..s.t.len() {
        csv_num(&mut out, s.t[k]);
        for &x in s.x[k].iter().chain(&s.u[k]).chain(&s.labels[k]) {
            out.push(',');
            csv_num(&mut out, x);
        }
        out.push('\n');
    }
    out
}

/// Writes `DIR/solution.json`, `DIR/trajectory.csv` and `DIR/route.svg`
/// ([`DEFAULT_SAMPLES`] samples), creating `DIR` if missing. Each file is
/// written to a temporary name in `DIR` and renamed into place.
pub fn write_all(
    dir: &Path,
    problem: &Problem,
    solution: &Solution,
    report: &Report,
    info: &RunInfo,
) -> Result<Written, OutputError> {
    let s = sample(problem, solution, DEFAULT_SAMPLES)?;
    let doc = json_from_samples(problem, solution, report, info, &s)?;
    let json = to_text(&doc);
    let csv = trajectory_csv(problem, &s);
    let svg = route_svg(problem, solution, report, info)?;
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let w = Written {
        solution_json: dir.join("solution.json"),
        trajectory_csv: dir.join("trajectory.csv"),
        route_svg: dir.join("route.svg"),
    };
    write_atomic(&w.solution_json, json.as_bytes())?;
    write_atomic(&w.trajectory_csv, csv.as_bytes())?;
    write_atomic(&w.route_svg, svg.as_bytes())?;
    Ok(w)
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Err(e) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ad::Scalar;
    use crate::kernel_ad::{AdFn, AdKernel};
    use crate::model::Pattern;
    use crate::strategy::tests::var;
    use crate::tgraph::*;
    use crate::verify::{verify, Tolerances};
    use crate::{PhaseSolution, Residuals, Scheme};
    use std::sync::Arc;
    use std::time::Duration;

    type F = dyn Fn(&[f64], &[f64], &mut [f64]) + Send + Sync;
    /// A value-only kernel (nothing here asks for its derivatives).
    struct K(usize, usize, usize, Box<F>);
    impl PointFn for K {
        fn nin(&self) -> usize {
            self.0
        }
        fn nparam(&self) -> usize {
            self.1
        }
        fn nout(&self) -> usize {
            self.2
        }
        fn eval(&self, i: &[f64], p: &[f64], o: &mut [f64]) -> Result<(), EvalError> {
            (self.3)(i, p, o);
            Ok(())
        }
        fn jac_pattern(&self) -> Pattern {
            Pattern::new(self.2, self.0)
        }
        fn jac(&self, _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
            Ok(())
        }
        fn hess_pattern(&self) -> Pattern {
            Pattern::new(self.0, self.0)
        }
        fn hess(&self, _: &[f64], _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
            Ok(())
        }
    }
    fn kb(k: K, params: Vec<f64>) -> Bound {
        Bound {
            kernel: Arc::new(k),
            params,
        }
    }

    /// e = [t0, x1, x2, tf, x1, x2, T1, D1, T2, T3, Q] →
    /// [tf - t0; x1(tf); x2(tf); 2 T1 - 1.8; T2 - tau2; 2 - D1].
    struct End;
    impl AdFn for End {
        fn nin(&self) -> usize {
            11
        }
        fn nparam(&self) -> usize {
            1
        }
        fn nout(&self) -> usize {
            6
        }
        fn eval<S: Scalar>(&self, e: &[S], p: &[f64], o: &mut [S]) {
            o[0] = e[3] - e[0];
            o[1] = e[4];
            o[2] = e[5];
            o[3] = e[6] * 2.0 - 1.8;
            o[4] = e[8] - p[0];
            o[5] = S::cst(2.0) - e[7];
        }
    }

    /// v = [x1, x2, w1, w2, t], x' = w; cities C[1] at (2, 0), C[2] at
    /// (2, 2) (disks of radius 0.5), C[3] at (5, 5) without geometry; two
    /// forbidden squares (a box and a polygon geometry).
    pub(super) fn problem(tau2: f64) -> Problem {
        let disk = |v: &[f64], p: &[f64], o: &mut [f64]| {
            o[0] = ((v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2)) / (p[2] * p[2]) - 1.0
        };
        let square = |v: &[f64], p: &[f64], o: &mut [f64]| {
            o[0] = ((v[0] - p[0]).abs() / p[2]).max((v[1] - p[1]).abs() / p[2]) - 1.0
        };
        let city = |index: i64, c: [f64; 2], geometry: Option<Geometry>| Member {
            shape: None,
            index,
            params: vec![c[0], c[1], 0.5],
            window: None,
            geometry,
        };
        let fun = |name: &str, kind, member| Functional {
            name: name.into(),
            kind,
            family: 0,
            member,
        };
        Problem {
            name: "three_legs".into(),
            states: vec![var("x1", -10.0, 10.0), var("x2", -10.0, 10.0)],
            controls: vec![var("w1", -1.0, 1.0), var("w2", -1.0, 1.0)],
            statics: vec![],
            t0: (0.0, 0.0),
            tf: (0.0, 20.0),
            dynamics: kb(
                K(5, 0, 2, Box::new(|v, _, o| o.copy_from_slice(&v[2..4]))),
                vec![],
            ),
            path: vec![],
            label: LabelMap::Explicit(kb(
                K(5, 0, 2, Box::new(|v, _, o| o.copy_from_slice(&v[..2]))),
                vec![],
            )),
            label_names: vec!["l1".into(), "l2".into()],
            sets: vec![
                SetFamily {
                    name: "C".into(),
                    role: SetRole::City,
                    phi: Arc::new(K(5, 3, 1, Box::new(disk))),
                    members: vec![
                        city(
                            1,
                            [2.0, 0.0],
                            Some(Geometry::Ellipse {
                                center: [2.0, 0.0],
                                axes: [0.5, 0.5],
                                angle: 0.0,
                            }),
                        ),
                        city(
                            2,
                            [2.0, 2.0],
                            Some(Geometry::Ellipse {
                                center: [2.0, 2.0],
                                axes: [0.5, 0.5],
                                angle: 0.3,
                            }),
                        ),
                        city(3, [5.0, 5.0], None),
                    ],
                    coords: vec![0, 1],
                    singleton: false,
                },
                SetFamily {
                    name: "F".into(),
                    role: SetRole::Forbidden,
                    phi: Arc::new(K(5, 3, 1, Box::new(square))),
                    members: vec![
                        Member {
                            shape: None,
                            index: 1,
                            params: vec![3.5, 1.0, 0.5],
                            window: None,
                            geometry: Some(Geometry::Box {
                                lo: [3.0, 0.5],
                                hi: [4.0, 1.5],
                            }),
                        },
                        Member {
                            shape: None,
                            index: 2,
                            params: vec![0.5, 3.0, 0.5],
                            window: None,
                            geometry: Some(Geometry::Polygon {
                                vertices: vec![[0.0, 2.5], [1.0, 2.5], [1.0, 3.5], [0.0, 3.5]],
                            }),
                        },
                    ],
                    coords: vec![0, 1],
                    singleton: false,
                },
            ],
            functionals: vec![
                fun("T[C[1]]", FunctionalKind::TimeOnTask, 0),
                fun("D[C[1]]", FunctionalKind::Degree, 0),
                fun("T[C[2]]", FunctionalKind::TimeOnTask, 1),
                fun("T[C[3]]", FunctionalKind::TimeOnTask, 2),
            ],
            integrals: vec![(
                "speed".into(),
                kb(
                    K(5, 0, 1, Box::new(|v, _, o| o[0] = v[2].hypot(v[3]))),
                    vec![],
                ),
            )],
            endpoint: Endpoint {
                f: Bound {
                    kernel: Arc::new(AdKernel(End)),
                    params: vec![tau2],
                },
                lo: vec![0.0, 0.0, 0.0, 0.0, 0.0],
                hi: vec![0.0, 0.0, f64::INFINITY, f64::INFINITY, f64::INFINITY],
                names: vec![
                    "x1(tf) = 0".into(),
                    "x2(tf) = 0".into(),
                    "T[C[1]] >= 0.9".into(),
                    "T[C[2]] >= tau[2]".into(),
                    "D[C[1]] <= 2".into(),
                ],
            },
            hints: Hints::default(),
        }
    }

    /// A trapezoidal phase moving at constant velocity `w` from `x0`.
    fn leg(t0: f64, tf: f64, x0: [f64; 2], w: [f64; 2]) -> PhaseSolution {
        let n = 5;
        let t: Vec<f64> = (0..n)
            .map(|k| t0 + (tf - t0) * k as f64 / (n - 1) as f64)
            .collect();
        let x = t
            .iter()
            .map(|&s| vec![x0[0] + w[0] * (s - t0), x0[1] + w[1] * (s - t0)])
            .collect();
        PhaseSolution {
            scheme: Scheme::Trapezoidal,
            t: t.clone(),
            x,
            u: vec![w.to_vec(); n],
            xdot: vec![w.to_vec(); n],
            integrals: vec![],
            t0,
            tf,
            interval_nodes: (0..n).collect(),
            defect_multipliers: vec![],
        }
    }

    /// (0,0) → (2,0) → (2,2) → (0,0) at unit speed, in three phases.
    pub(super) fn solution() -> Solution {
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let tf = 4.0 + 2.0 * std::f64::consts::SQRT_2;
        Solution {
            status: Status::Optimal,
            objective: tf,
            phases: vec![
                leg(0.0, 2.0, [0.0, 0.0], [1.0, 0.0]),
                leg(2.0, 4.0, [2.0, 0.0], [0.0, 1.0]),
                leg(4.0, tf, [2.0, 2.0], [-d, -d]),
            ],
            statics: vec![],
            iterations: 17,
            qp_iterations: 123,
            residuals: Residuals::default(),
            endpoint_multipliers: vec![],
            wall: Duration::from_millis(20),
        }
    }

    pub(super) fn report(p: &Problem, s: &Solution) -> Report {
        verify(
            p,
            &SolutionTrajectory { solution: s },
            &Tolerances::default(),
        )
        .unwrap()
    }

    fn stages() -> Vec<Stage> {
        vec![Stage {
            width: 0.5,
            status: Status::Acceptable,
            iterations: 17,
            objective: 6.9,
            exact_objective: 6.83,
            verified: false,
            wall: Duration::from_millis(20),
            intervals: 40,
            mesh_error: None,
        }]
    }

    const TF: f64 = 4.0 + 2.0 * std::f64::consts::SQRT_2;

    #[test]
    fn solution_json_has_the_documented_fields() {
        let p = problem(0.9);
        let s = solution();
        let r = report(&p, &s);
        assert!(r.verified, "{:?}", r.failures().collect::<Vec<_>>());
        let st = stages();
        let mut timings = crate::strategy::Timings::default();
        timings.add(crate::strategy::Phase::Nlp, Duration::from_millis(20));
        let info = RunInfo {
            strategy: "direct",
            wall_s: 0.25,
            iterations: 17,
            stages: &st,
            timings,
            ..RunInfo::default()
        };
        let j = solution_json(&p, &s, &r, &info, 10).unwrap();
        assert_eq!(
            j["solver"]["timings"]["nlp"]["seconds"].as_f64(),
            Some(0.02)
        );
        assert_eq!(j["solver"]["timings"]["nlp"]["count"], 1);
        assert!(j["solver"]["timings"].get("verify").is_none());
        assert_eq!(j["status"], "optimal");
        assert_eq!(j["verified"], true);
        assert_eq!(j["message"], Value::Null);
        assert_eq!(j["sense"], "minimize");
        assert!((j["objective"].as_f64().unwrap() - TF).abs() < 1e-12);
        assert_eq!(j["t0"].as_f64(), Some(0.0));
        assert_eq!(j["tf"].as_f64(), Some(TF));
        assert_eq!(j["strategy"], "direct");
        // Derived from the visits: C[1] entered at 1.5, C[2] at 3.5.
        assert_eq!(j["order"], json!([1, 2]));
        assert!(j.get("order_families").is_none());
        // Trajectory: at least 1000 uniform samples, ends exact, monotone.
        let tr = &j["trajectory"];
        let t: Vec<f64> = tr["t"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(t.len(), MIN_SAMPLES);
        assert_eq!(t[0], 0.0);
        assert_eq!(*t.last().unwrap(), TF);
        assert!(t.windows(2).all(|w| w[1] > w[0]));
        let h = TF / (MIN_SAMPLES - 1) as f64;
        assert!(t.windows(2).all(|w| (w[1] - w[0] - h).abs() < 1e-12));
        for key in ["x1", "x2"] {
            assert_eq!(tr["states"][key].as_array().unwrap().len(), t.len());
        }
        // Values equal the interpolant (and the known route).
        let traj = SolutionTrajectory { solution: &s };
        let mut v = vec![0.0; 5];
        for k in [0, 137, 500, 731, 999] {
            traj.point(t[k], &mut v);
            assert_eq!(tr["states"]["x1"][k].as_f64(), Some(v[0]));
            assert_eq!(tr["states"]["x2"][k].as_f64(), Some(v[1]));
            assert_eq!(tr["controls"]["w1"][k].as_f64(), Some(v[2]));
            assert_eq!(tr["controls"]["w2"][k].as_f64(), Some(v[3]));
            assert_eq!(tr["labels"]["l1"][k].as_f64(), Some(v[0]));
            assert_eq!(tr["labels"]["l2"][k].as_f64(), Some(v[1]));
        }
        // t = 1 on the first leg: x = (1, 0), w = (1, 0).
        let k = t.iter().position(|&s| s > 1.0).unwrap();
        assert!((tr["states"]["x1"][k].as_f64().unwrap() - t[k]).abs() < 1e-12);
        assert_eq!(tr["controls"]["w1"][k].as_f64(), Some(1.0));
        // Functionals with the bounds read off the endpoint rows.
        let f = j["functionals"].as_array().unwrap();
        assert_eq!(f.len(), 4);
        assert_eq!(f[0]["name"], "T[C[1]]");
        assert_eq!(f[0]["kind"], "T");
        assert_eq!(f[0]["city"], 1);
        assert!((f[0]["value"].as_f64().unwrap() - 1.0).abs() < 1e-9);
        assert!((f[0]["bound"].as_f64().unwrap() - 0.9).abs() < 1e-12);
        assert_eq!(f[0]["hi"], Value::Null);
        assert_eq!(f[0]["check"], "T[C[1]] >= 0.9");
        assert_eq!(f[1]["kind"], "D");
        assert_eq!(f[1]["value"].as_f64(), Some(2.0));
        assert_eq!(f[1]["lo"], Value::Null);
        assert_eq!(f[1]["hi"].as_f64(), Some(2.0));
        assert_eq!(f[1]["bound"].as_f64(), Some(2.0));
        assert!((f[2]["bound"].as_f64().unwrap() - 0.9).abs() < 1e-12);
        assert_eq!(f[3]["value"].as_f64(), Some(0.0));
        assert_eq!(f[3]["bound"], Value::Null);
        assert_eq!(f[3]["check"], Value::Null);
        assert!(f.iter().all(|x| x["holds"] == true));
        assert!((j["integrals"][0]["value"].as_f64().unwrap() - TF).abs() < 1e-9);
        // Visits.
        let vis = j["visits"].as_array().unwrap();
        assert_eq!(vis.len(), 2);
        assert_eq!(vis[0]["city"], 1);
        assert_eq!(vis[0]["family"], "C");
        assert!((vis[0]["enter"].as_f64().unwrap() - 1.5).abs() < 1e-9);
        assert!((vis[0]["exit"].as_f64().unwrap() - 2.5).abs() < 1e-9);
        assert_eq!(vis[1]["city"], 2);
        assert!((vis[1]["enter"].as_f64().unwrap() - 3.5).abs() < 1e-9);
        // Solver log and checks.
        assert_eq!(j["solver"]["iterations"], 17);
        assert_eq!(j["solver"]["wall_s"].as_f64(), Some(0.25));
        assert_eq!(j["solver"]["stages"][0]["status"], "acceptable");
        assert_eq!(j["solver"]["stages"][0]["wall_s"].as_f64(), Some(0.02));
        let checks = j["checks"].as_array().unwrap();
        assert_eq!(checks.len(), r.checks.len());
        let c = checks.iter().find(|c| c["name"] == "x1 >= lo").unwrap();
        assert_eq!(c["lo"].as_f64(), Some(-10.0));
        assert_eq!(c["hi"], Value::Null); // +inf
    }

    #[test]
    fn failures_given_orders_and_maximisation_are_written() {
        let p = problem(1.5);
        let s = solution();
        let r = report(&p, &s);
        assert!(!r.verified);
        let order = [(0, 1), (0, 0)];
        let info = RunInfo {
            strategy: "sequenced",
            order: &order,
            maximize: true,
            ..RunInfo::default()
        };
        let j = solution_json(&p, &s, &r, &info, DEFAULT_SAMPLES).unwrap();
        assert_eq!(j["verified"], false);
        assert_eq!(j["order"], json!([2, 1]));
        assert!((j["objective"].as_f64().unwrap() + TF).abs() < 1e-12);
        assert_eq!(j["sense"], "maximize");
        let msg = j["message"].as_str().unwrap();
        assert_eq!(
            msg,
            "1 check(s) fail: T[C[2]] >= tau[2] = -0.5 not in [0, inf]"
        );
        let f = &j["functionals"][2];
        assert_eq!(f["holds"], false);
        assert!((f["bound"].as_f64().unwrap() - 1.5).abs() < 1e-12);
        assert_eq!(j["functionals"][0]["holds"], true);
        let failed: Vec<_> = j["checks"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["holds"] == false)
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(failed, ["T[C[2]] >= tau[2]"]);
        assert_eq!(
            j["trajectory"]["t"].as_array().unwrap().len(),
            DEFAULT_SAMPLES
        );
        // The plot says so, naming the failing check.
        let svg = route_svg(&p, &s, &r, &info).unwrap();
        assert!(svg.contains("NOT verified (sequenced)"));
        assert!(svg.contains("1 verification check(s) fail:"));
        assert!(svg.contains("  T[C[2]] &gt;= tau[2]"));
        // An explicit message wins.
        let info = RunInfo {
            message: Some("time budget too small".into()),
            ..RunInfo::default()
        };
        let j = solution_json(&p, &s, &r, &info, 0).unwrap();
        assert_eq!(j["message"], "time budget too small");
    }

    #[test]
    fn non_finite_numbers_become_null() {
        let p = problem(0.9);
        let s = solution();
        let mut r = report(&p, &s);
        r.objective = f64::NAN;
        r.checks[0].value = f64::INFINITY;
        r.functionals[3] = f64::NEG_INFINITY;
        r.verified = false;
        let mut st = stages();
        st[0].objective = f64::NAN;
        let info = RunInfo {
            stages: &st,
            wall_s: f64::INFINITY,
            ..RunInfo::default()
        };
        let j = solution_json(&p, &s, &r, &info, 0).unwrap();
        assert_eq!(j["objective"], Value::Null);
        assert_eq!(j["checks"][0]["value"], Value::Null);
        assert_eq!(j["functionals"][3]["value"], Value::Null);
        assert_eq!(j["solver"]["stages"][0]["objective"], Value::Null);
        assert_eq!(j["solver"]["wall_s"], Value::Null);
        assert_eq!(
            j["message"], "the exact objective is not finite",
            "all checks hold, so the reason is the objective"
        );
        let text = serde_json::to_string(&j).unwrap();
        let lower = text.to_lowercase();
        assert!(!lower.contains("nan") && !lower.contains("inf"), "{text}");
        // The text parses back as JSON.
        let back: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, j);
        // CSV fields: empty when not finite, exponent form for tiny numbers.
        let mut out = String::new();
        for x in [f64::NAN, 1.5, 1e-20, f64::NEG_INFINITY, -3e17, 0.0] {
            csv_num(&mut out, x);
            out.push(',');
        }
        assert_eq!(out, ",1.5,1e-20,,-3e17,0,");
        let f: Vec<String> = [0.1 + 0.2, -2.5e-7, 123456.0, 1.0 / 3.0, -0.0]
            .map(fmt_num)
            .into();
        assert_eq!(f, ["0.3", "-2.50000e-7", "123456", "0.333333", "0"]);
        assert_eq!(num(-0.0).to_string(), "0.0");
    }

    #[test]
    fn csv_has_the_header_and_the_same_samples() {
        let mut p = problem(0.9);
        p.label_names[1] = "l,2".into();
        let s = solution();
        let smp = sample(&p, &s, 1200).unwrap();
        let csv = trajectory_csv(&p, &smp);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "t,x1,x2,w1,w2,l1,\"l,2\"");
        assert_eq!(lines.len(), 1 + 1200);
        let row: Vec<f64> = lines[1 + 600]
            .split(',')
            .map(|f| f.parse().unwrap())
            .collect();
        assert_eq!(row.len(), 7);
        assert_eq!(row[0], smp.t[600]);
        assert_eq!(row[1], smp.x[600][0]);
        assert_eq!(row[4], smp.u[600][1]);
        assert_eq!(row[6], smp.labels[600][1]);
        let last: Vec<f64> = lines[1200].split(',').map(|f| f.parse().unwrap()).collect();
        assert_eq!(last[0], TF);
        assert!(last[1].abs() < 1e-12 && last[2].abs() < 1e-12);
    }

    #[test]
    fn derived_order_keeps_each_city_once_at_its_longest_visit() {
        use crate::verify::Visit;
        let visit = |member, enter, exit| Visit {
            family: 0,
            member,
            enter,
            exit,
        };
        let r = Report {
            objective: 0.0,
            functionals: vec![],
            integrals: vec![],
            // City 0 crossed briefly first, its dwell comes after city 1.
            visits: vec![visit(0, 0.5, 0.6), visit(1, 1.0, 2.0), visit(0, 3.0, 4.0)],
            checks: vec![],
            verified: true,
        };
        assert_eq!(
            visiting_order(&r, &RunInfo::default()),
            vec![(0, 1), (0, 0)]
        );
        let given = [(0, 0), (0, 1)];
        let info = RunInfo {
            order: &given,
            ..RunInfo::default()
        };
        assert_eq!(visiting_order(&r, &info), given.to_vec());
    }

    #[test]
    fn write_all_writes_three_files_atomically() {
        let p = problem(0.9);
        let s = solution();
        let r = report(&p, &s);
        let base = std::env::temp_dir().join(format!("tgx-output-{}", std::process::id()));
        let dir = base.join("nested").join("out");
        let _ = std::fs::remove_dir_all(&base);
        let w = write_all(&dir, &p, &s, &r, &RunInfo::default()).unwrap();
        assert_eq!(w.solution_json, dir.join("solution.json"));
        let text = std::fs::read_to_string(&w.solution_json).unwrap();
        let json: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(
            json["trajectory"]["t"].as_array().unwrap().len(),
            DEFAULT_SAMPLES
        );
        // The written text is the document, with the summary first and the
        // trajectory columns on one line each.
        let doc = solution_json(&p, &s, &r, &RunInfo::default(), DEFAULT_SAMPLES).unwrap();
        assert!(json == doc, "the written file differs from solution_json");
        assert!(text.starts_with("{\n  \"problem\": \"three_legs\",\n  \"status\": \"optimal\","));
        assert!(text.find("\"checks\"").unwrap() < text.find("\"trajectory\"").unwrap());
        assert!(text.lines().count() < 400, "{} lines", text.lines().count());
        let csv = std::fs::read_to_string(&w.trajectory_csv).unwrap();
        assert_eq!(csv.lines().count(), DEFAULT_SAMPLES + 1);
        let svg = std::fs::read_to_string(&w.route_svg).unwrap();
        assert!(svg.starts_with("<svg"));
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["route.svg", "solution.json", "trajectory.csv"]);
        // A directory that is a file: the error names the path.
        let file = base.join("plain");
        std::fs::write(&file, "x").unwrap();
        let err = write_all(&file, &p, &s, &r, &RunInfo::default()).unwrap_err();
        assert!(matches!(err, OutputError::Io { .. }));
        assert!(
            err.to_string().contains(&file.display().to_string()),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn solutions_that_do_not_fit_are_errors_not_panics() {
        let p = problem(0.9);
        let r = report(&p, &solution());
        let mut s = solution();
        s.phases.clear();
        let err = solution_json(&p, &s, &r, &RunInfo::default(), 0).unwrap_err();
        assert_eq!(
            err.to_string(),
            "solution does not fit the problem: the solution has no phases"
        );
        let mut s = solution();
        s.phases[1].u[3] = vec![1.0];
        let err = route_svg(&p, &s, &r, &RunInfo::default()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "solution does not fit the problem: phase 1 node 3: control of length != 2"
        );
    }

    // End to end: the one-city dwell problem of the strategy tests, solved
    // by the seeded direct strategy and written out.
    #[test]
    fn a_solved_one_city_dwell_is_written_verified() {
        let p = crate::strategy::tests::one_city();
        let mut opts = crate::strategy::DirectOptions::default();
        opts.solve.scheme = Scheme::Trapezoidal;
        let (out, order) = crate::strategy::solve_direct_seeded(&p, &opts, 0.05, 0.7).unwrap();
        let iterations = out.stages.iter().map(|s| s.iterations).sum();
        let info = RunInfo {
            strategy: "direct",
            order: &order,
            wall_s: out.stages.iter().map(|s| s.wall.as_secs_f64()).sum(),
            iterations,
            stages: &out.stages,
            ..RunInfo::default()
        };
        let dir = std::env::temp_dir().join(format!("tgx-output-e2e-{}", std::process::id()));
        let w = write_all(&dir, &p, &out.solution, &out.report, &info).unwrap();
        let j: Value =
            serde_json::from_str(&std::fs::read_to_string(&w.solution_json).unwrap()).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(j["verified"], true, "{}", j["message"]);
        assert!(matches!(
            j["status"].as_str(),
            Some("optimal" | "acceptable")
        ));
        let tf = j["tf"].as_f64().unwrap();
        assert!((tf - 4.0).abs() < 1e-3, "tf = {tf}");
        assert!((j["objective"].as_f64().unwrap() - tf).abs() < 1e-12);
        assert_eq!(j["order"], json!([1]));
        assert_eq!(
            j["solver"]["stages"].as_array().unwrap().len(),
            out.stages.len()
        );
        assert_eq!(j["solver"]["iterations"], iterations);
        let f = &j["functionals"][0];
        assert!(f["value"].as_f64().unwrap() >= 1.0 - 1e-6);
        assert!((f["bound"].as_f64().unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(f["holds"], true);
        // Start and end at the depot, dwelling in the city in between.
        let x1 = j["trajectory"]["states"]["x1"].as_array().unwrap();
        assert!(x1[0].as_f64().unwrap().abs() < 1e-6);
        assert!(x1[x1.len() - 1].as_f64().unwrap().abs() < 1e-6);
        let v = &j["visits"][0];
        let stay = v["exit"].as_f64().unwrap() - v["enter"].as_f64().unwrap();
        assert!(stay >= 1.0 - 1e-6, "{stay}");
    }
}
