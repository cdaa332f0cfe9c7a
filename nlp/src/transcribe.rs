//! Variable and constraint layout of the transcribed NLP, bounds, and the
//! initial guess.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use crate::colloc::{self, Grid};
use crate::model::{Model, PhaseBounds, PhaseDims};
use crate::{Guess, Mesh, Scaling, SolveError, SolveOptions};

const INF: f64 = f64::INFINITY;

/// Layout of one phase inside the NLP.
pub(crate) struct PhaseLayout {
    pub dims: PhaseDims,
    pub bounds: PhaseBounds,
    pub grid: Grid,
    /// Global index of the first state of each node (nodes of one state
    /// slot share it).
    pub x_off: Vec<usize>,
    /// Global index of the first control of each node (`usize::MAX` for a
    /// node without control).
    pub u_off: Vec<usize>,
    pub t0: usize,
    pub tf: usize,
    /// First integral variable.
    pub q_off: usize,
    /// First defect row; group `g`, state `r` is row `defect_row0 + g*nx + r`.
    pub defect_row0: usize,
    pub quad_row0: usize,
    /// First path row per node (`usize::MAX` for nodes not evaluated).
    pub path_row: Vec<usize>,
    pub duration_row: Option<usize>,
    /// Per node: `(defect group, b coefficient)`.
    pub node_brefs: Vec<Vec<(usize, f64)>>,
    /// Per node: quadrature weight.
    pub node_qw: Vec<f64>,
}

impl PhaseLayout {
    pub fn nnodes(&self) -> usize {
        self.grid.tau.len()
    }

    /// Global variable of node `j`'s local input `c < nx + nu`.
    pub fn var(&self, j: usize, c: usize) -> usize {
        let nx = self.dims.nx;
        if c < nx {
            self.x_off[j] + c
        } else {
            self.u_off[j] + c - nx
        }
    }

    /// Copies node `j`'s states and controls from `z` into `v[..nx + nu]`.
    pub fn load(&self, j: usize, z: &[f64], v: &mut [f64]) {
        let (nx, nu) = (self.dims.nx, self.dims.nu);
        v[..nx].copy_from_slice(&z[self.x_off[j]..self.x_off[j] + nx]);
        if self.u_off[j] != usize::MAX {
            v[nx..nx + nu].copy_from_slice(&z[self.u_off[j]..self.u_off[j] + nu]);
        }
    }
}

pub(crate) struct Layout {
    pub phases: Vec<PhaseLayout>,
    pub np: usize,
    pub p_off: usize,
    pub nvar: usize,
    pub ncon: usize,
    pub endpoint_row0: usize,
    pub nb: usize,
    /// Endpoint input index → global variable.
    pub e_map: Vec<usize>,
    pub var_lo: Vec<f64>,
    pub var_hi: Vec<f64>,
    pub con_lo: Vec<f64>,
    pub con_hi: Vec<f64>,
    /// Variable scales (`z = d * z̃`).
    pub dvar: Vec<f64>,
}

fn check_len(v: &[f64], n: usize, what: &str, k: usize) -> Result<(), SolveError> {
    if v.len() != n {
        return Err(SolveError::Invalid(format!(
            "phase {k}: {what} has length {}, expected {n}",
            v.len()
        )));
    }
    Ok(())
}

fn mesh_for(opts: &SolveOptions, k: usize) -> Result<Vec<f64>, SolveError> {
    let m = match opts.mesh.len() {
        0 => Mesh::uniform(50),
        1 => opts.mesh[0].clone(),
        _ => opts
            .mesh
            .get(k)
            .cloned()
            .ok_or_else(|| SolveError::Invalid(format!("no mesh given for phase {k}")))?,
    };
    if m.intervals.is_empty() || m.intervals.iter().any(|&s| !(s > 0.0 && s.is_finite())) {
        return Err(SolveError::Invalid(format!(
            "phase {k}: mesh intervals must be positive and finite"
        )));
    }
    let sum: f64 = m.intervals.iter().sum();
    Ok(m.intervals.iter().map(|s| s / sum).collect())
}

fn scale_of(lo: f64, hi: f64) -> f64 {
    // (`u in [-1e308, 1e308]`: the range overflows to infinity.)
    if lo.is_finite() && hi.is_finite() && (hi - lo).is_finite() && hi - lo > 1e-12 {
        hi - lo
    } else {
        1.0
    }
}

