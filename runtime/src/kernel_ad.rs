//! Hand-written [`PointFn`] kernels with exact derivatives by dual numbers.
//!
//! Implement [`AdFn`] once, generically in the [`Scalar`] type, and wrap it in
//! [`AdKernel`]: values in `f64`, Jacobians by forward mode ([`Dual`]), the
//! Lagrangian Hessian by second-order forward mode ([`HyperDual`]). Patterns
//! are dense (every output depends on every input): meant for small kernels
//! written by hand and for tests of strategies, not for generated models,
//! which come with exact sparse patterns.

use crate::ad::{Dual, HyperDual, Scalar};
use crate::model::{EvalError, Pattern};
use crate::tgraph::PointFn;

/// A kernel written generically in the scalar type.
pub trait AdFn: Send + Sync {
    fn nin(&self) -> usize;
    fn nparam(&self) -> usize;
    fn nout(&self) -> usize;
    fn eval<S: Scalar>(&self, input: &[S], params: &[f64], out: &mut [S]);
}

/// An [`AdFn`] as a [`PointFn`].
pub struct AdKernel<F>(pub F);

impl<F: AdFn> PointFn for AdKernel<F> {
    fn nin(&self) -> usize {
        self.0.nin()
    }
    fn nparam(&self) -> usize {
        self.0.nparam()
    }
    fn nout(&self) -> usize {
        self.0.nout()
    }
    fn eval(&self, input: &[f64], params: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        self.0.eval(input, params, out);
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        Pattern::dense(self.0.nout(), self.0.nin())
    }
    fn jac(&self, input: &[f64], params: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let (n, m) = (self.0.nin(), self.0.nout());
        let mut x: Vec<Dual> = input.iter().map(|&v| Dual::new(v, 0.0)).collect();
        let mut out = vec![Dual::new(0.0, 0.0); m];
        for c in 0..n {
            x[c] = Dual::new(input[c], 1.0);
            self.0.eval(&x, params, &mut out);
            x[c] = Dual::new(input[c], 0.0);
            for r in 0..m {
                vals[c * m + r] = out[r].eps;
            }
        }
        Ok(())
    }
    fn hess_pattern(&self) -> Pattern {
        Pattern::dense_lower(self.0.nin())
    }
    fn hess(
        &self,
        input: &[f64],
        params: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        let n = self.0.nin();
        let mut out = vec![HyperDual::new(0.0, 0.0, 0.0, 0.0); self.0.nout()];
        let mut k = 0;
        for c in 0..n {
            for r in c..n {
                let x: Vec<HyperDual> = input
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| {
                        HyperDual::new(
                            v,
                            if i == r { 1.0 } else { 0.0 },
                            if i == c { 1.0 } else { 0.0 },
                            0.0,
                        )
                    })
                    .collect();
                self.0.eval(&x, params, &mut out);
                vals[k] = out.iter().zip(lambda).map(|(o, l)| o.e12 * l).sum();
                k += 1;
            }
        }
        Ok(())
    }
}
