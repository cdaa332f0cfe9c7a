//! Lowering of `city` / `forbid` declarations: the set expressions
//! (shapes, set algebra, polygon tables, references to family members),
//! their normalised set functions `phi` and the member-range checks.

use super::*;

impl Lowerer<'_> {
    pub(super) fn lower_set(&mut self, id: SetId, sd: &ast::SetDecl) {
        if sd.family.len() > 1 {
            self.emit(err(
                "E0118",
                "a set family has one index",
                sd.family[1].span,
                "second index",
            ));
        }
        let mut index = None;
        let mut pushed = false;
        if let Some(b) = sd.family.first() {
            let (lo, hi) = (self.size_expr(&b.lo), self.size_expr(&b.hi));
            let (Some(lo), Some(hi)) = (lo, hi) else {
                return;
            };
            let l = self.new_loop(b, lo, hi);
            index = Some(l);
            self.scopes.push((b.var.name.clone(), Bound::Loop(l)));
            self.open_loops.push(l);
            pushed = true;
        }
        let mut kb = KB::default();
        let ctx = Ctx::Point {
            what: "a set",
            smooth: false,
        };
        let coords = match &sd.on {
            Some(e) => self.lower_expr(e, ctx, &mut kb).comps(),
            None => {
                if self.label_dim == 0 {
                    self.emit(
                        err(
                            "E0119",
                            format!(
                                "set `{}` has no `on` clause and the model has no label",
                                sd.name.name
                            ),
                            sd.name.span,
                            "which coordinates?",
                        )
                        .with_help("add `on (x1, x2)` or declare a `label`"),
                    );
                    Vec::new()
                } else {
                    (0..self.label_dim)
                        .map(|k| {
                            let s = self.layout.label(k);
                            self.g.var(s)
                        })
                        .collect()
                }
            }
        };
        let shape = self.lower_set_expr(&sd.set, coords.len(), &mut kb);
        let phi = match &shape {
            Some(s) => self.phi_of(s, &coords, &mut kb),
            None => self.g.constant(0.0),
        };
        let phi_max_over = match &shape {
            Some(SetShape::PolygonTable { vertex, .. }) => Some(*vertex),
            Some(s) if contains_table(s) => {
                self.emit(err("E0118", "a polygon with a data-sized vertex table cannot be combined with other sets yet", sd.set.span, "here"));
                None
            }
            _ => None,
        };
        let window = sd.during.as_ref().map(|w| {
            self.check_lo_hi(&w.lo, &w.hi, w.span, "time window");
            let cw = Ctx::Point {
                what: "a time window",
                smooth: false,
            };
            let a = self.lower_expr(&w.lo, cw, &mut kb);
            let a = self.scalar(a, &w.lo, "a time window");
            let b = self.lower_expr(&w.hi, cw, &mut kb);
            let b = self.scalar(b, &w.hi, "a time window");
            (a, b)
        });
        if pushed {
            self.open_loops.pop();
            self.scopes.pop();
        }
        let tslot = self.layout.time();
        let moving = match &shape {
            Some(s) => s
                .exprs()
                .iter()
                .any(|e| crate::sub::var_deps(&self.g, &[*e]).contains(&tslot)),
            None => false,
        };
        if let (Some(sh), Role::City) = (&shape, self.sets[id].role) {
            if !bounded(sh) {
                self.emit(
                    err(
                        "E0125",
                        format!("the city `{}` is unbounded", sd.name.name),
                        sd.set.span,
                        "a half-space is not bounded",
                    )
                    .with_note("a visit needs a bounded city: the order search and the guess go to a point inside it")
                    .with_help("intersect the half-space with a bounded set, e.g. `halfspace(a, b) intersect box(lo, hi)`"),
                );
            }
        }
        let s = &mut self.sets[id];
        s.index = index;
        s.coords = coords;
        s.shape = shape.unwrap_or(SetShape::Implicit(Vec::new()));
        s.phi = phi;
        s.phi_max_over = phi_max_over;
        s.window = window;
        s.params = kb.params;
        s.moving = moving;
    }

    pub(super) fn lower_set_expr(
        &mut self,
        se: &ast::SetExpr,
        dim: usize,
        kb: &mut KB,
    ) -> Option<SetShape> {
        let ctx = Ctx::Point {
            what: "a set",
            smooth: false,
        };
        match &se.kind {
            ast::SetExprKind::Binary { op, lhs, rhs } => {
                let a = self.lower_set_expr(lhs, dim, kb);
                let b = self.lower_set_expr(rhs, dim, kb);
                let (a, b) = (Box::new(a?), Box::new(b?));
                Some(match op {
                    ast::SetOp::Union => SetShape::Union(a, b),
                    ast::SetOp::Intersect => SetShape::Intersect(a, b),
                    ast::SetOp::Minus => SetShape::Minus(a, b),
                })
            }
            ast::SetExprKind::Implicit(stmts) => {
                let mut gs = Vec::new();
                for s in stmts {
                    let StmtKind::Rel { first, rest } = &s.kind else {
                        self.emit(err(
                            "E0119",
                            "an implicit set is a list of inequalities `phi <= 0`",
                            s.span,
                            "not an inequality",
                        ));
                        continue;
                    };
                    let mut prev = self.lower_expr(first, ctx, kb);
                    for t in rest {
                        let next = self.lower_expr(&t.rhs, ctx, kb);
                        let d = match t.op {
                            RelOp::Le => self.binop(BinOp::Sub, prev.clone(), next.clone(), s.span),
                            RelOp::Ge => self.binop(BinOp::Sub, next.clone(), prev.clone(), s.span),
                            RelOp::Eq => {
                                self.emit(
                                    err(
                                        "E0119",
                                        "an implicit set is defined by inequalities, not equations",
                                        t.op_span,
                                        "`=` here",
                                    )
                                    .with_help("write `phi <= 0`"),
                                );
                                None
                            }
                        };
                        if let Some(d) = d {
                            gs.extend(d.comps());
                        }
                        prev = next;
                    }
                }
                Some(SetShape::Implicit(gs))
            }
            ast::SetExprKind::Ref { name, indices } => match self.syms.get(&name.name).cloned() {
                Some((Sym::Set(sid), _)) => {
                    let member = self.member_term(sid, indices, name.span)?;
                    Some(SetShape::Ref { set: sid, member })
                }
                Some((sym, _)) => {
                    self.emit(err(
                        "E0119",
                        format!("`{}` is a {}, not a set", name.name, sym_kind(&sym)),
                        name.span,
                        "not a set",
                    ));
                    None
                }
                None => {
                    if SHAPES.contains(&name.name.as_str()) {
                        self.emit(
                            err(
                                "E0105",
                                format!("`{}` needs arguments", name.name),
                                se.span,
                                "no arguments",
                            )
                            .with_help(shape_signature(&name.name)),
                        );
                    } else {
                        self.unknown_name(&name.name, name.span);
                    }
                    None
                }
            },
            ast::SetExprKind::Shape { name, args } => {
                let n = name.name.as_str();
                let arity: &[usize] = match n {
                    "disk" | "ball" => &[2],
                    "ellipse" => &[2, 3],
                    "box" => &[2],
                    "polygon" => &[1],
                    "halfspace" => &[2],
                    _ => {
                        match self.syms.get(n) {
                            Some((Sym::Set(_), _)) => {
                                self.emit(err(
                                    "E0103",
                                    format!("set `{n}` is indexed with `[ ]`, not called"),
                                    se.span,
                                    "written as a call",
                                ));
                            }
                            _ => {
                                let mut d = err(
                                    "E0101",
                                    format!("unknown shape `{n}`"),
                                    name.span,
                                    "not a shape",
                                );
                                if let Some(s) = did_you_mean(n, SHAPES.iter().copied()) {
                                    d = d.with_help(format!("did you mean `{s}`?"));
                                } else {
                                    d = d.with_help(format!("shapes are {}", SHAPES.join(", ")));
                                }
                                self.emit(d);
                            }
                        }
                        return None;
                    }
                };
                if !arity.contains(&args.len()) {
                    let want = arity
                        .iter()
                        .map(|a| a.to_string())
                        .collect::<Vec<_>>()
                        .join(" or ");
                    self.emit(
                        err(
                            "E0105",
                            format!("`{n}` takes {want} arguments, got {}", args.len()),
                            se.span,
                            format!(
                                "{} argument{}",
                                args.len(),
                                if args.len() == 1 { "" } else { "s" }
                            ),
                        )
                        .with_help(shape_signature(n)),
                    );
                    return None;
                }
                if n == "polygon" {
                    if let Some(t) = self.polygon_table(&args[0], dim) {
                        return t;
                    }
                }
                let vals: Vec<Val> = args.iter().map(|a| self.lower_expr(a, ctx, kb)).collect();
                let vec_of = |this: &mut Self, k: usize, what: &str| -> Option<Vec<ExprId>> {
                    let c = vals[k].comps();
                    if c.len() != dim {
                        this.emit(
                            err(
                                "E0104",
                                format!("the {what} of `{n}` has {} component{}, the set's coordinates have {dim}", c.len(), if c.len() == 1 { "" } else { "s" }),
                                args[k].span,
                                format!("expected {dim}"),
                            )
                            .with_help(if c.len() > dim {
                                format!(
                                    "give it {dim} component{}, or make the label space {}-dimensional (`label l[{}] = …`) or place the set with `on (…)`",
                                    if dim == 1 { "" } else { "s" },
                                    c.len(),
                                    c.len()
                                )
                            } else {
                                format!("give it {dim} components, one per coordinate of the set")
                            }),
                        );
                        return None;
                    }
                    Some(c)
                };
                let scalar_of = |this: &mut Self, k: usize, what: &str| -> Option<ExprId> {
                    match &vals[k] {
                        Val::S(e) => Some(*e),
                        Val::V(v) => {
                            this.emit(err(
                                "E0104",
                                format!(
                                    "the {what} of `{n}` must be a scalar, got a vector of {}",
                                    v.len()
                                ),
                                args[k].span,
                                "a vector",
                            ));
                            None
                        }
                    }
                };
                match n {
                    "disk" | "ball" => {
                        let c = vec_of(self, 0, "center");
                        let r = scalar_of(self, 1, "radius");
                        Some(SetShape::Ball {
                            center: c?,
                            radius: r?,
                        })
                    }
                    "ellipse" => {
                        let c = vec_of(self, 0, "center");
                        let a = vec_of(self, 1, "axes");
                        let ang = if args.len() == 3 {
                            if dim != 2 {
                                self.emit(err(
                                    "E0105",
                                    "a rotation angle is only supported in 2-D",
                                    args[2].span,
                                    "angle",
                                ));
                                return None;
                            }
                            Some(scalar_of(self, 2, "angle")?)
                        } else {
                            None
                        };
                        Some(SetShape::Ellipse {
                            center: c?,
                            axes: a?,
                            angle: ang,
                        })
                    }
                    "box" => {
                        let lo = vec_of(self, 0, "lower corner");
                        let hi = vec_of(self, 1, "upper corner");
                        Some(SetShape::Box { lo: lo?, hi: hi? })
                    }
                    "halfspace" => {
                        let a = vec_of(self, 0, "normal");
                        let b = scalar_of(self, 1, "offset");
                        Some(SetShape::HalfSpace {
                            normal: a?,
                            offset: b?,
                        })
                    }
                    _ => {
                        // polygon: a flat list of 2-D vertices
                        if dim != 2 {
                            self.emit(err("E0104", "polygons are 2-D", se.span, "here"));
                            return None;
                        }
                        let c = vals[0].comps();
                        if c.len() < 6 || !c.len().is_multiple_of(2) {
                            self.emit(err(
                                "E0104",
                                "a polygon needs at least 3 vertices `[(x1, y1), (x2, y2), (x3, y3)]`",
                                args[0].span,
                                format!("{} numbers", c.len()),
                            ));
                            return None;
                        }
                        let mut vertices: Vec<[ExprId; 2]> =
                            c.chunks(2).map(|p| [p[0], p[1]]).collect();
                        // literal vertices: orientation, convexity and
                        // degeneracy now; a clockwise list is reversed
                        let known: Option<Vec<[f64; 2]>> = vertices
                            .iter()
                            .map(|[x, y]| Some([self.g.as_const(*x)?, self.g.as_const(*y)?]))
                            .collect();
                        if let Some(v) = known {
                            if let Some(d) = crate::check::polygon_diagnostic(
                                &v,
                                args[0].span,
                                "this polygon",
                                true,
                            ) {
                                if d.code == "W0154" {
                                    vertices.reverse();
                                }
                                self.emit(d);
                            }
                        }
                        Some(SetShape::Polygon { vertices })
                    }
                }
            }
        }
    }

    /// `polygon(verts[i])` with `verts[N][V][2]`: a data-sized vertex table.
    /// `None` when the argument is not such a table (then it is lowered as
    /// an ordinary vertex list).
    pub(super) fn polygon_table(&mut self, arg: &Expr, dim: usize) -> Option<Option<SetShape>> {
        let (name, indices): (&str, Vec<&Expr>) = match &arg.kind {
            ExprKind::Name(n) => (n.as_str(), Vec::new()),
            ExprKind::Index { base, indices } => (base.as_name()?, indices.iter().collect()),
            _ => return None,
        };
        if self.lookup_scope(name).is_some() {
            return None;
        }
        let Some((Sym::Data(id), _)) = self.syms.get(name).cloned() else {
            return None;
        };
        let shape = self.data[id].shape.clone();
        if shape.len() != indices.len() + 2 {
            return None;
        }
        let (Extent::Size(vs), Extent::Fixed(2)) =
            (&shape[indices.len()], &shape[indices.len() + 1])
        else {
            return None;
        };
        if dim != 2 {
            self.emit(err("E0104", "polygons are 2-D", arg.span, "here"));
            return Some(None);
        }
        let mut prefix = Vec::new();
        for (k, ie) in indices.iter().enumerate() {
            let t = self.index_value(ie)?;
            self.check_data_index(id, k, &t, ie.span);
            prefix.push(IndexTerm {
                offset: t.offset - 1,
                ..t
            });
        }
        let vertex = self.loops.len();
        self.loops.push(Loop {
            name: "vertex".into(),
            lo: SizeExpr {
                size: None,
                offset: 1,
            },
            hi: SizeExpr {
                size: Some(*vs),
                offset: 0,
            },
            span: arg.span,
        });
        Some(Some(SetShape::PolygonTable {
            data: id,
            prefix,
            vertex,
        }))
    }

    /// Whether two set-member expressions (`C[i]`) denote the same member.
    pub(super) fn same_member(&mut self, a: &Expr, b: &Expr) -> bool {
        let parts = |e: &Expr| -> Option<(String, Vec<Expr>)> {
            match &e.kind {
                ExprKind::Name(n) => Some((n.clone(), Vec::new())),
                ExprKind::Index { base, indices } => {
                    Some((base.as_name()?.to_string(), indices.clone()))
                }
                _ => None,
            }
        };
        let (Some((na, ia)), Some((nb, ib))) = (parts(a), parts(b)) else {
            return false;
        };
        if na != nb || ia.len() != ib.len() {
            return false;
        }
        ia.iter().zip(&ib).all(|(x, y)| {
            let (tx, ty) = (self.index_value(x), self.index_value(y));
            tx.is_some() && tx == ty
        })
    }

    /// The member index of `C[i]` (or `C` for a single set).
    pub(super) fn member_term(
        &mut self,
        sid: SetId,
        indices: &[Expr],
        span: Span,
    ) -> Option<IndexTerm> {
        let family = self.sets[sid].index.is_some() || self.is_family_decl(sid);
        match (family, indices) {
            (false, []) => Some(IndexTerm::constant(0)),
            (false, [first, ..]) => {
                self.emit(err(
                    "E0103",
                    format!(
                        "set `{}` is a single set and cannot be indexed",
                        self.sets[sid].name
                    ),
                    first.span,
                    "index of a single set",
                ));
                None
            }
            (true, []) => {
                self.emit(err(
                    "E0103",
                    format!("set family `{}` needs an index", self.sets[sid].name),
                    span,
                    "which member?",
                ));
                None
            }
            (true, [ie]) => {
                let t = self.index_value(ie)?;
                self.check_member_range(sid, &t, ie.span);
                Some(t)
            }
            (true, [_, second, ..]) => {
                self.emit(err(
                    "E0103",
                    format!("set family `{}` has one index", self.sets[sid].name),
                    second.span,
                    "extra index",
                ));
                None
            }
        }
    }

    pub(super) fn is_family_decl(&self, sid: SetId) -> bool {
        self.set_family_decl.get(sid).copied().unwrap_or(false)
    }

    pub(super) fn family_range(&self, sid: SetId) -> Option<(SizeExpr, SizeExpr)> {
        if let Some(l) = self.sets[sid].index {
            return Some((self.loops[l].lo, self.loops[l].hi));
        }
        None
    }

    /// A literal member index out of the family's range.
    pub(super) fn check_member_range(&mut self, sid: SetId, t: &IndexTerm, span: Span) {
        let Some((lo, hi)) = self.family_range(sid) else {
            return;
        };
        if let Some(l) = t.var {
            // a loop over members: its range must lie inside the family's
            let lp = self.loops[l].clone();
            let shift = |s: SizeExpr| SizeExpr {
                size: s.size.or(t.size),
                offset: s.offset + t.offset,
            };
            let (a, b) = (shift(lp.lo), shift(lp.hi));
            let val = |s: SizeExpr, sizes: &Option<Vec<usize>>| -> Option<i64> {
                match s.size {
                    None => Some(s.offset),
                    Some(k) => sizes.as_ref().map(|v| v[k] as i64 + s.offset),
                }
            };
            let sizes = self.instance.as_ref().map(|i| i.sizes.clone());
            let same_size = a.size == lo.size && b.size == hi.size;
            let bad = if same_size {
                a.offset < lo.offset || b.offset > hi.offset
            } else {
                match (
                    val(a, &sizes),
                    val(b, &sizes),
                    val(lo, &sizes),
                    val(hi, &sizes),
                ) {
                    (Some(a), Some(b), Some(x), Some(y)) => a <= b && (a < x || b > y),
                    _ => false,
                }
            };
            if bad {
                let name = self.sets[sid].name.clone();
                let show = |s: SizeExpr, this: &Self| match s.size {
                    Some(k) if s.offset == 0 => this.sizes[k].name.clone(),
                    Some(k) if s.offset > 0 => format!("{}+{}", this.sizes[k].name, s.offset),
                    Some(k) => format!("{}{}", this.sizes[k].name, s.offset),
                    None => s.offset.to_string(),
                };
                let msg = format!(
                    "the member index runs over {}..{}, but `{name}` has members {}..{}",
                    show(a, self),
                    show(b, self),
                    show(lo, self),
                    show(hi, self)
                );
                self.emit(err("E0111", msg, span, "out of range").with_help("members are numbered as in the family's declaration, e.g. `C[i in 1..N]` has members 1..N"));
            }
            return;
        }
        let sizes = self.instance.as_ref().map(|i| i.sizes.clone());
        let val = |s: Option<SizeId>, off: i64| -> Option<i64> {
            match s {
                None => Some(off),
                Some(k) => sizes.as_ref().map(|v| v[k] as i64 + off),
            }
        };
        let (Some(v), Some(a), Some(b)) = (
            val(t.size, t.offset),
            val(lo.size, lo.offset),
            val(hi.size, hi.offset),
        ) else {
            return;
        };
        if v < a || v > b {
            self.emit(err(
                "E0111",
                format!(
                    "member {v} is out of range for `{}`, whose members are {a}..{b}",
                    self.sets[sid].name
                ),
                span,
                "out of range",
            ));
        }
    }

    /// The normalised set function over the point layout.
    pub(super) fn phi_of(&mut self, s: &SetShape, coords: &[ExprId], kb: &mut KB) -> ExprId {
        let g = &mut self.g;
        match s {
            SetShape::Ball { center, radius } => {
                let d: Vec<ExprId> = coords
                    .iter()
                    .zip(center)
                    .map(|(&p, &c)| g.sub(p, c))
                    .collect();
                let ss = g.sum_squares(&d);
                let r2 = g.powi(*radius, 2);
                let q = g.div(ss, r2);
                let one = g.constant(1.0);
                g.sub(q, one)
            }
            SetShape::Ellipse {
                center,
                axes,
                angle,
            } => {
                let mut d: Vec<ExprId> = coords
                    .iter()
                    .zip(center)
                    .map(|(&p, &c)| g.sub(p, c))
                    .collect();
                if let (Some(a), 2) = (angle, d.len()) {
                    // rotate into the ellipse's frame: R(-angle) d
                    let (c, s) = (g.cos(*a), g.sin(*a));
                    let x = {
                        let t1 = g.mul(c, d[0]);
                        let t2 = g.mul(s, d[1]);
                        g.add(t1, t2)
                    };
                    let y = {
                        let t1 = g.mul(c, d[1]);
                        let t2 = g.mul(s, d[0]);
                        g.sub(t1, t2)
                    };
                    d = vec![x, y];
                }
                let terms: Vec<ExprId> = d
                    .iter()
                    .zip(axes)
                    .map(|(&di, &ai)| {
                        let q = g.div(di, ai);
                        g.powi(q, 2)
                    })
                    .collect();
                let s = g.sum(&terms);
                let one = g.constant(1.0);
                g.sub(s, one)
            }
            SetShape::Box { lo, hi } => {
                let half = g.constant(0.5);
                let mut acc: Option<ExprId> = None;
                for k in 0..coords.len().min(lo.len()) {
                    let m = {
                        let s = g.add(lo[k], hi[k]);
                        g.mul(half, s)
                    };
                    let h = {
                        let s = g.sub(hi[k], lo[k]);
                        g.mul(half, s)
                    };
                    let dev = g.sub(coords[k], m);
                    let a = g.abs(dev);
                    let q = g.div(a, h);
                    acc = Some(match acc {
                        None => q,
                        Some(p) => g.max(p, q),
                    });
                }
                let one = g.constant(1.0);
                match acc {
                    Some(a) => g.sub(a, one),
                    None => g.constant(-1.0),
                }
            }
            SetShape::Polygon { vertices } => {
                // max over edges of the signed distance, each times the
                // orientation sign(area): a clockwise list from data (W0154)
                // is the same set (a constant 1 for counter-clockwise
                // literals, folded away)
                let n = vertices.len();
                let orient = {
                    let terms: Vec<ExprId> = (0..n)
                        .map(|k| {
                            let ([x1, y1], [x2, y2]) = (vertices[k], vertices[(k + 1) % n]);
                            let a = g.mul(x1, y2);
                            let b = g.mul(x2, y1);
                            g.sub(a, b)
                        })
                        .collect();
                    let area = g.sum(&terms);
                    g.apply(tgx_sym::Op::Sign, &[area])
                        .unwrap_or_else(|_| g.constant(1.0))
                };
                let mut acc: Option<ExprId> = None;
                for k in 0..n {
                    let [x1, y1] = vertices[k];
                    let [x2, y2] = vertices[(k + 1) % n];
                    let ex = g.sub(x2, x1);
                    let ey = g.sub(y2, y1);
                    let px = g.sub(coords[0], x1);
                    let py = g.sub(coords[1], y1);
                    // outward normal of a CCW edge: (ey, -ex)
                    let c = {
                        let a = g.mul(ey, px);
                        let b = g.mul(ex, py);
                        g.sub(a, b)
                    };
                    let len = g.norm2(&[ex, ey]);
                    let q = g.div(c, len);
                    let q = g.mul(orient, q);
                    acc = Some(match acc {
                        None => q,
                        Some(p) => g.max(p, q),
                    });
                }
                acc.unwrap_or_else(|| g.constant(-1.0))
            }
            SetShape::PolygonTable {
                data,
                prefix,
                vertex,
            } => {
                // signed distance to edge `vertex` -> `vertex + 1` (cyclic)
                let at = |k: i64, c: i64, wrapped: bool| -> ParamRef {
                    let mut index = prefix.clone();
                    index.push(IndexTerm {
                        var: Some(*vertex),
                        size: None,
                        offset: k - 1,
                    });
                    index.push(IndexTerm::constant(c));
                    if wrapped {
                        ParamRef::DataWrapped {
                            data: *data,
                            index,
                            wrap_dim: prefix.len(),
                        }
                    } else {
                        ParamRef::Data { data: *data, index }
                    }
                };
                let x1 = kb.param(g, at(0, 0, false));
                let y1 = kb.param(g, at(0, 1, false));
                let x2 = kb.param(g, at(1, 0, true));
                let y2 = kb.param(g, at(1, 1, true));
                let ex = g.sub(x2, x1);
                let ey = g.sub(y2, y1);
                let px = g.sub(coords[0], x1);
                let py = g.sub(coords[1], y1);
                let a = g.mul(ey, px);
                let b = g.mul(ex, py);
                let c = g.sub(a, b);
                let len = g.norm2(&[ex, ey]);
                g.div(c, len)
            }
            SetShape::HalfSpace { normal, offset } => {
                let terms: Vec<ExprId> = normal
                    .iter()
                    .zip(coords)
                    .map(|(&a, &p)| g.mul(a, p))
                    .collect();
                let s = g.sum(&terms);
                let d = g.sub(s, *offset);
                let n = g.norm2(normal);
                g.div(d, n)
            }
            SetShape::Implicit(gs) => {
                let mut acc: Option<ExprId> = None;
                for &x in gs {
                    acc = Some(match acc {
                        None => x,
                        Some(p) => g.max(p, x),
                    });
                }
                acc.unwrap_or_else(|| g.constant(-1.0))
            }
            SetShape::Union(a, b) => {
                let (pa, pb) = (self.phi_of(a, coords, kb), self.phi_of(b, coords, kb));
                self.g.min(pa, pb)
            }
            SetShape::Intersect(a, b) => {
                let (pa, pb) = (self.phi_of(a, coords, kb), self.phi_of(b, coords, kb));
                self.g.max(pa, pb)
            }
            SetShape::Minus(a, b) => {
                let (pa, pb) = (self.phi_of(a, coords, kb), self.phi_of(b, coords, kb));
                let nb = self.g.neg(pb);
                self.g.max(pa, nb)
            }
            SetShape::Ref { set, member } => {
                // re-express the referenced set's phi with this kernel's params
                let src = &self.sets[*set];
                let (phi, params, index) = (src.phi, src.params.clone(), src.index);
                let src_coords = src.coords.clone();
                if src_coords.len() != coords.len() {
                    return self.g.constant(0.0);
                }
                let mut map_params = Vec::new();
                for p in &params {
                    let q = substitute_loop(p, index, *member);
                    map_params.push(kb.param(&mut self.g, q));
                }
                self.g.substitute(&[phi], |_, n| match n {
                    Node::Param(k) => map_params.get(*k as usize).copied(),
                    _ => None,
                })[0]
            }
        }
    }
}

