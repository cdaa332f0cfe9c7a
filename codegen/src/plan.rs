//! IR → kernels and instantiation tables, shared by both backends.
//!
//! [`build`] walks a checked [`ir::Model`] once and produces, in one
//! hash-consed graph, every kernel the runtime needs ([`KDef`]: outputs over
//! the runtime's phase point or over an endpoint piece's inputs, their sparse
//! Jacobian and lower-triangle Lagrangian Hessian, multipliers as `Param`
//! slots appended after the data params), together with a
//! [`tgx_problem::tgraph::spec::Spec`] that says how data fills the kernels'
//! params and how families are iterated. A backend supplies the `factory`
//! that turns a `KDef` into a runtime kernel: the tape backend compiles
//! tapes, the emitter records which generated struct stands for it.
//!
//! # Substitutions
//! * Explicit labels `l = h(x, u, p, t)` are substituted into every
//!   pointwise kernel (their params are appended to the kernel's).
//! * An implicit connexion `g(l, x, t) = 0` turns the labels into algebraic
//!   controls appended after the controls (`LabelMap::Algebraic`), the
//!   residuals into path equalities, and every slot after the controls is
//!   shifted by `nl`.
//! * Endpoint expressions: `l(t0)` / `l(tf)` become `h` at the end
//!   (states, statics and the end time; an `h` using controls is rejected),
//!   `l(t) in S` becomes `phi_S` at the end, a score `S[i]` without rate is
//!   `score · W[i]`.
//! * Sums over families must enter their expression affinely with a
//!   coefficient free of variables (as in `maximize sum(...)` or
//!   `sum(...) <= B`): the expression is split into the rest and one looped
//!   piece per sum, so the endpoint is a run-time [`Composite`] whose code
//!   does not grow with the family.
//! * Nonsmooth running costs of a minimised objective (`∫‖w‖`, `dist*`)
//!   are first given an epigraph form ([`tgx_lang::epigraph`],
//!   [`Options::epigraph`]): auxiliary controls after the model's, with
//!   smooth path rows.
//! * `J_dist` integrands are smoothed (see [`Options::dist_eps`]): the
//!   collocation solver needs them twice differentiable, and `‖dl/dt‖` is
//!   not at rest. The exact verifier re-evaluates the exact distance.
//!
//! [`Composite`]: tgx_problem::tgraph::Composite

use crate::Error;
use std::collections::HashMap;
use tgx_lang::ir::{self, EndVar, ExprId, Graph, ParamRef};
use tgx_problem::tgraph::spec::{self, EndIn, KRef, Src};
use tgx_problem::tgraph::{Kernel, SetRole};
use tgx_sym::{Node, Op, Pattern};

/// Knobs of the lowering to kernels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Smoothing of `J_dist` integrands: `‖w‖₂ → sqrt(Σ w² + eps²)`,
    /// `|w| → sqrt(w² + eps²)`, `max(a, b) → b + eps·softplus((a-b)/eps)`.
    pub dist_eps: f64,
    /// Epigraph reformulation of nonsmooth running costs in a minimised
    /// objective ([`tgx_lang::epigraph`]) before lowering; `None` lowers
    /// the model as written.
    pub epigraph: Option<tgx_lang::epigraph::Options>,
}

/// Weight `ρ` of the regulariser `ρ·∫ s²` on the epigraph controls of the
/// problem every front door solves
/// ([`tgx_lang::epigraph::Options::regularize`]). With a fixed horizon
/// (`time t in [0, 1]`) and `∫‖w‖`, every re-timing of a route costs the
/// same, and the solvers wander along those directions (dtsp and itsp stop
/// at the iteration limit without it); `ρ·∫ s²` picks the constant-speed
/// timing. When nothing else in the model depends on the timing, the route
/// is unchanged (the regularised cost `L + ρ·L²/T` of a route of length `L`
/// still increases with `L`); otherwise it moves by `O(ρ)`. Either way the
/// reported objective is the model's own: the answer is judged against the
/// model as written ([`Options::as_written`]). Measured on the catalog
/// examples: 1e-3 and 1e-2 give the same routes; 1e-4 and below do not
/// converge on itsp.
pub const EPIGRAPH_RHO: f64 = 1e-3;

/// The problem every front door solves: nonsmooth running costs in
/// regularised epigraph form ([`EPIGRAPH_RHO`]), distance integrands
/// smoothed at width 1e-4.
impl Default for Options {
    fn default() -> Self {
        Options {
            dist_eps: 1e-4,
            epigraph: Some(tgx_lang::epigraph::Options {
                regularize: EPIGRAPH_RHO,
                ..tgx_lang::epigraph::Options::default()
            }),
        }
    }
}

impl Options {
    /// The model as written (no epigraph form) with exact distance
    /// integrands (smoothing width 1e-12, below double precision for any
    /// speed above 1e-8): the problem an answer of a reformulated model is
    /// judged on, never solved.
    pub fn as_written() -> Options {
        Options {
            dist_eps: 1e-12,
            epigraph: None,
        }
    }
}

/// One kernel: outputs over `Var(0..nin)` and `Param(0..nparam)`, with
/// derivatives. Hessian multipliers are `Param(nparam + k)`.
#[derive(Clone, Debug)]
pub struct KDef {
    /// Unique, a valid Rust identifier fragment (`dynamics`, `path_1`, …).
    pub name: String,
    pub outputs: Vec<ExprId>,
    pub nin: usize,
    pub nparam: usize,
    pub jac_pattern: Pattern,
    pub jac: Vec<ExprId>,
    pub hess_pattern: Pattern,
    pub hess: Vec<ExprId>,
}

