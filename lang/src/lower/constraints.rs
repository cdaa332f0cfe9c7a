//! Path constraints and the endpoint block (`subject to`, the objective).

use super::*;

impl<'a> Lowerer<'a> {
    // ------------------------------------------------------------ path

    pub(super) fn lower_path_stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::For { bindings, body } => {
                self.with_bindings(bindings, true, |this| {
                    for st in body {
                        this.lower_path_stmt(st);
                    }
                });
            }
            StmtKind::Member { .. } => {
                self.emit(
                    err(
                        "E0118",
                        "set membership is not supported in `path` yet",
                        s.span,
                        "membership",
                    )
                    .with_help("write the set as inequalities, e.g. `x1^2 + x2^2 <= 1`"),
                );
            }
            StmtKind::Rel { first, rest } => {
                let ctx = Ctx::Point {
                    what: "a path constraint",
                    smooth: false,
                };
                let mut kb = KB::default();
                let mut vals = vec![self.lower_expr(first, ctx, &mut kb)];
                for t in rest {
                    vals.push(self.lower_expr(&t.rhs, ctx, &mut kb));
                }
                let loops = self.open_loops.clone();
                for (g, lo, hi) in self.relations(first, rest, vals, s.span) {
                    self.path.push(PathConstraint {
                        loops: loops.clone(),
                        g: Kernel {
                            expr: g,
                            params: kb.params.clone(),
                        },
                        lo,
                        hi,
                        span: s.span,
                    });
                }
            }
        }
    }

    /// Turns a relation chain into `(g, lo, hi)` triples: a chain
    /// `c1 <= e <= c2` with constant ends gives one two-sided constraint,
    /// anything else one constraint per pair (vector relations
    /// componentwise, a scalar broadcast against a vector).
    pub(super) fn relations(
        &mut self,
        first: &Expr,
        rest: &[ast::RelTail],
        vals: Vec<Val>,
        span: Span,
    ) -> Vec<(ExprId, f64, f64)> {
        let mut out = Vec::new();
        if rest.len() == 2 && rest[0].op == rest[1].op && rest[0].op != RelOp::Eq {
            if let (Val::S(a), Val::S(c)) = (&vals[0], &vals[2]) {
                if let (Some(x), Some(z)) = (self.g.as_const(*a), self.g.as_const(*c)) {
                    let (lo, hi) = if rest[0].op == RelOp::Le {
                        (x, z)
                    } else {
                        (z, x)
                    };
                    if lo > hi {
                        self.emit(
                            err(
                                "E0112",
                                format!("empty range: {} > {}", fmt_num(lo), fmt_num(hi)),
                                span,
                                "lower bound exceeds upper bound",
                            )
                            .with_help("swap the bounds"),
                        );
                    }
                    for e in vals[1].comps() {
                        out.push((e, lo, hi));
                    }
                    return out;
                }
            }
        }
        let _ = first;
        for (k, t) in rest.iter().enumerate() {
            let Some(d) = self.binop(BinOp::Sub, vals[k].clone(), vals[k + 1].clone(), span) else {
                continue;
            };
            for e in d.comps() {
                let (lo, hi) = match t.op {
                    RelOp::Eq => (0.0, 0.0),
                    RelOp::Le => (f64::NEG_INFINITY, 0.0),
                    RelOp::Ge => (0.0, f64::INFINITY),
                };
                // a constant on one side moves into the bounds
                out.push((e, lo, hi));
            }
        }
        out
    }

    // ------------------------------------------------------------ endpoint

    pub(super) fn lower_end_stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::For { bindings, body } => {
                self.with_bindings(bindings, true, |this| {
                    for st in body {
                        this.lower_end_stmt(st);
                    }
                });
            }
            StmtKind::Member { elem, set } => self.lower_membership(elem, set, s.span),
            StmtKind::Rel { first, rest } => {
                let mut kb = KB::default();
                let mut vals = vec![self.lower_expr(first, Ctx::End, &mut kb)];
                for t in rest {
                    vals.push(self.lower_expr(&t.rhs, Ctx::End, &mut kb));
                }
                let loops = self.open_loops.clone();
                let kind = if kb.vars.iter().any(|v| {
                    matches!(
                        v,
                        EndVar::Functional(_) | EndVar::Integral(_) | EndVar::Sum(_)
                    )
                }) {
                    ConstraintKind::Functional
                } else {
                    ConstraintKind::Boundary
                };
                for (g, lo, hi) in self.relations(first, rest, vals, s.span) {
                    self.constraints.push(EndConstraint {
                        kind,
                        loops: loops.clone(),
                        g: EndKernel {
                            expr: g,
                            vars: kb.vars.clone(),
                            params: kb.params.clone(),
                        },
                        lo,
                        hi,
                        span: s.span,
                    });
                }
            }
        }
    }

    pub(super) fn lower_membership(&mut self, elem: &Expr, set: &ast::SetExpr, span: Span) {
        // elem must be `v(t0)` / `v(tf)` for a pointwise v
        let (inner, at) = match &elem.kind {
            ExprKind::Call { callee, args } if args.len() == 1 => match args[0].as_name() {
                Some("t0") => (callee.as_ref(), End::Start),
                Some("tf") => (callee.as_ref(), End::Final),
                _ => {
                    self.emit(err(
                        "E0119",
                        "a boundary condition is about a value at `t0` or `tf`",
                        elem.span,
                        "write e.g. `l(t0) in C[0]`",
                    ));
                    return;
                }
            },
            _ => {
                self.emit(err(
                    "E0119",
                    "a boundary condition is about a value at `t0` or `tf`",
                    elem.span,
                    "write e.g. `l(t0) in C[0]`",
                ));
                return;
            }
        };
        let mut pk = KB::default();
        let ctx = Ctx::Point {
            what: "a boundary condition",
            smooth: false,
        };
        let coords = self.lower_expr(inner, ctx, &mut pk).comps();
        let (sid, member) = match &set.kind {
            ast::SetExprKind::Ref { name, indices } => match self.syms.get(&name.name).cloned() {
                Some((Sym::Set(sid), _)) => {
                    let Some(m) = self.member_term(sid, indices, name.span) else {
                        return;
                    };
                    (sid, m)
                }
                Some((sym, _)) => {
                    self.emit(err(
                        "E0119",
                        format!("`{}` is a {}, not a set", name.name, sym_kind(&sym)),
                        name.span,
                        "not a set",
                    ));
                    return;
                }
                None => {
                    self.unknown_name(&name.name, name.span);
                    return;
                }
            },
            _ => {
                // A box is its coordinates' bounds: `lo <= l(tf) <= hi` row by row
                // (its set function, a max of the faces, made the endpoint
                // nonsmooth: `l(tf) in box(..)` ended at an iteration limit where
                // the same end as a disk solved).
                if let ast::SetExprKind::Shape { name, args } = &set.kind {
                    if name.name == "box" && args.len() == 2 {
                        for (op, bound) in [(RelOp::Ge, &args[0]), (RelOp::Le, &args[1])] {
                            let rel = Stmt {
                                kind: StmtKind::Rel {
                                    first: elem.clone(),
                                    rest: vec![ast::RelTail {
                                        op,
                                        op_span: name.span,
                                        rhs: bound.clone(),
                                    }],
                                },
                                span,
                            };
                            self.lower_end_stmt(&rel);
                        }
                        return;
                    }
                }
                // an anonymous region on these coordinates
                let mut kb = KB::default();
                let Some(shape) = self.lower_set_expr(set, coords.len(), &mut kb) else {
                    return;
                };
                let phi = self.phi_of(&shape, &coords, &mut kb);
                let sid = self.sets.len();
                self.sets.push(SetFamily {
                    name: format!("region#{sid}"),
                    role: Role::Region,
                    index: None,
                    coords: coords.clone(),
                    shape,
                    phi,
                    phi_max_over: None,
                    window: None,
                    params: kb.params,
                    moving: false,
                    span: set.span,
                });
                self.set_spans.push(set.span);
                (sid, IndexTerm::constant(0))
            }
        };
        if self.sets[sid].coords != coords {
            self.emit(
                err(
                    "E0104",
                    format!(
                        "`{}` is a set on other coordinates than this value",
                        self.sets[sid].name
                    ),
                    elem.span,
                    "these coordinates",
                )
                .with_secondary(self.sets[sid].span, "the set's coordinates are given here"),
            );
            return;
        }
        // A declared box with constant corners, the same coordinate rows
        // as a `box(..)` written in place.
        let fam = &self.sets[sid];
        if let (SetShape::Box { lo, hi }, None, false, None) =
            (&fam.shape, fam.index, fam.moving, &fam.window)
        {
            let lo: Option<Vec<f64>> = lo.iter().map(|&e| self.g.as_const(e)).collect();
            let hi: Option<Vec<f64>> = hi.iter().map(|&e| self.g.as_const(e)).collect();
            if let (Some(lo), Some(hi)) = (lo, hi) {
                let mut kb = KB::default();
                let ends = self.lower_expr(elem, Ctx::End, &mut kb).comps();
                if ends.len() == lo.len() && lo.len() == hi.len() {
                    for (k, e) in ends.into_iter().enumerate() {
                        self.constraints.push(EndConstraint {
                            kind: ConstraintKind::Boundary,
                            loops: self.open_loops.clone(),
                            g: EndKernel {
                                expr: e,
                                vars: kb.vars.clone(),
                                params: kb.params.clone(),
                            },
                            lo: lo[k],
                            hi: hi[k],
                            span,
                        });
                    }
                    return;
                }
            }
        }
        let mut kb = KB::default();
        let v = kb.var(
            &mut self.g,
            EndVar::SetPhi {
                set: sid,
                member,
                at,
            },
        );
        self.constraints.push(EndConstraint {
            kind: ConstraintKind::Membership,
            loops: self.open_loops.clone(),
            g: EndKernel {
                expr: v,
                vars: kb.vars,
                params: kb.params,
            },
            lo: f64::NEG_INFINITY,
            hi: 0.0,
            span,
        });
    }
}
