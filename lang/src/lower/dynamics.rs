//! Time and bounds, the label (connexion) and the dynamics.

use super::*;

impl<'a> Lowerer<'a> {
    // ------------------------------------------------------------ time, bounds

    pub(super) fn const_kernel(&mut self, e: &Expr, what: &'static str) -> Option<Kernel> {
        let mut kb = KB::default();
        let v = self.lower_expr(e, Ctx::Const { what }, &mut kb);
        let x = self.scalar(v, e, what);
        Some(Kernel {
            expr: x,
            params: kb.params,
        })
    }

    pub(super) fn lower_time(&mut self, td: &ast::TimeDecl) {
        let mut free_used = vec![false; td.free.len()];
        let mut end = |this: &mut Self, e: &Expr, which: &str| -> TimeEnd {
            if let Some(n) = e.as_name() {
                if let Some(k) = td.free.iter().position(|f| f.name.name == n) {
                    free_used[k] = true;
                    let f = &td.free[k];
                    let (lo, hi) = match &f.bounds {
                        Some(b) => (
                            this.const_kernel(&b.lo, "a time bound"),
                            this.const_kernel(&b.hi, "a time bound"),
                        ),
                        None => (None, None),
                    };
                    return TimeEnd::Free { lo, hi };
                }
                if n == which {
                    // `tf` without `free`: a free end, unbounded
                    return TimeEnd::Free { lo: None, hi: None };
                }
            }
            match this.const_kernel(e, "a fixed time") {
                Some(k) => TimeEnd::Fixed(k),
                None => TimeEnd::Free { lo: None, hi: None },
            }
        };
        let t0 = end(self, &td.start, "t0");
        let tf = end(self, &td.end, "tf");
        for (k, used) in free_used.iter().enumerate() {
            if !used {
                let f = &td.free[k];
                self.emit(
                    err(
                        "E0101",
                        format!("`{}` is not an end of the time interval", f.name.name),
                        f.name.span,
                        "not `t0` or `tf` here",
                    )
                    .with_help("write e.g. `time t in [0, tf], tf free`"),
                );
            }
        }
        if let (TimeEnd::Fixed(a), TimeEnd::Fixed(b)) = (&t0, &tf) {
            if let (Some(x), Some(y)) = (self.g.as_const(a.expr), self.g.as_const(b.expr)) {
                if x > y {
                    self.emit(err(
                        "E0112",
                        format!("the time interval [{x}, {y}] is empty"),
                        td.span,
                        "start is after end",
                    ));
                }
            }
        }
        for f in &td.free {
            if let Some(b) = &f.bounds {
                self.check_lo_hi(&b.lo, &b.hi, b.span, "bounds");
            }
        }
        self.time = Some(Time {
            var: td.var.name.clone(),
            t0,
            tf,
        });
    }

    pub(super) fn check_lo_hi(&mut self, lo: &Expr, hi: &Expr, span: Span, what: &str) {
        let (Some(a), Some(b)) = (const_value(lo), const_value(hi)) else {
            return;
        };
        if a > b {
            self.emit(
                err(
                    "E0112",
                    format!("empty {what}: {} > {}", fmt_num(a), fmt_num(b)),
                    span,
                    "lower bound exceeds upper bound",
                )
                .with_help("swap the bounds"),
            );
        }
    }

    pub(super) fn lower_var_bounds(&mut self) {
        let file = self.file;
        for item in &file.items {
            let ast::ItemKind::Vars { kind, vars } = &item.kind else {
                continue;
            };
            for v in vars {
                let Some(b) = &v.bounds else { continue };
                self.check_lo_hi(&b.lo, &b.hi, b.span, "bounds");
                let lo = self.const_kernel(&b.lo, "a variable bound");
                let hi = self.const_kernel(&b.hi, "a variable bound");
                let Some((Sym::Var { first, len, .. }, _)) = self.syms.get(&v.name.name).cloned()
                else {
                    continue;
                };
                let list = match kind {
                    ast::VarKind::State => &mut self.states,
                    ast::VarKind::Control => &mut self.controls,
                    ast::VarKind::Static => &mut self.statics,
                };
                for k in first..first + len.max(1) {
                    if let Some(var) = list.get_mut(k) {
                        var.lo = lo.clone();
                        var.hi = hi.clone();
                    }
                }
            }
        }
    }