/// The result of [`build`].
pub struct Plan {
    pub graph: Graph,
    pub kernels: Vec<KDef>,
    pub spec: spec::Spec,
    /// Set families whose function is a max over a data-sized loop: applied
    /// after `spec.instantiate` by [`crate::support::apply_max_over`]
    /// (FIXME(runtime): belongs in `Spec`, see that module).
    pub max_over: Vec<crate::support::MaxOverSet>,
}

/// A kernel maker: given the plan graph and a kernel definition, the runtime
/// kernel standing for it.
pub type Factory<'a> = dyn FnMut(&Graph, &KDef) -> Result<Kernel, Error> + 'a;

/// Lowers `m` to kernels and tables.
pub fn build(m: &ir::Model, opts: Options, factory: &mut Factory<'_>) -> Result<Plan, Error> {
    let reformulated = opts
        .epigraph
        .map(|o| tgx_lang::epigraph::apply_with(m, o))
        .filter(|e| e.applied());
    let m = reformulated.as_ref().map_or(m, |e| &e.model);
    let mut b = Builder {
        m,
        g: m.graph.clone(),
        kernels: Vec::new(),
        names: HashMap::new(),
        opts,
        algebraic: matches!(m.label.connexion, ir::Connexion::Implicit(_)),
        factory,
        max_over: Vec::new(),
    };
    let spec = b.run()?;
    Ok(Plan {
        graph: b.g,
        kernels: b.kernels,
        spec,
        max_over: b.max_over,
    })
}

struct Builder<'a, 'f> {
    m: &'a ir::Model,
    g: Graph,
    kernels: Vec<KDef>,
    names: HashMap<String, usize>,
    opts: Options,
    algebraic: bool,
    factory: &'a mut Factory<'f>,
    max_over: Vec<crate::support::MaxOverSet>,
}

/// Rebuilds `roots` with leaves replaced where `leaf` says so.
pub(crate) fn substitute(
    g: &mut Graph,
    roots: &[ExprId],
    mut leaf: impl FnMut(&mut Graph, Node) -> Result<Option<ExprId>, Error>,
) -> Result<Vec<ExprId>, Error> {
    let order = g.reachable(roots);
    let mut map: HashMap<ExprId, ExprId> = HashMap::with_capacity(order.len());
    for id in order {
        let node = *g.node(id);
        let get = |map: &HashMap<ExprId, ExprId>, a: ExprId| map.get(&a).copied().unwrap_or(a);
        let new = match node {
            Node::Const(_) | Node::Var(_) | Node::Param(_) => leaf(g, node)?.unwrap_or(id),
            Node::Unary(op, a) => {
                let a2 = get(&map, a);
                if a2 == a {
                    id
                } else {
                    g.apply(op, &[a2])
                        .map_err(|e| Error::Internal(e.to_string()))?
                }
            }
            Node::Binary(op, a, b) => {
                let (a2, b2) = (get(&map, a), get(&map, b));
                if a2 == a && b2 == b {
                    id
                } else {
                    g.apply(op, &[a2, b2])
                        .map_err(|e| Error::Internal(e.to_string()))?
                }
            }
        };
        map.insert(id, new);
    }
    Ok(roots
        .iter()
        .map(|r| map.get(r).copied().unwrap_or(*r))
        .collect())
}

/// Index of `p` in `params`, appending it if new.
fn intern_param(params: &mut Vec<ParamRef>, p: &ParamRef) -> u32 {
    match params.iter().position(|q| q == p) {
        Some(k) => k as u32,
        None => {
            params.push(p.clone());
            (params.len() - 1) as u32
        }
    }
}

fn src(p: &ParamRef) -> Src {
    match p {
        ParamRef::Data { data, index } => Src::Data {
            data: *data,
            index: index.iter().map(index_term).collect(),
        },
        ParamRef::DataWrapped {
            data,
            index,
            wrap_dim,
        } => Src::DataWrapped {
            data: *data,
            index: index.iter().map(index_term).collect(),
            wrap_dim: *wrap_dim,
        },
        ParamRef::LoopValue(l) => Src::Loop(*l),
        ParamRef::Size(s) => Src::Size(*s),
    }
}

fn index_term(t: &ir::IndexTerm) -> spec::Index {
    spec::Index {
        var: t.var,
        size: t.size,
        offset: t.offset,
    }
}

fn size_expr(s: &ir::SizeExpr) -> spec::SizeExpr {
    spec::SizeExpr {
        size: s.size,
        offset: s.offset,
    }
}

/// Replaces a family's own loop in a param by a member term (the member's
/// source index value, from the enclosing loops).
fn member_param(p: &ParamRef, index: Option<ir::LoopId>, member: ir::IndexTerm) -> ParamRef {
    let Some(l) = index else { return p.clone() };
    let sub = |t: &ir::IndexTerm| -> ir::IndexTerm {
        if t.var == Some(l) {
            ir::IndexTerm {
                var: member.var,
                size: match (t.size, member.size) {
                    (Some(a), None) => Some(a),
                    (None, b) => b,
                    // Two sizes cannot be added in one term; keep the member's
                    // (the front end never produces this).
                    (Some(_), Some(b)) => Some(b),
                },
                offset: t.offset + member.offset,
            }
        } else {
            *t
        }
    };
    match p {
        ParamRef::Data { data, index } => ParamRef::Data {
            data: *data,
            index: index.iter().map(sub).collect(),
        },
        ParamRef::DataWrapped {
            data,
            index,
            wrap_dim,
        } => ParamRef::DataWrapped {
            data: *data,
            index: index.iter().map(sub).collect(),
            wrap_dim: *wrap_dim,
        },
        ParamRef::LoopValue(x) if *x == l => match member {
            ir::IndexTerm {
                var: Some(v),
                size: None,
                offset: 0,
            } => ParamRef::LoopValue(v),
            // A loop value shifted by a constant: not representable as a
            // ParamRef; the front end does not produce it for members.
            _ => p.clone(),
        },
        _ => p.clone(),
    }
}

