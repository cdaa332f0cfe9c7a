//! Expressions: values, vectors, calls, functionals, smoothness checks.

use super::*;

impl<'a> Lowerer<'a> {
    // ------------------------------------------------------------ expressions

    pub(super) fn scalar(&mut self, v: Val, e: &Expr, what: &str) -> ExprId {
        match v {
            Val::S(x) => x,
            Val::V(xs) => {
                self.emit(
                    err(
                        "E0104",
                        format!(
                            "{what} must be a scalar, but this is a vector of {} components",
                            xs.len()
                        ),
                        e.span,
                        "a vector",
                    )
                    .with_help("pick a component with `[k]`, or use `norm(...)`"),
                );
                self.g.constant(0.0)
            }
        }
    }

    pub(super) fn zero(&mut self) -> Val {
        Val::S(self.g.constant(0.0))
    }

    pub(super) fn lower_expr(&mut self, e: &Expr, ctx: Ctx, kb: &mut KB) -> Val {
        match self.try_expr(e, ctx, kb) {
            Some(v) => v,
            None => self.zero(),
        }
    }

    pub(super) fn try_expr(&mut self, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        match &e.kind {
            ExprKind::Int(n) => Some(Val::S(self.g.constant(*n as f64))),
            ExprKind::Real(x) => Some(Val::S(self.g.constant(*x))),
            ExprKind::Name(n) => self.lower_name(n, e, ctx, kb),
            ExprKind::Unary { op, arg } => {
                let v = self.try_expr(arg, ctx, kb)?;
                Some(match (op, v) {
                    (UnOp::Pos, v) => v,
                    (UnOp::Neg, Val::S(x)) => Val::S(self.g.neg(x)),
                    (UnOp::Neg, Val::V(xs)) => Val::V(xs.iter().map(|&x| self.g.neg(x)).collect()),
                })
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let a = self.try_expr(lhs, ctx, kb);
                let b = self.try_expr(rhs, ctx, kb);
                self.binop(*op, a?, b?, e.span)
            }
            ExprKind::Tuple(xs) | ExprKind::Array(xs) => {
                let mut out = Vec::new();
                let mut ok = true;
                for x in xs {
                    match self.try_expr(x, ctx, kb) {
                        Some(v) => out.extend(v.comps()),
                        None => ok = false,
                    }
                }
                ok.then_some(Val::V(out))
            }
            ExprKind::Abs(x) => {
                if let Ctx::Point { smooth: true, .. } = ctx {
                    self.non_smooth(e.span, "abs", Op::Abs.smooth_substitute());
                }
                match self.try_expr(x, ctx, kb)? {
                    Val::S(a) => Some(Val::S(self.g.abs(a))),
                    Val::V(v) => Some(Val::S(self.g.norm2(&v))),
                }
            }
            ExprKind::Norm(x) => {
                if let Ctx::Point { smooth: true, .. } = ctx {
                    self.non_smooth(e.span, "norm", Some("sqrt(x^2 + y^2 + eps^2)"));
                }
                let v = self.try_expr(x, ctx, kb)?.comps();
                Some(Val::S(self.g.norm2(&v)))
            }
            ExprKind::Deriv(x) => self.lower_deriv(x, e, ctx, kb),
            ExprKind::Integral(body) => {
                if !self.functional_allowed(ctx, "integral", e.span) {
                    return None;
                }
                let mut pk = KB::default();
                let pctx = Ctx::Point {
                    what: "an integrand",
                    smooth: false,
                };
                let v = self.try_expr(body, pctx, &mut pk)?;
                let x = self.scalar(v, body, "an integrand");
                let id = self.integrals.len();
                self.integrals.push(Integral {
                    kind: IntegralKind::Plain,
                    integrand: Kernel {
                        expr: x,
                        params: pk.params,
                    },
                    loops: self.open_loops.clone(),
                    span: e.span,
                });
                Some(Val::S(kb.var(&mut self.g, EndVar::Integral(id))))
            }
            ExprKind::Sum { bindings, body } => self.lower_sum(bindings, body, e, ctx, kb),
            ExprKind::Index { base, indices } => self.lower_index(base, indices, e, ctx, kb),
            ExprKind::Call { callee, args } => self.lower_call(callee, args, e, ctx, kb),
        }
    }

    pub(super) fn functional_allowed(&mut self, ctx: Ctx, what: &str, span: Span) -> bool {
        match ctx {
            Ctx::End => true,
            Ctx::Point { what: w, .. } | Ctx::Const { what: w } => {
                self.emit(err(
                    "E0108",
                    format!("the functional `{what}` cannot be used in {w}"),
                    span,
                    "a functional of the whole trajectory",
                ).with_help(format!(
                    "{w} is evaluated pointwise at each time; functionals belong in `subject to` or the objective"
                )));
                false
            }
        }
    }

    pub(super) fn non_smooth(&mut self, span: Span, what: &str, sub: Option<&str>) {
        let mut d = err(
            "E0113",
            format!("`{what}` is not differentiable; dynamics must be smooth"),
            span,
            format!("`{what}` inside dynamics"),
        );
        if let Some(s) = sub {
            d = d.with_help(format!(
                "use a smooth form such as `{s}` with a small `eps`"
            ));
        }
        self.emit(d);
    }

