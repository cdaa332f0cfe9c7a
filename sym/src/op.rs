//! The op table. Every fact about an operation lives in one exhaustive
//! `match` per aspect, next to each other in this file: arity, name,
//! evaluation on any [`Scalar`], domain check, symbolic partial derivative,
//! printing, Rust emission, smoothness. Adding an op without covering every
//! aspect does not compile.

use crate::graph::{ExprId, Graph};
use crate::scalar::Scalar;
use std::fmt;

/// An operation of the expression graph (leaves are [`Node::Const`],
/// [`Node::Var`], [`Node::Param`](crate::Node::Param)).
///
/// [`Node::Const`]: crate::Node::Const
/// [`Node::Var`]: crate::Node::Var
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Op {
    // binary
    /// `a + b`
    Add,
    /// `a - b`
    Sub,
    /// `a * b`
    Mul,
    /// `a / b`; domain: `b != 0`.
    Div,
    /// `a ^ b` (real exponent, `powf`); domain: not (`a < 0` and `b` non-integer), not (`a == 0` and `b < 0`).
    Pow,
    /// `atan2(a, b)`: the angle of the point `(b, a)`.
    Atan2,
    /// `min(a, b)` (NaN-propagating; not smooth).
    Min,
    /// `max(a, b)` (NaN-propagating; not smooth).
    Max,
    // unary
    /// `-a`
    Neg,
    /// `a ^ n` with an integer exponent (`powi`); domain: not (`a == 0` and `n < 0`).
    Powi(i32),
    /// `sqrt(a)`; domain: `a >= 0`.
    Sqrt,
    /// `exp(a)`
    Exp,
    /// natural logarithm `log(a)`; domain: `a > 0`.
    Log,
    /// `sin(a)`
    Sin,
    /// `cos(a)`
    Cos,
    /// `tan(a)`
    Tan,
    /// `atan(a)`
    Atan,
    /// `tanh(a)`
    Tanh,
    /// `abs(a)` (not smooth at 0).
    Abs,
    /// `sign(a)` ∈ {-1, 0, 1} (discontinuous; derivative taken as 0).
    Sign,
    /// `sigmoid(a) = 1 / (1 + exp(-a))`, overflow-safe.
    Sigmoid,
    /// `softplus(a) = log(1 + exp(a))`, overflow-safe.
    Softplus,
}

/// Why an op's argument is outside its domain. See [`Op::eval_checked`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DomainKind {
    /// `sqrt` of a negative number.
    SqrtOfNegative,
    /// `log` of zero or of a negative number.
    LogOfNonPositive,
    /// Division by zero.
    DivisionByZero,
    /// A negative base raised to a non-integer power.
    NegativeBaseNonIntegerPower,
    /// Zero raised to a negative power.
    ZeroToNegativePower,
}

impl fmt::Display for DomainKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DomainKind::SqrtOfNegative => "square root of a negative number",
            DomainKind::LogOfNonPositive => "logarithm of a non-positive number",
            DomainKind::DivisionByZero => "division by zero",
            DomainKind::NegativeBaseNonIntegerPower => {
                "negative base raised to a non-integer power"
            }
            DomainKind::ZeroToNegativePower => "zero raised to a negative power",
        })
    }
}

