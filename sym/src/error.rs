//! Errors: small data; the prose lives in the `Display` impls only.

use crate::graph::ExprId;
use crate::op::{DomainKind, Op};
use std::fmt;

/// A leaf slot named in an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Leaf {
    /// Decision-variable slot.
    Var(u32),
    /// Data slot.
    Param(u32),
}

impl fmt::Display for Leaf {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Leaf::Var(s) => write!(f, "vars[{s}]"),
            Leaf::Param(s) => write!(f, "params[{s}]"),
        }
    }
}

/// Why an evaluation failed. `node` is the graph node of the failing op, so
/// a front end can map it back to a source span.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// An op was applied outside its domain.
    #[error("{kind}: `{op}` applied to {} (node {node})", fmt_args(args))]
    Domain {
        /// The op.
        op: Op,
        /// What went wrong.
        kind: DomainKind,
        /// The operand values (1 or 2).
        args: Vec<f64>,
        /// The failing node.
        node: ExprId,
    },
    /// An output was not finite; this is the first node (in evaluation
    /// order) whose value is not finite, e.g. an `exp` that overflowed.
    #[error("{}", fmt_non_finite(*op, args, *value, *node))]
    NonFinite {
        /// The op (`None`: a non-finite constant).
        op: Option<Op>,
        /// The operand values.
        args: Vec<f64>,
        /// The non-finite result.
        value: f64,
        /// The node.
        node: ExprId,
    },
    /// An input slot holds a non-finite number that reached an output.
    #[error("input {leaf} is not finite: {value}")]
    NonFiniteInput {
        /// The slot.
        leaf: Leaf,
        /// Its value.
        value: f64,
    },
    /// An input slice is too short for a slot the expressions use.
    #[error("input {leaf} is used but only {len} values were given")]
    MissingInput {
        /// The first missing slot.
        leaf: Leaf,
        /// Length of the slice given.
        len: usize,
    },
    /// The output slice has the wrong length.
    #[error("output buffer has length {got}, but the tape has {expected} outputs")]
    OutputLength {
        /// Number of tape outputs.
        expected: usize,
        /// Length given.
        got: usize,
    },
}

fn fmt_non_finite(op: Option<Op>, args: &[f64], value: f64, node: ExprId) -> String {
    match op {
        Some(op) => format!(
            "non-finite value {value} from `{op}` applied to {} (node {node})",
            fmt_args(args)
        ),
        None => format!("non-finite constant {value} (node {node})"),
    }
}

fn fmt_args(args: &[f64]) -> String {
    match args {
        [a] => num(*a),
        [a, b] => format!("({}, {})", num(*a), num(*b)),
        _ => "()".to_string(),
    }
}

/// A number as a person reads it: `1e300`, not 301 digits.
fn num(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Misuse of the graph API (wrong arity, foreign handle, mismatched lengths).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GraphError {
    /// `op` takes `expected` operands.
    #[error("`{op}` takes {expected} operand(s), got {got}")]
    Arity {
        /// The op.
        op: Op,
        /// Its arity.
        expected: usize,
        /// Operands given.
        got: usize,
    },
    /// A handle that is not a node of this graph.
    #[error("handle {0} is not a node of this graph")]
    InvalidHandle(ExprId),
    /// `outputs` and `multipliers` differ in length.
    #[error("{outputs} outputs but {multipliers} multipliers")]
    MultiplierCount {
        /// Number of outputs.
        outputs: usize,
        /// Number of multipliers.
        multipliers: usize,
    },
    /// A multiplier depends on a variable we differentiate with respect to.
    #[error("multiplier {index} depends on vars[{slot}], which is differentiated")]
    MultiplierDependsOnWrt {
        /// Position of the multiplier.
        index: usize,
        /// The offending Var slot.
        slot: u32,
    },
}
