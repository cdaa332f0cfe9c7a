//! The filter of the filter line search (Wächter & Biegler, "On the
//! implementation of an interior-point filter line-search algorithm for
//! large-scale nonlinear programming", Math. Prog. 106, 2006, §2.3), used
//! by the interior point on `(θ, φ_μ)` and by the SQP on `(θ, f)`.
//!
//! A trial point `(θ(α), φ(α))` from the current `(θ, φ)` along a step of
//! length `α` with directional derivative `∇φᵀd` is
//!
//! * rejected when `θ(α) > θ_max` or when it lies in the filter: the
//!   filter holds the pairs `((1 − γθ) θ_l, φ_l − γφ θ_l)` of earlier
//!   iterates `l` (eq. (22)), and a pair dominates the trial when both
//!   `θ(α)` and `φ(α)` are at least its values;
//! * accepted as an *f-type* step by the Armijo condition (eq. (20))
//!   `φ(α) ≤ φ + ηφ α ∇φᵀd` when `θ ≤ θ_min` and the switching condition
//!   (eq. (19)) `∇φᵀd < 0 and α (−∇φᵀd)^sφ > δ θ^sθ` holds, i.e.
//!   `[−m(α)]^sφ α^(1−sφ) > δ θ^sθ` with `m(α) = α ∇φᵀd`;
//! * otherwise accepted as an *h-type* step (which augments the filter) by
//!   sufficient decrease against the current iterate (eq. (18)):
//!   `θ(α) ≤ (1 − γθ) θ` or `φ(α) ≤ φ − γφ θ`.
//!
//! The constants are [`FilterParams`]: [`FilterParams::IPOPT`] has IPOPT's
//! values; the SQP keeps its own, larger margins ([`FilterParams::SQP`])
//! and a round-off region ([`Filter::with_round_off`]).

/// The constants of a [`Filter`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct FilterParams {
    pub(crate) gamma_theta: f64,
    pub(crate) gamma_phi: f64,
    /// Armijo constant `ηφ`.
    pub(crate) eta_phi: f64,
    pub(crate) delta: f64,
    pub(crate) s_theta: f64,
    pub(crate) s_phi: f64,
    /// `θ_max = theta_max_fact · max(1, θ_0)`.
    pub(crate) theta_max_fact: f64,
    /// `θ_min = theta_min_fact · max(1, θ_0)`.
    pub(crate) theta_min_fact: f64,
    /// Slack of the Armijo test relative to `max(1, |φ|)` (round-off).
    pub(crate) armijo_slack: f64,
}

impl FilterParams {
    /// IPOPT's defaults (`gamma_theta`, `gamma_phi`, `eta_phi`, `delta`,
    /// `s_theta`, `s_phi`, `theta_max_fact`, `theta_min_fact`).
    pub(crate) const IPOPT: FilterParams = FilterParams {
        gamma_theta: 1e-5,
        gamma_phi: 1e-8,
        eta_phi: 1e-8,
        delta: 1.0,
        s_theta: 1.1,
        s_phi: 2.3,
        theta_max_fact: 1e4,
        theta_min_fact: 1e-4,
        armijo_slack: 1e-14,
    };

    /// The SQP's: a larger margin `γφ = 1e-5` and Armijo constant
    /// `ηφ = 1e-4`, and `θ_max = max(1, θ_0)`. With IPOPT's values instead
    /// 12 of the 33 SQP filter solves of the validation sweep change (glider
    /// trapezoidal from the COPS guess ends at the other local optimum
    /// −1254.6135 after 27 instead of 36 iterations, inconsistent needs
    /// 9–10 iterations instead of 6–7).
    pub(crate) const SQP: FilterParams = FilterParams {
        gamma_theta: 1e-5,
        gamma_phi: 1e-5,
        eta_phi: 1e-4,
        delta: 1.0,
        s_theta: 1.1,
        s_phi: 2.3,
        theta_max_fact: 1.0,
        theta_min_fact: 1e-4,
        armijo_slack: 1e-13,
    };
}

/// What the filter says about a trial point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Verdict {
    Reject,
    /// Accepted by the Armijo condition (an f-type step: the filter is not
    /// augmented).
    Armijo,
    /// Accepted by sufficient decrease (an h-type step: augment the filter
    /// with the current iterate).
    Decrease,
}