    pub(super) fn lower_name(&mut self, n: &str, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        if let Some(b) = self.lookup_scope(n) {
            return Some(match b {
                Bound::Value(v) => Val::S(self.g.constant(v as f64)),
                Bound::Loop(l) => Val::S(kb.param(&mut self.g, ParamRef::LoopValue(l))),
                Bound::Arg(v) => v,
            });
        }
        let Some((sym, _)) = self.syms.get(n).cloned() else {
            // `l1` for `l[1]` when `l` is a vector
            if let Some(v) = self.component_alias(n, e, ctx, kb) {
                return Some(v);
            }
            if FUNCTIONALS.contains(&n) {
                self.emit(err(
                    "E0103",
                    format!("the functional `{n}` needs a set: `{n}[C[i]]`"),
                    e.span,
                    "no set",
                ));
                return None;
            }
            self.unknown_name(n, e.span);
            return None;
        };
        match sym {
            Sym::Var { kind, first, len } => {
                let slots: Vec<usize> = if len == 0 {
                    vec![first]
                } else {
                    (first..first + len).collect()
                };
                let vals: Option<Vec<ExprId>> = slots
                    .iter()
                    .map(|&k| self.var_value(kind, k, n, e, ctx, kb))
                    .collect();
                let vals = vals?;
                Some(if len == 0 {
                    Val::S(vals[0])
                } else {
                    Val::V(vals)
                })
            }
            Sym::Label => match ctx {
                Ctx::Point { .. } => Some(Val::V(
                    (0..self.label_dim)
                        .map(|k| {
                            let s = self.layout.label(k);
                            self.g.var(s)
                        })
                        .collect(),
                )),
                _ => {
                    self.not_here(n, "the label", e.span, ctx);
                    None
                }
            },
            Sym::Time => match ctx {
                Ctx::Point { .. } => Some(Val::S(self.g.var(self.layout.time()))),
                _ => {
                    self.not_here(n, "the time variable", e.span, ctx);
                    None
                }
            },
            Sym::T0 | Sym::Tf => match ctx {
                Ctx::End => Some(Val::S(kb.var(
                    &mut self.g,
                    if matches!(sym, Sym::T0) {
                        EndVar::T0
                    } else {
                        EndVar::Tf
                    },
                ))),
                _ => {
                    // a fixed end is a constant
                    let fixed = self.time.as_ref().and_then(|t| match (&sym, &t.t0, &t.tf) {
                        (Sym::T0, TimeEnd::Fixed(k), _) | (Sym::Tf, _, TimeEnd::Fixed(k)) => {
                            Some(k.clone())
                        }
                        _ => None,
                    });
                    match fixed {
                        Some(k) if k.params.is_empty() => Some(Val::S(k.expr)),
                        _ => {
                            self.not_here(n, "a free end time", e.span, ctx);
                            None
                        }
                    }
                }
            },
            Sym::Data(id) => self.data_value(id, &[], e, kb),
            Sym::Size(k) => Some(Val::S(kb.param(&mut self.g, ParamRef::Size(k)))),
            Sym::Set(_) => {
                self.emit(
                    err(
                        "E0119",
                        format!("`{n}` is a set, not a number"),
                        e.span,
                        "a set",
                    )
                    .with_help(format!(
                        "use a functional such as `T[{n}[i]]`, or a membership `l(tf) in {n}[..]`"
                    )),
                );
                None
            }
            Sym::Let(k) => self.expand_let(k, &[], &[], e, ctx, kb),
        }
    }

    pub(super) fn not_here(&mut self, n: &str, what: &str, span: Span, ctx: Ctx) {
        let d = match ctx {
            Ctx::End => err(
                "E0119",
                format!("{what} `{n}` has no single value in an endpoint expression"),
                span,
                "a function of time",
            )
            .with_help(format!(
                "write `{n}(t0)` or `{n}(tf)`, or wrap it in `integral(...)`"
            )),
            Ctx::Const { what: w } => err(
                "E0119",
                format!("{what} `{n}` cannot be used in {w}"),
                span,
                "not a constant",
            )
            .with_help(format!("{w} must be made of numbers and data")),
            Ctx::Point { what: w, .. } => err(
                "E0119",
                format!("{what} `{n}` cannot be used in {w}"),
                span,
                "here",
            ),
        };
        self.emit(d);
    }

