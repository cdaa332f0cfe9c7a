//! Exact symbolic derivatives by reverse accumulation over the graph.
//!
//! First derivatives: one reverse sweep per seeded output, visiting only the
//! nodes that depend on a `wrt` variable; each edge contributes
//! `adjoint * Op::partial`, and partials that are identically zero are
//! dropped, so a derivative exists exactly when some chain of nonzero
//! partials links the output to the variable. Second derivatives:
//! reverse over reverse — the gradient of the Lagrangian is built once, then
//! each of its components is swept again and only the lower triangle kept.

use crate::error::GraphError;
use crate::graph::{children, ExprId, FxBuild, Graph, Node};
use crate::sparsity::Pattern;
use std::collections::HashMap;

impl Graph {
    /// `∂f/∂vars[var]` (the constant 0 when `f` does not depend on it).
    pub fn diff(&mut self, f: ExprId, var: u32) -> ExprId {
        match self.gradient(f, &[var]).first() {
            Some(&(_, d)) => d,
            None => self.constant(0.0),
        }
    }

    /// Sparse gradient of `f`: `(k, ∂f/∂vars[wrt[k]])` for every `k` whose
    /// derivative is not identically zero, ascending in `k`.
    pub fn gradient(&mut self, f: ExprId, wrt: &[u32]) -> Vec<(usize, ExprId)> {
        let one = self.constant(1.0);
        let adj = self.reverse(&[(f, one)], wrt);
        adj.into_iter()
            .enumerate()
            .filter_map(|(k, d)| d.map(|d| (k, d)))
            .collect()
    }

    /// Dense gradient: `∂f/∂vars[wrt[k]]` for each `k` (constant 0 where
    /// independent).
    pub fn gradient_dense(&mut self, f: ExprId, wrt: &[u32]) -> Vec<ExprId> {
        let zero = self.constant(0.0);
        let mut out = vec![zero; wrt.len()];
        for (k, d) in self.gradient(f, wrt) {
            out[k] = d;
        }
        out
    }

    /// Jacobian of `outputs` with respect to `vars[wrt[..]]`: the pattern
    /// (row `i` = `outputs[i]`, column `k` = `wrt[k]`) and one expression per
    /// nonzero, in pattern order.
    pub fn jacobian(&mut self, outputs: &[ExprId], wrt: &[u32]) -> (Pattern, Vec<ExprId>) {
        let one = self.constant(1.0);
        let mut entries = Vec::new();
        let mut values = Vec::new();
        for (i, &f) in outputs.iter().enumerate() {
            for (k, d) in self.reverse(&[(f, one)], wrt).into_iter().enumerate() {
                if let Some(d) = d {
                    entries.push((i as u32, k as u32));
                    values.push(d);
                }
            }
        }
        (
            Pattern::from_sorted(outputs.len(), wrt.len(), entries),
            values,
        )
    }