/// The largest scale a time range gives the phase's times. Users write a
/// wide bound for "free" (`tf free in [0.1, 1e8]`); scaled by the range,
/// `tf` lived in `[1e-9, 1]` and the interior point's tolerances and
/// barrier, applied in scaled units, left the minimum time 2 at 2.1036
/// (the error grew with the bound: 1e-7 at 1e2, 1.25e-5 at 1e4, 1.25e-3
/// at 1e6). Every catalog and corpus model's range is at most this, so
/// keeps its scale (states keep theirs: capping `x in [0, 1500]` of the
/// hang glider took it to its iteration limit).
pub const TIME_SCALE_CAP: f64 = 1e3;

pub(crate) fn layout(model: &dyn Model, opts: &SolveOptions) -> Result<Layout, SolveError> {
    let nph = model.num_phases();
    if nph == 0 {
        return Err(SolveError::Invalid("the model has no phase".into()));
    }
    if let Scheme::Radau { degree } = opts.scheme {
        if !(1..=12).contains(&degree) {
            return Err(SolveError::Invalid(format!(
                "Radau degree {degree} outside 1..=12"
            )));
        }
    }
    let np = model.num_static();
    let (p_lo, p_hi) = model.static_bounds();
    if p_lo.len() != np || p_hi.len() != np {
        return Err(SolveError::Invalid(
            "static bounds have the wrong length".into(),
        ));
    }
    let mut var_lo = Vec::new();
    let mut var_hi = Vec::new();
    let mut con_lo = Vec::new();
    let mut con_hi = Vec::new();
    let mut dvar = Vec::new();
    let mut phases = Vec::with_capacity(nph);
    for k in 0..nph {
        let dims = model.phase_dims(k);
        let b = model.phase_bounds(k);
        let (nx, nu) = (dims.nx, dims.nu);
        check_len(&b.x_lo, nx, "x_lo", k)?;
        check_len(&b.x_hi, nx, "x_hi", k)?;
        check_len(&b.x0_lo, nx, "x0_lo", k)?;
        check_len(&b.x0_hi, nx, "x0_hi", k)?;
        check_len(&b.xf_lo, nx, "xf_lo", k)?;
        check_len(&b.xf_hi, nx, "xf_hi", k)?;
        check_len(&b.u_lo, nu, "u_lo", k)?;
        check_len(&b.u_hi, nu, "u_hi", k)?;
        check_len(&b.path_lo, dims.npath, "path_lo", k)?;
        check_len(&b.path_hi, dims.npath, "path_hi", k)?;
        let manual = match &opts.scaling {
            Scaling::Manual { phases, .. } => {
                let ps = phases.get(k).ok_or_else(|| {
                    SolveError::Invalid(format!("manual scaling missing for phase {k}"))
                })?;
                check_len(&ps.x, nx, "scaling x", k)?;
                check_len(&ps.u, nu, "scaling u", k)?;
                Some(ps.clone())
            }
            _ => None,
        };
        let xs: Vec<f64> = (0..nx)
            .map(|i| match (&opts.scaling, &manual) {
                (Scaling::None, _) => 1.0,
                (_, Some(ps)) => ps.x[i],
                _ => scale_of(b.x_lo[i], b.x_hi[i]),
            })
            .collect();
        let us: Vec<f64> = (0..nu)
            .map(|i| match (&opts.scaling, &manual) {
                (Scaling::None, _) => 1.0,
                (_, Some(ps)) => ps.u[i],
                _ => scale_of(b.u_lo[i], b.u_hi[i]),
            })
            .collect();
        let ts = match (&opts.scaling, &manual) {
            (Scaling::None, _) => 1.0,
            (_, Some(ps)) => ps.t,
            _ => scale_of(b.t0.0.min(b.tf.0), b.t0.1.max(b.tf.1)).min(TIME_SCALE_CAP),
        };
        if xs
            .iter()
            .chain(&us)
            .chain([&ts])
            .any(|s| !(*s > 0.0 && s.is_finite()))
        {
            return Err(SolveError::Invalid(format!(
                "phase {k}: scales must be positive and finite"
            )));
        }
        let grid = colloc::grid(opts.scheme, &mesh_for(opts, k)?);
        let nn = grid.tau.len();
        // Variables slot by slot, each state slot followed by the control
        // slot of the same index (banded KKT).
        let mut xs_off = vec![0; grid.n_xslots];
        let mut us_off = vec![usize::MAX; grid.n_uslots];
        let last_x = grid.n_xslots - 1;
        let mut u_used = vec![false; grid.n_uslots];
        for &sl in &grid.u_slot {
            if let Some(f) = u_used.get_mut(sl) {
                *f = true;
            }
        }
        for sl in 0..grid.n_xslots.max(grid.n_uslots) {
            if sl < grid.n_xslots {
                xs_off[sl] = var_lo.len();
                for i in 0..nx {
                    let mut lo = b.x_lo[i];
                    let mut hi = b.x_hi[i];
                    if sl == 0 {
                        lo = lo.max(b.x0_lo[i]);
                        hi = hi.min(b.x0_hi[i]);
                    }
                    if sl == last_x {
                        lo = lo.max(b.xf_lo[i]);
                        hi = hi.min(b.xf_hi[i]);
                    }
                    var_lo.push(lo);
                    var_hi.push(hi);
                    dvar.push(xs[i]);
                }
            }
            if u_used.get(sl) == Some(&true) {
                us_off[sl] = var_lo.len();
                for i in 0..nu {
                    var_lo.push(b.u_lo[i]);
                    var_hi.push(b.u_hi[i]);
                    dvar.push(us[i]);
                }
            }
        }
        let x_off: Vec<usize> = grid.x_slot.iter().map(|&sl| xs_off[sl]).collect();
        let u_off: Vec<usize> = grid
            .u_slot
            .iter()
            .map(|&sl| us_off.get(sl).copied().unwrap_or(usize::MAX))
            .collect();
        let t0 = var_lo.len();
        var_lo.push(b.t0.0);
        var_hi.push(b.t0.1);
        dvar.push(ts);
        let tf = var_lo.len();
        var_lo.push(b.tf.0);
        var_hi.push(b.tf.1);
        dvar.push(ts);
        let q_off = var_lo.len();
        for _ in 0..dims.nint {
            var_lo.push(-INF);
            var_hi.push(INF);
            dvar.push(1.0);
        }
        // Rows.
        let defect_row0 = con_lo.len();
        for _ in 0..grid.defects.len() * nx {
            con_lo.push(0.0);
            con_hi.push(0.0);
        }
        let quad_row0 = con_lo.len();
        for _ in 0..dims.nint {
            con_lo.push(0.0);
            con_hi.push(0.0);
        }
        let mut path_row = vec![usize::MAX; nn];
        if dims.npath > 0 {
            for (j, pr) in path_row.iter_mut().enumerate() {
                if grid.eval[j] {
                    *pr = con_lo.len();
                    con_lo.extend_from_slice(&b.path_lo);
                    con_hi.extend_from_slice(&b.path_hi);
                }
            }
        }
        let duration_row = if b.duration.0 > -INF || b.duration.1 < INF {
            con_lo.push(b.duration.0);
            con_hi.push(b.duration.1);
            Some(con_lo.len() - 1)
        } else {
            None
        };
        let mut node_brefs = vec![Vec::new(); nn];
        for (g, d) in grid.defects.iter().enumerate() {
            for &(j, c) in &d.b {
                node_brefs[j].push((g, c));
            }
        }
        let mut node_qw = vec![0.0; nn];
        for &(j, w) in &grid.quad {
            node_qw[j] += w;
        }
        phases.push(PhaseLayout {
            dims,
            bounds: b,
            grid,
            x_off,
            u_off,
            t0,
            tf,
            q_off,
            defect_row0,
            quad_row0,
            path_row,
            duration_row,
            node_brefs,
            node_qw,
        });
    }
    let p_off = var_lo.len();
    for i in 0..np {
        var_lo.push(p_lo[i]);
        var_hi.push(p_hi[i]);
        dvar.push(match &opts.scaling {
            Scaling::None => 1.0,
            Scaling::Manual { statics, .. } => statics.get(i).copied().unwrap_or(1.0),
            Scaling::Auto => scale_of(p_lo[i], p_hi[i]),
        });
    }
    if dvar.iter().any(|s| !(*s > 0.0 && s.is_finite())) {
        return Err(SolveError::Invalid(
            "scales must be positive and finite".into(),
        ));
    }
    let nb = model.num_endpoint();
    let (b_lo, b_hi) = model.endpoint_bounds();
    if b_lo.len() != nb || b_hi.len() != nb {
        return Err(SolveError::Invalid(
            "endpoint bounds have the wrong length".into(),
        ));
    }
    let endpoint_row0 = con_lo.len();
    con_lo.extend_from_slice(&b_lo);
    con_hi.extend_from_slice(&b_hi);
    let mut e_map = Vec::new();
    for ph in &phases {
        let nx = ph.dims.nx;
        let last = ph.nnodes() - 1;
        e_map.push(ph.t0);
        e_map.extend((0..nx).map(|i| ph.x_off[0] + i));
        e_map.push(ph.tf);
        e_map.extend((0..nx).map(|i| ph.x_off[last] + i));
        e_map.extend((0..ph.dims.nint).map(|i| ph.q_off + i));
    }
    e_map.extend((0..np).map(|i| p_off + i));
    for (i, (&lo, &hi)) in var_lo.iter().zip(&var_hi).enumerate() {
        if lo > hi || lo.is_nan() || hi.is_nan() {
            return Err(SolveError::Invalid(format!(
                "variable {i}: empty bounds [{lo}, {hi}]"
            )));
        }
    }
    for (i, (&lo, &hi)) in con_lo.iter().zip(&con_hi).enumerate() {
        if lo > hi || lo.is_nan() || hi.is_nan() {
            return Err(SolveError::Invalid(format!(
                "constraint {i}: empty bounds [{lo}, {hi}]"
            )));
        }
    }
    Ok(Layout {
        nvar: var_lo.len(),
        ncon: con_lo.len(),
        phases,
        np,
        p_off,
        endpoint_row0,
        nb,
        e_map,
        var_lo,
        var_hi,
        con_lo,
        con_hi,
        dvar,
    })
}