    pub(super) fn var_value(
        &mut self,
        kind: ast::VarKind,
        k: usize,
        n: &str,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<ExprId> {
        match (kind, ctx) {
            (ast::VarKind::Static, Ctx::End) => Some(kb.var(&mut self.g, EndVar::Static(k))),
            (_, Ctx::Point { .. }) => {
                let slot = match kind {
                    ast::VarKind::State => self.layout.state(k),
                    ast::VarKind::Control => self.layout.control(k),
                    ast::VarKind::Static => self.layout.static_var(k),
                };
                Some(self.g.var(slot))
            }
            (ast::VarKind::State, Ctx::End) | (ast::VarKind::Control, Ctx::End) => {
                self.not_here(
                    n,
                    if kind == ast::VarKind::State {
                        "state"
                    } else {
                        "control"
                    },
                    e.span,
                    ctx,
                );
                None
            }
            (_, Ctx::Const { .. }) => {
                self.not_here(n, kind.as_str(), e.span, ctx);
                None
            }
        }
    }

    pub(super) fn component_alias(
        &mut self,
        n: &str,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let split = n.find(|c: char| c.is_ascii_digit())?;
        let (base, digits) = n.split_at(split);
        if base.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) || digits.starts_with('0')
        {
            return None;
        }
        let k: usize = digits.parse().ok()?;
        let len = match self.syms.get(base) {
            Some((Sym::Var { len, .. }, _)) if *len > 0 => *len,
            Some((Sym::Label, _)) => self.label_dim,
            _ => return None,
        };
        if k > len {
            return None;
        }
        let v = self.lower_name(base, e, ctx, kb)?;
        v.comps().get(k - 1).map(|x| Val::S(*x))
    }

    pub(super) fn expand_let(
        &mut self,
        k: usize,
        args: &[Val],
        arg_exprs: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let (params, body) = (self.lets[k].params.clone(), self.lets[k].body);
        let want = params.as_ref().map(|p| p.len()).unwrap_or(0);
        if want != args.len() {
            self.emit(err(
                "E0105",
                format!(
                    "this definition takes {want} argument{}, got {}",
                    if want == 1 { "" } else { "s" },
                    args.len()
                ),
                e.span,
                "wrong number of arguments",
            ));
            return None;
        }
        // Without arguments and outside every loop the value is the same
        // at each use in this kernel.
        let memo = params.is_none() && self.scopes.is_empty();
        if memo {
            if let Some(v) = kb.lets.get(&(k, ctx)) {
                return v.clone();
            }
        }
        if self.let_depth >= MAX_LET_DEPTH {
            self.emit(
                err(
                    "E0118",
                    "definitions nest too deeply (recursive `let`?)",
                    e.span,
                    "here",
                )
                .with_help(format!(
                    "a `let` may not use itself, directly or through others, and definitions nest at most {MAX_LET_DEPTH} deep"
                )),
            );
            return None;
        }
        // arguments are bound by name; outer loop variables stay visible
        let saved = self.scopes.len();
        // an argument that is an index (loop variable or integer) stays one
        let binds: Vec<Bound> = args
            .iter()
            .enumerate()
            .map(|(i, a)| match arg_exprs.get(i).map(|x| &x.kind) {
                Some(ExprKind::Int(n)) => Bound::Value(*n as i64),
                Some(ExprKind::Name(n)) => match self.lookup_scope(n) {
                    Some(b @ (Bound::Loop(_) | Bound::Value(_))) => b,
                    _ => Bound::Arg(a.clone()),
                },
                _ => Bound::Arg(a.clone()),
            })
            .collect();
        for (p, b) in params.unwrap_or_default().iter().zip(binds) {
            self.scopes.push((p.clone(), b));
        }
        self.let_depth += 1;
        let v = self.try_expr(body, ctx, kb);
        self.let_depth -= 1;
        self.scopes.truncate(saved);
        if memo {
            kb.lets.insert((k, ctx), v.clone());
        }
        v
    }

    /// `data[idx...]`: params, a vector of params over trailing fixed extents.
    pub(super) fn data_value(
        &mut self,
        id: DataId,
        indices: &[&Expr],
        e: &Expr,
        kb: &mut KB,
    ) -> Option<Val> {
        let decl_shape = self.data[id].shape.clone();
        let name = self.data[id].name.clone();
        if indices.len() > decl_shape.len() {
            let extra = indices[decl_shape.len()];
            self.emit(err(
                "E0103",
                if decl_shape.is_empty() {
                    format!("`{name}` is a scalar and cannot be indexed")
                } else {
                    format!(
                        "`{name}` has {} {}, got {}",
                        decl_shape.len(),
                        if decl_shape.len() == 1 {
                            "index"
                        } else {
                            "indices"
                        },
                        indices.len()
                    )
                },
                extra.span,
                "extra index",
            ));
            return None;
        }
        let mut terms = Vec::new();
        for (k, ie) in indices.iter().enumerate() {
            let t = self.index_value(ie)?;
            self.check_data_index(id, k, &t, ie.span);
            terms.push(IndexTerm {
                offset: t.offset - 1,
                ..t
            });
        }
        // trailing extents must be fixed
        let rest = &decl_shape[indices.len()..];
        let mut counts = Vec::new();
        for ext in rest {
            match ext {
                Extent::Fixed(n) => counts.push(*n),
                Extent::Size(s) => {
                    let sname = self.sizes[*s].name.clone();
                    self.emit(
                        err(
                            "E0103",
                            format!(
                                "`{name}` needs an index along its {sname}-sized dimension here",
                            ),
                            e.span,
                            format!("`{name}` is {name}{}", dims_text(&self.data_dims[id])),
                        )
                        .with_help(format!(
                            "index it, e.g. `{name}[i]` inside `for i in 1..{sname}`"
                        )),
                    );
                    return None;
                }
            }
        }
        let total: usize = counts.iter().product();
        if total > 4096 {
            self.emit(err(
                "E0118",
                format!("`{name}` is too large to use as a vector"),
                e.span,
                "here",
            ));
            return None;
        }
        if counts.is_empty() {
            return Some(Val::S(kb.param(
                &mut self.g,
                ParamRef::Data {
                    data: id,
                    index: terms,
                },
            )));
        }
        let mut out = Vec::new();
        for flat in 0..total {
            let mut idx = terms.clone();
            let mut rem = flat;
            let mut pos = vec![0usize; counts.len()];
            for (k, &c) in counts.iter().enumerate().rev() {
                pos[k] = rem % c;
                rem /= c;
            }
            for p in pos {
                idx.push(IndexTerm::constant(p as i64));
            }
            out.push(kb.param(
                &mut self.g,
                ParamRef::Data {
                    data: id,
                    index: idx,
                },
            ));
        }
        Some(Val::V(out))
    }