/// The filter: pairs `(θ, φ)`, already shifted by the margins, that later
/// trial points must not be dominated by.
pub(crate) struct Filter {
    pairs: Vec<(f64, f64)>,
    params: FilterParams,
    theta_max: f64,
    theta_min: f64,
    /// Violation at the level of round-off, below which only the objective
    /// is judged (with a relative noise allowance of [`ROUND_OFF_NOISE`]);
    /// `None`: no such region.
    theta_tiny: Option<f64>,
}

/// Relative summation noise of the objective allowed in the round-off
/// region ([`Filter::with_round_off`]).
const ROUND_OFF_NOISE: f64 = 1e-11;

impl Filter {
    /// An empty filter for a solve that starts at violation `theta0`.
    pub(crate) fn new(params: FilterParams, theta0: f64) -> Filter {
        Filter {
            pairs: Vec::new(),
            params,
            theta_max: params.theta_max_fact * theta0.max(1.0),
            theta_min: params.theta_min_fact * theta0.max(1.0),
            theta_tiny: None,
        }
    }

    /// Feasible to round-off: when both the current and the trial
    /// violation are at most `theta_tiny`, only the objective can improve,
    /// and its changes near a minimum are at the level of summation noise;
    /// the trial is then judged by the Armijo condition with that noise
    /// allowed (an f-type step).
    pub(crate) fn with_round_off(mut self, theta_tiny: f64) -> Filter {
        self.theta_tiny = Some(theta_tiny);
        self
    }

    /// Forget the pairs (keeps `θ_max` and `θ_min`).
    pub(crate) fn clear(&mut self) {
        self.pairs.clear();
    }

    /// Whether `(th, ph)` is outside the filter (no pair dominates it).
    pub(crate) fn acceptable(&self, th: f64, ph: f64) -> bool {
        !self.pairs.iter().any(|&(t, p)| th >= t && ph >= p)
    }

    /// The switching condition, eq. (19), for a step of length `alpha`
    /// with directional derivative `gd` from violation `theta`.
    fn switching(&self, theta: f64, alpha: f64, gd: f64) -> bool {
        let p = &self.params;
        gd < 0.0 && alpha * (-gd).powf(p.s_phi) > p.delta * theta.powf(p.s_theta)
    }

    /// The verdict on the trial `(th, ph)` from the current `(theta, phi)`
    /// along a step of length `alpha` with directional derivative `gd` of
    /// `φ` (see the module documentation).
    pub(crate) fn accept(
        &self,
        theta: f64,
        phi: f64,
        th: f64,
        ph: f64,
        alpha: f64,
        gd: f64,
    ) -> Verdict {
        let p = &self.params;
        let verdict = |ok: bool, v: Verdict| if ok { v } else { Verdict::Reject };
        if !(th.is_finite() && ph.is_finite()) || th > self.theta_max || !self.acceptable(th, ph) {
            return Verdict::Reject;
        }
        if let Some(tiny) = self.theta_tiny {
            if theta <= tiny && th <= tiny {
                let noise = ROUND_OFF_NOISE * phi.abs().max(1.0);
                let ok = ph <= phi + p.eta_phi * alpha * gd.min(0.0) + noise;
                return verdict(ok, Verdict::Armijo);
            }
        }
        if self.switching(theta, alpha, gd) && theta <= self.theta_min {
            let slack = p.armijo_slack * phi.abs().max(1.0);
            return verdict(ph <= phi + p.eta_phi * alpha * gd + slack, Verdict::Armijo);
        }
        let ok = th <= (1.0 - p.gamma_theta) * theta || ph <= phi - p.gamma_phi * theta;
        verdict(ok, Verdict::Decrease)
    }

    /// Add the iterate `(theta, phi)` (shifted by the margins, eq. (22)),
    /// dropping the pairs it dominates.
    pub(crate) fn augment(&mut self, theta: f64, phi: f64) {
        let p = &self.params;
        let (t, g) = ((1.0 - p.gamma_theta) * theta, phi - p.gamma_phi * theta);
        self.pairs.retain(|&(a, b)| !(a >= t && b >= g));
        self.pairs.push((t, g));
    }
}