/// Whether a shape is bounded (implicit sets and references are taken to
/// be: their own checks judge them).
fn bounded(s: &SetShape) -> bool {
    match s {
        SetShape::HalfSpace { .. } => false,
        SetShape::Union(a, b) => bounded(a) && bounded(b),
        SetShape::Intersect(a, b) => bounded(a) || bounded(b),
        SetShape::Minus(a, _) => bounded(a),
        _ => true,
    }
}

/// How a shape is written, for the help of an arity error.
fn shape_signature(n: &str) -> String {
    match n {
        "disk" => "write `disk(center, radius)`, e.g. `disk((3, 0), 1)`".into(),
        "ball" => "write `ball(center, radius)`, e.g. `ball((0, 0, 5), 2)`".into(),
        "ellipse" => "write `ellipse(center, axes)` or `ellipse(center, axes, angle)` (semi-axes; angle in radians)".into(),
        "box" => "write `box(lo, hi)` with the lower and upper corners, e.g. `box((0, 0), (1, 2))`".into(),
        "polygon" => "write `polygon(vertices)`, e.g. `polygon([[0, 0], [1, 0], [0, 1]])` (convex, counter-clockwise)".into(),
        "halfspace" => "write `halfspace(a, b)` for the points p with a · p <= b".into(),
        _ => format!("shapes are {}", SHAPES.join(", ")),
    }
}