    /// `lo > hi` for bounds that depend on data.
    pub(super) fn check_instance_bounds(&mut self) {
        let Some(inst) = self.instance.clone() else {
            return;
        };
        let mut bad = Vec::new();
        for v in self
            .states
            .iter()
            .chain(&self.controls)
            .chain(&self.statics)
        {
            if let (Some(lo), Some(hi)) = (&v.lo, &v.hi) {
                let a = eval_const(&self.g, lo, &inst);
                let b = eval_const(&self.g, hi, &inst);
                if let (Some(a), Some(b)) = (a, b) {
                    if a > b && (!lo.params.is_empty() || !hi.params.is_empty()) {
                        bad.push((v.span, v.name.clone(), a, b));
                    }
                }
            }
        }
        for (span, name, a, b) in bad {
            self.emit(err(
                "E0112",
                format!(
                    "empty bounds for `{name}` with this data: {} > {}",
                    fmt_num(a),
                    fmt_num(b)
                ),
                span,
                "lower bound exceeds upper bound",
            ));
        }
    }

    // ------------------------------------------------------------ label, dynamics

    pub(super) fn lower_label(&mut self, ld: &'a ast::LabelDecl) {
        match &ld.connexion {
            ast::Connexion::Explicit(e) => {
                let mut kb = KB::default();
                let ctx = Ctx::Point {
                    what: "the label connexion",
                    smooth: false,
                };
                let v = self.lower_expr(e, ctx, &mut kb);
                let comps = v.comps();
                if comps.len() != self.label_dim {
                    self.emit(err(
                        "E0104",
                        format!(
                            "label `{}` is declared with {} components but defined with {}",
                            ld.name.name,
                            self.label_dim,
                            comps.len()
                        ),
                        e.span,
                        format!(
                            "{} component{}",
                            comps.len(),
                            if comps.len() == 1 { "" } else { "s" }
                        ),
                    ));
                }
                let lslots: Vec<u32> = (0..self.label_dim).map(|k| self.layout.label(k)).collect();
                let deps = crate::sub::var_deps(&self.g, &comps);
                if deps.iter().any(|d| lslots.contains(d)) {
                    self.emit(err(
                        "E0107",
                        format!("label `{}` is defined in terms of itself", ld.name.name),
                        e.span,
                        "uses the label",
                    ).with_help("an implicit connexion is written `label l[n] where { g(l, x, t) = 0 }`"));
                }
                let ks = comps
                    .into_iter()
                    .map(|c| Kernel {
                        expr: c,
                        params: kb.params.clone(),
                    })
                    .collect();
                self.connexion = Connexion::Explicit(ks);
            }
            ast::Connexion::Implicit(stmts) => {
                let mut res = Vec::new();
                for s in stmts {
                    let StmtKind::Rel { first, rest } = &s.kind else {
                        self.emit(err(
                            "E0119",
                            "a connexion is a list of equations `g(l, x, t) = 0`",
                            s.span,
                            "not an equation",
                        ));
                        continue;
                    };
                    if rest.len() != 1 || rest[0].op != RelOp::Eq {
                        self.emit(err(
                            "E0119",
                            "a connexion is a list of equations `g(l, x, t) = 0`",
                            s.span,
                            "not an equation",
                        ));
                        continue;
                    }
                    let mut kb = KB::default();
                    let ctx = Ctx::Point {
                        what: "the label connexion",
                        smooth: false,
                    };
                    let a = self.lower_expr(first, ctx, &mut kb);
                    let b = self.lower_expr(&rest[0].rhs, ctx, &mut kb);
                    if let Some(d) = self.binop(BinOp::Sub, a, b, s.span) {
                        for c in d.comps() {
                            res.push(Kernel {
                                expr: c,
                                params: kb.params.clone(),
                            });
                        }
                    }
                }
                if res.len() != self.label_dim {
                    self.emit(err(
                        "E0104",
                        format!(
                            "label `{}` has {} components but its connexion has {} equations",
                            ld.name.name,
                            self.label_dim,
                            res.len()
                        ),
                        ld.span,
                        "here",
                    ));
                }
                self.connexion = Connexion::Implicit(res);
            }
            ast::Connexion::None => {
                self.emit(err(
                    "E0119",
                    format!("label `{}` has no connexion", ld.name.name),
                    ld.span,
                    "declared here",
                ).with_help(format!(
                    "tie it to the state: `label {}[..] = (x1, x2)` or `label {} where {{ ... = 0 }}`",
                    ld.name.name, ld.name.name
                )));
            }
        }
    }

