//! The hash-consed arena: [`Graph`], [`ExprId`], [`Node`], the builders with
//! value-preserving simplification, and the reference evaluator.

use crate::error::{EvalError, GraphError, Leaf};
use crate::op::Op;
use crate::scalar::Scalar;
use std::collections::HashMap;
use std::fmt;
use std::hash::{BuildHasherDefault, Hasher};

/// A handle to a node of one [`Graph`]. Handles are only meaningful for the
/// graph that made them; a child's handle is always smaller than its
/// parent's, so ascending handle order is an evaluation order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub u32);

impl ExprId {
    /// Position in [`Graph::nodes`].
    #[inline]
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl fmt::Display for ExprId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "%{}", self.0)
    }
}

/// An `f64` constant, compared and hashed by its bits after canonicalising
/// `-0.0` to `+0.0` and every NaN to one quiet NaN.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Const(u64);

impl Const {
    /// Canonicalise and wrap.
    pub fn new(v: f64) -> Self {
        let v = if v == 0.0 {
            0.0
        } else if v.is_nan() {
            f64::NAN
        } else {
            v
        };
        Const(v.to_bits())
    }
    /// The value.
    #[inline]
    pub fn get(self) -> f64 {
        f64::from_bits(self.0)
    }
}

impl fmt::Debug for Const {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.get())
    }
}

/// One node of the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A number.
    Const(Const),
    /// Decision-variable slot (state, control, static, time, …); derivatives
    /// are taken with respect to these.
    Var(u32),
    /// Run-time data slot (bound per city, per instance, …); never
    /// differentiated.
    Param(u32),
    /// `op(arg)`; `op.arity() == 1`.
    Unary(Op, ExprId),
    /// `op(lhs, rhs)`; `op.arity() == 2`.
    Binary(Op, ExprId, ExprId),
}

impl Node {
    /// The operands, in order (none for leaves).
    #[inline]
    pub fn args(&self) -> impl Iterator<Item = ExprId> {
        let (ch, n) = children(self);
        ch.into_iter().take(n)
    }

    /// The constant value, if this is a constant.
    #[inline]
    pub fn as_const(&self) -> Option<f64> {
        match self {
            Node::Const(c) => Some(c.get()),
            _ => None,
        }
    }
}

/// The children of a node as a fixed pair plus a count.
#[inline]
pub(crate) fn children(node: &Node) -> ([ExprId; 2], usize) {
    match *node {
        Node::Const(_) | Node::Var(_) | Node::Param(_) => ([ExprId(0); 2], 0),
        Node::Unary(_, a) => ([a, a], 1),
        Node::Binary(_, a, b) => ([a, b], 2),
    }
}

/// FxHash (rustc's hasher): hash-consing looks up every inserted node.
#[derive(Default, Clone, Copy)]
pub(crate) struct FxHasher(u64);

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.add(u64::from(b));
        }
    }
    #[inline]
    fn write_u8(&mut self, i: u8) {
        self.add(u64::from(i));
    }
    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }
    #[inline]
    fn write_i32(&mut self, i: i32) {
        self.add(i as u32 as u64);
    }
    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}

