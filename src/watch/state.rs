//! What the screen shows, as plain data: the rolling window of recent estimates, the latest
//! one, the link status and the numbers derived from them.
//!
//! Pure and clock-free (stream time only), so every number on the screen can be tested without
//! a terminal, and a paused view is just a clone.

use std::collections::VecDeque;

use crate::model::EFFECT_COUNT;
use crate::signals::{default_stale_after_s, Channel, CHANNEL_COUNT};
use crate::watch::record::Sample;

/// The time windows `+`/`-` step through (s): a glance at a shift, up to ten minutes of a
/// drive.
pub const WINDOWS_S: [f64; 7] = [10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0];

/// The window on start (s): the last minute, as the test engineers asked.
pub const DEFAULT_WINDOW_S: f64 = 60.0;

/// Most points handed to a chart: more than any terminal can show, few enough to draw at 10 Hz.
const MAX_CHART_POINTS: usize = 1500;

/// A step back in stream time larger than this (s) means a new stream (the daemon restarted,
/// a new trip): the history is cleared rather than drawn backwards.
const RESTART_BACKSTEP_S: f64 = 1.0;

/// The state of the link to the source, shown in the header so the engineer knows whether the
/// numbers are live.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    /// Before the first connection attempt has finished.
    Connecting,
    /// Connected to the daemon's socket.
    Connected,
    /// The socket is gone or refused; the next attempt is `delay_s` away.
    Retrying {
        /// Why the link dropped (the OS error or "closed by the daemon").
        reason: String,
        /// Back-off before the next attempt (s).
        delay_s: f64,
    },
    /// A file is being replayed at `speed` times real time.
    Replaying {
        /// Speed-up over real time.
        speed: f64,
    },
    /// The replay reached the end of its file (what it amounted to in `note`).
    Finished {
        /// The replay summary, one line.
        note: String,
    },
    /// The source stopped for good (it failed).
    Failed {
        /// What went wrong.
        reason: String,
    },
}

/// One step of the rolling window: what the charts and the effect scale need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Stream time (s).
    pub time_s: f64,
    /// Measured fuel rate (g/s).
    pub measured_gps: Option<f64>,
    /// Predicted fuel rate (g/s).
    pub predicted_gps: f64,
    /// Wind band around the predicted rate, tail and head wind (g/s).
    pub band_gps: (f64, f64),
    /// Fuel per effect (g/s).
    pub effect_gps: [f64; EFFECT_COUNT],
}

/// The chart data of the current window, x relative to the latest sample (s, ≤ 0).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Measured fuel rate (g/s).
    pub measured: Vec<(f64, f64)>,
    /// Predicted fuel rate (g/s).
    pub predicted: Vec<(f64, f64)>,
    /// Measured − predicted (g/s).
    pub residual: Vec<(f64, f64)>,
    /// Lower and upper edge of the wind band, relative to the prediction (g/s).
    pub band_low: Vec<(f64, f64)>,
    /// See `band_low`.
    pub band_high: Vec<(f64, f64)>,
    /// y range of the fuel-rate chart (g/s), rounded to a readable scale.
    pub rate_range: (f64, f64),
    /// y range of the residual chart (g/s), symmetric about zero.
    pub residual_range: (f64, f64),
}

/// Health of one input: how old its latest sample is, and whether the model is now supplying
/// it instead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalHealth {
    /// The input.
    pub channel: Channel,
    /// Age of its latest sample (s); `None` if never seen.
    pub age_s: Option<f64>,
    /// Older than its staleness limit, or never seen.
    pub stale: bool,
    /// Reported stuck by the daemon (a frozen value, treated as missing).
    pub stuck: bool,
}

/// Everything the screen is drawn from.
#[derive(Debug, Clone)]
pub struct WatchState {
    window_index: usize,
    history: VecDeque<Point>,
    latest: Option<Sample>,
    stale_after_s: [f64; CHANNEL_COUNT],
    /// The link to the source.
    pub link: Link,
    /// Samples received.
    pub samples: u64,
    /// Lines that could not be read (counted and skipped, never fatal).
    pub malformed: u64,
    /// Why the last bad line was rejected.
    pub last_malformed: Option<String>,
    /// Times the stream time jumped back (a new stream): the history was cleared.
    pub restarts: u64,
}

impl Default for WatchState {
    fn default() -> Self {
        WatchState::new(default_stale_after_s())
    }
}

