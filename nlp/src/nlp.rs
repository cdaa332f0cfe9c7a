//! The transcribed NLP: values, sparse constraint Jacobian and Lagrangian
//! Hessian in CSC with patterns fixed at construction.
//!
//! Everything is *scaled*: variables `z̃ = z / d`, constraints `r ⊙ c`,
//! objective `σ f`. The Hessian is a sum of small dense *element* blocks (one
//! per evaluated node over `[x, u, p, t0, tf]`, one for the endpoint function),
//! each split into connected components and made positive semidefinite on its
//! own; a sum of PSD blocks is PSD.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;

use crate::model::{endpoint_len, EvalError, Model, Pattern, PhaseNames};
use crate::sparse::assemble;
use crate::transcribe::Layout;
use crate::SolveError;

struct PhaseCache {
    jp: Pattern,
    hp: Pattern,
    /// Jacobian entries by output class.
    dyn_e: Vec<usize>,
    path_e: Vec<usize>,
    quad_e: Vec<usize>,
    /// Per node outputs `c` (`nn × nc`) and Jacobian values (`nn × nnz`).
    c: Vec<f64>,
    jv: Vec<f64>,
    hv: Vec<f64>,
    v: Vec<f64>,
    lam: Vec<f64>,
    names: PhaseNames,
}

struct Element {
    /// Phase and node (`None` for the endpoint element).
    node: Option<(usize, usize)>,
    /// Global variable of each local index.
    gid: Vec<usize>,
    /// Components: local indices.
    comps: Vec<Vec<usize>>,
    /// Per component the slots of its dense lower triangle (`a ≥ b`, row-major).
    slots: Vec<Vec<usize>>,
}

/// How many Hessian blocks were modified in the last [`Nlp::hessian`] call.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct HessStats {
    pub projected: usize,
}

pub(crate) struct Nlp<'m> {
    model: &'m dyn Model,
    pub lay: Layout,
    ph: Vec<PhaseCache>,
    ejp: Pattern,
    ehp: Pattern,
    e: Vec<f64>,
    eout: Vec<f64>,
    ejv: Vec<f64>,
    ehv: Vec<f64>,
    elam: Vec<f64>,
    endpoint_names: Vec<String>,
    /// Constraint row scales.
    pub rcon: Vec<f64>,
    /// Objective scale.
    pub fscale: f64,
    /// Scaled constraint Jacobian `r ⊙ J ⊙ d`.
    pub jac: CscMatrix<f64>,
    jac_slot: Vec<usize>,
    jac_fac: Vec<f64>,
    /// Scaled objective gradient.
    pub grad: Vec<f64>,
    /// Scaled objective and constraints at the last evaluated point.
    pub f: f64,
    pub c: Vec<f64>,
    /// Unscaled objective at the last evaluated point.
    pub f_raw: f64,
    /// Upper triangle of the scaled, convexified Lagrangian Hessian.
    pub hess: CscMatrix<f64>,
    hdiag: Vec<usize>,
    elements: Vec<Element>,
    fixed: Vec<bool>,
    dense: Vec<f64>,
    block: Vec<f64>,
    gl: Vec<f64>,
    chol: Vec<f64>,
    w: Vec<f64>,
    /// Make each Hessian block PSD in [`Nlp::hessian`] (default). The SQP
    /// loop turns this off to try the exact Hessian first.
    pub convexify: bool,
}

fn eval_err(phase: Option<usize>, node: Option<usize>, error: EvalError) -> SolveError {
    SolveError::Eval { phase, node, error }
}

fn output_name(names: &PhaseNames, nx: usize, npath: usize, r: usize) -> (&'static str, String) {
    let nm = |v: &[String], i: usize, p: &str| v.get(i).cloned().unwrap_or(format!("{p}{i}"));
    if r < nx {
        ("dynamics", format!("d{}/dt", nm(&names.states, r, "x")))
    } else if r < nx + npath {
        ("path", nm(&names.path, r - nx, "g"))
    } else {
        ("integrand", nm(&names.integrals, r - nx - npath, "q"))
    }
}

fn input_name(names: &PhaseNames, nx: usize, nu: usize, np: usize, c: usize) -> String {
    let nm = |v: &[String], i: usize, p: &str| v.get(i).cloned().unwrap_or(format!("{p}{i}"));
    if c < nx {
        nm(&names.states, c, "x")
    } else if c < nx + nu {
        nm(&names.controls, c - nx, "u")
    } else if c < nx + nu + np {
        format!("p{}", c - nx - nu)
    } else {
        "t".into()
    }
}

