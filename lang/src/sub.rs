//! Graph walks whose cost is the size of the expression, not of the graph.
//!
//! `tgx_sym::Graph`'s own walks (`reachable`, `var_deps`, `eval`,
//! `jacobian`, `Tape::compile`) sweep a dense mask over every node below
//! their root. A model with 50 000 cities or 200 000 states holds one graph
//! for all its kernels, so calling them once per declaration is quadratic.
//! The front end calls these instead: a depth-first walk from the roots
//! (children always have smaller ids than their parents), and, where `sym`
//! must sweep, a copy of just the reachable nodes into a small graph.

use std::collections::{HashMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};
use tgx_sym::{ExprId, Graph, Node};

/// FxHash (rustc's): node ids are small integers, SipHash is overkill for
/// the many small walks here.
#[derive(Default, Clone, Copy)]
pub struct FxHasher(u64);

impl Hasher for FxHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u32(&mut self, i: u32) {
        self.write_u64(i as u64);
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// A `HashMap` / `HashSet` hasher for small integer keys.
pub type FxBuild = BuildHasherDefault<FxHasher>;

/// The nodes reachable from `roots`, ascending (so children come before
/// their parents). `O(k log k)` in the number `k` of nodes reached.
pub fn reachable(g: &Graph, roots: &[ExprId]) -> Vec<ExprId> {
    let mut seen: HashSet<ExprId, FxBuild> = HashSet::default();
    let mut stack: Vec<ExprId> = Vec::new();
    for &r in roots {
        if seen.insert(r) {
            stack.push(r);
        }
    }
    while let Some(id) = stack.pop() {
        for c in g.node(id).args() {
            if seen.insert(c) {
                stack.push(c);
            }
        }
    }
    let mut out: Vec<ExprId> = seen.into_iter().collect();
    out.sort_unstable();
    out
}

/// The Var slots `roots` depend on, sorted and unique.
pub fn var_deps(g: &Graph, roots: &[ExprId]) -> Vec<u32> {
    let mut out: Vec<u32> = reachable(g, roots)
        .into_iter()
        .filter_map(|id| match *g.node(id) {
            Node::Var(s) => Some(s),
            _ => None,
        })
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// A copy of the nodes reachable from some roots in a graph of their own,
/// with the same Var and Param slots (node for node, not re-simplified).
pub struct Extract {
    pub graph: Graph,
    /// The copies of the roots, in the order given.
    pub roots: Vec<ExprId>,
}

/// Copies the expressions `roots` of `g` into a small graph.
pub fn extract(g: &Graph, roots: &[ExprId]) -> Extract {
    let mut small = if g.simplifies() {
        Graph::new()
    } else {
        Graph::new_unsimplified()
    };
    let order = reachable(g, roots);
    let mut map: HashMap<ExprId, ExprId, FxBuild> =
        HashMap::with_capacity_and_hasher(order.len(), FxBuild::default());
    for id in order {
        let node = match *g.node(id) {
            Node::Unary(op, a) => Node::Unary(op, map[&a]),
            Node::Binary(op, a, b) => Node::Binary(op, map[&a], map[&b]),
            leaf => leaf,
        };
        // children are copied first and the node was valid in `g`, so the
        // insert cannot fail
        let new = small.insert(node).unwrap_or(ExprId(0));
        map.insert(id, new);
    }
    let roots = roots.iter().map(|r| map[r]).collect();
    Extract {
        graph: small,
        roots,
    }
}

/// `g.eval(e, vars, params)` at the cost of the expression's size.
pub fn eval(g: &Graph, e: ExprId, vars: &[f64], params: &[f64]) -> Option<f64> {
    let x = extract(g, &[e]);
    x.graph.eval(x.roots[0], vars, params).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extract_keeps_values_and_deps() {
        let mut g = Graph::new();
        let filler: Vec<ExprId> = (0..100).map(|k| g.constant(k as f64 + 0.5)).collect();
        let x = g.var(3);
        let p = g.param(1);
        let s = g.apply(tgx_sym::Op::Sin, &[x]).unwrap_or(x);
        let e = g.mul(s, p);
        let e = g.add(e, filler[7]);
        assert_eq!(var_deps(&g, &[e]), vec![3]);
        let r = reachable(&g, &[e]);
        assert!(r.windows(2).all(|w| w[0] < w[1]));
        let vars = [0.0, 0.0, 0.0, 0.7];
        let want = g.eval(e, &vars, &[0.0, 2.0]).unwrap_or(f64::NAN);
        assert_eq!(eval(&g, e, &vars, &[0.0, 2.0]), Some(want));
        assert_eq!(want, 0.7f64.sin() * 2.0 + 7.5);
        let xg = extract(&g, &[e]);
        assert_eq!(xg.graph.len(), r.len());
    }
}