impl WatchState {
    /// An empty state with the staleness limit of each input (s), the replay's by default.
    pub fn new(stale_after_s: [f64; CHANNEL_COUNT]) -> Self {
        WatchState {
            window_index: WINDOWS_S
                .iter()
                .position(|&w| w == DEFAULT_WINDOW_S)
                .unwrap_or(0),
            history: VecDeque::new(),
            latest: None,
            stale_after_s,
            link: Link::Connecting,
            samples: 0,
            malformed: 0,
            last_malformed: None,
            restarts: 0,
        }
    }

    /// Takes in one estimate.
    pub fn ingest(&mut self, s: Sample) {
        self.samples += 1;
        if let Some(last) = self.history.back() {
            if s.time_s < last.time_s - RESTART_BACKSTEP_S {
                self.history.clear();
                self.restarts += 1;
            }
        }
        let newer = self.history.back().is_none_or(|p| s.time_s > p.time_s);
        if newer {
            self.history.push_back(Point {
                time_s: s.time_s,
                measured_gps: s.fuel_measured_gps.filter(|x| x.is_finite()),
                predicted_gps: s.fuel_predicted_gps,
                band_gps: (s.wind_band_low_gps, s.wind_band_high_gps),
                effect_gps: s.effect_fuel_gps.0,
            });
            let keep_from = s.time_s - WINDOWS_S[WINDOWS_S.len() - 1];
            while self.history.front().is_some_and(|p| p.time_s < keep_from) {
                self.history.pop_front();
            }
        }
        self.latest = Some(s);
    }

    /// Counts a line that could not be read.
    pub fn reject(&mut self, reason: String) {
        self.malformed += 1;
        self.last_malformed = Some(reason);
    }

    /// The latest estimate, if any arrived.
    pub fn latest(&self) -> Option<&Sample> {
        self.latest.as_ref()
    }

    /// Steps kept in the rolling window.
    pub fn history_len(&self) -> usize {
        self.history.len()
    }

    /// The chart window (s).
    pub fn window_s(&self) -> f64 {
        WINDOWS_S[self.window_index]
    }

    /// A longer window (`+`).
    pub fn widen(&mut self) {
        self.window_index = (self.window_index + 1).min(WINDOWS_S.len() - 1);
    }

    /// A shorter window (`-`).
    pub fn narrow(&mut self) {
        self.window_index = self.window_index.saturating_sub(1);
    }

    /// Running fuel error, (predicted − measured)/measured (%), over the steps that had a
    /// measurement where the source says which those were; the sign convention of the replay
    /// summary's `fuel_error_pct`.
    pub fn fuel_error_pct(&self) -> Option<f64> {
        let s = self.latest.as_ref()?;
        let measured = s.fuel_measured_g;
        let predicted = if s.fuel_predicted_matched_g.is_finite() {
            s.fuel_predicted_matched_g
        } else {
            s.fuel_predicted_g
        };
        let e = 100.0 * (predicted - measured) / measured;
        (measured > 0.0 && e.is_finite()).then_some(e)
    }

    /// The wind band relative to the prediction, (tail, head) (g/s): where the residual may lie
    /// for unmeasured wind alone.
    pub fn residual_band(&self) -> Option<(f64, f64)> {
        let s = self.latest.as_ref()?;
        let lo = s.wind_band_low_gps - s.fuel_predicted_gps;
        let hi = s.wind_band_high_gps - s.fuel_predicted_gps;
        (lo.is_finite() && hi.is_finite()).then_some((lo, hi))
    }

    /// Whether the residual now lies inside the wind band (wind alone could explain it).
    pub fn residual_in_band(&self) -> Option<bool> {
        let r = self
            .latest
            .as_ref()?
            .residual_gps
            .filter(|r| r.is_finite())?;
        let (a, b) = self.residual_band()?;
        Some(r >= a.min(b) && r <= a.max(b))
    }