/// Whether the dense symmetric `d × d` block is positive definite up to a
/// tiny shift: a Cholesky attempt into the scratch `l`, `b` untouched.
fn chol_ok(b: &[f64], d: usize, l: &mut [f64]) -> bool {
    let mut maxd: f64 = 0.0;
    for i in 0..d {
        maxd = maxd.max(b[i * d + i].abs());
    }
    let shift = 1e-12 * maxd.max(1e-300);
    let l = &mut l[..d * d];
    for j in 0..d {
        let mut s = b[j * d + j] + shift;
        for k in 0..j {
            s -= l[j * d + k] * l[j * d + k];
        }
        if s <= 0.0 || !s.is_finite() {
            return false;
        }
        let ljj = s.sqrt();
        l[j * d + j] = ljj;
        for i in j + 1..d {
            let mut s = b[i * d + j];
            for k in 0..j {
                s -= l[i * d + k] * l[j * d + k];
            }
            l[i * d + j] = s / ljj;
        }
    }
    true
}

/// Dense symmetric `d × d` block (row-major, full) made PSD in place.
/// Returns whether it was modified.
fn make_psd(b: &mut [f64], d: usize, l: &mut [f64]) -> bool {
    if d == 1 {
        if b[0] < 0.0 {
            b[0] = 0.0;
            return true;
        }
        return false;
    }
    if chol_ok(b, d, l) {
        return false;
    }
    let m = faer::Mat::from_fn(d, d, |i, j| b[i * d + j]);
    let Ok(eig) = m.self_adjoint_eigen(faer::Side::Lower) else {
        // No convergence (not seen on finite blocks): a shift by the
        // Gershgorin bound makes the block positive semidefinite.
        let shift = (0..d)
            .map(|i| (0..d).map(|j| b[i * d + j].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        for i in 0..d {
            b[i * d + i] += shift;
        }
        return true;
    };
    let mut changed = false;
    let mut lam: Vec<f64> = (0..d).map(|k| eig.S().column_vector()[k]).collect();
    for v in lam.iter_mut() {
        if *v < 0.0 {
            *v = 0.0;
            changed = true;
        }
    }
    if !changed {
        return false;
    }
    let q = eig.U();
    for i in 0..d {
        for j in 0..=i {
            let mut s = 0.0;
            for k in 0..d {
                s += q[(i, k)] * lam[k] * q[(j, k)];
            }
            b[i * d + j] = s;
            b[j * d + i] = s;
        }
    }
    true
}

fn components(m: usize, active: &[bool], edge: &[bool]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..m).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for a in 0..m {
        for b in 0..a {
            if edge[a * m + b] && active[a] && active[b] {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra] = rb;
                }
            }
        }
    }
    let mut comps: Vec<Vec<usize>> = Vec::new();
    let mut root_comp = vec![usize::MAX; m];
    for a in 0..m {
        if !active[a] || !(0..m).any(|b| edge[a * m + b] && active[b]) {
            continue;
        }
        let r = find(&mut parent, a);
        if root_comp[r] == usize::MAX {
            root_comp[r] = comps.len();
            comps.push(Vec::new());
        }
        comps[root_comp[r]].push(a);
    }
    comps
}

