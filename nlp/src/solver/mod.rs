//! The pieces both NLP solvers ([`ipm`](crate::ipm), the interior point,
//! and [`sqp`](crate::sqp)) share: the problem's bounds in scaled units and
//! the violation measures over them ([`bounds`]), the KKT residuals the
//! solvers report ([`residuals`]), the stopping rules ([`stopping`]), the
//! filter of the filter line search ([`filter`]) and the assembly of a
//! [`Solution`](crate::Solution) from the final iterate ([`solution`]).
//! Neither solver imports from the other.

pub(crate) mod bounds;
pub(crate) mod filter;
pub(crate) mod residuals;
pub(crate) mod solution;
pub(crate) mod stopping;

pub(crate) use bounds::{dot, norm_inf, unscale, viol1, viol_inf, Bounds};
pub(crate) use filter::{Filter, FilterParams, Verdict};
pub(crate) use residuals::{residuals, Work};
pub(crate) use solution::build_solution;
pub(crate) use stopping::Stopping;