const SUM_BASE: u32 = 1 << 30;

impl Builder<'_, '_> {
    fn layout(&self) -> ir::Layout {
        self.m.layout
    }

    /// Runtime phase-point length.
    fn nv(&self) -> usize {
        self.layout().nv() + if self.algebraic { self.layout().nl } else { 0 }
    }

    fn unique_name(&mut self, base: &str) -> String {
        let n = self.names.entry(base.to_string()).or_insert(0);
        *n += 1;
        if *n == 1 {
            base.to_string()
        } else {
            format!("{base}_{}", *n - 1)
        }
    }

    /// Makes a kernel and its runtime stand-in.
    fn kernel(
        &mut self,
        base: &str,
        outputs: Vec<ExprId>,
        nin: usize,
        params: &[ParamRef],
    ) -> Result<KRef, Error> {
        let name = self.unique_name(base);
        let nparam = params.len();
        // Params past `nparam` would be read out of bounds: every output must
        // only use the params it was given.
        let wrt: Vec<u32> = (0..nin as u32).collect();
        let (jac_pattern, jac) = self.g.jacobian(&outputs, &wrt);
        let mult: Vec<ExprId> = (0..outputs.len())
            .map(|k| self.g.param((nparam + k) as u32))
            .collect();
        let (hess_pattern, hess) = self
            .g
            .hessian_lagrangian(&outputs, &mult, &wrt)
            .map_err(|e| Error::Internal(e.to_string()))?;
        let def = KDef {
            name,
            outputs,
            nin,
            nparam,
            jac_pattern,
            jac,
            hess_pattern,
            hess,
        };
        let kernel = (self.factory)(&self.g, &def)?;
        self.kernels.push(def);
        Ok(KRef {
            kernel,
            params: params.iter().map(src).collect(),
        })
    }

    /// A pointwise expression over IR slots → over the runtime phase point
    /// (labels substituted or remapped); its params are extended in place.
    fn point(&mut self, e: ExprId, params: &mut Vec<ParamRef>) -> Result<ExprId, Error> {
        let lay = self.layout();
        let m = self.m;
        if self.algebraic {
            let (nx, nu, np, nl) = (lay.nx as u32, lay.nu as u32, lay.np as u32, lay.nl as u32);
            let out = substitute(&mut self.g, &[e], |g, n| {
                Ok(match n {
                    Node::Var(s) if s >= nx + nu && s < nx + nu + np + 1 => Some(g.var(s + nl)),
                    Node::Var(s) if s > nx + nu + np => Some(g.var(nx + nu + (s - lay.time() - 1))),
                    _ => None,
                })
            })?;
            return Ok(out[0]);
        }
        let ir::Connexion::Explicit(h) = &m.label.connexion else {
            return Ok(e);
        };
        // Which label slots does `e` use?
        let deps = self.g.var_deps(e);
        if !deps.iter().any(|&s| s >= lay.label(0)) {
            return Ok(e);
        }
        // Substituted label components, with their params renumbered.
        let mut hs: Vec<Option<ExprId>> = vec![None; lay.nl];
        for &s in &deps {
            if s < lay.label(0) {
                continue;
            }
            let k = (s - lay.label(0)) as usize;
            let Some(hk) = h.get(k) else {
                return Err(Error::Internal(format!("label slot {s} without h")));
            };
            let map: Vec<u32> = hk.params.iter().map(|p| intern_param(params, p)).collect();
            let r = substitute(&mut self.g, &[hk.expr], |g, n| {
                Ok(match n {
                    Node::Param(j) => map.get(j as usize).map(|&q| g.param(q)),
                    _ => None,
                })
            })?;
            hs[k] = Some(r[0]);
        }
        let l0 = lay.label(0);
        let out = substitute(&mut self.g, &[e], |_, n| {
            Ok(match n {
                Node::Var(s) if s >= l0 => hs.get((s - l0) as usize).copied().flatten(),
                _ => None,
            })
        })?;
        Ok(out[0])
    }

    /// A pointwise IR kernel as a runtime kernel over the phase point.
    fn point_kernel(&mut self, base: &str, ks: &[&ir::Kernel]) -> Result<KRef, Error> {
        let mut params = Vec::new();
        let mut outs = Vec::new();
        for k in ks {
            // Renumber this kernel's params into the shared list.
            let map: Vec<u32> = k
                .params
                .iter()
                .map(|p| intern_param(&mut params, p))
                .collect();
            let e = substitute(&mut self.g, &[k.expr], |g, n| {
                Ok(match n {
                    Node::Param(j) => map.get(j as usize).map(|&q| g.param(q)),
                    _ => None,
                })
            })?[0];
            outs.push(self.point(e, &mut params)?);
        }
        let nv = self.nv();
        self.kernel(base, outs, nv, &params)
    }

    /// A param-only scalar (`nin = 0`).
    fn const_kernel(&mut self, base: &str, k: &ir::Kernel) -> Result<KRef, Error> {
        self.kernel(base, vec![k.expr], 0, &k.params)
    }

    fn opt_const(&mut self, base: &str, k: &Option<ir::Kernel>) -> Result<Option<KRef>, Error> {
        k.as_ref().map(|k| self.const_kernel(base, k)).transpose()
    }