impl<'m> Nlp<'m> {
    /// Build the NLP: patterns of the Jacobian and Hessian are fixed here from
    /// the model's patterns (values at `z0` are only used for scaling).
    pub fn new(model: &'m dyn Model, lay: Layout, z0: &[f64]) -> Result<Nlp<'m>, SolveError> {
        let np = lay.np;
        let mut ph = Vec::new();
        for (k, pl) in lay.phases.iter().enumerate() {
            let d = pl.dims;
            let nv = d.nv(np);
            let nc = d.nc();
            let jp = model.continuous_jac_pattern(k);
            let hp = model.continuous_hess_pattern(k);
            if jp.nrows != nc || jp.ncols != nv || jp.rows.len() != jp.cols.len() {
                return Err(SolveError::Invalid(format!(
                    "phase {k}: continuous Jacobian pattern is {}x{}, expected {nc}x{nv}",
                    jp.nrows, jp.ncols
                )));
            }
            if hp.nrows != nv || hp.ncols != nv || hp.rows.len() != hp.cols.len() {
                return Err(SolveError::Invalid(format!(
                    "phase {k}: continuous Hessian pattern is {}x{}, expected {nv}x{nv}",
                    hp.nrows, hp.ncols
                )));
            }
            if jp.rows.iter().any(|&r| r >= nc) || jp.cols.iter().any(|&c| c >= nv) {
                return Err(SolveError::Invalid(format!(
                    "phase {k}: continuous Jacobian pattern entry out of range"
                )));
            }
            if hp
                .rows
                .iter()
                .zip(&hp.cols)
                .any(|(&r, &c)| r >= nv || c > r)
            {
                return Err(SolveError::Invalid(format!(
                    "phase {k}: continuous Hessian pattern entry out of range or above the diagonal"
                )));
            }
            let mut dyn_e = Vec::new();
            let mut path_e = Vec::new();
            let mut quad_e = Vec::new();
            for (e, &r) in jp.rows.iter().enumerate() {
                if r < d.nx {
                    dyn_e.push(e);
                } else if r < d.nx + d.npath {
                    path_e.push(e);
                } else {
                    quad_e.push(e);
                }
            }
            let nn = pl.nnodes();
            ph.push(PhaseCache {
                c: vec![0.0; nn * nc],
                jv: vec![0.0; nn * jp.nnz()],
                hv: vec![0.0; hp.nnz()],
                v: vec![0.0; nv],
                lam: vec![0.0; nc],
                names: model.phase_names(k),
                jp,
                hp,
                dyn_e,
                path_e,
                quad_e,
            });
        }
        let ne = endpoint_len(model);
        let nb = lay.nb;
        let ejp = model.endpoint_jac_pattern();
        let ehp = model.endpoint_hess_pattern();
        if ejp.nrows != 1 + nb
            || ejp.ncols != ne
            || ejp.rows.iter().any(|&r| r > nb)
            || ejp.cols.iter().any(|&c| c >= ne)
            || ejp.rows.len() != ejp.cols.len()
        {
            return Err(SolveError::Invalid(format!(
                "endpoint Jacobian pattern is {}x{} (or has entries out of range), expected {}x{ne}",
                ejp.nrows,
                ejp.ncols,
                1 + nb
            )));
        }
        if ehp.nrows != ne
            || ehp.ncols != ne
            || ehp.rows.len() != ehp.cols.len()
            || ehp
                .rows
                .iter()
                .zip(&ehp.cols)
                .any(|(&r, &c)| r >= ne || c > r)
        {
            return Err(SolveError::Invalid(
                "endpoint Hessian pattern has the wrong size or entries above the diagonal".into(),
            ));
        }
        let n = lay.nvar;
        let fixed: Vec<bool> = (0..n).map(|i| lay.var_lo[i] == lay.var_hi[i]).collect();
        let mut nlp = Nlp {
            model,
            rcon: vec![1.0; lay.ncon],
            fscale: 1.0,
            jac: CscMatrix::new(lay.ncon, n, vec![0; n + 1], vec![], vec![]),
            jac_slot: Vec::new(),
            jac_fac: Vec::new(),
            grad: vec![0.0; n],
            f: 0.0,
            c: vec![0.0; lay.ncon],
            f_raw: 0.0,
            hess: CscMatrix::new(n, n, vec![0; n + 1], vec![], vec![]),
            hdiag: Vec::new(),
            elements: Vec::new(),
            fixed,
            dense: Vec::new(),
            block: Vec::new(),
            gl: Vec::new(),
            chol: Vec::new(),
            w: vec![0.0; lay.ncon],
            convexify: true,
            ph,
            e: vec![0.0; ne],
            eout: vec![0.0; 1 + nb],
            ejv: vec![0.0; ejp.nnz()],
            ehv: vec![0.0; ehp.nnz()],
            elam: vec![0.0; 1 + nb],
            endpoint_names: model.endpoint_names(),
            ejp,
            ehp,
            lay,
        };
        let z = z0.to_vec();
        nlp.eval(&z, true)?;
        // Jacobian pattern.
        let mut rows = Vec::new();
        let mut cols = Vec::new();
        let jvals_dummy: &mut Vec<f64> = &mut Vec::new();
        nlp.walk_jac(&z, &mut |r, c, v| {
            rows.push(r);
            cols.push(c);
            jvals_dummy.push(v);
        });
        let a = assemble(nlp.lay.ncon, n, &rows, &cols);
        nlp.jac = a.mat;
        nlp.jac_slot = a.slot;
        // Row scaling: defects like their state, integrals like their value
        // scale, others by gradient (never up).
        let mut rowmax = vec![0.0f64; nlp.lay.ncon];
        for (k, (&r, &c)) in rows.iter().zip(&cols).enumerate() {
            rowmax[r] = rowmax[r].max((jvals_dummy[k] * nlp.lay.dvar[c]).abs());
        }
        let mut rcon = vec![1.0; nlp.lay.ncon];
        let mut kind_defect = vec![false; nlp.lay.ncon];
        for pl in &nlp.lay.phases {
            let nx = pl.dims.nx;
            for g in 0..pl.grid.defects.len() {
                for r in 0..nx {
                    let row = pl.defect_row0 + g * nx + r;
                    rcon[row] = 1.0 / nlp.lay.dvar[pl.x_off[0] + r];
                    kind_defect[row] = true;
                }
            }
        }
        for (i, rc) in rcon.iter_mut().enumerate() {
            if !kind_defect[i] && rowmax[i] > 100.0 {
                *rc = 100.0 / rowmax[i];
            }
        }
        nlp.rcon = rcon;
        let mut gmax: f64 = 0.0;
        for e in 0..nlp.ejp.nnz() {
            if nlp.ejp.rows[e] == 0 {
                gmax = gmax.max((nlp.ejv[e] * nlp.lay.dvar[nlp.lay.e_map[nlp.ejp.cols[e]]]).abs());
            }
        }
        nlp.fscale = if gmax > 100.0 { 100.0 / gmax } else { 1.0 };
        nlp.jac_fac = rows
            .iter()
            .zip(&cols)
            .map(|(&r, &c)| nlp.rcon[r] * nlp.lay.dvar[c])
            .collect();
        nlp.build_hessian_pattern();
        Ok(nlp)
    }

    /// The integral-consistent, clamped initial point used by `new`.
    pub fn consistent_start(&mut self, z0: &[f64]) -> Result<Vec<f64>, SolveError> {
        let mut z = z0.to_vec();
        self.eval(&z, false)?;
        for (k, pl) in self.lay.phases.iter().enumerate() {
            let d = pl.dims;
            let nc = d.nc();
            let h = z[pl.tf] - z[pl.t0];
            for i in 0..d.nint {
                let mut s = 0.0;
                for &(j, w) in &pl.grid.quad {
                    s += w * self.ph[k].c[j * nc + d.nx + d.npath + i];
                }
                z[pl.q_off + i] = h * s;
            }
        }
        Ok(z)
    }

    fn build_hessian_pattern(&mut self) {
        let lay = &self.lay;
        let np = lay.np;
        let mut elements = Vec::new();
        for (k, pl) in lay.phases.iter().enumerate() {
            let d = pl.dims;
            let (nx, nu) = (d.nx, d.nu);
            let m = nx + nu + np + 2;
            let pc = &self.ph[k];
            for j in 0..pl.nnodes() {
                if !pl.grid.eval[j] {
                    continue;
                }
                let mut gid = Vec::with_capacity(m);
                for i in 0..nx + nu {
                    gid.push(pl.var(j, i));
                }
                for i in 0..np {
                    gid.push(lay.p_off + i);
                }
                gid.push(pl.t0);
                gid.push(pl.tf);
                let mut edge = vec![false; m * m];
                let map = |vc: usize| -> Vec<usize> {
                    if vc < nx + nu + np {
                        vec![vc]
                    } else {
                        vec![m - 2, m - 1]
                    }
                };
                for (&r, &c) in pc.hp.rows.iter().zip(&pc.hp.cols) {
                    for a in map(r) {
                        for b in map(c) {
                            edge[a * m + b] = true;
                            edge[b * m + a] = true;
                        }
                    }
                }
                let timed = pl.dims.nx > 0 || pl.dims.nint > 0;
                if timed {
                    for &e in pc.dyn_e.iter().chain(&pc.quad_e) {
                        for a in map(pc.jp.cols[e]) {
                            for b in [m - 2, m - 1] {
                                edge[a * m + b] = true;
                                edge[b * m + a] = true;
                            }
                        }
                    }
                }
                let active: Vec<bool> = gid.iter().map(|&g| !self.fixed[g]).collect();
                let comps = components(m, &active, &edge);
                elements.push(Element {
                    node: Some((k, j)),
                    gid,
                    comps,
                    slots: Vec::new(),
                });
            }
        }
        {
            let ne = self.e.len();
            let mut edge = vec![false; ne * ne];
            for (&r, &c) in self.ehp.rows.iter().zip(&self.ehp.cols) {
                edge[r * ne + c] = true;
                edge[c * ne + r] = true;
            }
            let gid = lay.e_map.clone();
            let active: Vec<bool> = gid.iter().map(|&g| !self.fixed[g]).collect();
            let comps = components(ne, &active, &edge);
            elements.push(Element {
                node: None,
                gid,
                comps,
                slots: Vec::new(),
            });
        }
        let n = lay.nvar;
        let mut rows: Vec<usize> = (0..n).collect();
        let mut cols: Vec<usize> = (0..n).collect();
        let mut maxm = 0;
        let mut maxd = 0;
        for el in &elements {
            maxm = maxm.max(el.gid.len());
            for comp in &el.comps {
                maxd = maxd.max(comp.len());
                for (ia, &a) in comp.iter().enumerate() {
                    for &b in &comp[..=ia] {
                        let (ga, gb) = (el.gid[a], el.gid[b]);
                        rows.push(ga.min(gb));
                        cols.push(ga.max(gb));
                    }
                }
            }
        }
        let asm = assemble(n, n, &rows, &cols);
        self.hdiag = asm.slot[..n].to_vec();
        let mut t = n;
        for el in &mut elements {
            el.slots = el
                .comps
                .iter()
                .map(|comp| {
                    let cnt = comp.len() * (comp.len() + 1) / 2;
                    let s = asm.slot[t..t + cnt].to_vec();
                    t += cnt;
                    s
                })
                .collect();
        }
        self.hess = asm.mat;
        self.elements = elements;
        self.dense = vec![0.0; maxm * maxm];
        self.block = vec![0.0; maxd * maxd];
        self.chol = vec![0.0; maxd * maxd];
        self.gl = vec![0.0; maxm];
    }

    /// Evaluate the model at `z` (and its Jacobians when `derivs`); fills the
    /// scaled `f`, `c` (and `grad`, `jac`).
    pub fn eval(&mut self, z: &[f64], derivs: bool) -> Result<(), SolveError> {
        let model = self.model;
        let np = self.lay.np;
        for (k, pl) in self.lay.phases.iter().enumerate() {
            let d = pl.dims;
            let (nx, nu) = (d.nx, d.nu);
            let nc = d.nc();
            let pc = &mut self.ph[k];
            let nnzj = pc.jp.nnz();
            let (t0, tf) = (z[pl.t0], z[pl.tf]);
            for j in 0..pl.nnodes() {
                if !pl.grid.eval[j] {
                    continue;
                }
                pl.load(j, z, &mut pc.v);
                pc.v[nx + nu..nx + nu + np]
                    .copy_from_slice(&z[self.lay.p_off..self.lay.p_off + np]);
                pc.v[nx + nu + np] = t0 + (tf - t0) * pl.grid.tau[j];
                let out = &mut pc.c[j * nc..(j + 1) * nc];
                model
                    .continuous(k, &pc.v, out)
                    .map_err(|e| eval_err(Some(k), Some(j), e))?;
                if let Some(r) = out.iter().position(|v| !v.is_finite()) {
                    let (function, variable) = output_name(&pc.names, nx, d.npath, r);
                    return Err(SolveError::NonFinite {
                        function: function.into(),
                        phase: Some(k),
                        node: Some(j),
                        variable,
                        value: out[r],
                    });
                }
                if derivs {
                    let jv = &mut pc.jv[j * nnzj..(j + 1) * nnzj];
                    model
                        .continuous_jac(k, &pc.v, jv)
                        .map_err(|e| eval_err(Some(k), Some(j), e))?;
                    if let Some(e) = jv.iter().position(|v| !v.is_finite()) {
                        let (_, out) = output_name(&pc.names, nx, d.npath, pc.jp.rows[e]);
                        let inp = input_name(&pc.names, nx, nu, np, pc.jp.cols[e]);
                        return Err(SolveError::NonFinite {
                            function: "continuous_jac".into(),
                            phase: Some(k),
                            node: Some(j),
                            variable: format!("d({out})/d({inp})"),
                            value: jv[e],
                        });
                    }
                }
            }
        }
        for (i, &g) in self.lay.e_map.iter().enumerate() {
            self.e[i] = z[g];
        }
        model
            .endpoint(&self.e, &mut self.eout)
            .map_err(|e| eval_err(None, None, e))?;
        if let Some(r) = self.eout.iter().position(|v| !v.is_finite()) {
            let variable = if r == 0 {
                "objective".to_string()
            } else {
                self.endpoint_names
                    .get(r - 1)
                    .cloned()
                    .unwrap_or(format!("b{}", r - 1))
            };
            return Err(SolveError::NonFinite {
                function: "endpoint".into(),
                phase: None,
                node: None,
                variable,
                value: self.eout[r],
            });
        }
        if derivs {
            model
                .endpoint_jac(&self.e, &mut self.ejv)
                .map_err(|e| eval_err(None, None, e))?;
            if let Some(e) = self.ejv.iter().position(|v| !v.is_finite()) {
                return Err(SolveError::NonFinite {
                    function: "endpoint_jac".into(),
                    phase: None,
                    node: None,
                    variable: format!("d(out{})/d(e{})", self.ejp.rows[e], self.ejp.cols[e]),
                    value: self.ejv[e],
                });
            }
        }
        self.constraint_values(z);
        if derivs && !self.jac_slot.is_empty() {
            let mut nz = std::mem::take(&mut self.jac.nzval);
            nz.iter_mut().for_each(|v| *v = 0.0);
            let mut k = 0;
            let slot = std::mem::take(&mut self.jac_slot);
            let fac = std::mem::take(&mut self.jac_fac);
            self.walk_jac(z, &mut |_, _, v| {
                nz[slot[k]] += v * fac[k];
                k += 1;
            });
            self.jac.nzval = nz;
            self.jac_slot = slot;
            self.jac_fac = fac;
            self.grad.iter_mut().for_each(|g| *g = 0.0);
            for e in 0..self.ejp.nnz() {
                if self.ejp.rows[e] == 0 {
                    let g = self.lay.e_map[self.ejp.cols[e]];
                    self.grad[g] += self.ejv[e] * self.fscale * self.lay.dvar[g];
                }
            }
        }
        Ok(())
    }

    fn constraint_values(&mut self, z: &[f64]) {
        let c = &mut self.c;
        for (k, pl) in self.lay.phases.iter().enumerate() {
            let d = pl.dims;
            let (nx, nc) = (d.nx, d.nc());
            let pc = &self.ph[k];
            let h = z[pl.tf] - z[pl.t0];
            for (g, def) in pl.grid.defects.iter().enumerate() {
                let r0 = pl.defect_row0 + g * nx;
                for r in 0..nx {
                    let mut s = 0.0;
                    for &(j, a) in &def.a {
                        s += a * z[pl.x_off[j] + r];
                    }
                    for &(j, b) in &def.b {
                        s -= h * b * pc.c[j * nc + r];
                    }
                    c[r0 + r] = s;
                }
            }
            for i in 0..d.nint {
                let mut s = z[pl.q_off + i];
                for &(j, w) in &pl.grid.quad {
                    s -= h * w * pc.c[j * nc + nx + d.npath + i];
                }
                c[pl.quad_row0 + i] = s;
            }
            if d.npath > 0 {
                for (j, &pr) in pl.path_row.iter().enumerate() {
                    if pr != usize::MAX {
                        c[pr..pr + d.npath]
                            .copy_from_slice(&pc.c[j * nc + nx..j * nc + nx + d.npath]);
                    }
                }
            }
            if let Some(r) = pl.duration_row {
                c[r] = h;
            }
        }
        let r0 = self.lay.endpoint_row0;
        c[r0..r0 + self.lay.nb].copy_from_slice(&self.eout[1..]);
        for (ci, r) in c.iter_mut().zip(&self.rcon) {
            *ci *= r;
        }
        self.f_raw = self.eout[0];
        self.f = self.eout[0] * self.fscale;
    }

    /// Emit every Jacobian contribution `(row, col, unscaled value)` in a fixed order.
    fn walk_jac<F: FnMut(usize, usize, f64)>(&self, z: &[f64], emit: &mut F) {
        let np = self.lay.np;
        let p_off = self.lay.p_off;
        for (k, pl) in self.lay.phases.iter().enumerate() {
            let d = pl.dims;
            let (nx, nu, nc) = (d.nx, d.nu, d.nc());
            let pc = &self.ph[k];
            let nnzj = pc.jp.nnz();
            let h = z[pl.tf] - z[pl.t0];
            let emit_v = |emit: &mut F, j: usize, vc: usize, row: usize, val: f64| {
                if vc < nx + nu {
                    emit(row, pl.var(j, vc), val);
                } else if vc < nx + nu + np {
                    emit(row, p_off + vc - nx - nu, val);
                } else {
                    let tau = pl.grid.tau[j];
                    emit(row, pl.t0, val * (1.0 - tau));
                    emit(row, pl.tf, val * tau);
                }
            };
            for (g, def) in pl.grid.defects.iter().enumerate() {
                let r0 = pl.defect_row0 + g * nx;
                for r in 0..nx {
                    for &(j, a) in &def.a {
                        emit(r0 + r, pl.x_off[j] + r, a);
                    }
                }
                for &(j, b) in &def.b {
                    let jv = &pc.jv[j * nnzj..(j + 1) * nnzj];
                    for &e in &pc.dyn_e {
                        emit_v(emit, j, pc.jp.cols[e], r0 + pc.jp.rows[e], -h * b * jv[e]);
                    }
                    for r in 0..nx {
                        let f = pc.c[j * nc + r];
                        emit(r0 + r, pl.t0, b * f);
                        emit(r0 + r, pl.tf, -b * f);
                    }
                }
            }
            for i in 0..d.nint {
                emit(pl.quad_row0 + i, pl.q_off + i, 1.0);
            }
            if d.nint > 0 {
                for &(j, w) in &pl.grid.quad {
                    let jv = &pc.jv[j * nnzj..(j + 1) * nnzj];
                    for &e in &pc.quad_e {
                        let row = pl.quad_row0 + pc.jp.rows[e] - nx - d.npath;
                        emit_v(emit, j, pc.jp.cols[e], row, -h * w * jv[e]);
                    }
                    for i in 0..d.nint {
                        let q = pc.c[j * nc + nx + d.npath + i];
                        emit(pl.quad_row0 + i, pl.t0, w * q);
                        emit(pl.quad_row0 + i, pl.tf, -w * q);
                    }
                }
            }
            if d.npath > 0 {
                for (j, &pr) in pl.path_row.iter().enumerate() {
                    if pr == usize::MAX {
                        continue;
                    }
                    let jv = &pc.jv[j * nnzj..(j + 1) * nnzj];
                    for &e in &pc.path_e {
                        emit_v(emit, j, pc.jp.cols[e], pr + pc.jp.rows[e] - nx, jv[e]);
                    }
                }
            }
            if let Some(r) = pl.duration_row {
                emit(r, pl.tf, 1.0);
                emit(r, pl.t0, -1.0);
            }
        }
        let r0 = self.lay.endpoint_row0;
        for e in 0..self.ejp.nnz() {
            let r = self.ejp.rows[e];
            if r > 0 {
                emit(r0 + r - 1, self.lay.e_map[self.ejp.cols[e]], self.ejv[e]);
            }
        }
    }

    /// Fill `hess` with the convexified scaled Hessian of the scaled
    /// Lagrangian at the last point evaluated with derivatives, for scaled
    /// multipliers `lam` (`∇f̃ + J̃ᵀλ + …`), plus `reg` on the diagonal.
    /// `obj` weights the objective (0 in restoration).
    pub fn hessian(
        &mut self,
        z: &[f64],
        lam: &[f64],
        obj: f64,
        reg: f64,
    ) -> Result<HessStats, SolveError> {
        let model = self.model;
        let np = self.lay.np;
        for (w, (l, r)) in self.w.iter_mut().zip(lam.iter().zip(&self.rcon)) {
            *w = l * r;
        }
        let mut stats = HessStats::default();
        let mut nz = std::mem::take(&mut self.hess.nzval);
        nz.iter_mut().for_each(|v| *v = 0.0);
        let elements = std::mem::take(&mut self.elements);
        let mut dense = std::mem::take(&mut self.dense);
        let mut block = std::mem::take(&mut self.block);
        let mut gl = std::mem::take(&mut self.gl);
        let mut chol = std::mem::take(&mut self.chol);
        let mut result = Ok(());
        for el in &elements {
            let m = el.gid.len();
            if el.comps.is_empty() {
                continue;
            }
            let mm = &mut dense[..m * m];
            mm.iter_mut().for_each(|v| *v = 0.0);
            match el.node {
                Some((k, j)) => {
                    let pl = &self.lay.phases[k];
                    let d = pl.dims;
                    let (nx, nu, nc) = (d.nx, d.nu, d.nc());
                    let pc = &mut self.ph[k];
                    let nnzj = pc.jp.nnz();
                    let (t0, tf) = (z[pl.t0], z[pl.tf]);
                    let h = tf - t0;
                    let tau = pl.grid.tau[j];
                    // α (coefficient of h) and β.
                    pc.lam.iter_mut().for_each(|v| *v = 0.0);
                    for &(g, b) in &pl.node_brefs[j] {
                        let r0 = pl.defect_row0 + g * nx;
                        for r in 0..nx {
                            pc.lam[r] -= b * self.w[r0 + r];
                        }
                    }
                    for i in 0..d.nint {
                        pc.lam[nx + d.npath + i] = -pl.node_qw[j] * self.w[pl.quad_row0 + i];
                    }
                    // Rank-2 time term from the gradient of φ = αᵀc.
                    let gl = &mut gl[..m];
                    gl.iter_mut().for_each(|v| *v = 0.0);
                    let jv = &pc.jv[j * nnzj..(j + 1) * nnzj];
                    for &e in pc.dyn_e.iter().chain(&pc.quad_e) {
                        let val = pc.lam[pc.jp.rows[e]] * jv[e];
                        let vc = pc.jp.cols[e];
                        if vc < nx + nu + np {
                            gl[vc] += val;
                        } else {
                            gl[m - 2] += val * (1.0 - tau);
                            gl[m - 1] += val * tau;
                        }
                    }
                    for a in 0..m {
                        mm[a * m + m - 2] -= gl[a];
                        mm[(m - 2) * m + a] -= gl[a];
                        mm[a * m + m - 1] += gl[a];
                        mm[(m - 1) * m + a] += gl[a];
                    }
                    // λ for the model: h α + β.
                    for v in pc.lam[..nx].iter_mut() {
                        *v *= h;
                    }
                    for i in 0..d.nint {
                        pc.lam[nx + d.npath + i] *= h;
                    }
                    if d.npath > 0 {
                        let pr = pl.path_row[j];
                        pc.lam[nx..nx + d.npath].copy_from_slice(&self.w[pr..pr + d.npath]);
                    }
                    pl.load(j, z, &mut pc.v);
                    pc.v[nx + nu..nx + nu + np]
                        .copy_from_slice(&z[self.lay.p_off..self.lay.p_off + np]);
                    pc.v[nx + nu + np] = t0 + h * tau;
                    let _ = nc;
                    if let Err(e) = model.continuous_hess(k, &pc.v, &pc.lam, &mut pc.hv) {
                        result = Err(eval_err(Some(k), Some(j), e));
                        break;
                    }
                    if let Some(e) = pc.hv.iter().position(|v| !v.is_finite()) {
                        let a = input_name(&pc.names, nx, nu, np, pc.hp.rows[e]);
                        let b = input_name(&pc.names, nx, nu, np, pc.hp.cols[e]);
                        result = Err(SolveError::NonFinite {
                            function: "continuous_hess".into(),
                            phase: Some(k),
                            node: Some(j),
                            variable: format!("d2/d({a})d({b})"),
                            value: pc.hv[e],
                        });
                        break;
                    }
                    let tl = nx + nu + np;
                    for (e, &hval) in pc.hv.iter().enumerate() {
                        let (r, c) = (pc.hp.rows[e], pc.hp.cols[e]);
                        let rm: [(usize, f64); 2] = if r < tl {
                            [(r, 1.0), (usize::MAX, 0.0)]
                        } else {
                            [(m - 2, 1.0 - tau), (m - 1, tau)]
                        };
                        let cm: [(usize, f64); 2] = if c < tl {
                            [(c, 1.0), (usize::MAX, 0.0)]
                        } else {
                            [(m - 2, 1.0 - tau), (m - 1, tau)]
                        };
                        for &(a, ca) in &rm {
                            if a == usize::MAX {
                                continue;
                            }
                            for &(b, cb) in &cm {
                                if b == usize::MAX {
                                    continue;
                                }
                                let v = ca * cb * hval;
                                mm[a * m + b] += v;
                                if r != c {
                                    mm[b * m + a] += v;
                                }
                            }
                        }
                    }
                }
                None => {
                    self.elam[0] = obj * self.fscale;
                    let r0 = self.lay.endpoint_row0;
                    self.elam[1..].copy_from_slice(&self.w[r0..r0 + self.lay.nb]);
                    if let Err(e) = model.endpoint_hess(&self.e, &self.elam, &mut self.ehv) {
                        result = Err(eval_err(None, None, e));
                        break;
                    }
                    if let Some(e) = self.ehv.iter().position(|v| !v.is_finite()) {
                        result = Err(SolveError::NonFinite {
                            function: "endpoint_hess".into(),
                            phase: None,
                            node: None,
                            variable: format!(
                                "d2/d(e{})d(e{})",
                                self.ehp.rows[e], self.ehp.cols[e]
                            ),
                            value: self.ehv[e],
                        });
                        break;
                    }
                    for (e, &hval) in self.ehv.iter().enumerate() {
                        let (r, c) = (self.ehp.rows[e], self.ehp.cols[e]);
                        mm[r * m + c] += hval;
                        if r != c {
                            mm[c * m + r] += hval;
                        }
                    }
                }
            }
            for (comp, slots) in el.comps.iter().zip(&el.slots) {
                let dd = comp.len();
                let b = &mut block[..dd * dd];
                for (ia, &a) in comp.iter().enumerate() {
                    let sa = self.lay.dvar[el.gid[a]];
                    for (ib, &bb) in comp.iter().enumerate() {
                        b[ia * dd + ib] = sa * self.lay.dvar[el.gid[bb]] * mm[a * m + bb];
                    }
                }
                if self.convexify && el.node.is_some() {
                    // A node's block couples its states and controls with the
                    // phase's t0 and tf through h·f(v) — bilinear, hence
                    // indefinite. Projecting that block onto the PSD cone
                    // adds positive curvature to t0/tf at every node, which
                    // summed over the mesh freezes the phase duration. Drop
                    // the time rows and columns instead (the defects'
                    // Jacobian still moves the times) and project the rest.
                    let timed = comp.iter().any(|&a| a >= m - 2);
                    if timed && !chol_ok(b, dd, &mut chol) {
                        for (ia, &a) in comp.iter().enumerate() {
                            if a >= m - 2 {
                                for ib in 0..dd {
                                    b[ia * dd + ib] = 0.0;
                                    b[ib * dd + ia] = 0.0;
                                }
                            }
                        }
                    }
                    if make_psd(b, dd, &mut chol) {
                        stats.projected += 1;
                    }
                } else if self.convexify && make_psd(b, dd, &mut chol) {
                    stats.projected += 1;
                }
                let mut s = 0;
                for ia in 0..dd {
                    for ib in 0..=ia {
                        nz[slots[s]] += b[ia * dd + ib];
                        s += 1;
                    }
                }
            }
        }
        for &s in &self.hdiag {
            nz[s] += reg;
        }
        self.hess.nzval = nz;
        self.elements = elements;
        self.dense = dense;
        self.block = block;
        self.gl = gl;
        self.chol = chol;
        result.map(|_| stats)
    }

    pub fn fixed(&self) -> &[bool] {
        &self.fixed
    }

    /// Per-node model outputs of phase `k` at the last evaluated point.
    pub fn node_outputs(&self, k: usize, j: usize) -> &[f64] {
        let nc = self.lay.phases[k].dims.nc();
        &self.ph[k].c[j * nc..(j + 1) * nc]
    }
}