use crate::Scheme;

/// A point inside finite bounds: the midpoint, else the finite one, else 0.
fn mid(lo: f64, hi: f64) -> f64 {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => 0.5 * (lo + hi),
        (true, false) => lo.max(0.0),
        (false, true) => hi.min(0.0),
        _ => 0.0,
    }
}

/// Boundary value guess: fixed/bounded end value, else the path bounds' middle.
fn end_guess(lo_end: f64, hi_end: f64, lo: f64, hi: f64) -> f64 {
    let (l, h) = (lo_end.max(lo), hi_end.min(hi));
    if l.is_finite() || h.is_finite() {
        mid(l, h)
    } else {
        mid(lo, hi)
    }
}

/// A final-time range wider than this (relative to `1 + |lower bound|`) is
/// guessed as if it had no upper bound.
const WIDE_TIME: f64 = 1e6;

fn time_guess(b: &PhaseBounds) -> (f64, f64) {
    let t0 = mid(b.t0.0, b.t0.1);
    let dur = match (b.duration.0.is_finite(), b.duration.1.is_finite()) {
        (true, true) => 0.5 * (b.duration.0 + b.duration.1),
        (true, false) => b.duration.0.max(1.0),
        _ => 1.0,
    };
    // A bound far above the lower one stands for "free": its midpoint
    // (5e19 for `tf free in [0.1, 1e20]`) started the NLP where it never
    // came back from (reported as diverging).
    let wide = b.tf.1 - b.tf.0 > WIDE_TIME * (1.0 + b.tf.0.abs());
    let tf = if b.tf.0.is_finite() && b.tf.1.is_finite() && !wide {
        0.5 * (b.tf.0 + b.tf.1)
    } else {
        (t0 + dur).clamp(b.tf.0, b.tf.1)
    };
    (t0, tf)
}