    /// Literal indices out of range, and loop ranges that leave the extent.
    pub(super) fn check_data_index(&mut self, id: DataId, k: usize, t: &IndexTerm, span: Span) {
        let ext = &self.data[id].shape[k];
        let name = self.data[id].name.clone();
        let sizes = self.instance.as_ref().map(|i| i.sizes.clone()).or_else(|| {
            let v: Option<Vec<usize>> = self
                .sizes
                .iter()
                .map(|s| self.size_env.get(&s.name))
                .collect();
            v
        });
        let n = match ext {
            Extent::Fixed(n) => Some(*n as i64),
            Extent::Size(s) => sizes.as_ref().map(|v| v[*s] as i64),
        };
        let Some(n) = n else { return };
        let sv = |s: Option<SizeId>| -> Option<i64> {
            match s {
                None => Some(0),
                Some(k) => sizes.as_ref().map(|v| v[k] as i64),
            }
        };
        let (lo, hi) = match t.var {
            None => match sv(t.size) {
                Some(b) => (b + t.offset, b + t.offset),
                None => return,
            },
            Some(l) => {
                let lp = self.loops[l].clone();
                let (Some(a), Some(b)) = (sv(lp.lo.size), sv(lp.hi.size)) else {
                    return;
                };
                let (Some(c), Some(_)) = (sv(t.size), Some(())) else {
                    return;
                };
                (
                    a + lp.lo.offset + c + t.offset,
                    b + lp.hi.offset + c + t.offset,
                )
            }
        };
        if lo > hi {
            return; // empty loop
        }
        if lo < 1 || hi > n {
            let what = if t.var.is_some() {
                format!("the index runs over {lo}..{hi}")
            } else {
                format!("index {lo}")
            };
            self.emit(
                err(
                    "E0111",
                    format!(
                        "{what}, out of range for `{name}`, whose {} dimension has indices 1..{n}",
                        data::ordinal(k + 1)
                    ),
                    span,
                    "out of range",
                )
                .with_help("indices are 1-based: the first entry is `[1]`, the last `[n]`"),
            );
        }
    }

    pub(super) fn lower_deriv(&mut self, x: &Expr, e: &Expr, ctx: Ctx, kb: &mut KB) -> Option<Val> {
        match ctx {
            Ctx::Point {
                what: "dynamics", ..
            }
            | Ctx::End
            | Ctx::Const { .. } => {
                self.emit(err(
                    "E0107",
                    "a derivative `'` is only allowed on the left of a dynamics equation or in integrands",
                    e.span,
                    "derivative here",
                ));
                None
            }
            Ctx::Point { .. } => {
                let v = self.try_expr(x, ctx, kb)?;
                let comps = v.comps();
                let mut out = Vec::new();
                for c in comps {
                    out.push(self.time_derivative(c, x.span)?);
                }
                Some(if out.len() == 1 && matches!(v, Val::S(_)) {
                    Val::S(out[0])
                } else {
                    Val::V(out)
                })
            }
        }
    }

    /// `d/dt e(x, t, l)` along the dynamics (labels through an explicit
    /// connexion). Controls have no derivative.
    pub(super) fn time_derivative(&mut self, e: ExprId, span: Span) -> Option<ExprId> {
        let deps = crate::sub::var_deps(&self.g, &[e]);
        let l = self.layout;
        let mut terms = Vec::new();
        for s in deps {
            let su = s as usize;
            let d = self.g.diff(e, s);
            let rate = if su < l.nx {
                match &self.dynamics.get(su).cloned().flatten() {
                    Some(k) if k.params.is_empty() => k.expr,
                    Some(_) | None => {
                        self.emit(err(
                            "E0118",
                            "this derivative needs dynamics that do not use data (not supported yet)",
                            span,
                            "here",
                        ));
                        return None;
                    }
                }
            } else if su == l.nv() - 1 {
                self.g.constant(1.0)
            } else if su >= l.nv() && su < l.n_slots() {
                let k = su - l.nv();
                let h = match &self.connexion {
                    Connexion::Explicit(hs) => hs.get(k).map(|k| k.expr),
                    _ => None,
                };
                let Some(h) = h else {
                    self.emit(err(
                        "E0118",
                        "the derivative of a label needs an explicit connexion `label l = h(x, t)`",
                        span,
                        "here",
                    ));
                    return None;
                };
                self.time_derivative(h, span)?
            } else {
                self.emit(err(
                    "E0107",
                    "a derivative of an expression that depends on a control or static variable",
                    span,
                    "not differentiable in time",
                ).with_help("only states, labels and time have time derivatives"));
                return None;
            };
            terms.push(self.g.mul(d, rate));
        }
        Some(if terms.is_empty() {
            self.g.constant(0.0)
        } else {
            self.g.sum(&terms)
        })
    }

