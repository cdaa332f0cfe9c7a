//! The [`Solution`] of a solve, assembled from the final iterate in model
//! units.

use std::time::Instant;

use crate::nlp::Nlp;
use crate::{colloc, PhaseSolution, Residuals, Scheme, Solution, Status};

#[allow(clippy::too_many_arguments)]
pub(crate) fn build_solution(
    model: &dyn crate::Model,
    nlp: &Nlp,
    zu: &[f64],
    lam: &[f64],
    status: Status,
    iterations: usize,
    qp_iterations: usize,
    residuals: Residuals,
    scheme: Scheme,
    start: Instant,
) -> Solution {
    let lay = &nlp.lay;
    let np = lay.np;
    let statics = zu[lay.p_off..lay.p_off + np].to_vec();
    // Unscaled multipliers: λ = λ̃ r / σ.
    let lu = |i: usize| lam[i] * nlp.rcon[i] / nlp.fscale;
    let mut phases = Vec::new();
    for (k, pl) in lay.phases.iter().enumerate() {
        let dm = pl.dims;
        let (nx, nu) = (dm.nx, dm.nu);
        let (t0, tf) = (zu[pl.t0], zu[pl.tf]);
        let nn = pl.nnodes();
        let t: Vec<f64> = pl.grid.tau.iter().map(|tau| t0 + (tf - t0) * tau).collect();
        let x: Vec<Vec<f64>> = (0..nn)
            .map(|j| zu[pl.x_off[j]..pl.x_off[j] + nx].to_vec())
            .collect();
        let mut u: Vec<Vec<f64>> = (0..nn)
            .map(|j| {
                if pl.u_off[j] != usize::MAX {
                    zu[pl.u_off[j]..pl.u_off[j] + nu].to_vec()
                } else {
                    vec![0.0; nu]
                }
            })
            .collect();
        let mut xdot: Vec<Vec<f64>> = (0..nn)
            .map(|j| {
                if pl.grid.eval[j] {
                    nlp.node_outputs(k, j)[..nx].to_vec()
                } else {
                    vec![0.0; nx]
                }
            })
            .collect();
        if matches!(scheme, Scheme::Radau { .. }) && nn >= 2 {
            let iv = &pl.grid.interval_nodes;
            let a = iv[iv.len() - 2];
            colloc::radau_extrapolate_u(&t, &mut u, a, nn - 1);
            let mut v = Vec::with_capacity(dm.nv(np));
            v.extend_from_slice(&x[nn - 1]);
            v.extend_from_slice(&u[nn - 1]);
            v.extend_from_slice(&statics);
            v.push(tf);
            let mut out = vec![0.0; dm.nc()];
            if model.continuous(k, &v, &mut out).is_ok() && out.iter().all(|v| v.is_finite()) {
                xdot[nn - 1] = out[..nx].to_vec();
            } else {
                xdot[nn - 1] = xdot[nn - 2].clone();
            }
        }
        let defect_multipliers = (0..pl.grid.defects.len())
            .map(|g| (0..nx).map(|r| lu(pl.defect_row0 + g * nx + r)).collect())
            .collect();
        phases.push(PhaseSolution {
            scheme,
            t,
            x,
            u,
            xdot,
            integrals: zu[pl.q_off..pl.q_off + dm.nint].to_vec(),
            t0,
            tf,
            interval_nodes: pl.grid.interval_nodes.clone(),
            defect_multipliers,
        });
    }
    Solution {
        status,
        objective: nlp.f_raw,
        phases,
        statics,
        iterations,
        qp_iterations,
        residuals,
        endpoint_multipliers: (0..lay.nb).map(|i| lu(lay.endpoint_row0 + i)).collect(),
        wall: start.elapsed(),
    }
}
