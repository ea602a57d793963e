//! The aim — at least the coverage of the best baseline in at most
//! 70 % of its flight time — decided once per table ([`Aim::of`]) and said
//! in one sentence ([`Aim::sentence`]) by the terminal, the markdown and the
//! HTML reports alike.

use serde::Serialize;

/// Our flight time may be at most this share of the best baseline's.
pub const TIME_SHARE_MAX: f64 = 0.7;

/// One plan's figures the aim is decided on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AimEntry<'a> {
    /// The plan's name (the table's first column).
    pub plan: &'a str,
    /// Its ≥1 coverage, %.
    pub coverage_pct: f64,
    /// Its flight time, s.
    pub flight_time_s: f64,
}

/// How the sentence marks up the baseline's name and the verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Markup {
    /// Terminal text: no marks.
    Plain,
    /// Markdown: the name in backticks, the verdict in bold.
    Markdown,
    /// HTML: the name in `<code>` (escaped), the verdict in `<b>`.
    Html,
}

/// The verdict on the aim for one table (modelled or flown).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aim {
    /// The baseline with the highest ≥1 coverage (ties: shorter flight).
    pub best_baseline: String,
    /// Its ≥1 coverage, %.
    pub baseline_coverage_pct: f64,
    /// Its flight time, s.
    pub baseline_time_s: f64,
    /// Our ≥1 coverage, %.
    pub our_coverage_pct: f64,
    /// Our flight time, s.
    pub our_time_s: f64,
    /// Our flight time / its flight time.
    pub time_ratio: f64,
    /// Whether both parts of the aim hold.
    pub met: bool,
    /// Whether ours is the SCvx trajectory (false: the waypoint fallback,
    /// so the verdict is not about the optimised plan).
    pub ours_from_scvx: bool,
    /// Why ours may not be flown (it fails the safety gate, or enters a
    /// keep-out): then the aim is not met, whatever the figures.
    pub ours_unsafe: Option<String>,
}

impl Aim {
    /// The aim of `ours` against the best of `baselines`; None when there is
    /// no baseline to compare with.
    pub fn of(ours: AimEntry, baselines: &[AimEntry], ours_from_scvx: bool) -> Option<Aim> {
        let best = baselines.iter().max_by(|a, b| {
            a.coverage_pct
                .total_cmp(&b.coverage_pct)
                .then(b.flight_time_s.total_cmp(&a.flight_time_s))
        })?;
        let ratio = ours.flight_time_s / best.flight_time_s.max(1e-9);
        Some(Aim {
            best_baseline: best.plan.to_string(),
            baseline_coverage_pct: best.coverage_pct,
            baseline_time_s: best.flight_time_s,
            our_coverage_pct: ours.coverage_pct,
            our_time_s: ours.flight_time_s,
            time_ratio: ratio,
            met: ours.coverage_pct + 1e-9 >= best.coverage_pct && ratio <= TIME_SHARE_MAX,
            ours_from_scvx,
            ours_unsafe: None,
        })
    }

    /// The aim with ours found unsafe (`why`): not met. None leaves it as it is.
    pub fn with_unsafe(mut self, why: Option<String>) -> Self {
        if let Some(w) = why {
            self.met = false;
            self.ours_unsafe = Some(w);
        }
        self
    }

    /// The sentence: "best baseline X a %, ours b % in c % of its flight
    /// time → met" (coverage to 0.01 %), with a note when ours is the
    /// waypoint fallback.
    pub fn sentence(&self, markup: Markup) -> String {
        let verdict = if self.met { "met" } else { "not met" };
        let (name, verdict) = match markup {
            Markup::Plain => (self.best_baseline.clone(), verdict.to_string()),
            Markup::Markdown => (
                format!("`{}`", self.best_baseline),
                format!("**{verdict}**"),
            ),
            Markup::Html => (
                format!("<code>{}</code>", html_escape(&self.best_baseline)),
                format!("<b>{verdict}</b>"),
            ),
        };
        let why = match &self.ours_unsafe {
            Some(w) => format!(
                " ({})",
                match markup {
                    Markup::Html => html_escape(w),
                    _ => w.clone(),
                }
            ),
            None => String::new(),
        };
        format!(
            "best baseline {name} {:.2} %, ours {:.2} % in {:.0} % of its flight time → {verdict}{why}{}",
            self.baseline_coverage_pct,
            self.our_coverage_pct,
            100.0 * self.time_ratio,
            if self.ours_from_scvx {
                ""
            } else {
                " (ours is the waypoint fallback, not the SCvx plan)"
            }
        )
    }
}

