//! Exact verification: the judge of every reported solution.
//!
//! Whatever a strategy did internally (smoothed indicators, phases, a coarse
//! mesh), the answer is re-evaluated here with the *exact* definitions of
//! docs/LANGUAGE.md §2 on the solution's interpolant:
//!
//! * set membership intervals of every city member, with boundary crossings
//!   located by bracketing and bisection on `phi(v(t))`, and with every grid
//!   cell searched for a hidden dip (a minimum of `phi` between two outside
//!   samples) so a brief entry is not missed by sampling luck;
//! * `T` (measure of the inside set within the time window), `D` (number of
//!   crossings), `W` (`T > 0`), `R` (Gauss quadrature of the rate over the
//!   inside intervals);
//! * integrals `Q` by composite Gauss–Legendre quadrature;
//! * the dynamics, by integrating the controls with RK4 from the initial
//!   state and comparing with the states;
//! * path constraints, variable bounds and forbidden sets on a fine grid
//!   (forbidden sets also between samples, like cities);
//! * the endpoint function (objective and boundary/functional constraints)
//!   with the exact `F` and `Q`.
//!
//! Each item gets a value, its bounds and pass/fail; the solution is verified
//! only when all pass.

use crate::model::EvalError;
use crate::tgraph::{FunctionalKind, Problem, SetRole};

/// A trajectory to judge: the phase point `v = [x, u, p, t]` at any time.
pub trait Trajectory {
    fn t0(&self) -> f64;
    fn tf(&self) -> f64;
    /// Writes `v(t)`; `t` is within `[t0, tf]`.
    fn point(&self, t: f64, v: &mut [f64]);
    /// Times where the interpolant has kinks or jumps (mesh nodes, phase
    /// boundaries); the verification grid includes them.
    fn breakpoints(&self) -> Vec<f64>;
}

/// A solved (possibly multi-phase) trajectory as one function of time.
/// Phases are taken in order; at a phase boundary the later phase wins.
/// All phases must share the state and control layout (one vehicle).
pub struct SolutionTrajectory<'a> {
    pub solution: &'a crate::Solution,
}

impl Trajectory for SolutionTrajectory<'_> {
    fn t0(&self) -> f64 {
        self.solution.phases.first().map_or(0.0, |p| p.t0)
    }
    fn tf(&self) -> f64 {
        self.solution.phases.last().map_or(0.0, |p| p.tf)
    }
    fn point(&self, t: f64, v: &mut [f64]) {
        let phases = &self.solution.phases;
        let k = phases.partition_point(|p| p.t0 <= t).saturating_sub(1);
        let (x, u) = phases[k].interpolate(t);
        let (nx, nu) = (x.len(), u.len());
        v[..nx].copy_from_slice(&x);
        v[nx..nx + nu].copy_from_slice(&u);
        let np = self.solution.statics.len();
        v[nx + nu..nx + nu + np].copy_from_slice(&self.solution.statics);
        v[nx + nu + np] = t;
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.solution
            .phases
            .iter()
            .flat_map(|p| p.t.iter().copied())
            .collect()
    }
}

/// Tolerances of the verifier.
#[derive(Clone, Debug, PartialEq)]
pub struct Tolerances {
    /// Absolute tolerance on constraints, scaled by `1 + |bound|`.
    pub constraint: f64,
    /// Tolerance on `phi` for forbidden sets (penetration depth, in
    /// normalised units).
    pub forbidden: f64,
    /// Relative tolerance of the integrated states against the solution.
    pub dynamics: f64,
    /// Number of uniform grid cells (breakpoints are added).
    pub grid: usize,
    /// Relative difference, scaled by `1 + |J|`, allowed between the
    /// objective of the answer and the objective of the trajectory its
    /// controls produce when re-integrated (RK4 from the initial state):
    /// a verified objective is one the controls achieve.
    pub objective: f64,
    /// Tolerance, scaled by `1 + |bound|`, of an endpoint row evaluated
    /// with the functionals and integrals of the re-integrated controls.
    pub replay: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            constraint: 1e-6,
            forbidden: 1e-6,
            dynamics: 1e-3,
            grid: 4000,
            objective: 1e-6,
            replay: 1e-6,
        }
    }
}

/// What a [`Check`] judges; repairs and the Auto fallback decide by this,
/// never by the check's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CheckKind {
    /// The trajectory stays outside forbidden member `member` of family
    /// `family` (value: the least set function, ≥ −tolerance).
    Outside { family: usize, member: usize },
    /// A state's bound between the nodes.
    StateBound { state: usize, upper: bool },
    /// A control's bound between the nodes.
    ControlBound { control: usize, upper: bool },
    /// Row `row` of path constraint `constraint` between the nodes.
    Path {
        constraint: usize,
        row: usize,
        upper: bool,
    },
    /// The states against an RK4 integration of the controls.
    Dynamics,
    /// Endpoint row `row` with the exact functionals and integrals (the
    /// model's boundary conditions and functional constraints).
    Endpoint { row: usize },
    /// The objective of the re-integrated controls against the answer's.
    Achieved,
    /// Endpoint row `row` with the functionals and integrals of the
    /// re-integrated controls (set membership judged on the trajectory the
    /// controls produce, not on the answer's states).
    Replayed { row: usize },
    /// The trajectory could not be evaluated (a domain error between nodes).
    Evaluation,
}

/// One verified item.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    pub kind: CheckKind,
    pub name: String,
    pub value: f64,
    pub lo: f64,
    pub hi: f64,
    pub holds: bool,
}

/// One contiguous stay inside a city member.
#[derive(Clone, Debug, PartialEq)]
pub struct Visit {
    pub family: usize,
    pub member: usize,
    pub enter: f64,
    pub exit: f64,
}

/// The verifier's findings.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Exact objective `J` (minimised form).
    pub objective: f64,
    /// Exact values of the problem's functionals, in order.
    pub functionals: Vec<f64>,
    /// Exact values of the problem's integrals, in order.
    pub integrals: Vec<f64>,
    pub visits: Vec<Visit>,
    pub checks: Vec<Check>,
    pub verified: bool,
    /// City members `(family, member)` whose functionals the re-integrated
    /// controls change, with the largest amount the replayed trajectory's
    /// set function exceeds the answer's while the answer is inside (how
    /// much deeper the answer must stay for its controls to get there).
    pub replay_shifts: Vec<((usize, usize), f64)>,
}

