//! Pass 1 (names, sizes, symbols) and the declarations: time, states,
//! controls, statics, data, labels, sets as names.

use super::*;

impl<'a> Lowerer<'a> {
    // ------------------------------------------------------------ pass 1

    pub(super) fn run(&mut self) {
        let file = self.file;
        // time first (its names are used everywhere)
        let mut time_seen: Option<Span> = None;
        for item in &file.items {
            if let ast::ItemKind::Time(td) = &item.kind {
                if let Some(prev) = time_seen {
                    self.emit(
                        err(
                            "E0102",
                            "a second `time` declaration",
                            item.span,
                            "second one",
                        )
                        .with_secondary(prev, "first one here"),
                    );
                    continue;
                }
                time_seen = Some(item.span);
                self.time_var = td.var.name.clone();
                let v = td.var.clone();
                self.declare(&v, Sym::Time);
            }
        }
        self.syms.insert("t0".into(), (Sym::T0, Span::default()));
        self.syms.insert("tf".into(), (Sym::Tf, Span::default()));
        // sizes and data
        for item in &file.items {
            if let ast::ItemKind::Data(decls) = &item.kind {
                for d in decls {
                    self.declare_data(d);
                }
            }
        }
        // variables
        for item in &file.items {
            if let ast::ItemKind::Vars { kind, vars } = &item.kind {
                for v in vars {
                    self.declare_var(*kind, v);
                }
            }
        }
        self.layout.nx = self.states.len();
        self.layout.nu = self.controls.len();
        self.layout.np = self.statics.len();
        // definitions
        for item in &file.items {
            if let ast::ItemKind::Let(ld) = &item.kind {
                let k = self.lets.len();
                self.lets.push(LetDef {
                    params: ld
                        .params
                        .as_ref()
                        .map(|ps| ps.iter().map(|p| p.name.clone()).collect()),
                    body: &ld.body,
                });
                self.declare(&ld.name, Sym::Let(k));
            }
        }
        // label
        for item in &file.items {
            if let ast::ItemKind::Label(ld) = &item.kind {
                if self.label_decl.is_some() {
                    self.emit(err(
                        "E0102",
                        "a second `label` declaration",
                        item.span,
                        "second label",
                    ));
                    continue;
                }
                if self.declare(&ld.name, Sym::Label) {
                    self.label_decl = Some(ld);
                    self.label_name = ld.name.name.clone();
                    self.label_dim = self.label_dim_of(ld);
                }
            }
        }
        self.layout.nl = self.label_dim;
        // sets (names only)
        for item in &file.items {
            {
                if let ast::ItemKind::Set(sd) = &item.kind {
                    let id = self.sets.len();
                    // placeholder, filled in pass 2
                    self.sets.push(SetFamily {
                        name: sd.name.name.clone(),
                        role: match sd.role {
                            ast::SetRole::City => Role::City,
                            ast::SetRole::Forbid => Role::Forbid,
                        },
                        index: None,
                        coords: Vec::new(),
                        shape: SetShape::Implicit(Vec::new()),
                        phi: self.g.constant(0.0),
                        phi_max_over: None,
                        window: None,
                        params: Vec::new(),
                        moving: false,
                        span: sd.span,
                    });
                    self.set_spans.push(sd.name.span);
                    self.declare(&sd.name, Sym::Set(id));
                }
            }
        }
        self.load_data();
        // time
        for item in &file.items {
            if let ast::ItemKind::Time(td) = &item.kind {
                if self.time.is_none() {
                    self.lower_time(td);
                }
            }
        }
        if self.time.is_none() {
            self.emit(
                err(
                    "E0119",
                    "the model has no `time` declaration",
                    file.name.span,
                    "in this model",
                )
                .with_help("add e.g. `time t in [0, tf], tf free`"),
            );
        }
        self.lower_var_bounds();
        // label connexion
        if let Some(ld) = self.label_decl {
            self.lower_label(ld);
        }
        // dynamics
        self.dynamics = vec![None; self.states.len()];
        let mut dyn_spans: Vec<Option<Span>> = vec![None; self.states.len()];
        for item in &file.items {
            if let ast::ItemKind::Dynamics(b) = &item.kind {
                for s in &b.stmts {
                    self.lower_dyn_stmt(s, &mut dyn_spans);
                }
            }
        }
        let missing: Vec<usize> = (0..self.states.len())
            .filter(|&k| self.dynamics[k].is_none())
            .collect();
        for (n, &k) in missing.iter().enumerate() {
            let v = &self.states[k];
            if n == MAX_MISSING_DYNAMICS && missing.len() > MAX_MISSING_DYNAMICS + 1 {
                // one diagnostic for the rest, not 200 000
                let rest = missing.len() - n;
                let last = &self.states[missing[missing.len() - 1]];
                let d = err(
                    "E0106",
                    format!(
                        "{rest} more states have no dynamics (`{}` to `{}`)",
                        v.name, last.name
                    ),
                    v.span,
                    "the first of them",
                )
                .with_help(
                    "give each state an equation `x' = ...` in a `dynamics` block, or declare them as `control`s",
                );
                self.emit(d);
                break;
            }
            let d = err(
                "E0106",
                format!("state `{}` has no dynamics", v.name),
                v.span,
                "declared here",
            )
            .with_help(format!(
                "add `{}' = ...` to a `dynamics` block, or declare it as a `control`",
                v.name
            ));
            self.emit(d);
        }
        // sets
        let mut set_id = 0;
        for item in &file.items {
            if let ast::ItemKind::Set(sd) = &item.kind {
                self.lower_set(set_id, sd);
                set_id += 1;
            }
        }
        // path
        for item in &file.items {
            if let ast::ItemKind::Path(b) = &item.kind {
                for s in &b.stmts {
                    self.lower_path_stmt(s);
                }
            }
        }
        // constraints
        for item in &file.items {
            if let ast::ItemKind::Constraints(b) = &item.kind {
                for s in &b.stmts {
                    self.lower_end_stmt(s);
                }
            }
        }
        // objective
        for item in &file.items {
            if let ast::ItemKind::Objective(o) = &item.kind {
                if let Some(prev) = &self.objective {
                    let prev = prev.span;
                    self.emit(
                        err("E0102", "a second objective", o.span, "second objective")
                            .with_secondary(prev, "first objective here")
                            .with_help("combine them into one expression, e.g. `minimize a + b`"),
                    );
                    continue;
                }
                let mut kb = KB::default();
                let v = self.lower_expr(&o.expr, Ctx::End, &mut kb);
                let e = self.scalar(v, &o.expr, "the objective");
                self.objective = Some(Objective {
                    sense: match o.sense {
                        ast::Sense::Minimize => Sense::Minimize,
                        ast::Sense::Maximize => Sense::Maximize,
                    },
                    expr: EndKernel {
                        expr: e,
                        vars: kb.vars,
                        params: kb.params,
                    },
                    span: o.span,
                });
            }
        }
        if self.objective.is_none() {
            self.emit(
                err(
                    "E0119",
                    "the model has no objective",
                    file.name.span,
                    "in this model",
                )
                .with_help("add `minimize tf - t0` or another `minimize`/`maximize` line"),
            );
        }
        self.check_instance_bounds();
    }