    /// Lower triangle (`row >= col`, positions in `wrt`) of the Hessian of
    /// the Lagrangian `L = Σᵢ multipliers[i] · outputs[i]` with respect to
    /// `vars[wrt[..]]`, and one expression per nonzero in pattern order.
    ///
    /// Multipliers are ordinary expressions — typically `param(k)` slots, so
    /// one emitted kernel takes λ (and an objective factor σ: pass the
    /// objective as an output with multiplier `param(σ slot)`) as input —
    /// and must not depend on any `wrt` variable. The pattern is the union
    /// over all multiplier values: entries are kept unless identically zero.
    pub fn hessian_lagrangian(
        &mut self,
        outputs: &[ExprId],
        multipliers: &[ExprId],
        wrt: &[u32],
    ) -> Result<(Pattern, Vec<ExprId>), GraphError> {
        if outputs.len() != multipliers.len() {
            return Err(GraphError::MultiplierCount {
                outputs: outputs.len(),
                multipliers: multipliers.len(),
            });
        }
        // One pass: which nodes depend on a wrt variable.
        let top = multipliers.iter().map(|m| m.index() + 1).max().unwrap_or(0);
        let mut dep = vec![false; top];
        for i in 0..top {
            dep[i] = match self.nodes()[i] {
                Node::Var(s) => wrt.contains(&s),
                Node::Const(_) | Node::Param(_) => false,
                Node::Unary(_, a) => dep[a.index()],
                Node::Binary(_, a, b) => dep[a.index()] || dep[b.index()],
            };
        }
        for (index, &m) in multipliers.iter().enumerate() {
            if dep[m.index()] {
                let deps = self.var_deps(m);
                let slot = deps.into_iter().find(|s| wrt.contains(s)).unwrap_or(0);
                return Err(GraphError::MultiplierDependsOnWrt { index, slot });
            }
        }
        let seeds: Vec<(ExprId, ExprId)> = outputs
            .iter()
            .zip(multipliers)
            .filter(|(_, &m)| self.as_const(m) != Some(0.0))
            .map(|(&f, &m)| (f, m))
            .collect();
        let grad = self.reverse(&seeds, wrt);
        let one = self.constant(1.0);
        let mut entries = Vec::new();
        let mut values = Vec::new();
        for (j, gj) in grad.into_iter().enumerate() {
            let Some(gj) = gj else { continue };
            let row = self.reverse(&[(gj, one)], &wrt[..=j]);
            for (k, h) in row.into_iter().enumerate() {
                if let Some(h) = h {
                    entries.push((j as u32, k as u32));
                    values.push(h);
                }
            }
        }
        Ok((Pattern::from_sorted(wrt.len(), wrt.len(), entries), values))
    }

    /// Reverse sweep: `Σ_seeds seed · ∂node/∂vars[wrt[k]]` for each `k`,
    /// `None` where identically zero.
    pub(crate) fn reverse(
        &mut self,
        seeds: &[(ExprId, ExprId)],
        wrt: &[u32],
    ) -> Vec<Option<ExprId>> {
        let mut result = vec![None; wrt.len()];
        let top = seeds.iter().map(|s| s.0.index() + 1).max().unwrap_or(0);
        if top == 0 || wrt.is_empty() {
            return result;
        }
        let mut slot_index: HashMap<u32, Vec<usize>, FxBuild> = HashMap::default();
        for (k, &s) in wrt.iter().enumerate() {
            slot_index.entry(s).or_default().push(k);
        }
        // dep[i]: node i depends on some wrt variable.
        let mut dep = vec![false; top];
        for i in 0..top {
            dep[i] = match self.nodes()[i] {
                Node::Var(s) => slot_index.contains_key(&s),
                Node::Const(_) | Node::Param(_) => false,
                Node::Unary(_, a) => dep[a.index()],
                Node::Binary(_, a, b) => dep[a.index()] || dep[b.index()],
            };
        }
        let mut adj: Vec<Option<ExprId>> = vec![None; top];
        for &(f, seed) in seeds {
            if dep[f.index()] {
                adj[f.index()] = Some(match adj[f.index()] {
                    None => seed,
                    Some(s) => self.add(s, seed),
                });
            }
        }
        for i in (0..top).rev() {
            let Some(a) = adj[i] else { continue };
            let node = self.nodes()[i];
            let (ch, n) = children(&node);
            let op = match node {
                Node::Unary(op, _) | Node::Binary(op, _, _) => op,
                Node::Var(s) => {
                    if let Some(ks) = slot_index.get(&s) {
                        if self.as_const(a) != Some(0.0) {
                            for &k in ks {
                                result[k] = Some(a);
                            }
                        }
                    }
                    continue;
                }
                Node::Const(_) | Node::Param(_) => continue,
            };
            for (arg, &c) in ch[..n].iter().enumerate() {
                if !dep[c.index()] {
                    continue;
                }
                let Some(p) = op.partial(self, ch[0], ch[1], ExprId(i as u32), arg) else {
                    continue;
                };
                if self.as_const(p) == Some(0.0) {
                    continue;
                }
                let contrib = self.mul(a, p);
                adj[c.index()] = Some(match adj[c.index()] {
                    None => contrib,
                    Some(s) => self.add(s, contrib),
                });
            }
        }
        result
    }
}