    pub(super) fn lower_dyn_stmt(&mut self, s: &Stmt, spans: &mut Vec<Option<Span>>) {
        match &s.kind {
            StmtKind::For { bindings, body } => {
                self.with_bindings(bindings, true, |this| {
                    for st in body {
                        this.lower_dyn_stmt(st, spans);
                    }
                });
            }
            StmtKind::Member { .. } => {
                self.emit(err(
                    "E0107",
                    "a dynamics equation is written `x' = f(x, u, t)`",
                    s.span,
                    "not an equation",
                ));
            }
            StmtKind::Rel { first, rest } => {
                if rest.len() != 1 || rest[0].op != RelOp::Eq {
                    self.emit(err(
                        "E0107",
                        "a dynamics equation is written `x' = f(x, u, t)`",
                        s.span,
                        "not an equation",
                    ));
                    return;
                }
                let ExprKind::Deriv(inner) = &first.kind else {
                    self.emit(err(
                        "E0107",
                        "the left side of a dynamics equation must be a derivative `x'`",
                        first.span,
                        "not a derivative",
                    ));
                    return;
                };
                let Some(targets) = self.state_targets(inner) else {
                    return;
                };
                let ctx = Ctx::Point {
                    what: "dynamics",
                    smooth: true,
                };
                let mut kb = KB::default();
                let v = self.lower_expr(&rest[0].rhs, ctx, &mut kb);
                let comps = v.comps();
                if comps.len() != targets.len() {
                    // count the equation as given, so no "no dynamics" follows
                    let zero = self.g.constant(0.0);
                    for &k in &targets {
                        if spans[k].is_none() {
                            spans[k] = Some(s.span);
                            self.dynamics[k] = Some(Kernel {
                                expr: zero,
                                params: Vec::new(),
                            });
                        }
                    }
                    self.emit(err(
                        "E0104",
                        format!(
                            "shape mismatch: the left side has {} component{}, the right side {}",
                            targets.len(),
                            if targets.len() == 1 { "" } else { "s" },
                            comps.len()
                        ),
                        rest[0].rhs.span,
                        format!(
                            "{} component{}",
                            comps.len(),
                            if comps.len() == 1 { "" } else { "s" }
                        ),
                    ));
                    return;
                }
                for (k, c) in targets.into_iter().zip(comps) {
                    if let Some(prev) = spans[k] {
                        self.emit(
                            err(
                                "E0106",
                                format!(
                                    "state `{}` has two dynamics equations",
                                    self.states[k].name
                                ),
                                s.span,
                                "second equation",
                            )
                            .with_secondary(prev, "first equation"),
                        );
                        continue;
                    }
                    spans[k] = Some(s.span);
                    self.dynamics[k] = Some(Kernel {
                        expr: c,
                        params: kb.params.clone(),
                    });
                }
            }
        }
    }

    /// The state indices named by the operand of `'` in a dynamics equation.
    pub(super) fn state_targets(&mut self, e: &Expr) -> Option<Vec<usize>> {
        let (name, idx) = match &e.kind {
            ExprKind::Name(n) => (n.clone(), None),
            ExprKind::Index { base, indices } if base.as_name().is_some() && indices.len() == 1 => {
                (
                    base.as_name().unwrap_or_default().to_string(),
                    Some(&indices[0]),
                )
            }
            _ => {
                self.emit(err(
                    "E0107",
                    "only a state can be differentiated here",
                    e.span,
                    "not a state",
                ));
                return None;
            }
        };
        match self.syms.get(&name).cloned() {
            Some((
                Sym::Var {
                    kind: ast::VarKind::State,
                    first,
                    len,
                },
                _,
            )) => match idx {
                None => Some(if len == 0 {
                    vec![first]
                } else {
                    (first..first + len).collect()
                }),
                Some(ie) => {
                    let k = self.literal_component(ie, &name, len)?;
                    Some(vec![first + k])
                }
            },
            Some((sym, _)) => {
                let what = sym_kind(&sym);
                self.emit(
                    err(
                        "E0107",
                        format!("`{name}` is a {what}, not a state; only states have dynamics"),
                        e.span,
                        format!("a {what}"),
                    )
                    .with_help(format!("declare `{name}` with `state` to give it dynamics")),
                );
                None
            }
            None => {
                self.unknown_name(&name, e.span);
                None
            }
        }
    }

    /// A literal 1-based component index of a vector of length `len`.
    pub(super) fn literal_component(&mut self, ie: &Expr, name: &str, len: usize) -> Option<usize> {
        if len == 0 {
            self.emit(err(
                "E0103",
                format!("`{name}` is a scalar and cannot be indexed"),
                ie.span,
                "index of a scalar",
            ));
            return None;
        }
        let v = match self.index_value(ie) {
            Some(IndexTerm {
                var: None,
                size: None,
                offset,
            }) => offset,
            _ => {
                self.emit(err(
                    "E0118",
                    format!("the index of vector `{name}` must be a literal or a literal-range loop variable"),
                    ie.span,
                    "not a constant index",
                ));
                return None;
            }
        };
        if v < 1 || v as usize > len {
            self.emit(
                err(
                    "E0111",
                    format!("index {v} is out of range for `{name}`, which has {len} components"),
                    ie.span,
                    format!("valid indices are 1..{len}"),
                )
                .with_help("indices are 1-based: the first component is `[1]`"),
            );
            return None;
        }
        Some(v as usize - 1)
    }
}