    fn vars(&mut self, kind: &str, vs: &[ir::Variable]) -> Result<Vec<spec::VarSpec>, Error> {
        vs.iter()
            .map(|v| {
                Ok(spec::VarSpec {
                    name: v.name.clone(),
                    lo: self.opt_const(&format!("{kind}_lo"), &v.lo)?,
                    hi: self.opt_const(&format!("{kind}_hi"), &v.hi)?,
                })
            })
            .collect()
    }

    fn time(&mut self, base: &str, t: &ir::TimeEnd) -> Result<spec::TimeSpec, Error> {
        Ok(match t {
            ir::TimeEnd::Fixed(k) => spec::TimeSpec::Fixed(self.const_kernel(base, k)?),
            ir::TimeEnd::Free { lo, hi } => spec::TimeSpec::Free {
                lo: self.opt_const(&format!("{base}_lo"), lo)?,
                hi: self.opt_const(&format!("{base}_hi"), hi)?,
            },
        })
    }

    fn run(&mut self) -> Result<spec::Spec, Error> {
        let m = self.m;
        let lay = m.layout;
        let states = self.vars("state", &m.states)?;
        let mut controls = self.vars("control", &m.controls)?;
        let statics = self.vars("static", &m.statics)?;
        let t0 = self.time("t0", &m.time.t0)?;
        let tf = self.time("tf", &m.time.tf)?;
        let dyn_refs: Vec<&ir::Kernel> = m.dynamics.iter().collect();
        let dynamics = self.point_kernel("dynamics", &dyn_refs)?;

        // Labels.
        let label_names: Vec<String> = (0..lay.nl)
            .map(|k| format!("{}[{}]", m.label.name, k + 1))
            .collect();
        let mut extra_eq: Vec<&ir::Kernel> = Vec::new();
        let label = match &m.label.connexion {
            ir::Connexion::Explicit(h) => {
                let refs: Vec<&ir::Kernel> = h.iter().collect();
                spec::LabelSpec::Explicit(self.point_kernel("label", &refs)?)
            }
            ir::Connexion::Implicit(gs) => {
                for name in &label_names {
                    controls.push(spec::VarSpec {
                        name: name.clone(),
                        lo: None,
                        hi: None,
                    });
                }
                extra_eq.extend(gs.iter());
                spec::LabelSpec::Algebraic { first: lay.nu }
            }
            ir::Connexion::None => {
                // No label: an explicit map with no outputs.
                let nv = self.nv();
                spec::LabelSpec::Explicit(self.kernel("label", Vec::new(), nv, &[])?)
            }
        };

        // Path constraints: loop-free ones (and connexion residuals) in one
        // kernel, looped ones one kernel each.
        let mut path = Vec::new();
        // `sqrt(A) - c <= 0` becomes `A - c·|c| <= 0`: the same set (for
        // `c < 0` both are empty), but smooth where `A = 0`, e.g. a speed
        // bound at rest (docs/SOLVING.md §5: the norm's square root at zero
        // velocity has no derivative).
        let squared: Vec<ir::PathConstraint> = m
            .path
            .iter()
            .map(|p| {
                let mut p = p.clone();
                if p.lo == f64::NEG_INFINITY && p.hi == 0.0 {
                    p.g.expr = square_root_bound(&mut self.g, p.g.expr);
                }
                p
            })
            .collect();
        let m_path = &squared;
        let free: Vec<&ir::PathConstraint> = m_path.iter().filter(|p| p.loops.is_empty()).collect();
        if !free.is_empty() || !extra_eq.is_empty() {
            let mut ks: Vec<&ir::Kernel> = free.iter().map(|p| &p.g).collect();
            ks.extend(extra_eq.iter().copied());
            let mut lo: Vec<f64> = free.iter().map(|p| p.lo).collect();
            let mut hi: Vec<f64> = free.iter().map(|p| p.hi).collect();
            // Names from the model as written (before the squaring rewrite).
            let mut names: Vec<String> = m
                .path
                .iter()
                .filter(|p| p.loops.is_empty())
                .map(|p| m.show(&p.g))
                .collect();
            for k in &extra_eq {
                lo.push(0.0);
                hi.push(0.0);
                names.push(format!("connexion: {} = 0", m.show(k)));
            }
            path.push(spec::PathSpec {
                g: self.point_kernel("path", &ks)?,
                loops: Vec::new(),
                lo,
                hi,
                names,
            });
        }
        for (p, orig) in m_path
            .iter()
            .zip(&m.path)
            .filter(|(p, _)| !p.loops.is_empty())
        {
            path.push(spec::PathSpec {
                g: self.point_kernel("path", &[&p.g])?,
                loops: p.loops.clone(),
                lo: vec![p.lo],
                hi: vec![p.hi],
                names: vec![m.show(&orig.g)],
            });
        }

        // Sets (anonymous regions appear only through `SetPhi`).
        let mut set_map: Vec<Option<usize>> = vec![None; m.sets.len()];
        let mut sets = Vec::new();
        for (sid, s) in m.sets.iter().enumerate() {
            let role = match s.role {
                ir::Role::City => SetRole::City,
                ir::Role::Forbid => SetRole::Forbidden,
                ir::Role::Region => continue,
            };
            let base = format!("phi_{}", crate::names::ident_fragment(&s.name));
            let mut phi = self.point_kernel(
                &base,
                &[&ir::Kernel {
                    expr: s.phi,
                    params: s.params.clone(),
                }],
            )?;
            if let Some(over) = s.phi_max_over {
                // `phi` is one edge's signed distance; the set function is
                // the max over the vertex loop, completed after
                // instantiation (see `crate::support`).
                let vertex = match &s.shape {
                    ir::SetShape::PolygonTable {
                        data,
                        prefix,
                        vertex,
                    } => {
                        let at = |c: i64| {
                            let mut index: Vec<spec::Index> =
                                prefix.iter().map(index_term).collect();
                            index.push(spec::Index {
                                var: Some(*vertex),
                                size: None,
                                offset: -1,
                            });
                            index.push(spec::Index {
                                var: None,
                                size: None,
                                offset: c,
                            });
                            let want = Src::Data { data: *data, index };
                            phi.params.iter().position(|p| *p == want)
                        };
                        // The edge's other end: the next vertex (wrapped).
                        let next = |c: i64| {
                            let mut index: Vec<spec::Index> =
                                prefix.iter().map(index_term).collect();
                            index.push(spec::Index {
                                var: Some(*vertex),
                                size: None,
                                offset: 0,
                            });
                            index.push(spec::Index {
                                var: None,
                                size: None,
                                offset: c,
                            });
                            let want = Src::DataWrapped {
                                data: *data,
                                index,
                                wrap_dim: prefix.len(),
                            };
                            phi.params.iter().position(|p| *p == want)
                        };
                        (
                            at(0).zip(at(1)).map(|(x, y)| [x, y]),
                            next(0).zip(next(1)).map(|(x, y)| [x, y]),
                        )
                    }
                    _ => (None, None),
                };
                let (vertex, next) = vertex;
                self.max_over.push(crate::support::MaxOverSet {
                    set: sets.len(),
                    over,
                    edge: phi.clone(),
                    vertex,
                    next,
                });
                phi.params = Vec::new();
            }
            let window = match s.window {
                Some((a, b)) => Some((
                    self.kernel("window_lo", vec![a], 0, &s.params)?,
                    self.kernel("window_hi", vec![b], 0, &s.params)?,
                )),
                None => None,
            };
            let geometry = if s.phi_max_over.is_some() {
                None
            } else {
                self.geometry(&s.shape, &s.params)?
            };
            let coords = self.coords(&s.coords);
            set_map[sid] = Some(sets.len());
            sets.push(spec::SetSpec {
                name: s.name.clone(),
                role,
                phi,
                index: s.index,
                window,
                geometry,
                coords,
            });
        }

        // Functionals (1:1 with the IR).
        let mut functionals = Vec::new();
        for f in &m.functionals {
            let Some(set) = set_map[f.set] else {
                return Err(Error::Unsupported(format!(
                    "a vertex functional of the anonymous region `{}`",
                    m.sets[f.set].name
                )));
            };
            let (letter, kind) = match &f.kind {
                ir::FunctionalKind::TimeOnTask => ("T", spec::FunKind::TimeOnTask),
                ir::FunctionalKind::Degree => ("D", spec::FunKind::Degree),
                ir::FunctionalKind::Walk => ("W", spec::FunKind::Walk),
                ir::FunctionalKind::Return { rate } => (
                    "R",
                    spec::FunKind::Return(self.point_kernel("rate", &[rate])?),
                ),
                ir::FunctionalKind::Score {
                    rate: None,
                    threshold: None,
                    ..
                } => ("W", spec::FunKind::Walk),
                // `S(score, R(rate), threshold)`: the functional is the
                // return `R`; the endpoint reads `score · [R >= threshold]`.
                ir::FunctionalKind::Score {
                    rate: Some(rate),
                    threshold: Some(_),
                    ..
                } => (
                    "R",
                    spec::FunKind::Return(self.point_kernel("rate", &[rate])?),
                ),
                ir::FunctionalKind::Score { .. } => {
                    return Err(Error::Unsupported(
                        "a neighborhood score `S` with a rate but no threshold".into(),
                    ))
                }
            };
            functionals.push(spec::FunSpec {
                letter: letter.into(),
                kind,
                set,
                member: index_term(&f.member),
                loops: f.loops.clone(),
            });
        }

        // Integrals.
        let mut integrals = Vec::new();
        for (k, q) in m.integrals.iter().enumerate() {
            let mut kern = q.integrand.clone();
            let name = match q.kind {
                ir::IntegralKind::Plain => format!("integral#{k}"),
                ir::IntegralKind::Distance { norm } => {
                    kern.expr = self.smooth(kern.expr, norm)?;
                    format!("dist#{k}")
                }
            };
            integrals.push(spec::IntSpec {
                name,
                q: self.point_kernel("integrand", &[&kern])?,
                loops: q.loops.clone(),
            });
        }

        // Endpoint rows and pieces.
        let mut groups = vec![spec::RowGroup {
            name: "objective".into(),
            loops: Vec::new(),
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        }];
        let mut pieces = Vec::new();
        let mut obj = m.objective.expr.clone();
        if m.objective.sense == ir::Sense::Maximize {
            obj.expr = self.g.neg(obj.expr);
        }
        self.end_piece(&obj, &[], 0, &set_map, &mut pieces)?;
        for c in &m.constraints {
            let g = groups.len();
            groups.push(spec::RowGroup {
                name: format!(
                    "{} <= {} <= {}",
                    ir::fmt_num(c.lo),
                    m.show_end(&c.g),
                    ir::fmt_num(c.hi)
                ),
                loops: c.loops.clone(),
                lo: c.lo,
                hi: c.hi,
            });
            self.end_piece(&c.g, &c.loops, g, &set_map, &mut pieces)?;
        }

        Ok(spec::Spec {
            name: m.name.clone(),
            sizes: m.sizes.iter().map(|s| s.name.clone()).collect(),
            data: m
                .data
                .iter()
                .map(|d| spec::DataDecl {
                    name: d.name.clone(),
                    shape: d
                        .shape
                        .iter()
                        .map(|e| match e {
                            ir::Extent::Fixed(n) => spec::Extent::Fixed(*n),
                            ir::Extent::Size(s) => spec::Extent::Size(*s),
                        })
                        .collect(),
                    default: d
                        .default
                        .as_ref()
                        .map(|v| (v.shape.clone(), v.values.clone())),
                })
                .collect(),
            loops: m
                .loops
                .iter()
                .map(|l| spec::LoopSpec {
                    name: l.name.clone(),
                    lo: size_expr(&l.lo),
                    hi: size_expr(&l.hi),
                })
                .collect(),
            states,
            controls,
            statics,
            t0,
            tf,
            dynamics,
            path,
            label,
            label_names,
            sets,
            functionals,
            integrals,
            groups,
            pieces,
        })
    }

