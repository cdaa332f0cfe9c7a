//! The tape backend: a checked model evaluated in-process.
//!
//! Every kernel of the [`crate::plan`] becomes a [`TapeFn`]: three
//! [`tgx_sym::Tape`]s (value, Jacobian values, Hessian values) behind
//! [`PointFn`]. The same [`spec::Spec`] tables the emitter writes as Rust
//! are instantiated with the instance's data, so both backends build the
//! same [`Problem`].

use crate::plan::{self, KDef, Options};
use crate::support::{self, MaxOverSet};
use crate::Error;
use std::sync::{Arc, Mutex};
use tgx_lang::ir::{self, Graph, Instance};
use tgx_problem::model::{EvalError, Pattern};
use tgx_problem::tgraph::{spec, Data, DataError, Kernel, PointFn, Problem};
use tgx_sym::{Tape, Workspace};

/// A kernel evaluated by tapes.
pub struct TapeFn {
    name: String,
    nin: usize,
    nparam: usize,
    nout: usize,
    value: Tape,
    jac: Tape,
    hess: Tape,
    jac_pattern: Pattern,
    hess_pattern: Pattern,
    ws: Mutex<Scratch>,
}

#[derive(Default)]
struct Scratch {
    value: Workspace,
    jac: Workspace,
    hess: Workspace,
    params: Vec<f64>,
}

/// The runtime pattern of a symbolic one.
pub(crate) fn pattern(p: &tgx_sym::Pattern) -> Pattern {
    Pattern {
        nrows: p.nrows(),
        ncols: p.ncols(),
        rows: p.rows().iter().map(|&r| r as usize).collect(),
        cols: p.cols().iter().map(|&c| c as usize).collect(),
    }
}

impl TapeFn {
    /// Compiles the three tapes of a kernel.
    pub fn new(g: &Graph, k: &KDef) -> TapeFn {
        TapeFn {
            name: k.name.clone(),
            nin: k.nin,
            nparam: k.nparam,
            nout: k.outputs.len(),
            value: Tape::compile(g, &k.outputs),
            jac: Tape::compile(g, &k.jac),
            hess: Tape::compile(g, &k.hess),
            jac_pattern: pattern(&k.jac_pattern),
            hess_pattern: pattern(&k.hess_pattern),
            ws: Mutex::new(Scratch::default()),
        }
    }

    /// The kernel's name in the plan (`dynamics`, `path`, …).
    pub fn name(&self) -> &str {
        &self.name
    }

    fn err(&self, what: &str, e: impl std::fmt::Display) -> EvalError {
        EvalError {
            function: format!("{} ({what})", self.name),
            message: e.to_string(),
        }
    }

    fn check(&self, what: &str, input: &[f64], params: &[f64]) -> Result<(), EvalError> {
        if input.len() != self.nin {
            return Err(self.err(
                what,
                format!("input has length {}, expected {}", input.len(), self.nin),
            ));
        }
        if params.len() != self.nparam {
            return Err(self.err(
                what,
                format!(
                    "params have length {}, expected {}",
                    params.len(),
                    self.nparam
                ),
            ));
        }
        Ok(())
    }

