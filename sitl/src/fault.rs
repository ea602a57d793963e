//! Seeded fault injection for one link direction: loss, duplication and delay.
use std::collections::VecDeque;

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::SitlError;

/// Faults applied to one direction of the link.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultConfig {
    /// Probability that a message is dropped, percent [0, 100].
    pub loss_pct: f64,
    /// Probability that a (not dropped) message is delivered twice, percent [0, 100].
    pub dup_pct: f64,
    /// Delay added to every message, seconds of link (wall) time.
    pub delay_s: f64,
}

impl FaultConfig {
    /// Checks the ranges.
    pub fn validate(&self, direction: &'static str) -> Result<(), SitlError> {
        let pct = |field: &'static str, v: f64| {
            if (0.0..=100.0).contains(&v) {
                Ok(())
            } else {
                Err(SitlError::Config {
                    field,
                    value: format!("{v} ({direction})"),
                    reason: "a percentage must be within 0..=100",
                })
            }
        };
        pct("loss_pct", self.loss_pct)?;
        pct("dup_pct", self.dup_pct)?;
        if !(self.delay_s >= 0.0 && self.delay_s.is_finite()) {
            return Err(SitlError::Config {
                field: "delay_s",
                value: format!("{} ({direction})", self.delay_s),
                reason: "a delay must be finite and non-negative",
            });
        }
        Ok(())
    }

    /// Whether this direction is a perfect link.
    pub fn is_clean(&self) -> bool {
        self.loss_pct == 0.0 && self.dup_pct == 0.0 && self.delay_s == 0.0
    }
}

/// Counters of what a [`FaultyPipe`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultStats {
    /// Messages offered.
    pub offered: u64,
    /// Messages dropped.
    pub dropped: u64,
    /// Extra copies delivered.
    pub duplicated: u64,
}

/// A delay line with seeded loss and duplication.
#[derive(Debug, Clone)]
pub struct FaultyPipe<T> {
    cfg: FaultConfig,
    rng: ChaCha8Rng,
    queue: VecDeque<(f64, T)>,
    /// What happened so far.
    pub stats: FaultStats,
}

impl<T: Clone> FaultyPipe<T> {
    /// A pipe with `cfg`, its random choices drawn from `seed`.
    pub fn new(cfg: FaultConfig, seed: u64) -> Self {
        Self {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::new(),
            stats: FaultStats::default(),
        }
    }

    /// Offers `item` at link time `now_s`.
    pub fn push(&mut self, item: T, now_s: f64) {
        self.stats.offered += 1;
        if self.cfg.loss_pct > 0.0 && self.rng.random_range(0.0..100.0) < self.cfg.loss_pct {
            self.stats.dropped += 1;
            return;
        }
        let due = now_s + self.cfg.delay_s;
        if self.cfg.dup_pct > 0.0 && self.rng.random_range(0.0..100.0) < self.cfg.dup_pct {
            self.stats.duplicated += 1;
            self.queue.push_back((due, item.clone()));
        }
        self.queue.push_back((due, item));
    }

    /// Items due at `now_s`, in the order they were offered.
    pub fn pop_due(&mut self, now_s: f64) -> Vec<T> {
        let mut out = Vec::new();
        while self.queue.front().is_some_and(|(t, _)| *t <= now_s) {
            if let Some((_, x)) = self.queue.pop_front() {
                out.push(x);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_dup_delay_are_seeded_and_roughly_as_configured() {
        let cfg = FaultConfig {
            loss_pct: 20.0,
            dup_pct: 10.0,
            delay_s: 0.5,
        };
        let run = |seed| {
            let mut p = FaultyPipe::new(cfg, seed);
            for i in 0..10_000 {
                p.push(i, 0.0);
            }
            assert!(p.pop_due(0.49).is_empty());
            (p.pop_due(0.5), p.stats)
        };
        let (a, sa) = run(1);
        let (b, _) = run(1);
        let (c, _) = run(2);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!((1800..2200).contains(&sa.dropped), "{sa:?}");
        assert!((650..950).contains(&sa.duplicated), "{sa:?}");
        assert_eq!(a.len() as u64, 10_000 - sa.dropped + sa.duplicated);
        assert!(FaultConfig {
            loss_pct: 120.0,
            ..cfg
        }
        .validate("in")
        .is_err());
    }
}