    pub(super) fn finish(&mut self) -> Model {
        let time = self.time.take().unwrap_or(Time {
            var: self.time_var.clone(),
            t0: TimeEnd::Free { lo: None, hi: None },
            tf: TimeEnd::Free { lo: None, hi: None },
        });
        let c0 = self.g.constant(0.0);
        Model {
            name: self.file.name.name.clone(),
            graph: std::mem::take(&mut self.g),
            layout: self.layout,
            time,
            states: std::mem::take(&mut self.states),
            controls: std::mem::take(&mut self.controls),
            statics: std::mem::take(&mut self.statics),
            sizes: std::mem::take(&mut self.sizes),
            data: std::mem::take(&mut self.data),
            loops: std::mem::take(&mut self.loops),
            label: Label {
                name: self.label_name.clone(),
                dim: self.label_dim,
                connexion: std::mem::replace(&mut self.connexion, Connexion::None),
            },
            dynamics: std::mem::take(&mut self.dynamics)
                .into_iter()
                .map(|k| {
                    k.unwrap_or(Kernel {
                        expr: c0,
                        params: Vec::new(),
                    })
                })
                .collect(),
            path: std::mem::take(&mut self.path),
            sets: std::mem::take(&mut self.sets),
            functionals: std::mem::take(&mut self.functionals),
            integrals: std::mem::take(&mut self.integrals),
            reductions: std::mem::take(&mut self.reductions),
            constraints: std::mem::take(&mut self.constraints),
            objective: self.objective.take().unwrap_or(Objective {
                sense: Sense::Minimize,
                expr: EndKernel {
                    expr: c0,
                    vars: Vec::new(),
                    params: Vec::new(),
                },
                span: Span::default(),
            }),
        }
    }

