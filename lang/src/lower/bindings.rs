//! Loop bindings (`for i in 1..N`), scopes and name lookup.

use super::*;

impl<'a> Lowerer<'a> {
    // ------------------------------------------------------------ bindings

    /// Runs `f` with the bindings in scope. Literal ranges are unrolled
    /// (`f` runs once per value); data-sized ranges open a loop.
    pub(super) fn with_bindings(
        &mut self,
        bindings: &[ast::Binding],
        allow_loops: bool,
        mut f: impl FnMut(&mut Self),
    ) {
        self.with_bindings_dyn(bindings, allow_loops, &mut f)
    }

    pub(super) fn with_bindings_dyn(
        &mut self,
        bindings: &[ast::Binding],
        allow_loops: bool,
        f: &mut dyn FnMut(&mut Self),
    ) {
        let Some((b, rest)) = bindings.split_first() else {
            f(self);
            return;
        };
        let lo = self.size_expr(&b.lo);
        let hi = self.size_expr(&b.hi);
        let (Some(lo), Some(hi)) = (lo, hi) else {
            return;
        };
        if lo.size.is_none() && hi.size.is_none() {
            if hi.offset - lo.offset >= MAX_UNROLL {
                self.emit(err(
                    "E0118",
                    format!("a literal range longer than {MAX_UNROLL}"),
                    b.span,
                    "too long",
                ));
                return;
            }
            for v in lo.offset..=hi.offset {
                self.scopes.push((b.var.name.clone(), Bound::Value(v)));
                self.with_bindings_dyn(rest, allow_loops, f);
                self.scopes.pop();
            }
            return;
        }
        if !allow_loops {
            self.emit(
                err(
                    "E0118",
                    "a data-sized range is not supported here",
                    b.span,
                    "range depends on data",
                )
                .with_help("use a literal range, e.g. `1..4`"),
            );
            return;
        }
        let id = self.new_loop(b, lo, hi);
        self.scopes.push((b.var.name.clone(), Bound::Loop(id)));
        self.open_loops.push(id);
        self.with_bindings_dyn(rest, allow_loops, f);
        self.open_loops.pop();
        self.scopes.pop();
    }

    pub(super) fn new_loop(&mut self, b: &ast::Binding, lo: SizeExpr, hi: SizeExpr) -> LoopId {
        let id = self.loops.len();
        self.loops.push(Loop {
            name: b.var.name.clone(),
            lo,
            hi,
            span: b.span,
        });
        id
    }

    /// `1`, `N`, `N - 1`, `N + 1` as a size expression.
    pub(super) fn size_expr(&mut self, e: &Expr) -> Option<SizeExpr> {
        match self.index_value(e) {
            Some(IndexTerm {
                var: None,
                size,
                offset,
            }) => Some(SizeExpr { size, offset }),
            Some(_) => {
                self.emit(err(
                    "E0118",
                    "a range bound cannot depend on a loop variable",
                    e.span,
                    "here",
                ));
                None
            }
            None => None,
        }
    }

