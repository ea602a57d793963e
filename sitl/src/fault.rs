//! Seeded fault injection for one link direction: loss, duplication, delay, jitter,
//! reordering and corruption.
//!
//! Per offered message, in this order: dropped with `loss_pct`; otherwise delivered after
//! `delay_s` + uniform [0, `jitter_s`] (jitter alone can reorder), held back a further
//! `reorder_delay_s` with `reorder_pct` (so later messages overtake it), marked for corruption
//! with `corrupt_pct` (the transport flips one byte of the encoded frame, so the receiver's
//! CRC check drops it — or, for the signature bytes, the signing check), and delivered twice
//! with `dup_pct` (the copy right behind the original).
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
    /// Uniform extra delay in [0, jitter_s] per message, seconds.
    pub jitter_s: f64,
    /// Probability that a message is held back by `reorder_delay_s`, percent [0, 100].
    pub reorder_pct: f64,
    /// Hold-back of a reordered message, seconds (0 → 20 ms).
    pub reorder_delay_s: f64,
    /// Probability that a message is corrupted (one byte flipped), percent [0, 100].
    pub corrupt_pct: f64,
    /// Drop everything after this many messages were offered (the link dies), if set.
    pub cut_after: Option<u64>,
}

/// Hold-back of a reordered message when `reorder_delay_s` is 0.
pub const DEFAULT_REORDER_DELAY_S: f64 = 0.02;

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
        pct("reorder_pct", self.reorder_pct)?;
        pct("corrupt_pct", self.corrupt_pct)?;
        for (field, v) in [
            ("delay_s", self.delay_s),
            ("jitter_s", self.jitter_s),
            ("reorder_delay_s", self.reorder_delay_s),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SitlError::Config {
                    field,
                    value: format!("{v} ({direction})"),
                    reason: "a delay must be finite and non-negative",
                });
            }
        }
        Ok(())
    }

    /// Whether this direction is a perfect link.
    pub fn is_clean(&self) -> bool {
        self.loss_pct == 0.0
            && self.dup_pct == 0.0
            && self.delay_s == 0.0
            && self.jitter_s == 0.0
            && self.reorder_pct == 0.0
            && self.corrupt_pct == 0.0
            && self.cut_after.is_none()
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
    /// Messages held back (reordered).
    pub reordered: u64,
    /// Messages marked for corruption.
    pub corrupted: u64,
}

/// A delay line with seeded loss, duplication, jitter, reordering and corruption marks.
#[derive(Debug, Clone)]
pub struct FaultyPipe<T> {
    cfg: FaultConfig,
    rng: ChaCha8Rng,
    /// (due time, corruption mark, item), sorted by due time (stable).
    queue: VecDeque<(f64, Option<u32>, T)>,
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

    fn chance(&mut self, pct: f64) -> bool {
        pct > 0.0 && self.rng.random_range(0.0..100.0) < pct
    }

    fn insert(&mut self, due: f64, mark: Option<u32>, item: T) {
        // After every entry due no later than this one: equal due times keep offer order.
        let at = self.queue.partition_point(|(t, _, _)| *t <= due);
        self.queue.insert(at, (due, mark, item));
    }

    /// Offers `item` at link time `now_s`.
    pub fn push(&mut self, item: T, now_s: f64) {
        self.stats.offered += 1;
        if self.cfg.cut_after.is_some_and(|n| self.stats.offered > n)
            || self.chance(self.cfg.loss_pct)
        {
            self.stats.dropped += 1;
            return;
        }
        let mut due = now_s + self.cfg.delay_s;
        if self.cfg.jitter_s > 0.0 {
            due += self.rng.random_range(0.0..self.cfg.jitter_s);
        }
        if self.chance(self.cfg.reorder_pct) {
            self.stats.reordered += 1;
            due += if self.cfg.reorder_delay_s > 0.0 {
                self.cfg.reorder_delay_s
            } else {
                DEFAULT_REORDER_DELAY_S
            };
        }
        let mark = if self.chance(self.cfg.corrupt_pct) {
            self.stats.corrupted += 1;
            Some(self.rng.random::<u32>())
        } else {
            None
        };
        if self.chance(self.cfg.dup_pct) {
            self.stats.duplicated += 1;
            self.insert(due, mark, item.clone());
        }
        self.insert(due, mark, item);
    }

    /// Items due at `now_s` in delivery order, each with its corruption mark (Some(r): flip
    /// one byte chosen by r).
    pub fn pop_due_marked(&mut self, now_s: f64) -> Vec<(T, Option<u32>)> {
        let mut out = Vec::new();
        while self.queue.front().is_some_and(|(t, _, _)| *t <= now_s) {
            if let Some((_, m, x)) = self.queue.pop_front() {
                out.push((x, m));
            }
        }
        out
    }

    /// Items due at `now_s` in delivery order (corruption marks ignored).
    pub fn pop_due(&mut self, now_s: f64) -> Vec<T> {
        self.pop_due_marked(now_s)
            .into_iter()
            .map(|(x, _)| x)
            .collect()
    }
}

/// Flips one byte of `frame` chosen by `mark` (a [`FaultyPipe`] corruption mark).
pub fn corrupt(frame: &mut [u8], mark: u32) {
    if frame.len() > 1 {
        // Never the start marker: a frame that still starts is the realistic case.
        let i = 1 + (mark as usize) % (frame.len() - 1);
        frame[i] ^= 1 << ((mark >> 24) % 8);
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
            ..Default::default()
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

    #[test]
    fn reordering_and_jitter_change_the_order_but_lose_nothing() {
        let cfg = FaultConfig {
            jitter_s: 0.01,
            reorder_pct: 20.0,
            corrupt_pct: 10.0,
            ..Default::default()
        };
        let mut p = FaultyPipe::new(cfg, 3);
        for i in 0..1000 {
            p.push(i, f64::from(i) * 0.001);
        }
        let out = p.pop_due_marked(10.0);
        let order: Vec<i32> = out.iter().map(|(x, _)| *x).collect();
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..1000).collect::<Vec<_>>());
        assert_ne!(order, sorted);
        let marked = out.iter().filter(|(_, m)| m.is_some()).count() as u64;
        assert_eq!(marked, p.stats.corrupted);
        assert!((60..140).contains(&marked), "{marked}");
        assert!((150..250).contains(&p.stats.reordered), "{:?}", p.stats);
        let mut f = vec![0xFDu8, 1, 2, 3];
        corrupt(&mut f, 0x0300_0001);
        assert_eq!(f[0], 0xFD);
        assert_ne!(f, vec![0xFD, 1, 2, 3]);
    }
}
