//! `tgx-sym`: the symbolic engine of tgxc — a hash-consed expression graph
//! with one op table that drives evaluation, derivatives, printing and Rust
//! emission, plus exact symbolic Jacobians / Hessians with sparsity and a
//! fast tape evaluator.
//!
//! # The central data structure
//! A [`Graph`] is an arena of [`Node`]s addressed by typed handles
//! [`ExprId`]`(u32)`. Leaves are [`Node::Const`] (an `f64`), [`Node::Var`]
//! (a decision-variable slot: state, control, static variable, time, …) and
//! [`Node::Param`] (a run-time data slot, e.g. a city's centre, bound when a
//! kernel is iterated over a family — how loops over cities are generated
//! instead of unrolled graphs). Inner nodes are [`Node::Unary`] /
//! [`Node::Binary`] applications of an [`Op`].
//!
//! # Invariants
//! 1. **Children before parents**: every operand handle is smaller than its
//!    node's handle, so ascending order is an evaluation order — the graph
//!    is already a tape.
//! 2. **Hash-consing**: a node is stored once; inserting an identical node
//!    returns the existing handle ([`Graph::insert`], every builder). Common
//!    subexpressions are shared for free. Constants are keyed by their bits
//!    after mapping `-0.0` to `0.0` and all NaNs to one NaN.
//! 3. **One op table**: everything about an op is an exhaustive `match` in
//!    [`op`]: [`Op::arity`], [`Op::eval`] (generic over [`Scalar`]),
//!    [`Op::eval_checked`] (domain), [`Op::partial`] (symbolic derivative),
//!    [`Op::notation`] (printing), [`Op::rust_form`] (emission; the `f64`
//!    result equals [`Op::eval`]`::<f64>` bit for bit, helpers in
//!    [`HELPERS_SOURCE`]), [`Op::is_smooth`] / [`Op::smooth_substitute`].
//! 4. **Derivatives only w.r.t. Vars**; Params and Consts are constants.
//! 5. **No recursion** over the graph anywhere (evaluation, differentiation,
//!    printing, pruning), so 100 000-deep expressions are fine.
//!
//! # Simplification (on insert, in graphs from [`Graph::new`])
//! Rules are exact in IEEE `f64` — the simplified node computes the same
//! value as the unsimplified one, bit for bit, **except the sign of a zero
//! result** (`x + 0 → x` turns `-0 + 0 = +0` into `-0`) — and never discard
//! a non-constant operand, so every domain error of the unsimplified graph
//! is still reported:
//! * constant folding when every operand is a constant, the op is inside
//!   its domain and the result is finite (otherwise the node is kept so the
//!   evaluator reports the error with its op);
//! * `x + 0`, `0 + x`, `x - 0`, `x * 1`, `1 * x`, `x / 1`, `x ^ 1`,
//!   `powi(x, 1)` → `x`; `0 - x`, `x * -1`, `x / -1` → `-x`; `-(-x)` → `x`;
//! * `x + (-y)` → `x - y`, `x - (-y)` → `x + y`, `(-x) * y` → `-(x * y)`,
//!   `(-x) / y`, `x / (-y)` → `-(x / y)`;
//! * `min(x, x)`, `max(x, x)` → `x`;
//! * operands of commutative ops (`+ * min max`) are ordered by handle,
//!   constants first in products and last in sums (exact: IEEE `+`, `*`
//!   commute).
//! * One rule changes rounding: `x ^ k` with an integer constant `|k| ≤ 1024`
//!   becomes `powi(x, k)` (repeated multiplication; can differ from `powf`
//!   by a few ulps; same domain).
//!
//! Deliberately **not** done: `x * 0 → 0` and `x - x → 0` (wrong for
//! `x = ±inf`/NaN and they would hide domain errors inside `x`),
//! `x ^ 0 → 1` (hides errors), reassociation (changes rounding).
//! [`Graph::new_unsimplified`] builds without any of these rules.
//!
//! # Derivatives
//! [`Graph::gradient`], [`Graph::jacobian`] and
//! [`Graph::hessian_lagrangian`] build new nodes in the same graph by
//! reverse accumulation; structurally zero entries never appear in the
//! returned [`Pattern`] (a partial that is identically zero, such as that of
//! `sign` or of an independent operand, is dropped). The Hessian of
//! `Σ λᵢ fᵢ` takes the multipliers as expressions (usually `param` slots), so
//! one emitted kernel serves every λ; its pattern is the lower triangle.
//!
//! # Evaluation and errors
//! [`Graph::eval`] is the reference evaluator; [`Tape`] is the fast one
//! (pruned, register-allocated, allocation-free with a [`Workspace`]). Both
//! run [`Op::eval_checked`] on every op in graph order and return the first
//! domain violation as [`EvalError::Domain`] (sqrt of a negative, log of a
//! non-positive, division by zero, negative base with non-integer exponent,
//! zero to a negative power). A non-finite **output** (overflow, inf - inf,
//! NaN input) is an error too, naming the first non-finite input, else the
//! first node in graph order whose value is non-finite. Both evaluators
//! give bit-identical values and identical errors.
//!
//! # API at a glance
//! * build: [`Graph::new`], [`Graph::constant`], [`Graph::var`],
//!   [`Graph::param`], one method per op ([`Graph::add`], [`Graph::sqrt`],
//!   [`Graph::powi`], …), [`Graph::apply`]`(op, &args)` with
//!   [`Op::function_by_name`] for front ends, [`Graph::insert`] (raw),
//!   helpers [`Graph::sum`], [`Graph::norm2`], [`Graph::smooth_norm`],
//!   [`Graph::smooth_abs`] / `smooth_min` / `smooth_max` / `smooth_sign`;
//! * inspect: [`Graph::node`], [`Graph::var_deps`], [`Graph::param_deps`],
//!   [`Graph::reachable`], [`Graph::non_smooth_ops`], [`Graph::display`];
//! * rewrite: [`Graph::substitute`] (bind or rename leaves),
//!   [`Graph::copy_from`] (copy / compact into another graph);
//! * differentiate: [`Graph::diff`], [`Graph::gradient`],
//!   [`Graph::jacobian`], [`Graph::hessian_lagrangian`];
//! * evaluate: [`Graph::eval`], [`Graph::eval_many`] (any [`Scalar`]),
//!   [`Tape::compile`] + [`Tape::eval`] with a [`Workspace`], or
//!   [`Tape::eval_batch`] over many points (collocation nodes, cities) with a
//!   [`BatchWorkspace`] — [`LANES`] points per dispatch, same bits;
//! * emit: [`Op::rust_form`], [`Op::domain_checks`], [`HELPERS_SOURCE`],
//!   [`Tape::instruction_nodes`] / [`Graph::reachable`] for the order.
//!
//! # Example
//! ```
//! use tgx_sym::{Graph, Tape, Workspace};
//! let mut g = Graph::new();
//! let (x, y, c) = (g.var(0), g.var(1), g.param(0));
//! let dx = g.sub(x, c);
//! let r = g.norm2(&[dx, y]);                   // sqrt((x0 - p0)^2 + x1^2)
//! assert_eq!(g.display(r).to_string(), "sqrt((x0 - p0)^2 + x1^2)");
//! let (pat, jac) = g.jacobian(&[r], &[0, 1]);
//! assert_eq!(pat.nnz(), 2);
//! let tape = Tape::compile(&g, &jac);
//! let mut ws = Workspace::new();
//! let mut out = [0.0; 2];
//! tape.eval(&mut ws, &[5.0, 3.0], &[1.0], &mut out).unwrap(); // ∂r/∂x0, ∂r/∂x1 at r = 5
//! assert!((out[0] - 0.8).abs() < 1e-15 && (out[1] - 0.6).abs() < 1e-15);
//! ```

mod batch;
mod diff;
mod display;
mod error;
mod graph;
pub mod op;
mod scalar;
mod sparsity;
mod tape;

/// Exact `f64` implementations of `min`, `max`, `sign`, `sigmoid`,
/// `softplus` (also available as source text: [`HELPERS_SOURCE`]).
#[path = "helpers.rs"]
pub mod helpers;

/// Source of [`helpers`], for emitters to paste into generated code so the
/// emitted functions agree with the tape bit for bit.
pub const HELPERS_SOURCE: &str = include_str!("helpers.rs");

pub use batch::{Batch, BatchError, BatchWorkspace, LANES};
pub use display::{fmt_const, DefaultNames, DisplayExpr, Names, DEFAULT_BUDGET};
pub use error::{EvalError, GraphError, Leaf};
pub use graph::{Const, ExprId, Graph, Node};
pub use op::{DomainKind, Notation, Op, RustForm, ALL_OPS};
pub use scalar::{Dual, Scalar};
pub use sparsity::Pattern;
pub use tape::{Tape, Workspace};