    /// The chart data of the current window.
    pub fn series(&self) -> Series {
        let Some(t_now) = self.history.back().map(|p| p.time_s) else {
            return Series {
                rate_range: (0.0, 1.0),
                residual_range: (-0.1, 0.1),
                ..Default::default()
            };
        };
        let from = t_now - self.window_s();
        let start = self.history.partition_point(|p| p.time_s < from);
        let n = self.history.len() - start;
        let stride = n.div_ceil(MAX_CHART_POINTS).max(1);
        let mut out = Series::default();
        let (mut lo, mut hi, mut res_max) = (0.0_f64, 0.0_f64, 0.0_f64);
        for p in self.history.range(start..).step_by(stride) {
            let x = p.time_s - t_now;
            let finite = |v: f64| v.is_finite().then_some(v);
            if let Some(pr) = finite(p.predicted_gps) {
                out.predicted.push((x, pr));
                lo = lo.min(pr);
                hi = hi.max(pr);
                if let (Some(a), Some(b)) = (finite(p.band_gps.0), finite(p.band_gps.1)) {
                    out.band_low.push((x, a - pr));
                    out.band_high.push((x, b - pr));
                    res_max = res_max.max((a - pr).abs()).max((b - pr).abs());
                }
                if let Some(m) = p.measured_gps {
                    out.residual.push((x, m - pr));
                    res_max = res_max.max((m - pr).abs());
                }
            }
            if let Some(m) = p.measured_gps {
                out.measured.push((x, m));
                lo = lo.min(m);
                hi = hi.max(m);
            }
        }
        // Flow-meter noise dips a little below zero on overrun: not worth a negative axis.
        let lo = if lo < -0.1 * hi { -nice_ceil(-lo) } else { 0.0 };
        out.rate_range = (lo, nice_ceil((hi * 1.05).max(0.5)));
        let r = nice_ceil((res_max * 1.1).max(0.05));
        out.residual_range = (-r, r);
        out
    }

    /// Largest |fuel per effect| over the window (g/s, at least 0.01): the full length of an
    /// effect bar, steady enough to read between frames.
    pub fn effect_scale(&self) -> f64 {
        let Some(t_now) = self.history.back().map(|p| p.time_s) else {
            return 0.01;
        };
        let from = t_now - self.window_s();
        self.history
            .iter()
            .rev()
            .take_while(|p| p.time_s >= from)
            .flat_map(|p| p.effect_gps)
            .filter(|v| v.is_finite())
            .fold(0.01_f64, |m, v| m.max(v.abs()))
    }

    /// Health of every input, in the fixed channel order.
    pub fn health(&self) -> [SignalHealth; CHANNEL_COUNT] {
        Channel::ALL.map(|c| {
            let age_s = self.latest.as_ref().and_then(|s| s.age_s[c.index()]);
            SignalHealth {
                channel: c,
                age_s,
                stale: age_s.is_none_or(|a| a > self.stale_after_s[c.index()]),
                stuck: self
                    .latest
                    .as_ref()
                    .is_some_and(|s| s.stuck_inputs.iter().any(|n| n == c.column())),
            }
        })
    }

    /// How many inputs are stale or missing.
    pub fn stale_count(&self) -> usize {
        self.health().iter().filter(|h| h.stale).count()
    }
}

