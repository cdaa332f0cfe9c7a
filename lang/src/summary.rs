//! The summary `tgxc check` prints for a good model, with the derivative
//! sparsity computed by `tgx-sym`.

use crate::ir::*;
use std::fmt::Write as _;
use tgx_sym::Node;

/// Counts and sparsity of a model (per phase point; families count once per
/// kernel, and as instances when the data is known).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub name: String,
    pub nx: usize,
    pub nu: usize,
    pub np: usize,
    pub nl: usize,
    /// City declarations and, with data, members.
    pub city_sets: usize,
    pub cities: Option<usize>,
    pub forbid_sets: usize,
    pub forbids: Option<usize>,
    pub functionals: usize,
    pub integrals: usize,
    /// Path-constraint kernels (and instances with data).
    pub path: usize,
    pub path_instances: Option<usize>,
    /// Endpoint constraint kernels (and instances with data).
    pub constraints: usize,
    pub constraint_instances: Option<usize>,
    pub objective: String,
    /// Nonzeros of `∂f/∂[x, u, p, t]`.
    pub dyn_jac_nnz: usize,
    /// Nonzeros of `∂[f; g; q]/∂[x, u, p, t]` (one instance of each family kernel).
    pub cont_jac_nnz: usize,
    /// Nonzeros of the lower triangle of `∇² Σ λ_i c_i` over `[x, u, p, t]`.
    pub hess_nnz: usize,
}

fn instances(m: &Model, loops: &[LoopId], inst: &Instance) -> usize {
    loops
        .iter()
        .map(|&l| {
            let lp = &m.loops[l];
            (inst.size_expr(lp.hi) - inst.size_expr(lp.lo) + 1).max(0) as usize
        })
        .product()
}

/// Nonzeros of the gradient of each row of `c` over the slots `0..nv`
/// and of the lower triangle of `∇² Σ λ_i c_i`: the Hessian is the union
/// of each row's pattern (the multipliers are independent symbols, so rows
/// cannot cancel). Each row is differentiated on a copy of itself alone, so
/// a model with 200 000 kernels costs the sum of their sizes (`tgx-sym`'s
/// whole-graph `jacobian` sweeps every node below each row).
fn sparsity(g: &Graph, c: &[ExprId], nv: u32) -> (Vec<usize>, usize) {
    let mut rows = Vec::with_capacity(c.len());
    let mut entries: std::collections::HashSet<(u32, u32), crate::sub::FxBuild> =
        Default::default();
    for &e in c {
        let x = crate::sub::extract(g, &[e]);
        let deps: Vec<u32> = crate::sub::var_deps(&x.graph, &x.roots)
            .into_iter()
            .filter(|&s| s < nv)
            .collect();
        if deps.is_empty() {
            rows.push(0);
            continue;
        }
        let mut small = x.graph;
        rows.push(small.gradient(x.roots[0], &deps).len());
        let lam = small.param(u32::MAX);
        if let Ok((p, _)) = small.hessian_lagrangian(&x.roots, &[lam], &deps) {
            entries.extend(p.iter().map(|(j, k)| (deps[j], deps[k])));
        }
    }
    (rows, entries.len())
}

