//! Where a solve's wall time goes (issue 20 item 4): a fixed table of
//! [`Phase`]s, each with the time spent in it and how many times it ran,
//! filled where the work happens (the strategies: order search, guess,
//! NLP solves, repairs, verification; the pipeline: presolve, order
//! moves, polish, judgement; the front door: writing the files).
//!
//! Phases do not nest: every measured interval belongs to one phase, so
//! their sum is at most the wall time and the rest is printed as `other`
//! (model building, mesh-error estimates, bookkeeping).

use std::time::{Duration, Instant};

/// One kind of work of a solve, in pipeline order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Phase {
    /// Hints read off the kernels, presolve, strategy choice.
    Presolve,
    /// Obstacle-aware leg costs between the surrogate points (the
    /// visibility graph of the plane tour search).
    Surrogate,
    /// The visiting order: the plane's tour search (or orienteering), the
    /// time-aware schedule, the cell choice; the space order in other
    /// dimensions; waypoints of a given order.
    Orders,
    /// The guess trajectory along the order (insets, routes, timeline).
    Guess,
    /// NLP solves of the first attempt (sequenced) or of the continuation
    /// (direct smoothing widths, the first mesh).
    Nlp,
    /// The SQP's second opinion after an interior point that did not give
    /// a verified converged answer ([`crate::Algorithm::Auto`]).
    Fallback,
    /// NLP re-solves after a failed verification: sequenced margin and
    /// mesh repairs, direct shortfall corrections and mesh passes.
    Repair,
    /// Exact verification of each NLP answer.
    Verify,
    /// `--improve`: neighbouring orders re-solved (everything inside).
    Improve,
    /// `--polish`: the direct polish (everything inside).
    Polish,
    /// The answer of a reformulated job judged on the model as written.
    Judge,
    /// Writing `solution.json`, `trajectory.csv` and `route.svg`.
    Write,
}

impl Phase {
    /// Every phase, in pipeline order.
    pub const ALL: [Phase; 12] = [
        Phase::Presolve,
        Phase::Surrogate,
        Phase::Orders,
        Phase::Guess,
        Phase::Nlp,
        Phase::Fallback,
        Phase::Repair,
        Phase::Verify,
        Phase::Improve,
        Phase::Polish,
        Phase::Judge,
        Phase::Write,
    ];

    /// The key in `solution.json` and the word in the log line.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Presolve => "presolve",
            Phase::Surrogate => "surrogate",
            Phase::Orders => "orders",
            Phase::Guess => "guess",
            Phase::Nlp => "nlp",
            Phase::Fallback => "fallback",
            Phase::Repair => "repair",
            Phase::Verify => "verify",
            Phase::Improve => "improve",
            Phase::Polish => "polish",
            Phase::Judge => "judge",
            Phase::Write => "write",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Time and count per [`Phase`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    spent: [(Duration, usize); Phase::ALL.len()],
}

impl Timings {
    /// Adds one run of `phase` that took `d`.
    pub fn add(&mut self, phase: Phase, d: Duration) {
        let e = &mut self.spent[phase.index()];
        e.0 += d;
        e.1 += 1;
    }

    /// Adds one run of `phase` from `since` to now; returns now (the start
    /// of whatever comes next).
    pub fn since(&mut self, phase: Phase, since: Instant) -> Instant {
        let now = Instant::now();
        self.add(phase, now.saturating_duration_since(since));
        now
    }

    /// Runs `f` as one run of `phase`.
    pub fn time<T>(&mut self, phase: Phase, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let r = f();
        self.since(phase, t);
        r
    }

    /// Adds every phase of `other`.
    pub fn merge(&mut self, other: &Timings) {
        for (a, b) in self.spent.iter_mut().zip(&other.spent) {
            a.0 += b.0;
            a.1 += b.1;
        }
    }

    /// Time and count of `phase` (zero when it never ran).
    pub fn get(&self, phase: Phase) -> (Duration, usize) {
        self.spent[phase.index()]
    }

    /// The phases that ran, in pipeline order, with their time and count.
    pub fn iter(&self) -> impl Iterator<Item = (Phase, Duration, usize)> + '_ {
        Phase::ALL
            .iter()
            .map(|&p| (p, self.spent[p.index()].0, self.spent[p.index()].1))
            .filter(|e| e.2 > 0)
    }

    /// Sum over all phases.
    pub fn total(&self) -> Duration {
        self.spent.iter().map(|e| e.0).sum()
    }

    /// The log line: each phase's seconds (and count when it ran more than
    /// once) with its share of `wall`, then the unmeasured rest as `other`.
    pub fn line(&self, wall: Duration) -> String {
        let w = wall.as_secs_f64();
        let share = |d: Duration| {
            if w > 0.0 {
                100.0 * d.as_secs_f64() / w
            } else {
                0.0
            }
        };
        let mut parts: Vec<String> = self
            .iter()
            .map(|(p, d, n)| {
                let count = if n > 1 {
                    format!(" ×{n}")
                } else {
                    String::new()
                };
                format!(
                    "{} {:.2} s{count} ({:.0}%)",
                    p.name(),
                    d.as_secs_f64(),
                    share(d)
                )
            })
            .collect();
        let other = wall.saturating_sub(self.total());
        parts.push(format!(
            "other {:.2} s ({:.0}%)",
            other.as_secs_f64(),
            share(other)
        ));
        format!("time: {w:.2} s = {}", parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_are_in_pipeline_order_and_named_once() {
        for (k, p) in Phase::ALL.iter().enumerate() {
            assert_eq!(p.index(), k);
        }
        let names: std::collections::HashSet<_> = Phase::ALL.iter().map(|p| p.name()).collect();
        assert_eq!(names.len(), Phase::ALL.len());
    }

    #[test]
    fn adds_merges_and_prints_the_rest_as_other() {
        let mut t = Timings::default();
        t.add(Phase::Nlp, Duration::from_millis(300));
        t.add(Phase::Nlp, Duration::from_millis(200));
        t.add(Phase::Presolve, Duration::from_millis(100));
        let x = t.time(Phase::Verify, || 7);
        assert_eq!(x, 7);
        let mut u = Timings::default();
        u.add(Phase::Orders, Duration::from_millis(100));
        t.merge(&u);
        assert_eq!(t.get(Phase::Nlp), (Duration::from_millis(500), 2));
        assert_eq!(t.get(Phase::Repair), (Duration::ZERO, 0));
        let order: Vec<Phase> = t.iter().map(|e| e.0).collect();
        assert_eq!(
            order,
            vec![Phase::Presolve, Phase::Orders, Phase::Nlp, Phase::Verify]
        );
        let line = t.line(Duration::from_secs(1));
        assert!(
            line.starts_with("time: 1.00 s = presolve 0.10 s (10%)"),
            "{line}"
        );
        assert!(line.contains("nlp 0.50 s ×2 (50%)"), "{line}");
        assert!(line.contains(", other 0."), "{line}");
    }
}