    fn scratch(&self) -> std::sync::MutexGuard<'_, Scratch> {
        // A poisoned lock only means another thread panicked mid-evaluation;
        // the scratch space holds no invariant worth refusing over.
        self.ws.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl PointFn for TapeFn {
    fn nin(&self) -> usize {
        self.nin
    }
    fn nparam(&self) -> usize {
        self.nparam
    }
    fn nout(&self) -> usize {
        self.nout
    }
    fn eval(&self, input: &[f64], params: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        self.check("value", input, params)?;
        let mut s = self.scratch();
        self.value
            .eval(&mut s.value, input, params, out)
            .map_err(|e| self.err("value", e))
    }
    fn jac_pattern(&self) -> Pattern {
        self.jac_pattern.clone()
    }
    fn jac(&self, input: &[f64], params: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        self.check("jacobian", input, params)?;
        let mut s = self.scratch();
        self.jac
            .eval(&mut s.jac, input, params, vals)
            .map_err(|e| self.err("jacobian", e))
    }
    fn hess_pattern(&self) -> Pattern {
        self.hess_pattern.clone()
    }
    fn hess(
        &self,
        input: &[f64],
        params: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        self.check("hessian", input, params)?;
        if lambda.len() != self.nout {
            return Err(self.err(
                "hessian",
                format!("lambda has length {}, expected {}", lambda.len(), self.nout),
            ));
        }
        let mut guard = self.scratch();
        let s = &mut *guard;
        s.params.clear();
        s.params.extend_from_slice(params);
        s.params.extend_from_slice(lambda);
        self.hess
            .eval(&mut s.hess, input, &s.params, vals)
            .map_err(|e| self.err("hessian", e))
    }
}

/// The kernels and tables of a model, with tapes: instantiate once per
/// data set with [`ModelSpec::instantiate`].
///
/// The runtime's [`spec::Spec`] plus what it cannot describe yet
/// (set functions that are a max over a data-sized loop, completed by
/// [`crate::support::apply_max_over`]); dereferences to the `Spec`.
#[derive(Clone)]
pub struct ModelSpec {
    pub spec: spec::Spec,
    pub max_over: Vec<MaxOverSet>,
}

impl ModelSpec {
    /// Builds the problem instance for `data` (the same steps as the
    /// generated `problem(&Data)`).
    pub fn instantiate(&self, data: &Data) -> Result<Problem, DataError> {
        let mut p = self.spec.instantiate(data)?;
        support::apply_max_over(&self.spec, data, &mut p, &self.max_over)?;
        Ok(p)
    }
}

impl std::ops::Deref for ModelSpec {
    type Target = spec::Spec;
    fn deref(&self) -> &spec::Spec {
        &self.spec
    }
}

/// The kernels and tables of a model, with tapes.
pub fn spec(ir: &ir::Model) -> Result<ModelSpec, Error> {
    spec_with(ir, Options::default())
}

/// [`spec`] with options.
pub fn spec_with(ir: &ir::Model, opts: Options) -> Result<ModelSpec, Error> {
    let mut factory =
        |g: &Graph, k: &KDef| -> Result<Kernel, Error> { Ok(Arc::new(TapeFn::new(g, k))) };
    let plan = plan::build(ir, opts, &mut factory)?;
    Ok(ModelSpec {
        spec: plan.spec,
        max_over: plan.max_over,
    })
}

/// The runtime data set of a checked instance (sizes included explicitly).
pub fn data_of(ir: &ir::Model, inst: &Instance) -> Data {
    let mut d = Data::default();
    for (decl, v) in ir.data.iter().zip(&inst.data) {
        d.insert(&decl.name, v.shape.clone(), v.values.clone());
    }
    for (s, &n) in ir.sizes.iter().zip(&inst.sizes) {
        d.insert(&s.name, Vec::new(), vec![n as f64]);
    }
    d
}

/// The runtime data set of a parsed data file.
pub fn data_of_file(file: &tgx_lang::data::DataFile) -> Data {
    let mut d = Data::default();
    for (k, item) in &file.items {
        d.insert(k, item.value.shape.clone(), item.value.values.clone());
    }
    d
}

/// The problem instance of a checked model and its data, evaluated by tapes.
pub fn problem(ir: &ir::Model, data: &Instance) -> Result<Problem, Error> {
    let spec = spec(ir)?;
    spec.instantiate(&data_of(ir, data)).map_err(Error::Data)
}

/// The problem instance of a checked model for a runtime data set.
pub fn problem_from_data(ir: &ir::Model, data: &Data) -> Result<Problem, Error> {
    spec(ir)?.instantiate(data).map_err(Error::Data)
}

/// The job every front door solves for a checked model and its data: the
/// problem of [`Options::default`] and, when the epigraph form applies, the
/// model as written ([`Options::as_written`]) to judge the answer on.
pub fn job(ir: &ir::Model, data: &Instance) -> Result<tgx_problem::Job, Error> {
    job_from_data(ir, &data_of(ir, data))
}

/// [`job`] for a runtime data set.
pub fn job_from_data(ir: &ir::Model, data: &Data) -> Result<tgx_problem::Job, Error> {
    let problem = spec(ir)?.instantiate(data).map_err(Error::Data)?;
    let judge = if tgx_lang::epigraph::apply(ir).applied() {
        Some(
            spec_with(ir, Options::as_written())?
                .instantiate(data)
                .map_err(Error::Data)?,
        )
    } else {
        None
    };
    Ok(tgx_problem::Job {
        problem,
        judge,
        maximize: ir.objective.sense == ir::Sense::Maximize,
    })
}
