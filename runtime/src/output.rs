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
//!   "discrete": {...},              // the exact discrete solution (crate::discrete),
//!                                   // every key: docs/SOLUTION_FORMAT.md
//!   "costates": {...}               // costate estimates, Hamiltonian (crate::costate)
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
    doc.insert(
        "costates".into(),
        crate::costate::section(problem, solution),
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
mod tests;
