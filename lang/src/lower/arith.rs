//! Arithmetic on lowered values: scalar and vector `+ - * / ^`, and the
//! constant arithmetic that cannot be a number (E0126).

use super::*;

impl<'a> Lowerer<'a> {
    pub(super) fn binop(&mut self, op: BinOp, a: Val, b: Val, span: Span) -> Option<Val> {
        let f = |g: &mut Graph, x: ExprId, y: ExprId| match op {
            BinOp::Add => g.add(x, y),
            BinOp::Sub => g.sub(x, y),
            BinOp::Mul => g.mul(x, y),
            BinOp::Div => g.div(x, y),
            BinOp::Pow => g.pow(x, y),
        };
        // Constant arithmetic that cannot be a number: a division by the
        // constant 0 (`u / 0`), or constants folded to an infinity or NaN
        // (`1e308 * 10`). They passed `check` and failed in `solve` with no
        // place in the file.
        let (ca, cb) = (a.comps(), b.comps());
        if op == BinOp::Div && cb.iter().any(|&y| self.g.as_const(y) == Some(0.0)) {
            self.emit(
                err(
                    "E0126",
                    "division by zero",
                    span,
                    "the divisor is the constant 0",
                )
                .with_help(
                    "divide by a non-zero constant, or write the expression without the division",
                ),
            );
            return None;
        }
        // Constant operands whose result is not finite (the graph folds
        // only finite results, so it would stay a node).
        let pairs: Vec<(ExprId, ExprId)> = if ca.len() == cb.len() {
            ca.iter().copied().zip(cb.iter().copied()).collect()
        } else if ca.len() == 1 {
            cb.iter().map(|&y| (ca[0], y)).collect()
        } else if cb.len() == 1 {
            ca.iter().map(|&x| (x, cb[0])).collect()
        } else {
            Vec::new()
        };
        let bad = pairs.iter().find_map(|&(x, y)| {
            let (x, y) = (self.g.as_const(x)?, self.g.as_const(y)?);
            let v = match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
            };
            (!v.is_finite()).then_some(v)
        });
        if let Some(c) = bad {
            self.emit(
                err(
                    "E0126",
                    format!("this constant expression is not a finite number ({c})"),
                    span,
                    "evaluates to a non-finite constant",
                )
                .with_help("the numbers overflow f64 (about 1.8e308): rescale the model's units"),
            );
            return None;
        }
        let v = self.binop_values(op, a, b, span, f)?;
        Some(v)
    }

    fn binop_values(
        &mut self,
        op: BinOp,
        a: Val,
        b: Val,
        span: Span,
        f: impl Fn(&mut Graph, ExprId, ExprId) -> ExprId,
    ) -> Option<Val> {
        match (a, b) {
            (Val::S(x), Val::S(y)) => Some(Val::S(f(&mut self.g, x, y))),
            (Val::V(xs), Val::V(ys)) => {
                if xs.len() != ys.len() {
                    self.emit(
                        err(
                            "E0104",
                            format!(
                                "shape mismatch: vectors of {} and {} components",
                                xs.len(),
                                ys.len()
                            ),
                            span,
                            "here",
                        )
                        .with_help(format!(
                            "write one value per component on both sides: {} here (a declared vector's length is its declaration's, e.g. `label l[{}]`)",
                            xs.len(),
                            xs.len()
                        )),
                    );
                    return None;
                }
                if matches!(op, BinOp::Mul | BinOp::Div | BinOp::Pow) {
                    self.emit(
                        err(
                            "E0104",
                            format!("`{}` between two vectors is not defined", op.as_str()),
                            span,
                            "vector op vector",
                        )
                        .with_help("write the components, or use `norm(...)`"),
                    );
                    return None;
                }
                Some(Val::V(
                    xs.iter()
                        .zip(&ys)
                        .map(|(&x, &y)| f(&mut self.g, x, y))
                        .collect(),
                ))
            }
            (Val::S(x), Val::V(ys)) => {
                if matches!(op, BinOp::Div | BinOp::Pow) {
                    self.emit(err(
                        "E0104",
                        format!("a scalar `{}` a vector is not defined", op.as_str()),
                        span,
                        "scalar op vector",
                    ));
                    return None;
                }
                Some(Val::V(ys.iter().map(|&y| f(&mut self.g, x, y)).collect()))
            }
            (Val::V(xs), Val::S(y)) => {
                if op == BinOp::Pow {
                    self.emit(
                        err(
                            "E0104",
                            "a vector cannot be raised to a power",
                            span,
                            "vector ^ scalar",
                        )
                        .with_help("use `norm(v)^2` or write the components"),
                    );
                    return None;
                }
                Some(Val::V(xs.iter().map(|&x| f(&mut self.g, x, y)).collect()))
            }
        }
    }
}
