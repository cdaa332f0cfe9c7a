//! Batched tape evaluation: one kernel at many points (collocation nodes,
//! cities, …) in blocks of [`LANES`] points, so the instruction dispatch is
//! paid once per block and plain arithmetic runs as SIMD. Results are the
//! scalar [`Tape::eval`] results bit for bit (the same IEEE operations).

use crate::error::EvalError;
use crate::op::Op;
use crate::tape::Tape;
use std::fmt;

/// Points per block.
pub const LANES: usize = 8;

/// How the points of a batch lie in the input slices: point `k` reads
/// `vars[k * vars_stride + slot]` and `params[k * params_stride + slot]`
/// (a stride of 0 shares one slice among all points) and writes its outputs
/// to `out[k * num_outputs .. (k + 1) * num_outputs]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Batch {
    /// Number of points.
    pub count: usize,
    /// Distance between consecutive points' vars (usually `vars_len`).
    pub vars_stride: usize,
    /// Distance between consecutive points' params (0: shared).
    pub params_stride: usize,
}

/// An evaluation error at one point of a batch (the first failing point).
#[derive(Clone, Debug, PartialEq)]
pub struct BatchError {
    /// Index of the point.
    pub point: usize,
    /// The error, exactly as [`Tape::eval`] reports it for that point.
    pub error: EvalError,
}

impl fmt::Display for BatchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at point {}: {}", self.point, self.error)
    }
}

impl std::error::Error for BatchError {}

/// Reusable memory for [`Tape::eval_batch`].
#[derive(Clone, Debug, Default)]
pub struct BatchWorkspace {
    tape_id: u64,
    regs: Vec<[f64; LANES]>,
    scalar: crate::tape::Workspace<f64>,
}

impl BatchWorkspace {
    /// An empty workspace; sized on first use.
    pub fn new() -> Self {
        BatchWorkspace::default()
    }
}

impl Tape {
    /// Evaluate at `batch.count` points (layout in [`Batch`]). Allocation-free
    /// once `ws` has been used with this tape. On error, the outputs of the
    /// points before [`BatchError::point`] are written; the rest are
    /// unspecified.
    pub fn eval_batch(
        &self,
        ws: &mut BatchWorkspace,
        batch: Batch,
        vars: &[f64],
        params: &[f64],
        out: &mut [f64],
    ) -> Result<(), BatchError> {
        let nout = self.num_outputs();
        let (vl, pl) = (self.vars_len(), self.params_len());
        let n = batch.count;
        if out.len() != n * nout {
            return Err(BatchError {
                point: 0,
                error: EvalError::OutputLength {
                    expected: n * nout,
                    got: out.len(),
                },
            });
        }
        let vslice = |k: usize| {
            let s = (k * batch.vars_stride).min(vars.len());
            &vars[s..(s + vl).min(vars.len())]
        };
        let pslice = |k: usize| {
            let s = (k * batch.params_stride).min(params.len());
            &params[s..(s + pl).min(params.len())]
        };
        // Input lengths: slices grow with the point index, so if the last
        // point has all its slots, every point has; else report the first
        // point that lacks one, with the scalar error.
        let short = |k: usize| vslice(k).len() < vl || pslice(k).len() < pl;
        if n > 0 && short(n - 1) {
            let k = (0..n).find(|&k| short(k)).unwrap_or(n - 1);
            let mut tmp = vec![0.0; nout];
            // (a short slice always fails; the fallback value is never used)
            let error = self
                .eval(&mut ws.scalar, vslice(k), pslice(k), &mut tmp)
                .err()
                .unwrap_or(EvalError::MissingInput {
                    leaf: crate::Leaf::Var(vl.saturating_sub(1) as u32),
                    len: vslice(k).len(),
                });
            return Err(BatchError { point: k, error });
        }
        if ws.tape_id != self.id() || ws.regs.len() != self.num_registers() {
            ws.regs.clear();
            ws.regs.resize(self.num_registers(), [0.0; LANES]);
            for &(r, c) in self.constants() {
                ws.regs[r as usize] = [c; LANES];
            }
            ws.tape_id = self.id();
        }
        let mut k0 = 0;
        while k0 < n {
            let m = LANES.min(n - k0);
            // lane l evaluates point k0 + min(l, m - 1): padding repeats the
            // last point, so it can fail only where a real point fails.
            let pt = |l: usize| k0 + l.min(m - 1);
            let r = &mut ws.regs[..];
            for ld in self.var_loads() {
                let mut v = [0.0; LANES];
                for (l, x) in v.iter_mut().enumerate() {
                    *x = vars[pt(l) * batch.vars_stride + ld.0 as usize];
                }
                r[ld.1 as usize] = v;
            }
            for ld in self.param_loads() {
                let mut v = [0.0; LANES];
                for (l, x) in v.iter_mut().enumerate() {
                    *x = params[pt(l) * batch.params_stride + ld.0 as usize];
                }
                r[ld.1 as usize] = v;
            }
            let ok = run_block(self, r);
            let mut finite = ok;
            if ok {
                for (j, &reg) in self.output_registers().iter().enumerate() {
                    let v = r[reg as usize];
                    for l in 0..m {
                        finite &= v[l].is_finite();
                        out[(k0 + l) * nout + j] = v[l];
                    }
                }
            }
            if !finite {
                // Redo this block point by point: the first failing point
                // gets exactly the scalar error.
                for k in k0..k0 + m {
                    let o = &mut out[k * nout..(k + 1) * nout];
                    if let Err(error) = self.eval(&mut ws.scalar, vslice(k), pslice(k), o) {
                        return Err(BatchError { point: k, error });
                    }
                }
            }
            k0 += m;
        }
        Ok(())
    }
}

/// Run all instructions on one block; false on a domain violation in any lane.
fn run_block(t: &Tape, r: &mut [[f64; LANES]]) -> bool {
    macro_rules! lanes {
        ($ins:ident, |$x:ident, $y:ident| $e:expr) => {{
            let (xs, ys) = (r[$ins.a as usize], r[$ins.b as usize]);
            let z = &mut r[$ins.dst as usize];
            for l in 0..LANES {
                let ($x, $y) = (xs[l], ys[l]);
                z[l] = $e;
            }
        }};
    }
    for ins in t.instructions() {
        match ins.op {
            Op::Add => lanes!(ins, |x, y| x + y),
            Op::Sub => lanes!(ins, |x, y| x - y),
            Op::Mul => lanes!(ins, |x, y| x * y),
            Op::Neg => lanes!(ins, |x, _y| -x),
            Op::Powi(n) => {
                if n < 0 && r[ins.a as usize].contains(&0.0) {
                    return false;
                }
                lanes!(ins, |x, _y| x.powi(n))
            }
            Op::Div => {
                if r[ins.b as usize].contains(&0.0) {
                    return false;
                }
                lanes!(ins, |x, y| x / y)
            }
            op => {
                let (xs, ys) = (r[ins.a as usize], r[ins.b as usize]);
                let mut z = [0.0; LANES];
                for l in 0..LANES {
                    match op.eval_checked(xs[l], ys[l]) {
                        Ok(v) => z[l] = v,
                        Err(_) => return false,
                    }
                }
                r[ins.dst as usize] = z;
            }
        }
    }
    true
}