/// Computes the summary; `inst` adds member and instance counts.
pub fn summarize(m: &Model, inst: Option<&Instance>) -> Summary {
    let mut g = m.graph.clone();
    let l = m.layout;
    let nv = l.nv() as u32;
    // substitute an explicit connexion so labels become functions of x, t
    let hs: Option<Vec<ExprId>> = match &m.label.connexion {
        Connexion::Explicit(hs) => Some(hs.iter().map(|h| h.expr).collect()),
        _ => None,
    };
    let subst = |g: &mut Graph, e: ExprId| -> ExprId {
        match &hs {
            Some(hs) => g.substitute(&[e], |_, n| match n {
                Node::Var(s) if *s >= nv => hs.get((*s - nv) as usize).copied(),
                _ => None,
            })[0],
            None => e,
        }
    };
    let f: Vec<ExprId> = m.dynamics.iter().map(|k| subst(&mut g, k.expr)).collect();
    let mut c = f.clone();
    for p in &m.path {
        let e = subst(&mut g, p.g.expr);
        c.push(e);
    }
    for i in &m.integrals {
        let e = subst(&mut g, i.integrand.expr);
        c.push(e);
    }
    let (rows, hess) = sparsity(&g, &c, nv);
    let dyn_jac_nnz: usize = rows[..f.len()].iter().sum();
    let cont_jac_nnz: usize = rows.iter().sum();
    let count = |role: Role| m.sets.iter().filter(|s| s.role == role).count();
    let members = |role: Role| {
        inst.map(|i| {
            m.sets
                .iter()
                .filter(|s| s.role == role)
                .map(|s| match s.index {
                    Some(li) => instances(m, &[li], i),
                    None => 1,
                })
                .sum()
        })
    };
    let sense = match m.objective.sense {
        Sense::Minimize => "minimize",
        Sense::Maximize => "maximize",
    };
    Summary {
        name: m.name.clone(),
        nx: l.nx,
        nu: l.nu,
        np: l.np,
        nl: l.nl,
        city_sets: count(Role::City),
        cities: members(Role::City),
        forbid_sets: count(Role::Forbid),
        forbids: members(Role::Forbid),
        functionals: m.functionals.len(),
        integrals: m.integrals.len(),
        path: m.path.len(),
        path_instances: inst.map(|i| m.path.iter().map(|p| instances(m, &p.loops, i)).sum()),
        constraints: m.constraints.len(),
        constraint_instances: inst.map(|i| {
            m.constraints
                .iter()
                .map(|c| instances(m, &c.loops, i))
                .sum()
        }),
        objective: format!("{sense} {}", m.show_end(&m.objective.expr)),
        dyn_jac_nnz,
        cont_jac_nnz,
        hess_nnz: hess,
    }
}

impl Summary {
    /// The summary as a JSON object (the counts [`Summary::render`] prints).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "name": self.name, "nx": self.nx, "nu": self.nu, "np": self.np,
            "label_dim": self.nl,
            "city_sets": self.city_sets, "cities": self.cities,
            "forbid_sets": self.forbid_sets, "forbids": self.forbids,
            "functionals": self.functionals, "integrals": self.integrals,
            "path_constraints": self.path, "path_instances": self.path_instances,
            "endpoint_constraints": self.constraints,
            "endpoint_instances": self.constraint_instances,
            "objective": self.objective,
            "dynamics_jacobian_nnz": self.dyn_jac_nnz,
            "continuous_jacobian_nnz": self.cont_jac_nnz,
            "lagrangian_hessian_nnz": self.hess_nnz,
        })
    }

    /// The text `tgxc check` prints.
    pub fn render(&self) -> String {
        let mut o = String::new();
        let with = |n: usize, inst: Option<usize>, what: &str| match inst {
            Some(k) => format!("{what} {n} ({k} with this data)"),
            None => format!("{what} {n}"),
        };
        let _ = writeln!(o, "model {}: ok", self.name);
        let _ = writeln!(
            o,
            "  variables:   nx = {}, nu = {}, np = {}, label dimension = {}",
            self.nx, self.nu, self.np, self.nl
        );
        let _ = writeln!(
            o,
            "  sets:        {}, {}",
            with(self.city_sets, self.cities, "cities"),
            with(self.forbid_sets, self.forbids, "forbidden")
        );
        let _ = writeln!(
            o,
            "  functionals: {}, integrals: {}",
            self.functionals, self.integrals
        );
        let _ = writeln!(
            o,
            "  constraints: {}, {}",
            with(self.path, self.path_instances, "path"),
            with(
                self.constraints,
                self.constraint_instances,
                "endpoint/functional"
            )
        );
        let _ = writeln!(o, "  objective:   {}", self.objective);
        let _ = writeln!(
            o,
            "  derivatives: dynamics Jacobian {} nonzeros, [f; g; q] Jacobian {} nonzeros, Hessian of the Lagrangian {} nonzeros (lower triangle)",
            self.dyn_jac_nnz, self.cont_jac_nnz, self.hess_nnz
        );
        o
    }
}