    // ------------------------------------------------------------ declarations

    pub(super) fn literal_usize(&mut self, e: &Expr, what: &str) -> Option<usize> {
        match &e.kind {
            ExprKind::Int(n) if *n <= 1_000_000 => Some(*n as usize),
            _ => {
                self.emit(err(
                    "E0104",
                    format!("the extent of {what} must be an integer literal"),
                    e.span,
                    "not an integer literal",
                )
                .with_help("vectors of variables have a fixed length; data-sized families belong in `data`"));
                None
            }
        }
    }

    pub(super) fn declare_data(&mut self, d: &ast::DataDecl) {
        let mut dims = Vec::new();
        let mut shape = Vec::new();
        for e in &d.shape {
            match &e.kind {
                ExprKind::Int(n) => {
                    dims.push(Dim::Fixed(*n as usize));
                    shape.push(Extent::Fixed(*n as usize));
                }
                ExprKind::Name(s) => {
                    let id = match self.syms.get(s) {
                        Some((Sym::Size(k), _)) => *k,
                        Some(_) => {
                            self.emit(err(
                                "E0104",
                                format!("`{s}` cannot be used as an extent"),
                                e.span,
                                "not a size",
                            ));
                            continue;
                        }
                        None => {
                            let k = self.sizes.len();
                            self.sizes.push(Size {
                                name: s.clone(),
                                span: e.span,
                            });
                            self.syms.insert(s.clone(), (Sym::Size(k), e.span));
                            k
                        }
                    };
                    dims.push(Dim::Size(s.clone()));
                    shape.push(Extent::Size(id));
                }
                _ => {
                    self.emit(err(
                        "E0104",
                        "an extent must be an integer or a size name",
                        e.span,
                        "expected e.g. `2` or `N`",
                    ));
                }
            }
        }
        let default = d.default.as_ref().and_then(|e| self.data_literal(e));
        // A scalar data item named like an already-used size is the size itself.
        if let Some((Sym::Size(_), _)) = self.syms.get(&d.name.name) {
            if d.shape.is_empty() {
                if let Some(v) = default {
                    self.set_explicit_size(&d.name.name, &v, d.span);
                }
                return;
            }
        }
        let id = self.data.len();
        if self.declare(&d.name, Sym::Data(id)) {
            self.data.push(DataDecl {
                name: d.name.name.clone(),
                shape,
                default,
                span: d.span,
            });
            self.data_dims.push(dims);
        }
    }

    pub(super) fn set_explicit_size(&mut self, name: &str, v: &DataValue, span: Span) {
        let ok =
            v.is_scalar() && v.values[0] >= 0.0 && v.values[0].fract() == 0.0 && v.values[0] < 1e9;
        if !ok {
            self.emit(err(
                "E0116",
                format!("size `{name}` must be a non-negative integer"),
                span,
                format!("got {}", describe_value(v)),
            ));
            return;
        }
        self.size_env.values.insert(
            name.to_string(),
            (v.values[0] as usize, SizeOrigin::Explicit),
        );
    }