impl Report {
    /// The checks that fail.
    pub fn failures(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| !c.holds)
    }
}

const GAUSS5_X: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683,
    0.0,
    0.538_469_310_105_683,
    0.906_179_845_938_664,
];
const GAUSS5_W: [f64; 5] = [
    0.236_926_885_056_189,
    0.478_628_670_499_366,
    0.568_888_888_888_889,
    0.478_628_670_499_366,
    0.236_926_885_056_189,
];

struct Ctx<'a> {
    traj: &'a dyn Trajectory,
    v: Vec<f64>,
}

impl Ctx<'_> {
    fn at(&mut self, t: f64) -> &[f64] {
        let (a, b) = (self.traj.t0(), self.traj.tf());
        self.traj.point(t.clamp(a.min(b), b.max(a)), &mut self.v);
        let nv = self.v.len();
        self.v[nv - 1] = t;
        &self.v
    }

    fn scalar(
        &mut self,
        k: &crate::tgraph::Bound,
        t: f64,
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        let Ctx { traj, v, .. } = self;
        let (a, b) = (traj.t0(), traj.tf());
        traj.point(t.clamp(a.min(b), b.max(a)), v);
        let nv = v.len();
        v[nv - 1] = t;
        k.kernel.eval(v, &k.params, out)
    }
}

fn scaled(tol: f64, bound: f64) -> f64 {
    tol * (1.0 + if bound.is_finite() { bound.abs() } else { 0.0 })
}

fn check(kind: CheckKind, name: String, value: f64, lo: f64, hi: f64, tol: f64) -> Check {
    let holds = value.is_finite() && value >= lo - scaled(tol, lo) && value <= hi + scaled(tol, hi);
    Check {
        kind,
        name,
        value,
        lo,
        hi,
        holds,
    }
}

/// Grid points of `[a, b]` closer than this are merged into one.
fn grid_merge(a: f64, b: f64) -> f64 {
    1e-12 * (1.0 + (b - a).abs())
}