    /// An integer index expression: literals, loop variables, sizes, `+`, `-`.
    pub(super) fn index_value(&mut self, e: &Expr) -> Option<IndexTerm> {
        match &e.kind {
            ExprKind::Int(n) => Some(IndexTerm::constant(*n as i64)),
            ExprKind::Name(n) => {
                if let Some(b) = self.lookup_scope(n) {
                    return match b {
                        Bound::Loop(l) => Some(IndexTerm {
                            var: Some(l),
                            size: None,
                            offset: 0,
                        }),
                        Bound::Value(v) => Some(IndexTerm::constant(v)),
                        Bound::Arg(_) => {
                            self.emit(err(
                                "E0118",
                                "a function argument cannot be used as an index",
                                e.span,
                                "here",
                            ));
                            None
                        }
                    };
                }
                match self.syms.get(n) {
                    Some((Sym::Size(k), _)) => Some(IndexTerm {
                        var: None,
                        size: Some(*k),
                        offset: 0,
                    }),
                    Some((sym, _)) => {
                        let what = sym_kind(sym);
                        let d = err(
                            "E0104",
                            format!("an index must be an integer; `{n}` is a {what}"),
                            e.span,
                            "not an integer",
                        );
                        // A scalar data item holds a real number even when
                        // the file gives `2`: ranges need a size.
                        let d = match sym {
                            Sym::Data(_) => d.with_help(format!(
                                "ranges and indices take sizes (the length of a data array, e.g. `N` in `data tau[N]`) or integer literals: declare an array whose length is the count, e.g. `data w[{n}]`, and write `1..{n}`"
                            )),
                            _ => d.with_help("use a loop variable, a size or an integer literal"),
                        };
                        self.emit(d);
                        None
                    }
                    None => {
                        self.unknown_name(n, e.span);
                        None
                    }
                }
            }
            ExprKind::Binary {
                op: op @ (BinOp::Add | BinOp::Sub),
                lhs,
                rhs,
            } => {
                let a = self.index_value(lhs)?;
                let b = self.index_value(rhs)?;
                match op {
                    BinOp::Add if a.var.is_none() || b.var.is_none() => {
                        if a.size.is_some() && b.size.is_some() {
                            self.emit(err(
                                "E0118",
                                "an index may use at most one size",
                                e.span,
                                "here",
                            ));
                            return None;
                        }
                        Some(IndexTerm {
                            var: a.var.or(b.var),
                            size: a.size.or(b.size),
                            offset: a.offset + b.offset,
                        })
                    }
                    BinOp::Sub if b.var.is_none() && b.size.is_none() => Some(IndexTerm {
                        offset: a.offset - b.offset,
                        ..a
                    }),
                    _ => {
                        self.emit(err(
                            "E0118",
                            "an index must be `i`, `i + k`, `i - k`, a size or a literal",
                            e.span,
                            "too complex",
                        ));
                        None
                    }
                }
            }
            ExprKind::Unary { op: UnOp::Neg, arg } => {
                let a = self.index_value(arg)?;
                if a.var.is_some() || a.size.is_some() {
                    self.emit(err(
                        "E0118",
                        "an index must be `i`, `i + k`, `i - k`, a size or a literal",
                        e.span,
                        "too complex",
                    ));
                    return None;
                }
                Some(IndexTerm::constant(-a.offset))
            }
            _ => {
                self.emit(err(
                    "E0104",
                    "an index must be an integer expression",
                    e.span,
                    "not an integer",
                ));
                None
            }
        }
    }

    pub(super) fn lookup_scope(&self, n: &str) -> Option<Bound> {
        self.scopes
            .iter()
            .rev()
            .find(|(s, _)| s == n)
            .map(|(_, b)| b.clone())
    }

    /// An unknown name where a functional wants a city: the hint names
    /// the declared cities, or how to declare one.
    pub(super) fn unknown_set(&mut self, name: &str, span: Span) {
        let mut sets: Vec<String> = self
            .syms
            .iter()
            .filter(|(_, (s, _))| matches!(s, Sym::Set(i) if self.sets[*i].role != Role::Forbid))
            .map(|(k, _)| k.clone())
            .collect();
        sets.sort();
        let mut d = err(
            "E0101",
            format!("unknown city `{name}`"),
            span,
            "not declared",
        );
        d = match did_you_mean(name, sets.iter().map(|s| s.as_str())) {
            Some(s) => d.with_help(format!("did you mean `{s}`?")),
            None if sets.is_empty() => {
                d.with_help(format!("declare it, e.g. `city {name} = disk((0, 0), 1)`"))
            }
            None => d.with_help(format!(
                "the cities are {}; or declare it, e.g. `city {name} = disk((0, 0), 1)`",
                sets.iter()
                    .map(|s| format!("`{s}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        };
        self.emit(d);
    }

    pub(super) fn unknown_name(&mut self, name: &str, span: Span) {
        let mut cands: Vec<String> = self.syms.keys().cloned().collect();
        cands.extend(self.scopes.iter().map(|(s, _)| s.clone()));
        cands.extend(
            FUNCTIONALS
                .iter()
                .chain(SHAPES)
                .chain(NORMS)
                .chain(DISTS)
                .map(|s| s.to_string()),
        );
        cands.extend(tgx_sym::ALL_OPS.iter().map(|o| o.name().to_string()));
        cands.sort();
        cands.dedup();
        let mut d = err(
            "E0101",
            format!("unknown name `{name}`"),
            span,
            "not declared",
        );
        if let Some(s) = did_you_mean(name, cands.iter().map(|s| s.as_str())) {
            d = d.with_help(format!("did you mean `{s}`?"));
        } else if name.chars().next().is_some_and(|c| c.is_alphabetic()) {
            d = d.with_help(format!("declare it, e.g. `data {name}` or `state {name}`"));
        }
        self.emit(d);
    }
}