/// The smallest of 1, 2, 2.5, 5 × 10ⁿ at or above `x` (x > 0): axis limits a reader takes in
/// at a glance.
pub fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let e = 10f64.powf(x.log10().floor());
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        if m * e >= x * (1.0 - 1e-12) {
            return m * e;
        }
    }
    10.0 * e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Effect;

    fn sample(t: f64, measured: Option<f64>, predicted: f64) -> Sample {
        let mut j = crate::stream::tests::known();
        j.time_s = t;
        j.elapsed_s = t;
        j.speed_kph = 50.0;
        j.fuel_measured_gps = measured;
        j.fuel_predicted_gps = predicted;
        j.residual_gps = measured.map(|m| m - predicted);
        j.fuel_measured_g = 100.0;
        j.fuel_predicted_g = 110.0;
        j.fuel_predicted_matched_g = f64::NAN;
        j.mpg_measured = Some(25.0);
        j.mpg_predicted = Some(24.0);
        j.coolant_model_c = 90.0;
        j.coolant_measured_c = Some(89.0);
        j.oil_model_c = 95.0;
        j.oil_measured_c = None;
        j.trans_oil_model_c = 80.0;
        j.trans_oil_measured_c = None;
        j.catalyst_model_c = 500.0;
        j.catalyst_measured_c = None;
        j.gear_model = 3;
        j.gear_measured = Some(3);
        j.engine_rpm_model = 1800.0;
        j.engine_rpm_measured = Some(1790.0);
        j.effect_fuel_gps = crate::stream::EffectValues([0.0; EFFECT_COUNT]);
        j.wind_band_low_gps = predicted - 0.05;
        j.wind_band_high_gps = predicted + 0.07;
        j.age_s = crate::stream::AgeValues([Some(0.0); CHANNEL_COUNT]);
        Sample::from(&j)
    }

    #[test]
    fn window_keeps_ten_minutes_and_steps_through_the_windows() {
        let mut st = WatchState::default();
        assert_eq!(st.window_s(), 60.0);
        for k in 0..8000 {
            st.ingest(sample(k as f64 * 0.1, Some(1.0), 1.0));
        }
        assert!((6000..=6001).contains(&st.history_len()), "600 s at 10 Hz");
        let s = st.series();
        assert!((600..=601).contains(&s.predicted.len()));
        assert!(s.predicted[0].0 >= -60.0 && s.predicted[0].0 < -59.8);
        assert_eq!(s.predicted.last().unwrap().0, 0.0);
        st.narrow();
        st.narrow();
        assert_eq!(st.window_s(), 20.0);
        for _ in 0..10 {
            st.widen();
        }
        assert_eq!(st.window_s(), 600.0);
        assert!(st.series().predicted.len() <= MAX_CHART_POINTS + 1);
        for _ in 0..10 {
            st.narrow();
        }
        assert_eq!(st.window_s(), 10.0);
    }

    #[test]
    fn a_step_back_in_time_starts_a_new_history() {
        let mut st = WatchState::default();
        for k in 0..100 {
            st.ingest(sample(500.0 + k as f64 * 0.1, None, 1.0));
        }
        st.ingest(sample(509.0, None, 1.0)); // a repeat: kept as latest, not charted twice
        assert_eq!(st.history_len(), 100);
        st.ingest(sample(0.0, None, 1.0));
        assert_eq!((st.history_len(), st.restarts), (1, 1));
        assert_eq!(st.samples, 102);
    }

    #[test]
    fn derived_numbers() {
        let mut st = WatchState::default();
        assert_eq!(st.fuel_error_pct(), None);
        st.ingest(sample(1.0, Some(1.10), 1.0));
        assert!((st.fuel_error_pct().unwrap() - 10.0).abs() < 1e-9);
        let mut s = sample(1.1, Some(1.10), 1.0);
        s.fuel_predicted_matched_g = 95.0;
        st.ingest(s);
        assert!(
            (st.fuel_error_pct().unwrap() + 5.0).abs() < 1e-9,
            "matched total wins"
        );
        let (lo, hi) = st.residual_band().unwrap();
        assert!((lo + 0.05).abs() < 1e-12 && (hi - 0.07).abs() < 1e-12);
        assert_eq!(st.residual_in_band(), Some(false), "0.10 is outside +0.07");
        st.ingest(sample(1.2, Some(1.06), 1.0));
        assert_eq!(st.residual_in_band(), Some(true));
        st.ingest(sample(1.3, None, 1.0));
        assert_eq!(st.residual_in_band(), None);
        let s = st.series();
        assert_eq!(s.measured.len(), 3);
        assert_eq!(s.residual.len(), 3);
        assert_eq!(s.rate_range, (0.0, 2.0));
        assert_eq!(s.residual_range, (-0.2, 0.2));
    }

    #[test]
    fn stale_is_over_the_limit_or_missing() {
        let mut st = WatchState::default();
        assert_eq!(st.stale_count(), CHANNEL_COUNT, "nothing seen yet");
        let mut s = sample(1.0, None, 1.0);
        s.age_s[Channel::Speed.index()] = Some(3.0); // at the limit: fresh
        s.age_s[Channel::Gear.index()] = Some(3.5); // over 3 s: stale
        s.age_s[Channel::Coolant.index()] = Some(9.0); // temperatures may be 10 s old
        s.age_s[Channel::Baro.index()] = None;
        st.ingest(s);
        let h = st.health();
        assert!(!h[Channel::Speed.index()].stale);
        assert!(h[Channel::Gear.index()].stale);
        assert!(!h[Channel::Coolant.index()].stale);
        assert!(h[Channel::Baro.index()].stale);
        assert_eq!(st.stale_count(), 2);
    }

    #[test]
    fn effect_scale_follows_the_window_peak() {
        let mut st = WatchState::default();
        let mut s = sample(0.0, None, 1.0);
        s.effect_fuel_gps[Effect::Grade.index()] = -0.4;
        st.ingest(s);
        for k in 1..100 {
            let mut s = sample(k as f64, None, 1.0);
            s.effect_fuel_gps[Effect::Wind.index()] = 0.1;
            st.ingest(s);
        }
        assert_eq!(st.effect_scale(), 0.1, "the -0.4 peak left the 60 s window");
        st.widen();
        assert_eq!(st.effect_scale(), 0.4);
    }

    #[test]
    fn nice_ceilings() {
        for (x, want) in [
            (0.3, 0.5),
            (0.5, 0.5),
            (0.51, 1.0),
            (1.7, 2.0),
            (2.1, 2.5),
            (3.0, 5.0),
            (7.0, 10.0),
            (0.012, 0.02),
            (f64::NAN, 1.0),
            (0.0, 1.0),
        ] {
            assert!(
                (nice_ceil(x) - want).abs() < 1e-12,
                "{x} -> {}",
                nice_ceil(x)
            );
        }
    }
}