/// The sentence of an aim, or why there is none (ours or every baseline
/// has no figures: not flown, or its flight did not complete).
pub fn sentence(aim: Option<&Aim>, markup: Markup) -> String {
    match aim {
        Some(a) => a.sentence(markup),
        None => "not decidable (ours or every baseline did not complete)".to_string(),
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(plan: &str, coverage_pct: f64, flight_time_s: f64) -> AimEntry<'_> {
        AimEntry {
            plan,
            coverage_pct,
            flight_time_s,
        }
    }

    #[test]
    fn met_when_ours_covers_as_much_in_at_most_70_percent_of_the_time() {
        let ours = e("ours", 99.5, 35.0);
        let baselines = [
            e("survey", 89.8, 120.0),
            e("orbits", 99.5, 60.0),
            // Same coverage, longer flight: the tie goes to the shorter one.
            e("structure_scan", 99.5, 80.0),
        ];
        let a = Aim::of(ours, &baselines, true).expect("baselines given");
        assert_eq!(a.best_baseline, "orbits");
        assert_eq!(a.baseline_time_s, 60.0);
        assert_eq!(a.our_time_s, 35.0);
        assert!((a.time_ratio - 35.0 / 60.0).abs() < 1e-12);
        assert!(a.met);
        assert_eq!(
            a.sentence(Markup::Plain),
            "best baseline orbits 99.50 %, ours 99.50 % in 58 % of its flight time → met"
        );
        assert_eq!(
            a.sentence(Markup::Markdown),
            "best baseline `orbits` 99.50 %, ours 99.50 % in 58 % of its flight time → **met**"
        );
        assert_eq!(
            a.sentence(Markup::Html),
            "best baseline <code>orbits</code> 99.50 %, ours 99.50 % in 58 % of its flight time → <b>met</b>"
        );
    }

    #[test]
    fn not_met_on_less_coverage_or_too_long_a_flight() {
        // The lion's structure scan: 99.96 % is not 100.0, and ours is short of it.
        let scan = [e("structure_scan", 99.957, 56.8)];
        let a = Aim::of(e("ours", 99.4, 21.0), &scan, true).expect("a baseline");
        assert!(!a.met);
        assert_eq!(
            a.sentence(Markup::Plain),
            "best baseline structure_scan 99.96 %, ours 99.40 % in 37 % of its flight time → not met"
        );
        // Enough coverage but 71 % of the time.
        let slow =
            Aim::of(e("ours", 100.0, 71.0), &[e("b", 90.0, 100.0)], true).expect("a baseline");
        assert!(!slow.met);
        assert!(slow
            .sentence(Markup::Plain)
            .ends_with("in 71 % of its flight time → not met"));
        // The waypoint fallback is named, and HTML escapes the name.
        let fb = Aim::of(
            e("ours (fallback)", 95.0, 10.0),
            &[e("a<b", 90.0, 100.0)],
            false,
        )
        .expect("a baseline");
        assert!(fb.met);
        assert_eq!(
            fb.sentence(Markup::Html),
            "best baseline <code>a&lt;b</code> 90.00 %, ours 95.00 % in 10 % of its flight time → <b>met</b> (ours is the waypoint fallback, not the SCvx plan)"
        );
    }

    /// The case: a fallback whose figures meet the aim but whose
    /// least clearance is −2.20 m (inside a keep-out) does not meet it.
    #[test]
    fn an_unsafe_plan_never_meets_the_aim() {
        let a = Aim::of(
            e("ours (fallback)", 99.6, 30.0),
            &[e("orbits", 99.0, 100.0)],
            false,
        )
        .expect("a baseline");
        assert!(a.met, "the figures alone meet it");
        let a = a.with_unsafe(Some(
            "ours enters a keep-out: least clearance -2.20 m".into(),
        ));
        assert!(!a.met);
        assert_eq!(
            a.sentence(Markup::Plain),
            "best baseline orbits 99.00 %, ours 99.60 % in 30 % of its flight time → not met (ours enters a keep-out: least clearance -2.20 m) (ours is the waypoint fallback, not the SCvx plan)"
        );
        // None leaves a verdict alone.
        let b = Aim::of(e("ours", 99.6, 30.0), &[e("orbits", 99.0, 100.0)], true)
            .expect("a baseline")
            .with_unsafe(None);
        assert!(b.met && b.ours_unsafe.is_none());
    }

    #[test]
    fn no_baseline_no_aim() {
        assert_eq!(Aim::of(e("ours", 99.0, 10.0), &[], true), None);
        assert_eq!(
            sentence(None, Markup::Markdown),
            "not decidable (ours or every baseline did not complete)"
        );
    }
}
