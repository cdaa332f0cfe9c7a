// Shared by the tape backend (`tgx_codegen::support`) and generated code
// (copied as text into `mod tgx_support`): absolute paths only, no
// inner attributes, free of warnings and clippy lints.

use ::std::sync::Arc;
use ::tgx_problem::model::{EvalError, Pattern};
use ::tgx_problem::tgraph::spec::{KRef, Spec};
use ::tgx_problem::tgraph::{Data, DataError, Geometry, Kernel, PointFn, Problem};

/// `y = max_k f(input; params[k·np .. (k+1)·np])` over `blocks` parameter
/// blocks of a one-output kernel `f` (`np = f.nparam()`). Derivatives are
/// those of the first maximising block (as `max` has them on the tape).
#[derive(Clone)]
pub struct MaxOver {
    pub f: Kernel,
    pub blocks: usize,
}

impl MaxOver {
    fn error(&self, message: String) -> EvalError {
        EvalError {
            function: "max over a loop".to_string(),
            message,
        }
    }

    /// The first block where `f` is largest, with its value.
    fn argmax(&self, input: &[f64], params: &[f64]) -> Result<(usize, f64), EvalError> {
        let np = self.f.nparam();
        if params.len() != self.blocks * np {
            return Err(self.error(format!(
                "params have length {}, expected {} blocks of {}",
                params.len(),
                self.blocks,
                np
            )));
        }
        let mut best: Option<(usize, f64)> = None;
        let mut y = [0.0];
        for k in 0..self.blocks {
            self.f.eval(input, &params[k * np..(k + 1) * np], &mut y)?;
            if best.is_none_or(|(_, b)| y[0] > b) {
                best = Some((k, y[0]));
            }
        }
        best.ok_or_else(|| self.error("a maximum over no blocks".to_string()))
    }

    fn block<'p>(&self, params: &'p [f64], k: usize) -> &'p [f64] {
        let np = self.f.nparam();
        &params[k * np..(k + 1) * np]
    }
}

impl PointFn for MaxOver {
    fn nin(&self) -> usize {
        self.f.nin()
    }
    fn nparam(&self) -> usize {
        self.blocks * self.f.nparam()
    }
    fn nout(&self) -> usize {
        1
    }
    fn eval(&self, input: &[f64], params: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        if out.len() != 1 {
            return Err(self.error(format!("out has length {}, expected 1", out.len())));
        }
        out[0] = self.argmax(input, params)?.1;
        Ok(())
    }
    fn jac_pattern(&self) -> Pattern {
        self.f.jac_pattern()
    }
    fn jac(&self, input: &[f64], params: &[f64], vals: &mut [f64]) -> Result<(), EvalError> {
        let (k, _) = self.argmax(input, params)?;
        self.f.jac(input, self.block(params, k), vals)
    }
    fn hess_pattern(&self) -> Pattern {
        self.f.hess_pattern()
    }
    fn hess(
        &self,
        input: &[f64],
        params: &[f64],
        lambda: &[f64],
        vals: &mut [f64],
    ) -> Result<(), EvalError> {
        let (k, _) = self.argmax(input, params)?;
        self.f.hess(input, self.block(params, k), lambda, vals)
    }
}

/// Set family `set` of the spec has the set function `max` over loop
/// `over` of `edge` (whose params may use that loop); `vertex`, when known,
/// gives the positions in `edge`'s params of the vertex coordinates of
/// block `k` (for the member's [`Geometry::Polygon`]).
#[derive(Clone)]
pub struct MaxOverSet {
    pub set: usize,
    pub over: usize,
    pub edge: KRef,
    pub vertex: Option<[usize; 2]>,
    /// Positions in `edge`'s params of the edge's other end (the next
    /// vertex): a clockwise polygon's edges are turned around by swapping
    /// them with `vertex`.
    pub next: Option<[usize; 2]>,
}

/// Completes a problem instantiated from `spec` with the max-over set
/// families in `sets` (call right after `spec.instantiate(data)`).
pub fn apply_max_over(
    spec: &Spec,
    data: &Data,
    problem: &mut Problem,
    sets: &[MaxOverSet],
) -> Result<(), DataError> {
    if sets.is_empty() {
        return Ok(());
    }
    let env = spec.check_data(data)?;
    let derr = |message: String| DataError {
        item: String::new(),
        message,
    };
    for s in sets {
        let (Some(sspec), Some(lspec)) = (spec.sets.get(s.set), spec.loops.get(s.over)) else {
            return Err(derr(format!(
                "set {} or loop {} out of range",
                s.set, s.over
            )));
        };
        let bound = |e: &::tgx_problem::tgraph::spec::SizeExpr| -> i64 {
            e.size
                .and_then(|k| env.sizes.get(k))
                .map_or(0, |&n| n as i64)
                + e.offset
        };
        let (lo, hi) = (bound(&lspec.lo), bound(&lspec.hi));
        if hi < lo {
            return Err(derr(format!(
                "`{}`: the loop `{}` over its vertices is empty",
                sspec.name, lspec.name
            )));
        }
        let blocks = (hi - lo + 1) as usize;
        let Some(family) = problem.sets.get_mut(s.set) else {
            return Err(derr(format!("`{}`: not in the problem", sspec.name)));
        };
        family.phi = Arc::new(MaxOver {
            f: s.edge.kernel.clone(),
            blocks,
        });
        let mut lv = vec![0i64; spec.loops.len()];
        for m in &mut family.members {
            if let Some(l) = sspec.index {
                lv[l] = m.index;
            }
            let mut params = Vec::with_capacity(blocks * s.edge.params.len());
            let mut vertices = Vec::with_capacity(blocks);
            for k in lo..=hi {
                lv[s.over] = k;
                let block = env.params(&s.edge, &lv)?;
                if let Some([px, py]) = s.vertex {
                    if let (Some(&x), Some(&y)) = (block.get(px), block.get(py)) {
                        vertices.push([x, y]);
                    }
                }
                params.extend(block);
            }
            // A clockwise polygon (data the check warned about, W0154):
            // every edge turned around, so each inward half-plane test
            // holds inside.
            if let (Some(v), Some(n), true) = (s.vertex, s.next, vertices.len() == blocks) {
                let k = vertices.len();
                let area: f64 = (0..k)
                    .map(|i| {
                        let (a, b) = (vertices[i], vertices[(i + 1) % k]);
                        a[0] * b[1] - b[0] * a[1]
                    })
                    .sum();
                let w = s.edge.params.len();
                if area < 0.0 && w > 0 {
                    for block in params.chunks_mut(w) {
                        block.swap(v[0], n[0]);
                        block.swap(v[1], n[1]);
                    }
                    vertices.reverse();
                }
            }
            m.params = params;
            if vertices.len() == blocks {
                m.shape = Some(::tgx_problem::shape::Shape::Polygon {
                    vertices: vertices.clone(),
                });
                m.geometry = Some(Geometry::Polygon { vertices });
            }
        }
    }
    Ok(())
}