    /// Smooth version of a distance integrand.
    fn smooth(&mut self, e: ExprId, norm: f64) -> Result<ExprId, Error> {
        let eps = self.opts.dist_eps;
        let g = &mut self.g;
        if norm == 2.0 {
            if let Node::Unary(Op::Sqrt, s) = *g.node(e) {
                let c = g.constant(eps * eps);
                let t = g.add(s, c);
                return Ok(g.sqrt(t));
            }
            return Ok(e);
        }
        // Norms 1 and inf: rebuild abs and max smoothly.
        let order = g.reachable(&[e]);
        let mut map: HashMap<ExprId, ExprId> = HashMap::new();
        for id in order {
            let get = |a: ExprId| map.get(&a).copied().unwrap_or(a);
            let new = match *g.node(id) {
                Node::Unary(Op::Abs, a) => {
                    let a = get(a);
                    g.smooth_abs(a, eps)
                }
                Node::Binary(Op::Max, a, b) => {
                    let (a, b) = (get(a), get(b));
                    g.smooth_max(a, b, eps)
                }
                Node::Unary(op, a) => {
                    let a = get(a);
                    g.apply(op, &[a])
                        .map_err(|e| Error::Internal(e.to_string()))?
                }
                Node::Binary(op, a, b) => {
                    let (a, b) = (get(a), get(b));
                    g.apply(op, &[a, b])
                        .map_err(|e| Error::Internal(e.to_string()))?
                }
                _ => id,
            };
            map.insert(id, new);
        }
        Ok(map.get(&e).copied().unwrap_or(e))
    }