impl FxHasher {
    #[inline]
    fn add(&mut self, w: u64) {
        self.0 = (self.0.rotate_left(5) ^ w).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

pub(crate) type FxBuild = BuildHasherDefault<FxHasher>;

/// The expression arena. See the crate docs for the invariants.
///
/// The builders (`add`, `sin`, …) take handles of this graph; passing a
/// handle from another graph is a programming error and may panic or build
/// a wrong expression. [`Graph::insert`] and [`Graph::apply`] check handles
/// and arity and return a [`GraphError`] instead.
#[derive(Clone, Debug)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, ExprId, FxBuild>,
    simplify: bool,
}

impl Default for Graph {
    fn default() -> Self {
        Graph::new()
    }
}

macro_rules! unary_builders {
    ($($(#[$m:meta])* $name:ident => $op:expr;)*) => {
        $( $(#[$m])* pub fn $name(&mut self, a: ExprId) -> ExprId { self.unary(a, $op) } )*
    };
}

impl Graph {
    /// An empty graph that simplifies on insert.
    pub fn new() -> Self {
        Graph {
            nodes: Vec::new(),
            index: HashMap::default(),
            simplify: true,
        }
    }

    /// An empty graph that only hash-conses (no folding, no identities, no
    /// operand reordering). Used to check the simplifier.
    pub fn new_unsimplified() -> Self {
        Graph {
            simplify: false,
            ..Graph::new()
        }
    }

    /// Whether this graph simplifies on insert.
    pub fn simplifies(&self) -> bool {
        self.simplify
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when no node has been inserted.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// All nodes; `nodes()[id.index()]` is the node of `id`.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The node of `id`. Panics if `id` is not from this graph.
    #[inline]
    pub fn node(&self, id: ExprId) -> &Node {
        &self.nodes[id.index()]
    }

    /// The constant value of `id`, if it is a constant.
    #[inline]
    pub fn as_const(&self, id: ExprId) -> Option<f64> {
        self.node(id).as_const()
    }

    /// The existing handle of an identical node, if any.
    pub fn lookup(&self, node: &Node) -> Option<ExprId> {
        self.index.get(node).copied()
    }

    /// Insert `node` exactly as given (hash-consed, not simplified), after
    /// checking arity and that children exist. Re-inserting an identical
    /// node returns its existing handle.
    pub fn insert(&mut self, node: Node) -> Result<ExprId, GraphError> {
        let (ch, n) = children(&node);
        let op_arity = match node {
            Node::Unary(op, _) | Node::Binary(op, _, _) => Some(op.arity()),
            _ => None,
        };
        if let Some(arity) = op_arity {
            if arity != n {
                return Err(GraphError::Arity {
                    op: match node {
                        Node::Unary(op, _) | Node::Binary(op, _, _) => op,
                        _ => Op::Add,
                    },
                    expected: arity,
                    got: n,
                });
            }
        }
        for &c in &ch[..n] {
            if c.index() >= self.nodes.len() {
                return Err(GraphError::InvalidHandle(c));
            }
        }
        Ok(self.intern(node))
    }

    /// Build `op(args)` with simplification (`args.len()` must be the arity).
    pub fn apply(&mut self, op: Op, args: &[ExprId]) -> Result<ExprId, GraphError> {
        if args.len() != op.arity() {
            return Err(GraphError::Arity {
                op,
                expected: op.arity(),
                got: args.len(),
            });
        }
        for &c in args {
            if c.index() >= self.nodes.len() {
                return Err(GraphError::InvalidHandle(c));
            }
        }
        match *args {
            [a] => Ok(self.unary(a, op)),
            [a, b] => Ok(self.binary(op, a, b)),
            _ => Err(GraphError::Arity {
                op,
                expected: op.arity(),
                got: args.len(),
            }),
        }
    }

    #[inline]
    fn intern(&mut self, node: Node) -> ExprId {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = ExprId(u32::try_from(self.nodes.len()).expect("more than u32::MAX nodes"));
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    // ----- leaves -------------------------------------------------------

    /// A constant (`-0.0` becomes `0.0`; every NaN the same NaN).
    pub fn constant(&mut self, v: f64) -> ExprId {
        self.intern(Node::Const(Const::new(v)))
    }

    /// Decision-variable slot `slot`.
    pub fn var(&mut self, slot: u32) -> ExprId {
        self.intern(Node::Var(slot))
    }

    /// Data slot `slot`.
    pub fn param(&mut self, slot: u32) -> ExprId {
        self.intern(Node::Param(slot))
    }

    // ----- builders -----------------------------------------------------

    /// `a + b`
    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Add, a, b)
    }
    /// `a - b`
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Sub, a, b)
    }
    /// `a * b`
    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Mul, a, b)
    }
    /// `a / b`
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Div, a, b)
    }
    /// `a ^ b` (becomes `powi` when `b` is an integer constant).
    pub fn pow(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Pow, a, b)
    }
    /// `atan2(y, x)`
    pub fn atan2(&mut self, y: ExprId, x: ExprId) -> ExprId {
        self.binary(Op::Atan2, y, x)
    }
    /// `min(a, b)`
    pub fn min(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Min, a, b)
    }
    /// `max(a, b)`
    pub fn max(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.binary(Op::Max, a, b)
    }
    /// `a ^ n`
    pub fn powi(&mut self, a: ExprId, n: i32) -> ExprId {
        self.unary(a, Op::Powi(n))
    }

    unary_builders! {
        /// `-a`
        neg => Op::Neg;
        /// `sqrt(a)`
        sqrt => Op::Sqrt;
        /// `exp(a)`
        exp => Op::Exp;
        /// `log(a)` (natural)
        log => Op::Log;
        /// `sin(a)`
        sin => Op::Sin;
        /// `cos(a)`
        cos => Op::Cos;
        /// `tan(a)`
        tan => Op::Tan;
        /// `atan(a)`
        atan => Op::Atan;
        /// `tanh(a)`
        tanh => Op::Tanh;
        /// `abs(a)`
        abs => Op::Abs;
        /// `sign(a)`
        sign => Op::Sign;
        /// `sigmoid(a)`
        sigmoid => Op::Sigmoid;
        /// `softplus(a)`
        softplus => Op::Softplus;
    }

    // ----- composite helpers --------------------------------------------

    /// `xs[0] + xs[1] + …` (left fold); `0` for an empty slice.
    pub fn sum(&mut self, xs: &[ExprId]) -> ExprId {
        match xs.split_first() {
            None => self.constant(0.0),
            Some((&first, rest)) => rest.iter().fold(first, |acc, &x| self.add(acc, x)),
        }
    }

    /// `Σ xᵢ²`
    pub fn sum_squares(&mut self, xs: &[ExprId]) -> ExprId {
        let sq: Vec<ExprId> = xs.iter().map(|&x| self.powi(x, 2)).collect();
        self.sum(&sq)
    }

    /// Euclidean norm `sqrt(Σ xᵢ²)` (its derivative is undefined at 0 and
    /// evaluates to a division-by-zero error there).
    pub fn norm2(&mut self, xs: &[ExprId]) -> ExprId {
        let s = self.sum_squares(xs);
        self.sqrt(s)
    }

    /// Smooth norm `sqrt(Σ xᵢ² + eps²)`: differentiable everywhere.
    pub fn smooth_norm(&mut self, xs: &[ExprId], eps: f64) -> ExprId {
        let s = self.sum_squares(xs);
        let e = self.constant(eps * eps);
        let t = self.add(s, e);
        self.sqrt(t)
    }

    /// Smooth `|x|`: `sqrt(x² + eps²)`.
    pub fn smooth_abs(&mut self, x: ExprId, eps: f64) -> ExprId {
        self.smooth_norm(&[x], eps)
    }

    /// Smooth `min(a, b)`: `a - eps*softplus((a - b)/eps)`.
    pub fn smooth_min(&mut self, a: ExprId, b: ExprId, eps: f64) -> ExprId {
        let e = self.constant(eps);
        let d = self.sub(a, b);
        let q = self.div(d, e);
        let s = self.softplus(q);
        let t = self.mul(e, s);
        self.sub(a, t)
    }

    /// Smooth `max(a, b)`: `b + eps*softplus((a - b)/eps)`.
    pub fn smooth_max(&mut self, a: ExprId, b: ExprId, eps: f64) -> ExprId {
        let e = self.constant(eps);
        let d = self.sub(a, b);
        let q = self.div(d, e);
        let s = self.softplus(q);
        let t = self.mul(e, s);
        self.add(b, t)
    }

    /// Smooth `sign(x)`: `tanh(x/eps)`.
    pub fn smooth_sign(&mut self, x: ExprId, eps: f64) -> ExprId {
        let e = self.constant(eps);
        let q = self.div(x, e);
        self.tanh(q)
    }

    // ----- simplification -----------------------------------------------

    fn unary(&mut self, a: ExprId, op: Op) -> ExprId {
        if self.simplify {
            if let Some(c) = self.as_const(a) {
                if let Ok(v) = op.eval_checked(c, c) {
                    if v.is_finite() {
                        return self.constant(v);
                    }
                }
            }
            match (op, *self.node(a)) {
                // -(-x) = x
                (Op::Neg, Node::Unary(Op::Neg, x)) => return x,
                // x^1 = x
                (Op::Powi(1), _) => return a,
                _ => {}
            }
        }
        self.intern(Node::Unary(op, a))
    }

    fn binary(&mut self, op: Op, mut a: ExprId, mut b: ExprId) -> ExprId {
        if !self.simplify {
            return self.intern(Node::Binary(op, a, b));
        }
        let (ca, cb) = (self.as_const(a), self.as_const(b));
        if let (Some(x), Some(y)) = (ca, cb) {
            if let Ok(v) = op.eval_checked(x, y) {
                if v.is_finite() {
                    return self.constant(v);
                }
            }
        }
        let neg_of = |g: &Graph, e: ExprId| match *g.node(e) {
            Node::Unary(Op::Neg, x) => Some(x),
            _ => None,
        };
        match op {
            Op::Add => {
                if ca == Some(0.0) {
                    return b;
                }
                if cb == Some(0.0) {
                    return a;
                }
                if let Some(y) = neg_of(self, b) {
                    return self.sub(a, y);
                }
                if let Some(x) = neg_of(self, a) {
                    return self.sub(b, x);
                }
            }
            Op::Sub => {
                if cb == Some(0.0) {
                    return a;
                }
                if ca == Some(0.0) {
                    return self.neg(b);
                }
                if let Some(y) = neg_of(self, b) {
                    return self.add(a, y);
                }
            }
            Op::Mul => {
                if ca == Some(1.0) {
                    return b;
                }
                if cb == Some(1.0) {
                    return a;
                }
                if ca == Some(-1.0) {
                    return self.neg(b);
                }
                if cb == Some(-1.0) {
                    return self.neg(a);
                }
                match (neg_of(self, a), neg_of(self, b)) {
                    (Some(x), Some(y)) => return self.mul(x, y),
                    (Some(x), None) => {
                        let m = self.mul(x, b);
                        return self.neg(m);
                    }
                    (None, Some(y)) => {
                        let m = self.mul(a, y);
                        return self.neg(m);
                    }
                    (None, None) => {}
                }
            }
            Op::Div => {
                if cb == Some(1.0) {
                    return a;
                }
                if cb == Some(-1.0) {
                    return self.neg(a);
                }
                if let Some(x) = neg_of(self, a) {
                    let q = self.div(x, b);
                    return self.neg(q);
                }
                if let Some(y) = neg_of(self, b) {
                    let q = self.div(a, y);
                    return self.neg(q);
                }
            }
            Op::Pow => {
                if let Some(e) = cb {
                    if e == 1.0 {
                        return a;
                    }
                    if e.fract() == 0.0 && e.abs() <= 1024.0 {
                        return self.powi(a, e as i32);
                    }
                }
            }
            Op::Min | Op::Max if a == b => return a,
            _ => {}
        }
        // Order by handle, constants first in products (`2*x`) and last in
        // sums (`x + 1`).
        let key = |g: &Graph, e: ExprId| (g.as_const(e).is_some() == (op == Op::Add), e);
        if op.is_commutative() && key(self, a) > key(self, b) {
            std::mem::swap(&mut a, &mut b);
        }
        self.intern(Node::Binary(op, a, b))
    }

    // ----- structure ----------------------------------------------------

    /// The nodes reachable from `roots`, ascending (a valid evaluation order;
    /// nodes not reachable are dead and left out).
    pub fn reachable(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mask = self.reach_mask(roots);
        mask.iter()
            .enumerate()
            .filter(|(_, &m)| m)
            .map(|(i, _)| ExprId(i as u32))
            .collect()
    }

    /// `mask[i]` is true when node `i` is reachable from `roots`; the mask
    /// covers `0..=max(roots)`.
    pub(crate) fn reach_mask(&self, roots: &[ExprId]) -> Vec<bool> {
        let top = roots.iter().map(|r| r.index() + 1).max().unwrap_or(0);
        let mut mask = vec![false; top];
        for r in roots {
            mask[r.index()] = true;
        }
        for i in (0..top).rev() {
            if mask[i] {
                let (ch, n) = children(&self.nodes[i]);
                for c in &ch[..n] {
                    mask[c.index()] = true;
                }
            }
        }
        mask
    }

    /// The non-smooth ops ([`Op::is_smooth`] false) reachable from `roots`,
    /// ascending by node: what a front end rejects inside dynamics.
    pub fn non_smooth_ops(&self, roots: &[ExprId]) -> Vec<(ExprId, Op)> {
        self.reachable(roots)
            .into_iter()
            .filter_map(|id| match *self.node(id) {
                Node::Unary(op, _) | Node::Binary(op, _, _) if !op.is_smooth() => Some((id, op)),
                _ => None,
            })
            .collect()
    }

    /// The Var slots `id` depends on, sorted and unique.
    pub fn var_deps(&self, id: ExprId) -> Vec<u32> {
        self.leaf_deps(&[id], |n| match n {
            Node::Var(s) => Some(*s),
            _ => None,
        })
    }

    /// The Param slots `id` depends on, sorted and unique.
    pub fn param_deps(&self, id: ExprId) -> Vec<u32> {
        self.leaf_deps(&[id], |n| match n {
            Node::Param(s) => Some(*s),
            _ => None,
        })
    }

    /// The Var slots any of `ids` depends on, sorted and unique.
    pub fn var_deps_many(&self, ids: &[ExprId]) -> Vec<u32> {
        self.leaf_deps(ids, |n| match n {
            Node::Var(s) => Some(*s),
            _ => None,
        })
    }

    fn leaf_deps(&self, ids: &[ExprId], f: impl Fn(&Node) -> Option<u32>) -> Vec<u32> {
        let mask = self.reach_mask(ids);
        let mut out: Vec<u32> = mask
            .iter()
            .enumerate()
            .filter(|(_, &m)| m)
            .filter_map(|(i, _)| f(&self.nodes[i]))
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Largest Var and Param slot used by `roots` (`None` when unused).
    pub fn max_slots(&self, roots: &[ExprId]) -> (Option<u32>, Option<u32>) {
        let mask = self.reach_mask(roots);
        let (mut v, mut p) = (None, None);
        for (i, &m) in mask.iter().enumerate() {
            if m {
                match self.nodes[i] {
                    Node::Var(s) => v = v.max(Some(s)),
                    Node::Param(s) => p = p.max(Some(s)),
                    _ => {}
                }
            }
        }
        (v, p)
    }

    // ----- rewriting ----------------------------------------------------

    /// Rebuild `roots` with some leaves replaced: `f` is called once for
    /// every reachable leaf (Const, Var, Param) and returns its replacement,
    /// or `None` to keep it. Parents are rebuilt through the simplifying
    /// builders (so binding a Param to a constant folds what it can).
    /// Returns the new roots, in order.
    pub fn substitute(
        &mut self,
        roots: &[ExprId],
        mut f: impl FnMut(&mut Graph, &Node) -> Option<ExprId>,
    ) -> Vec<ExprId> {
        let order = self.reachable(roots);
        let mut map: HashMap<ExprId, ExprId, FxBuild> = HashMap::default();
        for id in order {
            let node = self.nodes[id.index()];
            let new = match node {
                Node::Const(_) | Node::Var(_) | Node::Param(_) => f(self, &node).unwrap_or(id),
                Node::Unary(op, a) => {
                    let a2 = map[&a];
                    if a2 == a {
                        id
                    } else {
                        self.unary(a2, op)
                    }
                }
                Node::Binary(op, a, b) => {
                    let (a2, b2) = (map[&a], map[&b]);
                    if (a2, b2) == (a, b) {
                        id
                    } else {
                        self.binary(op, a2, b2)
                    }
                }
            };
            map.insert(id, new);
        }
        roots.iter().map(|r| map[r]).collect()
    }

    /// Copy the expressions `roots` of `other` into this graph (hash-consed
    /// and simplified here); returns their handles in this graph.
    pub fn copy_from(&mut self, other: &Graph, roots: &[ExprId]) -> Vec<ExprId> {
        let order = other.reachable(roots);
        let mut map: HashMap<ExprId, ExprId, FxBuild> = HashMap::default();
        for id in order {
            let new = match other.nodes[id.index()] {
                Node::Const(c) => self.constant(c.get()),
                Node::Var(s) => self.var(s),
                Node::Param(s) => self.param(s),
                Node::Unary(op, a) => self.unary(map[&a], op),
                Node::Binary(op, a, b) => self.binary(op, map[&a], map[&b]),
            };
            map.insert(id, new);
        }
        roots.iter().map(|r| map[r]).collect()
    }

    // ----- evaluation ---------------------------------------------------

    /// Evaluate `id` on `f64` (reference evaluator: visits the reachable
    /// nodes in order; use a [`Tape`](crate::Tape) in hot loops).
    pub fn eval(&self, id: ExprId, vars: &[f64], params: &[f64]) -> Result<f64, EvalError> {
        let mut out = [0.0];
        self.eval_into(&[id], vars, params, &mut out)?;
        Ok(out[0])
    }

    /// Evaluate several outputs on any [`Scalar`].
    pub fn eval_many<S: Scalar>(
        &self,
        ids: &[ExprId],
        vars: &[S],
        params: &[S],
    ) -> Result<Vec<S>, EvalError> {
        let mut out = vec![S::from_f64(0.0); ids.len()];
        self.eval_into(ids, vars, params, &mut out)?;
        Ok(out)
    }

    /// Evaluate one output on any [`Scalar`].
    pub fn eval_scalar<S: Scalar>(
        &self,
        id: ExprId,
        vars: &[S],
        params: &[S],
    ) -> Result<S, EvalError> {
        let mut out = [S::from_f64(0.0)];
        self.eval_into(&[id], vars, params, &mut out)?;
        Ok(out[0])
    }

    fn eval_into<S: Scalar>(
        &self,
        ids: &[ExprId],
        vars: &[S],
        params: &[S],
        out: &mut [S],
    ) -> Result<(), EvalError> {
        let mask = self.reach_mask(ids);
        // Missing inputs first: the smallest missing Var slot, else Param
        // slot (the same rule as `Tape::eval`).
        let mut missing: Option<(bool, u32)> = None;
        for (i, &m) in mask.iter().enumerate() {
            let key = match self.nodes[i] {
                Node::Var(s) if m && s as usize >= vars.len() => (false, s),
                Node::Param(s) if m && s as usize >= params.len() => (true, s),
                _ => continue,
            };
            missing = Some(missing.map_or(key, |k| k.min(key)));
        }
        if let Some((is_param, s)) = missing {
            return Err(if is_param {
                EvalError::MissingInput {
                    leaf: Leaf::Param(s),
                    len: params.len(),
                }
            } else {
                EvalError::MissingInput {
                    leaf: Leaf::Var(s),
                    len: vars.len(),
                }
            });
        }
        let mut val = vec![S::from_f64(0.0); mask.len()];
        for (i, &m) in mask.iter().enumerate() {
            if !m {
                continue;
            }
            val[i] = match self.nodes[i] {
                Node::Const(c) => S::from_f64(c.get()),
                Node::Var(s) => vars[s as usize],
                Node::Param(s) => params[s as usize],
                Node::Unary(op, a) => {
                    let x = val[a.index()];
                    op.eval_checked(x, x).map_err(|kind| EvalError::Domain {
                        op,
                        kind,
                        args: vec![x.value()],
                        node: ExprId(i as u32),
                    })?
                }
                Node::Binary(op, a, b) => {
                    let (x, y) = (val[a.index()], val[b.index()]);
                    op.eval_checked(x, y).map_err(|kind| EvalError::Domain {
                        op,
                        kind,
                        args: vec![x.value(), y.value()],
                        node: ExprId(i as u32),
                    })?
                }
            };
        }
        for (o, id) in out.iter_mut().zip(ids) {
            *o = val[id.index()];
        }
        if out.iter().any(|o| !o.value().is_finite()) {
            // Find the first non-finite input, else the first op that made one.
            let is_bad = |i: usize| mask[i] && !val[i].value().is_finite();
            let leaf_bad = (0..mask.len())
                .find(|&i| is_bad(i) && matches!(self.nodes[i], Node::Var(_) | Node::Param(_)));
            let first = leaf_bad.or_else(|| (0..mask.len()).find(|&i| is_bad(i)));
            if let Some(i) = first {
                return Err(self.non_finite_error(ExprId(i as u32), |e| val[e.index()].value()));
            }
        }
        Ok(())
    }

    /// The error for a non-finite value at node `at`, given the values of
    /// its operands.
    pub(crate) fn non_finite_error(
        &self,
        at: ExprId,
        value_of: impl Fn(ExprId) -> f64,
    ) -> EvalError {
        let value = value_of(at);
        match self.nodes[at.index()] {
            Node::Var(s) => EvalError::NonFiniteInput {
                leaf: Leaf::Var(s),
                value,
            },
            Node::Param(s) => EvalError::NonFiniteInput {
                leaf: Leaf::Param(s),
                value,
            },
            Node::Const(_) => EvalError::NonFinite {
                op: None,
                args: vec![],
                value,
                node: at,
            },
            Node::Unary(op, a) => EvalError::NonFinite {
                op: Some(op),
                args: vec![value_of(a)],
                value,
                node: at,
            },
            Node::Binary(op, a, b) => EvalError::NonFinite {
                op: Some(op),
                args: vec![value_of(a), value_of(b)],
                value,
                node: at,
            },
        }
    }
}