    pub(super) fn lower_sum(
        &mut self,
        bindings: &[ast::Binding],
        body: &Expr,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let Some((b, rest)) = bindings.split_first() else {
            return self.try_expr(body, ctx, kb);
        };
        let lo = self.size_expr(&b.lo)?;
        let hi = self.size_expr(&b.hi)?;
        if lo.size.is_none() && hi.size.is_none() {
            if hi.offset - lo.offset >= MAX_UNROLL {
                self.emit(err(
                    "E0118",
                    format!("a literal range longer than {MAX_UNROLL}"),
                    b.span,
                    "too long",
                ));
                return None;
            }
            let mut acc: Option<Val> = None;
            for v in lo.offset..=hi.offset {
                self.scopes.push((b.var.name.clone(), Bound::Value(v)));
                let term = if rest.is_empty() {
                    self.try_expr(body, ctx, kb)
                } else {
                    self.lower_sum(rest, body, e, ctx, kb)
                };
                self.scopes.pop();
                let term = term?;
                acc = Some(match acc {
                    None => term,
                    Some(a) => self.binop(BinOp::Add, a, term, e.span)?,
                });
            }
            return Some(acc.unwrap_or(Val::S(self.g.constant(0.0))));
        }
        if ctx != Ctx::End {
            let w = match ctx {
                Ctx::Point { what, .. } | Ctx::Const { what } => what,
                Ctx::End => "",
            };
            self.emit(
                err(
                    "E0118",
                    format!("a sum over a data-sized range is not supported in {w} yet"),
                    e.span,
                    "data-sized sum",
                )
                .with_help("sums over data are supported in the objective and `subject to`"),
            );
            return None;
        }
        let id = self.new_loop(b, lo, hi);
        let enclosing = self.open_loops.clone();
        self.scopes.push((b.var.name.clone(), Bound::Loop(id)));
        self.open_loops.push(id);
        let mut inner = KB::default();
        let v = if rest.is_empty() {
            self.try_expr(body, ctx, &mut inner)
        } else {
            self.lower_sum(rest, body, e, ctx, &mut inner)
        };
        self.open_loops.pop();
        self.scopes.pop();
        let x = self.scalar(v?, body, "the body of a sum");
        let rid = self.reductions.len();
        self.reductions.push(Reduction {
            over: id,
            body: EndKernel {
                expr: x,
                vars: inner.vars,
                params: inner.params,
            },
            loops: enclosing,
            span: e.span,
        });
        Some(Val::S(kb.var(&mut self.g, EndVar::Sum(rid))))
    }

    pub(super) fn lower_index(
        &mut self,
        base: &Expr,
        indices: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        // flatten a[i][j] into a[i, j]
        let mut idx: Vec<&Expr> = indices.iter().collect();
        let mut b = base;
        while let ExprKind::Index {
            base: bb,
            indices: ii,
        } = &b.kind
        {
            let mut v: Vec<&Expr> = ii.iter().collect();
            v.extend(idx);
            idx = v;
            b = bb;
        }
        let Some(name) = b.as_name() else {
            let v = self.try_expr(b, ctx, kb)?;
            return self.index_vector(v, &idx, "this expression", e);
        };
        if self.lookup_scope(name).is_none()
            && !self.syms.contains_key(name)
            && FUNCTIONALS.contains(&name)
        {
            return self.lower_functional(name, &idx, &[], e, ctx, kb);
        }
        if let Some((Sym::Data(id), _)) = self.syms.get(name).cloned() {
            if self.lookup_scope(name).is_none() {
                return self.data_value(id, &idx, e, kb);
            }
        }
        if let Some((Sym::Set(_), _)) = self.syms.get(name) {
            self.emit(
                err(
                    "E0119",
                    format!("`{name}[..]` is a set, not a number"),
                    e.span,
                    "a set",
                )
                .with_help(format!("use a functional such as `T[{name}[..]]`")),
            );
            return None;
        }
        let v = self.try_expr(b, ctx, kb)?;
        self.index_vector(v, &idx, name, e)
    }

    pub(super) fn index_vector(
        &mut self,
        v: Val,
        idx: &[&Expr],
        name: &str,
        e: &Expr,
    ) -> Option<Val> {
        let comps = match v {
            Val::S(_) => {
                self.emit(err(
                    "E0103",
                    format!("`{name}` is a scalar and cannot be indexed"),
                    e.span,
                    "index of a scalar",
                ));
                return None;
            }
            Val::V(c) => c,
        };
        if idx.len() != 1 {
            self.emit(err(
                "E0103",
                format!("`{name}` is a vector: one index, got {}", idx.len()),
                e.span,
                "wrong number of indices",
            ));
            return None;
        }
        let k = self.literal_component(idx[0], name, comps.len())?;
        Some(Val::S(comps[k]))
    }