    fn geometry(
        &mut self,
        s: &ir::SetShape,
        params: &[ParamRef],
    ) -> Result<Option<spec::GeomSpec>, Error> {
        let one = |b: &mut Self, name: &str, e: ExprId| -> Result<KRef, Error> {
            b.point_kernel(
                name,
                &[&ir::Kernel {
                    expr: e,
                    params: params.to_vec(),
                }],
            )
        };
        let many = |b: &mut Self, es: &[ExprId]| -> Result<Vec<KRef>, Error> {
            es.iter().map(|&e| one(b, "geom", e)).collect()
        };
        let pair = |b: &mut Self, x: &ir::SetShape, y: &ir::SetShape| -> Result<_, Error> {
            match (b.geometry(x, params)?, b.geometry(y, params)?) {
                (Some(x), Some(y)) => Ok(Some((Box::new(x), Box::new(y)))),
                _ => Ok(None),
            }
        };
        Ok(match s {
            ir::SetShape::Ball { center, radius } => {
                let center = many(self, center)?;
                let r = one(self, "geom", *radius)?;
                Some(spec::GeomSpec::Ellipse {
                    axes: vec![r; center.len()],
                    center,
                    angle: None,
                })
            }
            ir::SetShape::Ellipse {
                center,
                axes,
                angle,
            } if center.len() == axes.len() => Some(spec::GeomSpec::Ellipse {
                center: many(self, center)?,
                axes: many(self, axes)?,
                angle: match angle {
                    Some(a) if center.len() == 2 => Some(one(self, "geom", *a)?),
                    _ => None,
                },
            }),
            ir::SetShape::Box { lo, hi } if lo.len() == hi.len() => Some(spec::GeomSpec::Box {
                lo: many(self, lo)?,
                hi: many(self, hi)?,
            }),
            ir::SetShape::Polygon { vertices } => Some(spec::GeomSpec::Polygon {
                vertices: vertices
                    .iter()
                    .map(|[x, y]| Ok([one(self, "geom", *x)?, one(self, "geom", *y)?]))
                    .collect::<Result<_, Error>>()?,
            }),
            ir::SetShape::HalfSpace { normal, offset } => Some(spec::GeomSpec::HalfSpace {
                normal: many(self, normal)?,
                offset: one(self, "geom", *offset)?,
            }),
            ir::SetShape::Union(x, y) => {
                pair(self, x, y)?.map(|(x, y)| spec::GeomSpec::Union(x, y))
            }
            ir::SetShape::Intersect(x, y) => {
                pair(self, x, y)?.map(|(x, y)| spec::GeomSpec::Intersect(x, y))
            }
            ir::SetShape::Minus(x, y) => {
                pair(self, x, y)?.map(|(x, y)| spec::GeomSpec::Minus(x, y))
            }
            _ => None,
        })
    }

    /// Label coordinates a set lives on, where they can be named.
    fn coords(&self, cs: &[ExprId]) -> Vec<usize> {
        let lay = self.layout();
        let h = match &self.m.label.connexion {
            ir::Connexion::Explicit(h) => Some(h),
            _ => None,
        };
        let mut out = Vec::new();
        for &c in cs {
            let k = match *self.g.node(c) {
                Node::Var(s) if s >= lay.label(0) => Some((s - lay.label(0)) as usize),
                _ => h.and_then(|h| h.iter().position(|hk| hk.expr == c)),
            };
            match k {
                Some(k) => out.push(k),
                None => return Vec::new(),
            }
        }
        out
    }