    /// A number or nested array literal as a value.
    pub(super) fn data_literal(&mut self, e: &Expr) -> Option<DataValue> {
        fn walk(
            e: &Expr,
            depth: usize,
            shape: &mut Vec<usize>,
            out: &mut Vec<f64>,
        ) -> Result<(), (Span, String)> {
            match &e.kind {
                ExprKind::Int(n) => {
                    if shape.len() > depth {
                        return Err((e.span, "arrays must be rectangular".into()));
                    }
                    out.push(*n as f64);
                    Ok(())
                }
                ExprKind::Real(x) => {
                    if shape.len() > depth {
                        return Err((e.span, "arrays must be rectangular".into()));
                    }
                    out.push(*x);
                    Ok(())
                }
                ExprKind::Unary { op, arg } => {
                    let before = out.len();
                    walk(arg, depth, shape, out)?;
                    if out.len() != before + 1 {
                        return Err((e.span, "a sign applies to a number".into()));
                    }
                    if *op == UnOp::Neg {
                        if let Some(v) = out.last_mut() {
                            *v = -*v;
                        }
                    }
                    Ok(())
                }
                ExprKind::Array(items) | ExprKind::Tuple(items) => {
                    if depth == shape.len() {
                        if depth > 0 && !out.is_empty() {
                            return Err((e.span, "arrays must be rectangular".into()));
                        }
                        shape.push(items.len());
                    } else if shape[depth] != items.len() {
                        return Err((
                            e.span,
                            format!(
                                "this row has {} entries, earlier rows have {}",
                                items.len(),
                                shape[depth]
                            ),
                        ));
                    }
                    for it in items {
                        walk(it, depth + 1, shape, out)?;
                    }
                    Ok(())
                }
                _ => Err((
                    e.span,
                    "a default must be a number or an array of numbers".into(),
                )),
            }
        }
        let mut shape = Vec::new();
        let mut values = Vec::new();
        match walk(e, 0, &mut shape, &mut values) {
            Ok(()) => Some(DataValue { shape, values }),
            Err((span, msg)) => {
                self.emit(err(
                    "E0116",
                    format!("invalid default: {msg}"),
                    span,
                    "here",
                ));
                None
            }
        }
    }

    pub(super) fn declare_var(&mut self, kind: ast::VarKind, v: &ast::VarDecl) {
        let len = match v.shape.as_slice() {
            [] => 0,
            [e] => self.literal_usize(e, "a variable").unwrap_or(1),
            [_, second, ..] => {
                self.emit(err(
                    "E0103",
                    "variables are scalars or vectors (at most one index)",
                    second.span,
                    "extra index",
                ));
                1
            }
        };
        let list = match kind {
            ast::VarKind::State => &mut self.states,
            ast::VarKind::Control => &mut self.controls,
            ast::VarKind::Static => &mut self.statics,
        };
        let first = list.len();
        if len == 0 {
            list.push(Variable {
                name: v.name.name.clone(),
                lo: None,
                hi: None,
                span: v.span,
            });
        } else {
            for k in 0..len {
                list.push(Variable {
                    name: format!("{}[{}]", v.name.name, k + 1),
                    lo: None,
                    hi: None,
                    span: v.span,
                });
            }
        }
        self.declare(&v.name, Sym::Var { kind, first, len });
    }

    pub(super) fn label_dim_of(&mut self, ld: &ast::LabelDecl) -> usize {
        let declared = match ld.shape.as_slice() {
            [] => None,
            [e] => self.literal_usize(e, "the label"),
            [_, second, ..] => {
                self.emit(err(
                    "E0103",
                    "the label is a vector (one index)",
                    second.span,
                    "extra index",
                ));
                None
            }
        };
        let from_expr = match (&ld.connexion, declared) {
            (ast::Connexion::Explicit(e), None) => {
                // dry run (labels cannot appear in their own definition)
                let n_diags = self.diags.len();
                let mut kb = KB::default();
                let ctx = Ctx::Point {
                    what: "the label connexion",
                    smooth: false,
                };
                let n = self.lower_expr(e, ctx, &mut kb).comps().len();
                self.diags.truncate(n_diags);
                Some(n)
            }
            _ => None,
        };
        match (declared, from_expr) {
            (Some(d), _) => d,
            (None, Some(n)) => n,
            (None, None) => {
                self.emit(err(
                    "E0104",
                    format!("the dimension of label `{}` is unknown", ld.name.name),
                    ld.name.span,
                    "write e.g. `label l[2] where { ... }`",
                ));
                0
            }
        }
    }
}