/// The verification grid: `n` uniform cells plus the breakpoints.
fn grid(traj: &dyn Trajectory, n: usize) -> Vec<f64> {
    let (a, b) = (traj.t0(), traj.tf());
    let n = n.max(2);
    let mut g: Vec<f64> = (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect();
    g.extend(
        traj.breakpoints()
            .into_iter()
            .filter(|t| t.is_finite() && *t > a && *t < b),
    );
    g.sort_by(f64::total_cmp);
    let eps = grid_merge(a, b);
    g.dedup_by(|x, y| (*x - *y).abs() <= eps);
    g
}

/// Root of `f` in `[a, b]` where `f(a)` and `f(b)` have opposite signs
/// (inside = `<= 0`), by bisection to machine precision of `t`.
fn bisect(mut f: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, fa: f64) -> f64 {
    let inside_a = fa <= 0.0;
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if (f(m) <= 0.0) == inside_a {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// Golden-section search for the minimum of `f` on `[a, b]`; returns
/// `(t, f(t))`.
fn golden_min(mut f: impl FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (a, b);
    let mut c = hi - r * (hi - lo);
    let mut d = lo + r * (hi - lo);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
        if fc < fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - r * (hi - lo);
            fc = f(c);
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + r * (hi - lo);
            fd = f(d);
        }
        if hi - lo <= 1e-13 * (1.0 + hi.abs()) {
            break;
        }
    }
    if fc < fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

/// Whether `f`, positive at both ends of `[a, b]`, may reach 0 inside:
/// the parabola through the ends and the midpoint (exact for a quadratic
/// `f`, e.g. a disk's set function along a straight cell) dips below a
/// quarter of the smaller end value, or the midpoint is not above it. One
/// evaluation instead of a golden-section search per cell: 500 overlapping
/// CETSP disks ran one in nearly every cell.
fn may_dip(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, fa: f64, fb: f64) -> bool {
    let fm = f(0.5 * (a + b));
    let low = fa.min(fb);
    if fm <= low {
        return true;
    }
    // f(s) = fa + s (fb - fa) + c s (s - 1) on s ∈ [0, 1], c = 2(fa + fb) - 4 fm.
    let c = 2.0 * (fa + fb) - 4.0 * fm;
    if c <= 0.0 {
        return false;
    }
    let s = (0.5 - (fb - fa) / (2.0 * c)).clamp(0.0, 1.0);
    let min = fa + s * (fb - fa) + c * s * (s - 1.0);
    min < 0.25 * low
}

/// Inside intervals of `{ t : phi(t) <= 0 }` on the grid, exact to the
/// bisection tolerance. `phi` is normalised, so a dip search is done in
/// cells whose end values are both below `dip_below`.
fn inside_intervals(
    mut phi: impl FnMut(f64) -> f64,
    grid: &[f64],
    dip_below: f64,
) -> Vec<(f64, f64)> {
    let vals: Vec<f64> = grid.iter().map(|&t| phi(t)).collect();
    let mut out = Vec::new();
    let mut start: Option<f64> = if vals[0] <= 0.0 { Some(grid[0]) } else { None };
    for k in 0..grid.len() - 1 {
        let (a, b, fa, fb) = (grid[k], grid[k + 1], vals[k], vals[k + 1]);
        let ia = fa <= 0.0;
        let ib = fb <= 0.0;
        if ia != ib {
            let r = bisect(&mut phi, a, b, fa);
            if ia {
                if let Some(s) = start.take() {
                    out.push((s, r));
                }
            } else {
                start = Some(r);
            }
        } else if !ia && fa.min(fb) < dip_below && may_dip(&mut phi, a, b, fa, fb) {
            // Both outside: a hidden dip inside the cell?
            let (tm, fm) = golden_min(&mut phi, a, b);
            if fm <= 0.0 {
                let r1 = bisect(&mut phi, a, tm, fa);
                let r2 = bisect(&mut phi, tm, b, fm);
                if r2 > r1 {
                    out.push((r1, r2));
                }
            }
        } else if ia && fa.max(fb) > -dip_below && may_dip(|t| -phi(t), a, b, -fa, -fb) {
            // Both inside: a hidden excursion outside?
            let (tm, fm) = golden_min(|t| -phi(t), a, b);
            if -fm > 0.0 {
                let r1 = bisect(&mut phi, a, tm, fa);
                let r2 = bisect(&mut phi, tm, b, -fm);
                if r2 > r1 {
                    if let Some(s) = start.take() {
                        out.push((s, r1));
                    }
                    start = Some(r2);
                }
            }
        }
    }
    if let Some(s) = start {
        out.push((s, *grid.last().unwrap_or(&s)));
    }
    out
}

fn clip(iv: &[(f64, f64)], w: Option<(f64, f64)>) -> Vec<(f64, f64)> {
    match w {
        None => iv.to_vec(),
        Some((ta, tb)) => iv
            .iter()
            .filter_map(|&(a, b)| {
                let (a, b) = (a.max(ta), b.min(tb));
                (b > a).then_some((a, b))
            })
            .collect(),
    }
}

/// Composite 5-point Gauss–Legendre of `f` over `[a, b]` split at `cuts`.
pub(crate) fn quad(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, cells: usize) -> f64 {
    if b <= a {
        return 0.0;
    }
    let n = cells.max(1);
    let h = (b - a) / n as f64;
    let mut s = 0.0;
    for k in 0..n {
        let c = a + (k as f64 + 0.5) * h;
        for (x, w) in GAUSS5_X.iter().zip(GAUSS5_W) {
            s += w * f(c + 0.5 * h * x);
        }
    }
    0.5 * h * s
}

/// A replay whose relative drift stays below this is the answer itself.
const SAME_REPLAY: f64 = 1e-11;

/// How many times the tolerance, and the sum of the grid cells' own
/// errors, the drift of a replay from `t0` must be for the dynamics to be
/// judged cell by cell (an unstable plant).
const AMPLIFIED: f64 = 100.0;

/// Classical RK4 steps of the dynamics from `(a, x)` to `b`, with the
/// controls (and statics) read from a trajectory; the buffers are reused. Stage times are nudged inside
/// `(a, b)` so a control jump at a breakpoint is seen from the correct side.
/// The grid merges points closer than `merge`, so a phase boundary can sit
/// up to `merge` inside the cell (a dwell the solver shrank to ~1e-9): the
/// nudge steps past that sliver too, or the first stage reads the shrunk
/// phase's control for the whole cell.
struct Rk4 {
    /// The phase point of a stage.
    v: Vec<f64>,
    /// The four stage derivatives.
    ks: [Vec<f64>; 4],
    /// A state being stepped ([`Replayed`]).
    x: Vec<f64>,
}

impl Rk4 {
    fn new(nx: usize, nv: usize) -> Rk4 {
        Rk4 {
            v: vec![0.0; nv],
            ks: std::array::from_fn(|_| vec![0.0; nx]),
            x: vec![0.0; nx],
        }
    }

    fn step(
        &mut self,
        problem: &Problem,
        traj: &dyn Trajectory,
        x: &mut [f64],
        (a, b): (f64, f64),
        merge: f64,
    ) -> Result<(), EvalError> {
        let nx = x.len();
        let nv = self.v.len();
        let h = b - a;
        if h <= 0.0 {
            return Ok(());
        }
        let nudge = (1e-9 * h).max(2.0 * merge).min(0.25 * h);
        let stages = [
            (a + nudge, 0.0),
            (a + 0.5 * h, 0.5),
            (a + 0.5 * h, 0.5),
            (b - nudge, 1.0),
        ];
        let (lo, hi) = (traj.t0(), traj.tf());
        for (s, &(ts, c)) in stages.iter().enumerate() {
            traj.point(ts.clamp(lo.min(hi), hi.max(lo)), &mut self.v);
            for (i, &xi) in x.iter().enumerate() {
                let base = if s == 0 { 0.0 } else { self.ks[s - 1][i] };
                self.v[i] = xi + c * h * base;
            }
            self.v[nv - 1] = a + c * h;
            problem
                .dynamics
                .kernel
                .eval(&self.v, &problem.dynamics.params, &mut self.ks[s])?;
        }
        let ks = &self.ks;
        for i in 0..nx {
            x[i] += h / 6.0 * (ks[0][i] + 2.0 * ks[1][i] + 2.0 * ks[2][i] + ks[3][i]);
        }
        Ok(())
    }
}

/// The trajectory the answer's controls produce: the states of an RK4
/// integration of the controls from `x(t0)` at the verification grid's
/// points, continued between them by one RK4 step from the point before;
/// controls and statics are the answer's. Set membership, functionals and
/// integrals judged on it are the ones the controls achieve (a route whose
/// collocated states touch a city while its controls pass beside it does
/// not visit the city).
struct Replayed<'a> {
    base: &'a dyn Trajectory,
    problem: &'a Problem,
    grid: &'a [f64],
    /// `grid.len() × nx` states.
    states: Vec<f64>,
    merge: f64,
    rk4: std::cell::RefCell<Rk4>,
}

impl Trajectory for Replayed<'_> {
    fn t0(&self) -> f64 {
        self.base.t0()
    }
    fn tf(&self) -> f64 {
        self.base.tf()
    }
    fn point(&self, t: f64, v: &mut [f64]) {
        let nx = self.problem.nx();
        let k = self
            .grid
            .partition_point(|&g| g <= t)
            .saturating_sub(1)
            .min(self.grid.len() - 1);
        let rk4 = &mut *self.rk4.borrow_mut();
        let mut x = std::mem::take(&mut rk4.x);
        x.copy_from_slice(&self.states[k * nx..(k + 1) * nx]);
        let a = self.grid[k];
        if t > a
            && rk4
                .step(self.problem, self.base, &mut x, (a, t), self.merge)
                .is_err()
        {
            x.fill(f64::NAN);
        }
        self.base.point(t, v);
        v[..nx].copy_from_slice(&x);
        rk4.x = x;
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.base.breakpoints()
    }
}

/// What a trajectory does with the sets: every member's inside intervals
/// (clipped to its window) and, per forbidden member, its least set
/// function within the window.
struct Membership {
    intervals: Vec<Vec<Vec<(f64, f64)>>>,
    /// `(family, member, least phi)` of forbidden members.
    forbidden: Vec<(usize, usize, f64)>,
}