    /// `T[C[i]]`, `R[C[i]](rate)`, `S[C[i]](score[, rate, threshold])`.
    pub(super) fn lower_functional(
        &mut self,
        f: &str,
        idx: &[&Expr],
        args: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        if !self.functional_allowed(ctx, f, e.span) {
            return None;
        }
        let [target] = idx else {
            self.emit(err(
                "E0103",
                format!("`{f}` takes one set: `{f}[C[i]]`"),
                e.span,
                "wrong number of indices",
            ));
            return None;
        };
        let (sname, sidx): (&str, Vec<Expr>) = match &target.kind {
            ExprKind::Index { base, indices } if base.as_name().is_some() => {
                (base.as_name().unwrap_or_default(), indices.clone())
            }
            ExprKind::Name(n) => (n.as_str(), Vec::new()),
            _ => {
                self.emit(err(
                    "E0119",
                    format!("`{f}[..]` takes a city: `{f}[C[i]]`"),
                    target.span,
                    "not a city",
                ));
                return None;
            }
        };
        let sid = match self.syms.get(sname).cloned() {
            Some((Sym::Set(s), _)) => s,
            Some((sym, _)) => {
                self.emit(err(
                    "E0119",
                    format!("`{sname}` is a {}, not a set", sym_kind(&sym)),
                    target.span,
                    "not a set",
                ));
                return None;
            }
            None => {
                self.unknown_set(sname, target.span);
                return None;
            }
        };
        if self.sets[sid].role == Role::Forbid {
            // the solver has no functional of a forbidden set (it is kept
            // out of entirely: `T[F[k]]` would be 0 at every feasible point)
            let s = &self.sets[sid];
            let decl = self.set_spans.get(sid).copied().unwrap_or(s.span);
            let written = match sidx.len() {
                0 => s.name.clone(),
                _ => format!("{}[..]", s.name),
            };
            self.emit(
                err(
                    "E0124",
                    format!("`{f}[{written}]`: functionals are not supported on a forbidden set"),
                    target.span,
                    "declared with `forbid`",
                )
                .with_secondary(decl, "declared here")
                .with_note("a `forbid` set is never entered, so it has no time on task, degree, visit, return or score")
                .with_help(format!(
                    "to measure visits, declare it as a city: `city {} = ...`; to keep out of it, drop `{f}[..]`",
                    s.name
                )),
            );
            return None;
        }
        let member = self.member_term(sid, &sidx, target.span)?;
        let want: &[usize] = match f {
            "R" => &[1],
            "S" => &[1, 3],
            _ => &[0],
        };
        if !want.contains(&args.len()) {
            let w = want
                .iter()
                .map(|a| a.to_string())
                .collect::<Vec<_>>()
                .join(" or ");
            self.emit(
                err(
                    "E0105",
                    format!(
                        "`{f}[..]` takes {w} argument{}, got {}",
                        if want == [1] { "" } else { "s" },
                        args.len()
                    ),
                    e.span,
                    "wrong number of arguments",
                )
                .with_help(match f {
                    "R" => "the return functional takes a rate: `R[C[i]](rate)`",
                    "S" => "the score takes `S[C[i]](sigma[i])` or `S[C[i]](sigma[i], rate, r[i])`",
                    _ => "write it without arguments, e.g. `T[C[i]]`",
                }),
            );
            return None;
        }
        let point = |this: &mut Self, a: &Expr, what: &'static str| -> Option<Kernel> {
            let mut pk = KB::default();
            let v = this.try_expr(
                a,
                Ctx::Point {
                    what,
                    smooth: false,
                },
                &mut pk,
            )?;
            let x = this.scalar(v, a, what);
            Some(Kernel {
                expr: x,
                params: pk.params,
            })
        };
        let constant = |this: &mut Self, a: &Expr, what: &'static str| -> Option<Kernel> {
            let mut pk = KB::default();
            let v = this.try_expr(a, Ctx::Const { what }, &mut pk)?;
            let x = this.scalar(v, a, what);
            Some(Kernel {
                expr: x,
                params: pk.params,
            })
        };
        let kind = match f {
            "T" => FunctionalKind::TimeOnTask,
            "D" => FunctionalKind::Degree,
            "W" => FunctionalKind::Walk,
            "R" => FunctionalKind::Return {
                rate: point(self, &args[0], "a return rate")?,
            },
            _ => {
                let score = constant(self, &args[0], "a score")?;
                if args.len() == 3 {
                    // the second argument is `R[C[i]](rate)` (of the same city) or a rate
                    let rate_expr = match &args[1].kind {
                        ExprKind::Call {
                            callee,
                            args: rargs,
                        } if rargs.len() == 1 => match &callee.kind {
                            ExprKind::Index { base, indices }
                                if base.as_name() == Some("R") && !self.syms.contains_key("R") =>
                            {
                                let same =
                                    indices.len() == 1 && self.same_member(&indices[0], target);
                                if !same {
                                    self.emit(err("E0119", "the return in `S[..](score, R[..](rate), threshold)` must be of the same city", args[1].span, "another city"));
                                    return None;
                                }
                                &rargs[0]
                            }
                            _ => &args[1],
                        },
                        _ => &args[1],
                    };
                    let rate = point(self, rate_expr, "a return rate")?;
                    let th = constant(self, &args[2], "a return threshold")?;
                    FunctionalKind::Score {
                        score,
                        rate: Some(rate),
                        threshold: Some(th),
                    }
                } else {
                    FunctionalKind::Score {
                        score,
                        rate: None,
                        threshold: None,
                    }
                }
            }
        };
        let loops = self.open_loops.clone();
        let key = (sid, member, loops.clone());
        let existing = self.functional_index.get(&key).and_then(|ks| {
            ks.iter()
                .copied()
                .find(|&k| self.functionals[k].kind == kind)
        });
        let id = match existing {
            Some(k) => k,
            None => {
                self.functional_index
                    .entry(key)
                    .or_default()
                    .push(self.functionals.len());
                self.functionals.push(Functional {
                    kind,
                    set: sid,
                    member,
                    loops,
                    span: e.span,
                });
                self.functionals.len() - 1
            }
        };
        Some(Val::S(kb.var(&mut self.g, EndVar::Functional(id))))
    }

    pub(super) fn lower_call(
        &mut self,
        callee: &Expr,
        args: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        // R[C[i]](rate), S[C[i]](...)
        if let ExprKind::Index { base, indices } = &callee.kind {
            if let Some(f) = base.as_name() {
                if FUNCTIONALS.contains(&f)
                    && !self.syms.contains_key(f)
                    && self.lookup_scope(f).is_none()
                {
                    let idx: Vec<&Expr> = indices.iter().collect();
                    return self.lower_functional(f, &idx, args, e, ctx, kb);
                }
            }
        }
        // p[3](tf): a component at an end
        if let (ExprKind::Index { base, indices }, [arg]) = (&callee.kind, args) {
            if let (Some(n), Some(at)) = (base.as_name(), arg.as_name()) {
                if matches!(self.syms.get(n), Some((Sym::Var { .. } | Sym::Label, _))) {
                    let v = self.value_at(n, at, arg, e, ctx, kb)?;
                    let idx: Vec<&Expr> = indices.iter().collect();
                    return self.index_vector(v, &idx, n, e);
                }
            }
        }
        let Some(name) = callee.as_name() else {
            self.emit(err(
                "E0119",
                "only functions and definitions can be called",
                callee.span,
                "not a function",
            ));
            return None;
        };
        // v(t0), v(tf), v(t)
        if args.len() == 1 {
            if let Some(at) = args[0].as_name() {
                let known = self.syms.get(name).cloned();
                if let Some((Sym::Var { .. } | Sym::Label, _)) = known {
                    return self.value_at(name, at, &args[0], e, ctx, kb);
                }
            }
        }
        if let Some((Sym::Let(k), _)) = self.syms.get(name).cloned() {
            let mut vals = Vec::new();
            for a in args {
                vals.push(self.try_expr(a, ctx, kb)?);
            }
            return self.expand_let(k, &vals, args, e, ctx, kb);
        }
        if let Some((sym, _)) = self.syms.get(name).cloned() {
            self.emit(err(
                "E0119",
                format!("`{name}` is a {} and cannot be called", sym_kind(&sym)),
                callee.span,
                "not a function",
            ));
            return None;
        }
        if DISTS.contains(&name) {
            return self.lower_dist(name, args, e, ctx, kb);
        }
        let smooth = matches!(ctx, Ctx::Point { smooth: true, .. });
        if NORMS.contains(&name) {
            if smooth {
                self.non_smooth(e.span, name, Some("sqrt(x^2 + y^2 + eps^2)"));
            }
            let mut comps = Vec::new();
            for a in args {
                comps.extend(self.try_expr(a, ctx, kb)?.comps());
            }
            if comps.is_empty() {
                self.emit(err(
                    "E0105",
                    format!("`{name}` needs at least one argument"),
                    e.span,
                    "no arguments",
                ));
                return None;
            }
            let g = &mut self.g;
            return Some(Val::S(match name {
                "norm1" => {
                    let a: Vec<ExprId> = comps.iter().map(|&c| g.abs(c)).collect();
                    g.sum(&a)
                }
                "norminf" => {
                    let mut acc = g.abs(comps[0]);
                    for &c in &comps[1..] {
                        let a = g.abs(c);
                        acc = g.max(acc, a);
                    }
                    acc
                }
                _ => g.norm2(&comps),
            }));
        }
        let Some(op) = Op::function_by_name(name) else {
            if SHAPES.contains(&name) {
                self.emit(
                    err(
                        "E0119",
                        format!("`{name}(...)` is a set, not a number"),
                        e.span,
                        "a set",
                    )
                    .with_help("sets are used in `city`, `forbid` and `in` conditions"),
                );
                return None;
            }
            if FUNCTIONALS.contains(&name) {
                self.emit(err(
                    "E0103",
                    format!("the functional `{name}` is indexed by a set: `{name}[C[i]]`"),
                    e.span,
                    "written as a call",
                ));
                return None;
            }
            self.unknown_name(name, callee.span);
            return None;
        };
        if smooth && !op.is_smooth() {
            self.non_smooth(e.span, name, op.smooth_substitute());
        }
        let variadic = matches!(op, Op::Min | Op::Max) && args.len() >= 2;
        if args.len() != op.arity() && !variadic {
            self.emit(err(
                "E0105",
                format!(
                    "`{name}` takes {} argument{}, got {}",
                    op.arity(),
                    if op.arity() == 1 { "" } else { "s" },
                    args.len()
                ),
                e.span,
                "wrong number of arguments",
            ));
            return None;
        }
        let mut xs = Vec::new();
        for a in args {
            let v = self.try_expr(a, ctx, kb)?;
            xs.push(self.scalar(v, a, &format!("the argument of `{name}`")));
        }
        let mut acc = xs[0];
        if op.arity() == 1 {
            return self.g.apply(op, &[acc]).ok().map(Val::S);
        }
        for &x in &xs[1..] {
            acc = self.g.apply(op, &[acc, x]).ok()?;
        }
        Some(Val::S(acc))
    }

    pub(super) fn value_at(
        &mut self,
        name: &str,
        at: &str,
        arg: &Expr,
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        let end = match at {
            "t0" => Some(End::Start),
            "tf" => Some(End::Final),
            a if a == self.time_var => None,
            _ => {
                self.emit(err(
                    "E0119",
                    format!("`{name}(..)` is a value at `t0` or `tf`"),
                    arg.span,
                    "not `t0`/`tf`",
                ));
                return None;
            }
        };
        let Some(end) = end else {
            // v(t) is v
            return self.lower_name(name, e, ctx, kb);
        };
        if ctx != Ctx::End {
            let w = match ctx {
                Ctx::Point { what, .. } | Ctx::Const { what } => what,
                Ctx::End => "",
            };
            self.emit(
                err(
                    "E0108",
                    format!("`{name}({at})` is an endpoint value and cannot be used in {w}"),
                    e.span,
                    "endpoint value",
                )
                .with_help("endpoint values belong in `subject to` and the objective"),
            );
            return None;
        }
        match self.syms.get(name).cloned() {
            Some((
                Sym::Var {
                    kind: ast::VarKind::State,
                    first,
                    len,
                },
                _,
            )) => {
                let ids: Vec<ExprId> = (first..first + len.max(1))
                    .map(|k| kb.var(&mut self.g, EndVar::State { at: end, index: k }))
                    .collect();
                Some(if len == 0 {
                    Val::S(ids[0])
                } else {
                    Val::V(ids)
                })
            }
            Some((Sym::Label, _)) => {
                let ids: Vec<ExprId> = (0..self.label_dim)
                    .map(|k| kb.var(&mut self.g, EndVar::Label { at: end, index: k }))
                    .collect();
                Some(Val::V(ids))
            }
            Some((
                Sym::Var {
                    kind: ast::VarKind::Static,
                    ..
                },
                _,
            )) => self.lower_name(name, e, ctx, kb),
            _ => {
                self.emit(err(
                    "E0118",
                    format!("`{name}({at})`: only states and the label have endpoint values"),
                    e.span,
                    "here",
                ));
                None
            }
        }
    }

    /// `dist(v)` = `∫ ‖v'‖₂ dt` (`dist1`, `distinf` for the other norms).
    pub(super) fn lower_dist(
        &mut self,
        name: &str,
        args: &[Expr],
        e: &Expr,
        ctx: Ctx,
        kb: &mut KB,
    ) -> Option<Val> {
        if !self.functional_allowed(ctx, name, e.span) {
            return None;
        }
        if args.len() != 1 {
            self.emit(err(
                "E0105",
                format!(
                    "`{name}` takes 1 argument (the curve, e.g. the label), got {}",
                    args.len()
                ),
                e.span,
                "wrong number of arguments",
            ));
            return None;
        }
        let mut pk = KB::default();
        let pctx = Ctx::Point {
            what: "a distance",
            smooth: false,
        };
        let v = self.try_expr(&args[0], pctx, &mut pk)?;
        let mut rates = Vec::new();
        for c in v.comps() {
            rates.push(self.time_derivative(c, args[0].span)?);
        }
        let norm = match name {
            "dist1" => 1.0,
            "distinf" => f64::INFINITY,
            _ => 2.0,
        };
        let g = &mut self.g;
        let integrand = if norm == 1.0 {
            let a: Vec<ExprId> = rates.iter().map(|&r| g.abs(r)).collect();
            g.sum(&a)
        } else if norm == 2.0 {
            g.norm2(&rates)
        } else {
            let mut acc = g.abs(rates[0]);
            for &r in &rates[1..] {
                let a = g.abs(r);
                acc = g.max(acc, a);
            }
            acc
        };
        let id = self.integrals.len();
        self.integrals.push(Integral {
            kind: IntegralKind::Distance { norm },
            integrand: Kernel {
                expr: integrand,
                params: pk.params,
            },
            loops: self.open_loops.clone(),
            span: e.span,
        });
        Some(Val::S(kb.var(&mut self.g, EndVar::Integral(id))))
    }
}