    /// An IR expression at one end of the time interval: pointwise slots →
    /// piece inputs.
    fn at_end(
        &mut self,
        e: ExprId,
        params: &mut Vec<ParamRef>,
        at: ir::End,
        inputs: &mut Vec<EndIn>,
    ) -> Result<ExprId, Error> {
        if self.algebraic {
            return Err(Error::Unsupported(
                "label values at an end with an implicit connexion".into(),
            ));
        }
        let e = self.point(e, params)?;
        let lay = self.layout();
        let final_ = at == ir::End::Final;
        let mut err = None;
        let out = substitute(&mut self.g, &[e], |g, n| {
            Ok(match n {
                Node::Var(s) => {
                    let s = s as usize;
                    let input = if s < lay.nx {
                        EndIn::State { final_, index: s }
                    } else if s < lay.nx + lay.nu {
                        err = Some(s);
                        return Ok(None);
                    } else if s < lay.nx + lay.nu + lay.np {
                        EndIn::Static(s - lay.nx - lay.nu)
                    } else if final_ {
                        EndIn::Tf
                    } else {
                        EndIn::T0
                    };
                    Some(g.var(SUM_BASE * 2 + input_slot(inputs, input)))
                }
                _ => None,
            })
        })?;
        if let Some(s) = err {
            return Err(Error::Unsupported(format!(
                "the control `{}` at an end of the interval (through the label or a set)",
                self.m.controls[s - lay.nx].name
            )));
        }
        Ok(out[0])
    }

    /// Adds the pieces of one endpoint row group.
    fn end_piece(
        &mut self,
        k: &ir::EndKernel,
        loops: &[ir::LoopId],
        group: usize,
        set_map: &[Option<usize>],
        pieces: &mut Vec<spec::PieceSpec>,
    ) -> Result<(), Error> {
        let m = self.m;
        let mut params = k.params.clone();
        let mut inputs: Vec<EndIn> = Vec::new();
        // Pass 1: replace every EndVar by a piece input (slots offset by
        // 2·SUM_BASE while building), sums by markers SUM_BASE + r.
        let mut repl: Vec<ExprId> = Vec::with_capacity(k.vars.len());
        for v in &k.vars {
            let e = match v {
                EndVar::T0 => self.input(&mut inputs, EndIn::T0),
                EndVar::Tf => self.input(&mut inputs, EndIn::Tf),
                EndVar::Static(s) => self.input(&mut inputs, EndIn::Static(*s)),
                EndVar::State { at, index } => self.input(
                    &mut inputs,
                    EndIn::State {
                        final_: *at == ir::End::Final,
                        index: *index,
                    },
                ),
                EndVar::Integral(i) => self.input(&mut inputs, EndIn::Integral(*i)),
                EndVar::Functional(f) => {
                    let x = self.input(&mut inputs, EndIn::Functional(*f));
                    match &m.functionals[*f].kind {
                        ir::FunctionalKind::Score {
                            score, threshold, ..
                        } => {
                            let s = self.param_only(score, &mut params)?;
                            match threshold {
                                // `score · [R >= threshold]`, exactly (the
                                // step's derivative is zero; the runtime
                                // reads the threshold and the reward off
                                // the endpoint, `Hints::thresholds`).
                                Some(th) => {
                                    let th = self.param_only(th, &mut params)?;
                                    let d = self.g.sub(x, th);
                                    let h = step(&mut self.g, d)?;
                                    self.g.mul(s, h)
                                }
                                None => self.g.mul(s, x),
                            }
                        }
                        _ => x,
                    }
                }
                EndVar::Label { at, index } => {
                    let ir::Connexion::Explicit(h) = &m.label.connexion else {
                        return Err(Error::Unsupported(
                            "label values at an end with an implicit connexion".into(),
                        ));
                    };
                    let hk = &h[*index];
                    let map: Vec<u32> = hk
                        .params
                        .iter()
                        .map(|p| intern_param(&mut params, p))
                        .collect();
                    let e = substitute(&mut self.g, &[hk.expr], |g, n| {
                        Ok(match n {
                            Node::Param(j) => map.get(j as usize).map(|&q| g.param(q)),
                            _ => None,
                        })
                    })?[0];
                    self.at_end(e, &mut params, *at, &mut inputs)?
                }
                EndVar::SetPhi { set, member, at } => {
                    let s = &m.sets[*set];
                    let map: Vec<u32> = s
                        .params
                        .iter()
                        .map(|p| intern_param(&mut params, &member_param(p, s.index, *member)))
                        .collect();
                    let e = substitute(&mut self.g, &[s.phi], |g, n| {
                        Ok(match n {
                            Node::Param(j) => map.get(j as usize).map(|&q| g.param(q)),
                            _ => None,
                        })
                    })?[0];
                    self.at_end(e, &mut params, *at, &mut inputs)?
                }
                EndVar::Sum(r) => self.g.var(SUM_BASE + *r as u32),
            };
            repl.push(e);
        }
        let _ = set_map;
        let nvars = k.vars.len() as u32;
        let e = substitute(&mut self.g, &[k.expr], |_, n| {
            Ok(match n {
                Node::Var(s) if s < nvars => Some(repl[s as usize]),
                _ => None,
            })
        })?[0];
        // Pass 2: split off sums.
        let deps = self.g.var_deps(e);
        let sums: Vec<u32> = deps
            .iter()
            .copied()
            .filter(|&s| (SUM_BASE..2 * SUM_BASE).contains(&s))
            .collect();
        let mut rest = e;
        for &s in &sums {
            let r = (s - SUM_BASE) as usize;
            let d = self.g.diff(e, s);
            if !self.g.var_deps(d).is_empty() {
                return Err(Error::Unsupported(format!(
                    "a sum that enters `{}` nonlinearly (sums must appear with a constant coefficient)",
                    m.show_end(k)
                )));
            }
            let zero = self.g.constant(0.0);
            rest = substitute(&mut self.g, &[rest], |_, n| {
                Ok(match n {
                    Node::Var(x) if x == s => Some(zero),
                    _ => None,
                })
            })?[0];
            // The body, its vars after ours, its params after ours, times d.
            let body = &m.reductions[r].body;
            let off_v = k.vars.len() as u32;
            let off_p = params.len() as u32;
            let shifted = substitute(&mut self.g, &[body.expr], |g, n| {
                Ok(match n {
                    Node::Var(x) => Some(g.var(x + off_v)),
                    Node::Param(j) => Some(g.param(j + off_p)),
                    _ => None,
                })
            })?[0];
            // `d` uses our params and no vars; re-express it over the
            // original slots: rebuild our var references are absent in d.
            let d_orig = d;
            let prod = self.g.mul(d_orig, shifted);
            let mut vars = k.vars.clone();
            vars.extend(body.vars.iter().cloned());
            let mut ps = params.clone();
            ps.extend(body.params.iter().cloned());
            // The coefficient `d` may still reference piece inputs only via
            // params (checked above), so `prod` is a valid kernel over `vars`.
            let sub = ir::EndKernel {
                expr: prod,
                vars,
                params: ps,
            };
            let mut l2 = loops.to_vec();
            l2.push(m.reductions[r].over);
            self.end_piece(&sub, &l2, group, set_map, pieces)?;
        }
        // Pass 3: the rest as one piece over its inputs.
        let used = self.g.var_deps(rest);
        let mut local: Vec<EndIn> = Vec::new();
        let mut slot_map: HashMap<u32, u32> = HashMap::new();
        for s in used {
            if s >= 2 * SUM_BASE {
                let i = inputs[(s - 2 * SUM_BASE) as usize];
                slot_map.insert(s, local.len() as u32);
                local.push(i);
            }
        }
        let f = substitute(&mut self.g, &[rest], |g, n| {
            Ok(match n {
                Node::Var(s) => slot_map.get(&s).map(|&q| g.var(q)),
                _ => None,
            })
        })?[0];
        if self
            .g
            .var_deps(f)
            .iter()
            .any(|&s| s as usize >= local.len())
        {
            return Err(Error::Internal(
                "endpoint piece with an unmapped variable".into(),
            ));
        }
        // A piece that is identically zero (e.g. all sums split off) adds nothing.
        if self.g.as_const(f) == Some(0.0) && !sums.is_empty() {
            return Ok(());
        }
        let kref = self.kernel(
            if group == 0 { "objective" } else { "endpoint" },
            vec![f],
            local.len(),
            &params,
        )?;
        pieces.push(spec::PieceSpec {
            f: kref,
            inputs: local,
            group,
            loops: loops.to_vec(),
        });
        Ok(())
    }