/// `only`: judge only these members (the others get no intervals).
fn membership(
    problem: &Problem,
    ctx: &mut Ctx,
    g: &[f64],
    only: Option<&[(usize, usize)]>,
) -> Result<Membership, EvalError> {
    let nv = problem.nv();
    let (t0, tf) = (ctx.traj.t0(), ctx.traj.tf());
    let mut phi_err: Option<EvalError> = None;
    let mut intervals: Vec<Vec<Vec<(f64, f64)>>> = Vec::new();
    let mut forbidden = Vec::new();
    // The trajectory at the grid points, interpolated once for all members
    // (500 overlapping CETSP disks spent 17 s re-interpolating it).
    let mut table: Vec<f64> = Vec::new();
    if !problem.sets.is_empty() {
        table.reserve(g.len() * nv);
        for &t in g {
            table.extend_from_slice(ctx.at(t));
        }
    }
    for (fi, fam) in problem.sets.iter().enumerate() {
        let mut per = Vec::new();
        for (mi, m) in fam.members.iter().enumerate() {
            if only.is_some_and(|o| !o.contains(&(fi, mi))) {
                per.push(Vec::new());
                continue;
            }
            let mut phi = |t: f64| {
                let v = match g.binary_search_by(|x| x.total_cmp(&t)) {
                    Ok(k) => &table[k * nv..(k + 1) * nv],
                    Err(_) => ctx.at(t),
                };
                let mut o = [0.0];
                match fam.phi.eval(v, &m.params, &mut o) {
                    Ok(()) if o[0].is_finite() => o[0],
                    Ok(()) => f64::INFINITY,
                    Err(e) => {
                        phi_err.get_or_insert(e);
                        f64::INFINITY
                    }
                }
            };
            let iv = inside_intervals(&mut phi, g, 1.0);
            let iv = clip(&iv, m.window);
            if fam.role == SetRole::Forbidden {
                // Deepest penetration (min phi) within the window.
                let (wa, wb) = m.window.unwrap_or((t0, tf));
                let mut worst = f64::INFINITY;
                for k in 0..g.len() - 1 {
                    let (a, b) = (g[k].max(wa), g[k + 1].min(wb));
                    if b < a {
                        continue;
                    }
                    let (fa, fb) = (phi(a), phi(b));
                    worst = worst.min(fa).min(fb);
                    if fa.min(fb) < 1.0 && b > a {
                        worst = worst.min(golden_min(&mut phi, a, b).1);
                    }
                }
                forbidden.push((fi, mi, worst));
            }
            per.push(iv);
        }
        intervals.push(per);
    }
    if let Some(e) = phi_err {
        return Err(e);
    }
    Ok(Membership {
        intervals,
        forbidden,
    })
}