/// How a Rust emitter writes an op on `f64` operands `a`, `b`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RustForm {
    /// `a OP b`, e.g. `"+"`.
    Infix(&'static str),
    /// `OP a`, e.g. `"-"`.
    Prefix(&'static str),
    /// `a.NAME()`, e.g. `"sqrt"`.
    Method(&'static str),
    /// `a.NAME(b)`, e.g. `"powf"`, `"atan2"`.
    Method2(&'static str),
    /// `a.NAME(n)` with the op's integer payload, e.g. `"powi"`.
    MethodInt(&'static str),
    /// `NAME(a)` or `NAME(a, b)`: a function from [`HELPERS_SOURCE`](crate::HELPERS_SOURCE).
    Helper(&'static str),
}

/// How an op prints in infix form.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Notation {
    /// `a OP b` with the given precedence (higher binds tighter); left-associative.
    Infix(&'static str, u8),
    /// `a ^ b`, right-associative, precedence [`Notation::POW`].
    Power,
    /// `-a`, precedence [`Notation::NEG`].
    Prefix(&'static str),
    /// `name(a)` / `name(a, b)`.
    Call(&'static str),
}

impl Notation {
    /// Precedence of `+`, `-`.
    pub const SUM: u8 = 1;
    /// Precedence of `*`, `/`.
    pub const PRODUCT: u8 = 2;
    /// Precedence of unary minus (and of negative constants).
    pub const NEG: u8 = 3;
    /// Precedence of `^`.
    pub const POW: u8 = 4;
    /// Precedence of atoms and calls.
    pub const ATOM: u8 = 5;
}

/// All ops without payload, in table order (`Powi` appears as `Powi(2)`).
pub const ALL_OPS: [Op; 22] = [
    Op::Add,
    Op::Sub,
    Op::Mul,
    Op::Div,
    Op::Pow,
    Op::Atan2,
    Op::Min,
    Op::Max,
    Op::Neg,
    Op::Powi(2),
    Op::Sqrt,
    Op::Exp,
    Op::Log,
    Op::Sin,
    Op::Cos,
    Op::Tan,
    Op::Atan,
    Op::Tanh,
    Op::Abs,
    Op::Sign,
    Op::Sigmoid,
    Op::Softplus,
];

impl Op {
    /// Number of operands: 1 or 2.
    pub fn arity(self) -> usize {
        match self {
            Op::Add | Op::Sub | Op::Mul | Op::Div | Op::Pow | Op::Atan2 | Op::Min | Op::Max => 2,
            Op::Neg
            | Op::Powi(_)
            | Op::Sqrt
            | Op::Exp
            | Op::Log
            | Op::Sin
            | Op::Cos
            | Op::Tan
            | Op::Atan
            | Op::Tanh
            | Op::Abs
            | Op::Sign
            | Op::Sigmoid
            | Op::Softplus => 1,
        }
    }

    /// Short lowercase name (`"add"`, `"sqrt"`, `"powi"`, …), for messages.
    pub fn name(self) -> &'static str {
        match self {
            Op::Add => "add",
            Op::Sub => "sub",
            Op::Mul => "mul",
            Op::Div => "div",
            Op::Pow => "pow",
            Op::Atan2 => "atan2",
            Op::Min => "min",
            Op::Max => "max",
            Op::Neg => "neg",
            Op::Powi(_) => "powi",
            Op::Sqrt => "sqrt",
            Op::Exp => "exp",
            Op::Log => "log",
            Op::Sin => "sin",
            Op::Cos => "cos",
            Op::Tan => "tan",
            Op::Atan => "atan",
            Op::Tanh => "tanh",
            Op::Abs => "abs",
            Op::Sign => "sign",
            Op::Sigmoid => "sigmoid",
            Op::Softplus => "softplus",
        }
    }

    /// The op written as a function call `name(args)` in a model, if any:
    /// `sqrt exp log ln sin cos tan atan atan2 tanh abs sign min max sigmoid
    /// softplus pow`. Operators (`+ - * / ^`) are not looked up here.
    pub fn function_by_name(name: &str) -> Option<Op> {
        Some(match name {
            "sqrt" => Op::Sqrt,
            "exp" => Op::Exp,
            "log" | "ln" => Op::Log,
            "sin" => Op::Sin,
            "cos" => Op::Cos,
            "tan" => Op::Tan,
            "atan" | "arctan" => Op::Atan,
            "atan2" => Op::Atan2,
            "tanh" => Op::Tanh,
            "abs" => Op::Abs,
            "sign" | "sgn" => Op::Sign,
            "min" => Op::Min,
            "max" => Op::Max,
            "sigmoid" => Op::Sigmoid,
            "softplus" => Op::Softplus,
            "pow" => Op::Pow,
            _ => return None,
        })
    }

    /// `a op b == b op a` exactly (the graph orders commutative operands).
    pub fn is_commutative(self) -> bool {
        matches!(self, Op::Add | Op::Mul | Op::Min | Op::Max)
    }

    /// False for the ops that are not twice continuously differentiable on
    /// the interior of their domain: `abs`, `min`, `max`, `sign`. The front
    /// end rejects them inside dynamics; [`Op::smooth_substitute`] says what
    /// to write instead.
    pub fn is_smooth(self) -> bool {
        !matches!(self, Op::Abs | Op::Min | Op::Max | Op::Sign)
    }

    /// For a non-smooth op, a smooth form to suggest (with a small `eps`),
    /// matching the builders [`Graph::smooth_abs`], [`Graph::smooth_min`],
    /// [`Graph::smooth_max`], [`Graph::smooth_sign`].
    pub fn smooth_substitute(self) -> Option<&'static str> {
        match self {
            Op::Abs => Some("sqrt(x^2 + eps^2)"),
            Op::Min => Some("a - eps*softplus((a - b)/eps)"),
            Op::Max => Some("b + eps*softplus((a - b)/eps)"),
            Op::Sign => Some("tanh(x/eps)"),
            _ => None,
        }
    }

    /// Evaluate on any scalar, without domain checks (a unary op ignores `b`).
    #[inline(always)]
    pub fn eval<S: Scalar>(self, a: S, b: S) -> S {
        match self {
            Op::Add => a + b,
            Op::Sub => a - b,
            Op::Mul => a * b,
            Op::Div => a / b,
            Op::Pow => a.powf(b),
            Op::Atan2 => a.atan2(b),
            Op::Min => a.min(b),
            Op::Max => a.max(b),
            Op::Neg => -a,
            Op::Powi(n) => a.powi(n),
            Op::Sqrt => a.sqrt(),
            Op::Exp => a.exp(),
            Op::Log => a.ln(),
            Op::Sin => a.sin(),
            Op::Cos => a.cos(),
            Op::Tan => a.tan(),
            Op::Atan => a.atan(),
            Op::Tanh => a.tanh(),
            Op::Abs => a.abs(),
            Op::Sign => a.sign(),
            Op::Sigmoid => a.sigmoid(),
            Op::Softplus => a.softplus(),
        }
    }

    /// Evaluate with the domain check (on [`Scalar::value`]). NaN operands
    /// pass the checks and propagate; overflow is not a domain error (the
    /// evaluators report non-finite outputs separately).
    #[inline(always)]
    pub fn eval_checked<S: Scalar>(self, a: S, b: S) -> Result<S, DomainKind> {
        // One match (one jump) per op: this is the tape's inner loop.
        Ok(match self {
            Op::Add => a + b,
            Op::Sub => a - b,
            Op::Mul => a * b,
            Op::Div => {
                if b.value() == 0.0 {
                    return Err(DomainKind::DivisionByZero);
                }
                a / b
            }
            Op::Pow => {
                let (x, e) = (a.value(), b.value());
                if x < 0.0 && e.fract() != 0.0 && e.is_finite() {
                    return Err(DomainKind::NegativeBaseNonIntegerPower);
                }
                if x == 0.0 && e < 0.0 {
                    return Err(DomainKind::ZeroToNegativePower);
                }
                a.powf(b)
            }
            Op::Powi(n) => {
                if n < 0 && a.value() == 0.0 {
                    return Err(DomainKind::ZeroToNegativePower);
                }
                a.powi(n)
            }
            Op::Sqrt => {
                if a.value() < 0.0 {
                    return Err(DomainKind::SqrtOfNegative);
                }
                a.sqrt()
            }
            Op::Log => {
                if a.value() <= 0.0 {
                    return Err(DomainKind::LogOfNonPositive);
                }
                a.ln()
            }
            Op::Atan2
            | Op::Min
            | Op::Max
            | Op::Neg
            | Op::Exp
            | Op::Sin
            | Op::Cos
            | Op::Tan
            | Op::Atan
            | Op::Tanh
            | Op::Abs
            | Op::Sign
            | Op::Sigmoid
            | Op::Softplus => self.eval(a, b),
        })
    }

    /// The domain checks of the op, exactly as [`Op::eval_checked`] does
    /// them, for an emitter: each entry is a Rust boolean expression over
    /// the `f64` operands `a` and `b` that is **true when the argument is
    /// outside the domain**, and the error kind to report. Empty: defined
    /// everywhere.
    pub fn domain_checks(self) -> &'static [(&'static str, DomainKind)] {
        match self {
            Op::Div => &[("b == 0.0", DomainKind::DivisionByZero)],
            Op::Sqrt => &[("a < 0.0", DomainKind::SqrtOfNegative)],
            Op::Log => &[("a <= 0.0", DomainKind::LogOfNonPositive)],
            Op::Pow => &[
                (
                    "a < 0.0 && b.fract() != 0.0 && b.is_finite()",
                    DomainKind::NegativeBaseNonIntegerPower,
                ),
                ("a == 0.0 && b < 0.0", DomainKind::ZeroToNegativePower),
            ],
            Op::Powi(n) if n < 0 => &[("a == 0.0", DomainKind::ZeroToNegativePower)],
            _ => &[],
        }
    }

    /// Symbolic partial derivative `∂ op(a, b) / ∂ arg` (arg 0 is `a`, 1 is
    /// `b`), built in `g`. `value` is the node `op(a, b)` itself, reused by
    /// ops whose derivative mentions their result (exp, sqrt, tanh, …).
    /// `None` means identically zero (the term is dropped, which keeps
    /// sparsity exact; `sign`'s derivative is taken as 0 everywhere).
    pub fn partial(
        self,
        g: &mut Graph,
        a: ExprId,
        b: ExprId,
        value: ExprId,
        arg: usize,
    ) -> Option<ExprId> {
        let one = |g: &mut Graph| g.constant(1.0);
        Some(match (self, arg) {
            (Op::Add, _) => one(g),
            (Op::Sub, 0) => one(g),
            (Op::Sub, _) => g.constant(-1.0),
            (Op::Mul, 0) => b,
            (Op::Mul, _) => a,
            (Op::Div, 0) => {
                let o = one(g);
                g.div(o, b)
            }
            (Op::Div, _) => {
                // -(a/b)/b
                let q = g.div(value, b);
                g.neg(q)
            }
            (Op::Pow, 0) => {
                // b * a^(b-1)
                let o = one(g);
                let bm1 = g.sub(b, o);
                let p = g.pow(a, bm1);
                g.mul(b, p)
            }
            (Op::Pow, _) => {
                let l = g.log(a);
                g.mul(value, l)
            }
            (Op::Atan2, _) => {
                // d/da atan2(a, b) = b / (a² + b²);  d/db = -a / (a² + b²)
                let a2 = g.powi(a, 2);
                let b2 = g.powi(b, 2);
                let r2 = g.add(a2, b2);
                if arg == 0 {
                    g.div(b, r2)
                } else {
                    let q = g.div(a, r2);
                    g.neg(q)
                }
            }
            (Op::Min | Op::Max, _) => {
                // (1 ∓ sign(a - b)) / 2; ½ at ties
                let d = g.sub(a, b);
                let s = g.sign(d);
                let o = one(g);
                let plus = matches!((self, arg), (Op::Max, 0) | (Op::Min, 1));
                let t = if plus { g.add(o, s) } else { g.sub(o, s) };
                let h = g.constant(0.5);
                g.mul(h, t)
            }
            (Op::Neg, _) => g.constant(-1.0),
            (Op::Powi(n), _) => match n {
                0 => return None,
                1 => one(g),
                _ => {
                    let c = g.constant(f64::from(n));
                    let p = g.powi(a, n - 1);
                    g.mul(c, p)
                }
            },
            (Op::Sqrt, _) => {
                let h = g.constant(0.5);
                g.div(h, value)
            }
            (Op::Exp, _) => value,
            (Op::Log, _) => {
                let o = one(g);
                g.div(o, a)
            }
            (Op::Sin, _) => g.cos(a),
            (Op::Cos, _) => {
                let s = g.sin(a);
                g.neg(s)
            }
            (Op::Tan, _) => {
                let o = one(g);
                let t2 = g.powi(value, 2);
                g.add(o, t2)
            }
            (Op::Atan, _) => {
                let o = one(g);
                let a2 = g.powi(a, 2);
                let d = g.add(o, a2);
                g.div(o, d)
            }
            (Op::Tanh, _) => {
                let o = one(g);
                let t2 = g.powi(value, 2);
                g.sub(o, t2)
            }
            (Op::Abs, _) => g.sign(a),
            (Op::Sign, _) => return None,
            (Op::Sigmoid, _) => {
                let o = one(g);
                let c = g.sub(o, value);
                g.mul(value, c)
            }
            (Op::Softplus, _) => g.sigmoid(a),
        })
    }

    /// How the op prints.
    pub fn notation(self) -> Notation {
        match self {
            Op::Add => Notation::Infix("+", Notation::SUM),
            Op::Sub => Notation::Infix("-", Notation::SUM),
            Op::Mul => Notation::Infix("*", Notation::PRODUCT),
            Op::Div => Notation::Infix("/", Notation::PRODUCT),
            Op::Pow | Op::Powi(_) => Notation::Power,
            Op::Neg => Notation::Prefix("-"),
            Op::Atan2
            | Op::Min
            | Op::Max
            | Op::Sqrt
            | Op::Exp
            | Op::Log
            | Op::Sin
            | Op::Cos
            | Op::Tan
            | Op::Atan
            | Op::Tanh
            | Op::Abs
            | Op::Sign
            | Op::Sigmoid
            | Op::Softplus => Notation::Call(self.name()),
        }
    }

    /// How a Rust emitter writes the op on `f64`; the result equals
    /// [`Op::eval`]`::<f64>` bit for bit.
    pub fn rust_form(self) -> RustForm {
        match self {
            Op::Add => RustForm::Infix("+"),
            Op::Sub => RustForm::Infix("-"),
            Op::Mul => RustForm::Infix("*"),
            Op::Div => RustForm::Infix("/"),
            Op::Pow => RustForm::Method2("powf"),
            Op::Atan2 => RustForm::Method2("atan2"),
            Op::Min => RustForm::Helper("tgx_min"),
            Op::Max => RustForm::Helper("tgx_max"),
            Op::Neg => RustForm::Prefix("-"),
            Op::Powi(_) => RustForm::MethodInt("powi"),
            Op::Sqrt => RustForm::Method("sqrt"),
            Op::Exp => RustForm::Method("exp"),
            Op::Log => RustForm::Method("ln"),
            Op::Sin => RustForm::Method("sin"),
            Op::Cos => RustForm::Method("cos"),
            Op::Tan => RustForm::Method("tan"),
            Op::Atan => RustForm::Method("atan"),
            Op::Tanh => RustForm::Method("tanh"),
            Op::Abs => RustForm::Method("abs"),
            Op::Sign => RustForm::Helper("tgx_sign"),
            Op::Sigmoid => RustForm::Helper("tgx_sigmoid"),
            Op::Softplus => RustForm::Helper("tgx_softplus"),
        }
    }
}

impl fmt::Display for Op {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Op::Powi(n) => write!(f, "powi({n})"),
            _ => f.write_str(self.name()),
        }
    }
}