    /// A param-only IR kernel with its params renumbered into `params`.
    fn param_only(&mut self, k: &ir::Kernel, params: &mut Vec<ParamRef>) -> Result<ExprId, Error> {
        let map: Vec<u32> = k.params.iter().map(|p| intern_param(params, p)).collect();
        Ok(substitute(&mut self.g, &[k.expr], |g, n| {
            Ok(match n {
                Node::Param(j) => map.get(j as usize).map(|&q| g.param(q)),
                _ => None,
            })
        })?[0])
    }

    fn input(&mut self, inputs: &mut Vec<EndIn>, i: EndIn) -> ExprId {
        let s = input_slot(inputs, i);
        self.g.var(SUM_BASE * 2 + s)
    }
}

/// `[d >= 0]` ∈ {0, 1} from `sign` (whose derivative is zero):
/// `(sign(sign(d) + 1/2) + 1) / 2`.
///
/// The threshold of `S(score, R, threshold)` is this exact step in the
/// endpoint: right for evaluation and exact verification; a local solver
/// sees no gradient through it, so the runtime's strategies find the step
/// by probing the endpoint (`Hints::thresholds`), choose the members worth
/// their threshold and hold `R >= threshold` for them as a row.
fn step(g: &mut Graph, d: ExprId) -> Result<ExprId, Error> {
    let s = g
        .apply(Op::Sign, &[d])
        .map_err(|e| Error::Internal(e.to_string()))?;
    let half = g.constant(0.5);
    let t = g.add(s, half);
    let s2 = g
        .apply(Op::Sign, &[t])
        .map_err(|e| Error::Internal(e.to_string()))?;
    let one = g.constant(1.0);
    let u = g.add(s2, one);
    Ok(g.mul(u, half))
}

fn input_slot(inputs: &mut Vec<EndIn>, i: EndIn) -> u32 {
    match inputs.iter().position(|&x| x == i) {
        Some(k) => k as u32,
        None => {
            inputs.push(i);
            (inputs.len() - 1) as u32
        }
    }
}

/// `sqrt(A) - c` with `c` free of variables → `A - c·|c|`, and `sqrt(A)`
/// (a bound of 0, folded away) → `A`; anything else unchanged.
fn square_root_bound(g: &mut Graph, e: ExprId) -> ExprId {
    if let Node::Unary(Op::Sqrt, inner) = *g.node(e) {
        return inner;
    }
    if let Node::Binary(Op::Sub, a, c) = *g.node(e) {
        if let Node::Unary(Op::Sqrt, inner) = *g.node(a) {
            if g.var_deps(c).is_empty() {
                let ac = g.abs(c);
                let cc = g.mul(c, ac);
                return g.sub(inner, cc);
            }
        }
    }
    e
}