/// The initial point (not yet clamped, integrals not yet set).
pub(crate) fn initial_point(lay: &Layout, opts: &SolveOptions) -> Result<Vec<f64>, SolveError> {
    let mut z = vec![0.0; lay.nvar];
    for (k, ph) in lay.phases.iter().enumerate() {
        let b = &ph.bounds;
        let (nx, nu) = (ph.dims.nx, ph.dims.nu);
        let (t0, tf) = match (&opts.times_guess, &opts.guess) {
            (Some(v), _) => *v.get(k).ok_or_else(|| {
                SolveError::Invalid(format!("times_guess has no entry for phase {k}"))
            })?,
            (None, Guess::Solution(s)) => s
                .phases
                .get(k)
                .map(|p| (p.t0, p.tf))
                .unwrap_or_else(|| time_guess(b)),
            _ => time_guess(b),
        };
        if !(t0.is_finite() && tf.is_finite()) {
            return Err(SolveError::Invalid(format!(
                "phase {k}: non-finite time guess"
            )));
        }
        z[ph.t0] = t0;
        z[ph.tf] = tf;
        let x0: Vec<f64> = (0..nx)
            .map(|i| end_guess(b.x0_lo[i], b.x0_hi[i], b.x_lo[i], b.x_hi[i]))
            .collect();
        let xf: Vec<f64> = (0..nx)
            .map(|i| end_guess(b.xf_lo[i], b.xf_hi[i], b.x_lo[i], b.x_hi[i]))
            .collect();
        // One guess per variable slot: states at their node time, controls
        // at the mean time of the nodes sharing them (the interval middle
        // for piecewise-constant controls).
        let nn = ph.nnodes();
        let mut u_tau: Vec<(f64, usize)> = vec![(0.0, 0); ph.grid.n_uslots];
        for j in 0..nn {
            if let Some(e) = u_tau.get_mut(ph.grid.u_slot[j]) {
                e.0 += ph.grid.tau[j];
                e.1 += 1;
            }
        }
        let mut x_done = vec![false; ph.grid.n_xslots];
        let mut u_done = vec![false; ph.grid.n_uslots];
        let guess_at = |tau: f64| -> Result<(Vec<f64>, Vec<f64>), SolveError> {
            let t = t0 + (tf - t0) * tau;
            let (xg, ug): (Vec<f64>, Vec<f64>) = match &opts.guess {
                Guess::Linear => (
                    (0..nx).map(|i| (1.0 - tau) * x0[i] + tau * xf[i]).collect(),
                    (0..nu).map(|i| mid(b.u_lo[i], b.u_hi[i])).collect(),
                ),
                Guess::Function(f) => f(k, t),
                Guess::Solution(s) => match s.phases.get(k) {
                    Some(ps) => {
                        // Map by relative position in the old phase.
                        let tt = ps.t0 + (ps.tf - ps.t0) * tau;
                        ps.interpolate(tt)
                    }
                    None => (vec![0.0; nx], vec![0.0; nu]),
                },
            };
            if xg.len() != nx || ug.len() != nu {
                return Err(SolveError::Invalid(format!(
                    "phase {k}: guess gave {} states and {} controls, expected {nx} and {nu}",
                    xg.len(),
                    ug.len()
                )));
            }
            if xg.iter().chain(&ug).any(|v| !v.is_finite()) {
                return Err(SolveError::Invalid(format!(
                    "phase {k}: non-finite guess at t = {t}"
                )));
            }
            Ok((xg, ug))
        };
        for j in 0..nn {
            let (xsl, usl) = (ph.grid.x_slot[j], ph.grid.u_slot[j]);
            if !x_done[xsl] {
                x_done[xsl] = true;
                let (xg, _) = guess_at(ph.grid.tau[j])?;
                let off = ph.x_off[j];
                z[off..off + nx].copy_from_slice(&xg);
            }
            if usl != usize::MAX && !u_done[usl] {
                u_done[usl] = true;
                let (sum, cnt) = u_tau[usl];
                let (_, ug) = guess_at(sum / cnt.max(1) as f64)?;
                let off = ph.u_off[j];
                z[off..off + nu].copy_from_slice(&ug);
            }
        }
    }
    let np = lay.np;
    let statics: Vec<f64> = match (&opts.statics_guess, &opts.guess) {
        (Some(p), _) => p.clone(),
        (None, Guess::Solution(s)) if s.statics.len() == np => s.statics.clone(),
        _ => (0..np)
            .map(|i| mid(lay.var_lo[lay.p_off + i], lay.var_hi[lay.p_off + i]))
            .collect(),
    };
    if statics.len() != np {
        return Err(SolveError::Invalid(format!(
            "statics guess has length {}, expected {np}",
            statics.len()
        )));
    }
    z[lay.p_off..lay.p_off + np].copy_from_slice(&statics);
    for (i, zi) in z.iter_mut().enumerate() {
        *zi = zi.clamp(lay.var_lo[i], lay.var_hi[i]);
    }
    Ok(z)
}