/// The exact values of the problem's functionals from the inside intervals.
fn functionals(
    problem: &Problem,
    ctx: &mut Ctx,
    intervals: &[Vec<Vec<(f64, f64)>>],
    cells: usize,
) -> Result<Vec<f64>, EvalError> {
    let (t0, tf) = (ctx.traj.t0(), ctx.traj.tf());
    let mut one = [0.0];
    let mut fvals = Vec::with_capacity(problem.functionals.len());
    for f in &problem.functionals {
        let iv = &intervals[f.family][f.member];
        let tot: f64 = iv.iter().map(|(a, b)| b - a).sum();
        let val = match &f.kind {
            FunctionalKind::TimeOnTask => tot,
            FunctionalKind::Walk => {
                if tot > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            FunctionalKind::Degree => {
                // Each interval end strictly inside (t0, tf) is a crossing.
                let eps = 1e-12 * (1.0 + (tf - t0).abs());
                iv.iter()
                    .map(|&(a, b)| (a > t0 + eps) as usize + (b < tf - eps) as usize)
                    .sum::<usize>() as f64
            }
            FunctionalKind::Return(rate) => {
                let mut s = 0.0;
                for &(a, b) in iv {
                    let n = ((b - a) / (tf - t0) * cells as f64).ceil() as usize;
                    let mut err = None;
                    s += quad(
                        |t| match ctx.scalar(rate, t, &mut one) {
                            Ok(()) => one[0],
                            Err(e) => {
                                err.get_or_insert(e);
                                0.0
                            }
                        },
                        a,
                        b,
                        n.max(4),
                    );
                    if let Some(e) = err {
                        return Err(e);
                    }
                }
                s
            }
        };
        fvals.push(val);
    }
    Ok(fvals)
}

/// The problem's integrals by Gauss quadrature on every grid cell.
fn integrals(problem: &Problem, ctx: &mut Ctx, g: &[f64]) -> Result<Vec<f64>, EvalError> {
    let mut one = [0.0];
    let mut qvals = Vec::with_capacity(problem.integrals.len());
    for (_, q) in &problem.integrals {
        let mut s = 0.0;
        let mut err = None;
        for k in 0..g.len() - 1 {
            s += quad(
                |t| match ctx.scalar(q, t, &mut one) {
                    Ok(()) => one[0],
                    Err(e) => {
                        err.get_or_insert(e);
                        0.0
                    }
                },
                g[k],
                g[k + 1],
                1,
            );
        }
        if let Some(e) = err {
            return Err(e);
        }
        qvals.push(s);
    }
    Ok(qvals)
}

#[allow(clippy::needless_range_loop)] // parallel arrays indexed together
/// Verifies `traj` (with statics `p` already inside its points) against the
/// exact definitions of `problem`.
pub fn verify(
    problem: &Problem,
    traj: &dyn Trajectory,
    tol: &Tolerances,
) -> Result<Report, EvalError> {
    let nx = problem.nx();
    let nu = problem.nu();
    let np = problem.np();
    let nv = problem.nv();
    let mut ctx = Ctx {
        traj,
        v: vec![0.0; nv],
    };
    let g = grid(traj, tol.grid);
    let (t0, tf) = (traj.t0(), traj.tf());
    let mut checks = Vec::new();

    // Set membership: every family member's inside intervals.
    let member = membership(problem, &mut ctx, &g, None)?;
    for &(fi, mi, worst) in &member.forbidden {
        checks.push(check(
            CheckKind::Outside {
                family: fi,
                member: mi,
            },
            format!("outside {}", problem.sets[fi].member_name(mi)),
            worst,
            -tol.forbidden,
            f64::INFINITY,
            0.0,
        ));
    }

    // Visits (cities only).
    let mut visits = Vec::new();
    for (fi, fam) in problem.sets.iter().enumerate() {
        if fam.role != SetRole::City {
            continue;
        }
        for (mi, iv) in member.intervals[fi].iter().enumerate() {
            for &(a, b) in iv {
                visits.push(Visit {
                    family: fi,
                    member: mi,
                    enter: a,
                    exit: b,
                });
            }
        }
    }
    visits.sort_by(|a, b| a.enter.total_cmp(&b.enter));

    let fvals = functionals(problem, &mut ctx, &member.intervals, tol.grid)?;
    let qvals = integrals(problem, &mut ctx, &g)?;

    // Bounds and path constraints on the grid.
    let mut worst_x = vec![(f64::INFINITY, f64::NEG_INFINITY); nx];
    let mut worst_u = vec![(f64::INFINITY, f64::NEG_INFINITY); nu];
    let mut worst_path: Vec<Vec<(f64, f64)>> = problem
        .path
        .iter()
        .map(|p| vec![(f64::INFINITY, f64::NEG_INFINITY); p.lo.len()])
        .collect();
    for &t in &g {
        let v = ctx.at(t).to_vec();
        for i in 0..nx {
            worst_x[i].0 = worst_x[i].0.min(v[i]);
            worst_x[i].1 = worst_x[i].1.max(v[i]);
        }
        for i in 0..nu {
            worst_u[i].0 = worst_u[i].0.min(v[nx + i]);
            worst_u[i].1 = worst_u[i].1.max(v[nx + i]);
        }
        for (pi, p) in problem.path.iter().enumerate() {
            let mut out = vec![0.0; p.lo.len()];
            p.g.kernel.eval(&v, &p.g.params, &mut out)?;
            for (k, &o) in out.iter().enumerate() {
                let w = &mut worst_path[pi][k];
                w.0 = w.0.min(o);
                w.1 = w.1.max(o);
            }
        }
    }
    let mut range_checks =
        |kind: &dyn Fn(bool) -> CheckKind, name: &str, (mn, mx): (f64, f64), lo: f64, hi: f64| {
            if lo.is_finite() {
                checks.push(check(
                    kind(false),
                    format!("{name} >= lo"),
                    mn,
                    lo,
                    f64::INFINITY,
                    tol.constraint,
                ));
            }
            if hi.is_finite() {
                checks.push(check(
                    kind(true),
                    format!("{name} <= hi"),
                    mx,
                    f64::NEG_INFINITY,
                    hi,
                    tol.constraint,
                ));
            }
        };
    for (i, s) in problem.states.iter().enumerate() {
        let kind = |upper| CheckKind::StateBound { state: i, upper };
        range_checks(&kind, &s.name, worst_x[i], s.lo, s.hi);
    }
    for (i, s) in problem.controls.iter().enumerate() {
        let kind = |upper| CheckKind::ControlBound { control: i, upper };
        range_checks(&kind, &s.name, worst_u[i], s.lo, s.hi);
    }
    for (pi, p) in problem.path.iter().enumerate() {
        for k in 0..p.lo.len() {
            let name = p
                .names
                .get(k)
                .cloned()
                .unwrap_or_else(|| format!("path {pi}.{k}"));
            let kind = |upper| CheckKind::Path {
                constraint: pi,
                row: k,
                upper,
            };
            range_checks(&kind, &name, worst_path[pi][k], p.lo[k], p.hi[k]);
        }
    }

    // Dynamics: RK4 of the controls from x(t0), against the states.
    let merge = grid_merge(t0, tf);
    let mut rk4 = Rk4::new(nx, nv);
    let mut xi: Vec<f64> = ctx.at(t0)[..nx].to_vec();
    let mut replay = Vec::with_capacity(g.len() * nx);
    replay.extend_from_slice(&xi);
    let mut xscale = vec![1.0f64; nx];
    let mut worst_dyn = 0.0f64;
    for k in 0..g.len() - 1 {
        rk4.step(problem, traj, &mut xi, (g[k], g[k + 1]), merge)?;
        replay.extend_from_slice(&xi);
        let xs = &ctx.at(g[k + 1])[..nx];
        for i in 0..nx {
            xscale[i] = xscale[i].max(xs[i].abs());
            worst_dyn = worst_dyn.max((xi[i] - xs[i]).abs() / xscale[i]);
        }
    }
    // An unstable plant (x' = x + u over 20 time units) multiplies any
    // rounding by e^20: one integration from t0 rejects every answer. When
    // the drift is a hundred times the tolerance, each grid cell is also
    // integrated alone from the answer's state; when those cells' errors
    // add up to within the tolerance and to a hundredth of the drift, the
    // drift is the plant's, not the answer's: the dynamics are judged by
    // that sum, and what the controls achieve by the restarted replay. (A
    // cell's velocity error carried into the position over the horizon,
    // x'' = -x + u over pi, stays the answer's error.)
    let mut amplified = false;
    let mut worst_dyn_restarted = worst_dyn;
    if worst_dyn > AMPLIFIED * tol.dynamics {
        let mut restarted = Vec::with_capacity(g.len() * nx);
        restarted.extend_from_slice(&replay[..nx]);
        let mut local_sum = 0.0f64;
        let mut xl = vec![0.0; nx];
        for k in 0..g.len() - 1 {
            xl.copy_from_slice(&ctx.at(g[k])[..nx]);
            rk4.step(problem, traj, &mut xl, (g[k], g[k + 1]), merge)?;
            restarted.extend_from_slice(&xl);
            let xs = &ctx.at(g[k + 1])[..nx];
            local_sum += (0..nx)
                .map(|i| (xl[i] - xs[i]).abs() / xscale[i])
                .fold(0.0, f64::max);
        }
        amplified = local_sum <= tol.dynamics && worst_dyn > AMPLIFIED * local_sum;
        if amplified {
            replay = restarted;
            xi.copy_from_slice(&replay[replay.len() - nx..]);
            worst_dyn_restarted = local_sum;
        }
    }
    let dyn_name = if amplified {
        format!(
            "dynamics (RK4 of controls vs states, relative, restarted at every grid point: \
             the plant amplifies a replay from t0 to {worst_dyn:.3e})"
        )
    } else {
        "dynamics (RK4 of controls vs states, relative)".to_string()
    };
    checks.push(check(
        CheckKind::Dynamics,
        dyn_name,
        if amplified {
            worst_dyn_restarted
        } else {
            worst_dyn
        },
        0.0,
        tol.dynamics,
        0.0,
    ));

    // Endpoint with exact functionals and integrals.
    let vt0 = ctx.at(t0).to_vec();
    let vtf = ctx.at(tf).to_vec();
    let endpoint = |xf: &[f64], fv: &[f64], qv: &[f64]| {
        let mut e = Vec::with_capacity(problem.ne());
        e.push(t0);
        e.extend_from_slice(&vt0[..nx]);
        e.push(tf);
        e.extend_from_slice(xf);
        e.extend_from_slice(fv);
        e.extend_from_slice(qv);
        e.extend_from_slice(&vt0[nx + nu..nx + nu + np]);
        let ep = &problem.endpoint;
        let mut out = vec![0.0; ep.lo.len() + 1];
        ep.f.kernel.eval(&e, &ep.f.params, &mut out).map(|()| out)
    };
    let out = endpoint(&vtf[..nx], &fvals, &qvals)?;

    // What the controls achieve: membership, functionals and integrals of
    // the re-integrated trajectory (the answer's states may touch a city
    // its controls pass beside, or a chattering control may earn an
    // integral the states only collect at the nodes).
    let ep = &problem.endpoint;
    // A replay that reproduces the answer's states at every grid point to
    // rounding (integrators under a zero-order hold: CETSP's 500 disks) has
    // the answer's functionals: not judged twice.
    let judged = (!problem.functionals.is_empty() || !problem.integrals.is_empty())
        && worst_dyn > SAME_REPLAY;
    let mut shifts = Vec::new();
    let replayed_values = if judged {
        let replayed = Replayed {
            base: traj,
            problem,
            grid: &g,
            states: replay,
            merge,
            rk4: std::cell::RefCell::new(Rk4::new(nx, nv)),
        };
        let mut rctx = Ctx {
            traj: &replayed,
            v: vec![0.0; nv],
        };
        // Only the members the functionals are on (the replay judges
        // functionals; forbidden sets are the answer's to keep out of).
        let on: Vec<(usize, usize)> = problem
            .functionals
            .iter()
            .map(|f| (f.family, f.member))
            .collect();
        let rm = membership(problem, &mut rctx, &g, Some(&on))?;
        let fr = functionals(problem, &mut rctx, &rm.intervals, tol.grid)?;
        let qr = integrals(problem, &mut rctx, &g)?;
        // Per member whose functional the replay changes: how far the
        // replay lies outside the answer while the answer is inside.
        for (k, f) in problem.functionals.iter().enumerate() {
            let key = (f.family, f.member);
            if (fr[k] - fvals[k]).abs() <= 1e-12 * (1.0 + fvals[k].abs())
                || shifts.iter().any(|(m, _)| *m == key)
            {
                continue;
            }
            let fam = &problem.sets[f.family];
            let params = &fam.members[f.member].params;
            let mut times = Vec::new();
            for &(a, b) in &member.intervals[f.family][f.member] {
                times.extend([a, 0.5 * (a + b), b]);
                let lo = g.partition_point(|&t| t < a);
                times.extend(g[lo..].iter().take_while(|&&t| t <= b));
            }
            let mut shift = f64::NEG_INFINITY;
            let (mut pc, mut pr) = ([0.0], [0.0]);
            for t in times {
                let vc = ctx.at(t).to_vec();
                let vr = rctx.at(t);
                if fam.phi.eval(&vc, params, &mut pc).is_ok()
                    && fam.phi.eval(vr, params, &mut pr).is_ok()
                    && (pr[0] - pc[0]).is_finite()
                {
                    shift = shift.max(pr[0] - pc[0]);
                }
            }
            if shift > 0.0 {
                shifts.push((key, shift));
            }
        }
        Some((fr, qr))
    } else {
        None
    };
    let (fr, qr) = replayed_values
        .as_ref()
        .map_or((&fvals, &qvals), |(f, q)| (f, q));
    // The objective the controls achieve: the final state re-integrated.
    let out_r = endpoint(&xi, fr, qr)?;
    checks.push(check(
        CheckKind::Achieved,
        "objective achieved by the re-integrated controls (relative difference)".into(),
        (out_r[0] - out[0]).abs() / (1.0 + out[0].abs()),
        0.0,
        tol.objective,
        0.0,
    ));
    let rows_r = if judged {
        // The final state is the answer's here: its drift is the dynamics
        // check's to judge, at the dynamics tolerance.
        Some(endpoint(&vtf[..nx], fr, qr)?)
    } else {
        None
    };
    for k in 0..ep.lo.len() {
        let name = ep
            .names
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("endpoint {k}"));
        let own = check(
            CheckKind::Endpoint { row: k },
            name.clone(),
            out[k + 1],
            ep.lo[k],
            ep.hi[k],
            tol.constraint,
        );
        let holds = own.holds;
        checks.push(own);
        // Only where the replay changes a row the answer meets: otherwise
        // the row's own check says all there is (and its repair is the
        // answer's, not the mesh's).
        if let Some(r) = rows_r
            .as_ref()
            .filter(|r| holds && (r[k + 1] - out[k + 1]).abs() > 1e-12 * (1.0 + out[k + 1].abs()))
        {
            checks.push(check(
                CheckKind::Replayed { row: k },
                format!("{name} (re-integrated controls)"),
                r[k + 1],
                ep.lo[k],
                ep.hi[k],
                tol.replay,
            ));
        }
    }
    let verified = out[0].is_finite() && checks.iter().all(|c| c.holds);
    Ok(Report {
        objective: out[0],
        functionals: fvals,
        integrals: qvals,
        visits,
        checks,
        verified,
        replay_shifts: shifts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Pattern;
    use crate::tgraph::*;
    use std::sync::Arc;

    type F = dyn Fn(&[f64], &[f64], &mut [f64]) + Send + Sync;
    /// A value-only kernel (the verifier never asks for derivatives).
    struct K(usize, usize, usize, Box<F>);
    impl PointFn for K {
        fn nin(&self) -> usize {
            self.0
        }
        fn nparam(&self) -> usize {
            self.1
        }
        fn nout(&self) -> usize {
            self.2
        }
        fn eval(&self, i: &[f64], p: &[f64], o: &mut [f64]) -> Result<(), EvalError> {
            (self.3)(i, p, o);
            Ok(())
        }
        fn jac_pattern(&self) -> Pattern {
            Pattern::new(self.2, self.0)
        }
        fn jac(&self, _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
            Ok(())
        }
        fn hess_pattern(&self) -> Pattern {
            Pattern::new(self.0, self.0)
        }
        fn hess(&self, _: &[f64], _: &[f64], _: &[f64], _: &mut [f64]) -> Result<(), EvalError> {
            Ok(())
        }
    }
    fn b(k: K, params: Vec<f64>) -> Bound {
        Bound {
            kernel: Arc::new(k),
            params,
        }
    }
    fn var(name: &str, lo: f64, hi: f64) -> Var {
        Var {
            name: name.into(),
            lo,
            hi,
        }
    }

    /// v = [x1, x2, w1, w2, t]; x' = w; a disk city family and a forbidden
    /// disk; endpoint [tf; T[1]] with T[1] >= tau.
    fn problem(tau: f64) -> Problem {
        let disk = |v: &[f64], p: &[f64], o: &mut [f64]| {
            o[0] = ((v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2)) / (p[2] * p[2]) - 1.0
        };
        let member = |c: [f64; 2], r: f64| Member {
            shape: None,
            index: 1,
            params: vec![c[0], c[1], r],
            window: None,
            geometry: None,
        };
        Problem {
            name: "line".into(),
            states: vec![var("x1", -10.0, 10.0), var("x2", -10.0, 10.0)],
            controls: vec![var("w1", -1.0, 1.0), var("w2", -1.0, 1.0)],
            statics: vec![],
            t0: (0.0, 0.0),
            tf: (0.0, 100.0),
            dynamics: b(
                K(5, 0, 2, Box::new(|v, _, o| o.copy_from_slice(&v[2..4]))),
                vec![],
            ),
            path: vec![],
            label: LabelMap::Explicit(b(
                K(5, 0, 2, Box::new(|v, _, o| o.copy_from_slice(&v[..2]))),
                vec![],
            )),
            label_names: vec!["l1".into(), "l2".into()],
            sets: vec![
                SetFamily {
                    name: "C".into(),
                    role: SetRole::City,
                    phi: Arc::new(K(5, 3, 1, Box::new(disk))),
                    members: vec![member([2.0, 0.0], 0.5)],
                    coords: vec![0, 1],
                    singleton: false,
                },
                SetFamily {
                    name: "F".into(),
                    role: SetRole::Forbidden,
                    phi: Arc::new(K(5, 3, 1, Box::new(disk))),
                    members: vec![member([2.0, 3.0], 1.0)],
                    coords: vec![0, 1],
                    singleton: false,
                },
            ],
            functionals: vec![
                Functional {
                    name: "T[C[1]]".into(),
                    kind: FunctionalKind::TimeOnTask,
                    family: 0,
                    member: 0,
                },
                Functional {
                    name: "D[C[1]]".into(),
                    kind: FunctionalKind::Degree,
                    family: 0,
                    member: 0,
                },
            ],
            integrals: vec![(
                "speed".into(),
                b(
                    K(5, 0, 1, Box::new(|v, _, o| o[0] = v[2].hypot(v[3]))),
                    vec![],
                ),
            )],
            endpoint: Endpoint {
                // e = [t0, x1, x2, tf, x1, x2, T, D, Q]
                f: b(
                    K(
                        9,
                        1,
                        2,
                        Box::new(|e, p, o| {
                            o[0] = e[3];
                            o[1] = e[6] - p[0];
                        }),
                    ),
                    vec![tau],
                ),
                lo: vec![0.0],
                hi: vec![f64::INFINITY],
                names: vec!["T[C[1]] >= tau[1]".into()],
            },
            hints: Hints::default(),
        }
    }

    /// x(t) = (t * speed, y), w = (speed_claimed, 0) on [0, 4].
    struct Line {
        speed: f64,
        claimed: f64,
        y: f64,
    }
    impl Trajectory for Line {
        fn t0(&self) -> f64 {
            0.0
        }
        fn tf(&self) -> f64 {
            4.0
        }
        fn point(&self, t: f64, v: &mut [f64]) {
            v.copy_from_slice(&[self.speed * t, self.y, self.claimed, 0.0, t]);
        }
        fn breakpoints(&self) -> Vec<f64> {
            vec![]
        }
    }

    #[test]
    fn straight_line_through_a_disk() {
        let p = problem(0.9);
        let tr = Line {
            speed: 1.0,
            claimed: 1.0,
            y: 0.0,
        };
        let r = verify(&p, &tr, &Tolerances::default()).unwrap();
        assert!(
            (r.functionals[0] - 1.0).abs() < 1e-12,
            "{:?}",
            r.functionals
        );
        assert_eq!(r.functionals[1], 2.0);
        assert!((r.integrals[0] - 4.0).abs() < 1e-12);
        assert_eq!(r.objective, 4.0);
        assert_eq!(r.visits.len(), 1);
        assert!((r.visits[0].enter - 1.5).abs() < 1e-12);
        assert!(r.verified, "{:?}", r.failures().collect::<Vec<_>>());
    }

    #[test]
    fn failures_are_reported() {
        // Dwell requirement not met: T = 1 < 1.5.
        let r = verify(
            &problem(1.5),
            &Line {
                speed: 1.0,
                claimed: 1.0,
                y: 0.0,
            },
            &Tolerances::default(),
        )
        .unwrap();
        assert!(!r.verified);
        let names: Vec<_> = r.failures().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["T[C[1]] >= tau[1]"]);
        // Controls that do not produce the states: the dynamics check fails.
        let r = verify(
            &problem(0.9),
            &Line {
                speed: 1.0,
                claimed: 0.8,
                y: 0.0,
            },
            &Tolerances::default(),
        )
        .unwrap();
        let names: Vec<_> = r.failures().map(|c| c.name.clone()).collect();
        assert_eq!(names, ["dynamics (RK4 of controls vs states, relative)"]);
        // Passing through the forbidden disk (y = 3 is its centre line),
        // and missing the city entirely (T = 0).
        let r = verify(
            &problem(0.9),
            &Line {
                speed: 1.0,
                claimed: 1.0,
                y: 3.0,
            },
            &Tolerances::default(),
        )
        .unwrap();
        let names: Vec<_> = r.failures().map(|c| c.name.clone()).collect();
        assert_eq!(names, ["outside F[1]", "T[C[1]] >= tau[1]"]);
        assert_eq!(r.functionals, vec![0.0, 0.0]);
    }

    #[test]
    fn membership_is_judged_on_what_the_controls_produce() {
        // States that cross the city at speed 1, controls that move at 0.3:
        // with the dynamics tolerance opened wide, the answer's own states
        // dwell 1 s in the disk, but the re-integrated controls end at
        // x = 1.2 and never reach it (x >= 1.5). The endpoint row holds on
        // the states and fails on the replay; the member's shift says how
        // far the replay lies outside while the answer is inside.
        let tol = Tolerances {
            dynamics: 10.0,
            ..Tolerances::default()
        };
        let line = Line {
            speed: 1.0,
            claimed: 0.3,
            y: 0.0,
        };
        let r = verify(&problem(0.9), &line, &tol).unwrap();
        assert!((r.functionals[0] - 1.0).abs() < 1e-12);
        let names: Vec<_> = r.failures().map(|c| c.name.clone()).collect();
        assert_eq!(names, ["T[C[1]] >= tau[1] (re-integrated controls)"]);
        let replayed = r
            .checks
            .iter()
            .find(|c| c.kind == CheckKind::Replayed { row: 0 })
            .unwrap();
        assert!((replayed.value - (0.0 - 0.9)).abs() < 1e-12);
        // phi_replay - phi_answer = 4 ((2 - 0.3 t)^2 - (2 - t)^2) inside the
        // answer's stay t in [1.5, 2.5], largest at t = 2.8 / 1.82.
        let ts: f64 = 2.8 / 1.82;
        let gap = 4.0 * ((2.0 - 0.3 * ts).powi(2) - (2.0 - ts).powi(2));
        assert_eq!(r.replay_shifts.len(), 1);
        let ((f, m), shift) = r.replay_shifts[0];
        assert_eq!((f, m), (0, 0));
        assert!((shift - gap).abs() < 1e-6, "{shift} against {gap}");
        // Controls that do produce the states: the replay agrees, no shift.
        let exact = Line {
            speed: 1.0,
            claimed: 1.0,
            y: 0.0,
        };
        let r = verify(&problem(0.9), &exact, &tol).unwrap();
        assert!(r.verified);
        assert!(r.replay_shifts.is_empty());
        assert!(!r
            .checks
            .iter()
            .any(|c| matches!(c.kind, CheckKind::Replayed { .. })));
    }

    #[test]
    fn intervals_find_crossings_and_hidden_dips() {
        // phi(t) = (t - 0.5)^2 / 0.01 - 1 is inside on [0.4, 0.6].
        let phi = |t: f64| (t - 0.5) * (t - 0.5) / 0.01 - 1.0;
        let g: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
        let iv = inside_intervals(phi, &g, 1.0);
        assert_eq!(iv.len(), 1);
        assert!((iv[0].0 - 0.4).abs() < 1e-12 && (iv[0].1 - 0.6).abs() < 1e-12);
        // A dip entirely between two grid points: inside on [0.52, 0.58].
        let phi = |t: f64| (t - 0.55) * (t - 0.55) / 0.0009 - 1.0;
        let iv = inside_intervals(phi, &g, 10.0);
        assert_eq!(iv.len(), 1, "{iv:?}");
        assert!((iv[0].0 - 0.52).abs() < 1e-9 && (iv[0].1 - 0.58).abs() < 1e-9);
        // Starting inside, leaving and re-entering.
        let phi = |t: f64| 0.5 - (2.0 * std::f64::consts::PI * t).cos();
        let iv = inside_intervals(phi, &g, 1.0);
        // inside where cos(2πt) >= 0.5: [0, 1/6] and [5/6, 1].
        assert_eq!(iv.len(), 2, "{iv:?}");
        assert!((iv[0].1 - 1.0 / 6.0).abs() < 1e-12);
        assert!((iv[1].0 - 5.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn dip_prefilter_keeps_quadratic_dips_and_drops_rises() {
        // A dip to -0.01 between ends at 1 and 2 (vertex off-centre).
        let f = |t: f64| 3.01 * (t - 0.4) * (t - 0.4) / 0.36 - 0.01;
        let (fa, fb) = (f(0.0), f(1.0));
        assert!(fa > 0.0 && fb > 0.0);
        assert!(may_dip(f, 0.0, 1.0, fa, fb));
        // Convex and rising from its lower end: no dip.
        let g = |t: f64| 1.0 + 0.5 * t * t;
        assert!(!may_dip(g, 0.0, 1.0, g(0.0), g(1.0)));
        // A midpoint below both ends is always searched.
        let m = |t: f64| 1.0 + 0.2 * (t - 0.5) * (t - 0.5);
        assert!(may_dip(m, 0.0, 1.0, m(0.0), m(1.0)));
        // Monotone across the cell.
        let h = |t: f64| 1.0 + t;
        assert!(!may_dip(h, 0.0, 1.0, 1.0, 2.0));
        // A hump (concave): no dip.
        let k = |t: f64| 1.0 + t * (1.0 - t);
        assert!(!may_dip(k, 0.0, 1.0, 1.0, 1.0));
    }

    #[test]
    fn windows_clip_intervals() {
        let iv = vec![(0.0, 1.0), (2.0, 3.0)];
        assert_eq!(clip(&iv, Some((0.5, 2.5))), vec![(0.5, 1.0), (2.0, 2.5)]);
        assert_eq!(clip(&iv, Some((1.2, 1.8))), vec![]);
    }

    #[test]
    fn gauss_quadrature_is_exact_for_polynomials() {
        let q = quad(|t| t.powi(9), 0.0, 2.0, 1);
        assert!((q - 2f64.powi(10) / 10.0).abs() < 1e-10);
    }
}
