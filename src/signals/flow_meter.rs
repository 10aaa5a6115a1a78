//! Inline fuel flow meters: volume readings to a fuel mass rate.
//!
//! A volumetric meter reports a flow rate (mL/s), a totalised volume (mL) and often the fuel
//! temperature. The model wants grams per second, so every volume is turned into mass with the
//! fuel's density at the measured fuel temperature ([`Fuel::density_at`]): a litre of petrol at
//! 35 °C weighs about 2 % less than at 15 °C, which is as large as the effects the diagnosis
//! looks for.
//!
//! The rate can come from the rate signal, or from differences of the totaliser, which is
//! immune to the meter's own averaging and never misses fuel between frames. A totaliser is a
//! counter of fixed width: it wraps from its top to zero, and it restarts from zero when the
//! meter is power-cycled or reset. [`Totaliser`] tells the two apart: a step backwards that is
//! explained by one wrap and a plausible flow is a wrap; any other step backwards, or a jump
//! forwards larger than the meter could flow in the time, is a reset, after which differencing
//! starts again from the new reading.

use std::collections::VecDeque;

use crate::model::params::Fuel;

/// Which reading of the meter becomes the fuel rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateSource {
    /// The meter's rate signal, converted frame by frame.
    Rate,
    /// Differences of the totalised volume over a window.
    Total,
}

/// What a meter needs to know beyond its readings; built from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeterParams {
    /// Which reading gives the rate.
    pub source: RateSource,
    /// Totaliser modulus (mL): the counter counts up to just below this and wraps to zero.
    /// Zero or negative: the counter never wraps.
    pub wrap_ml: f64,
    /// Highest flow the meter can see (mL/s); larger apparent flows are resets or glitches.
    pub max_rate_ml_s: f64,
    /// Window of totaliser differences (s): longer is smoother, shorter follows faster.
    pub window_s: f64,
    /// Totaliser readings further apart than this (s) do not make a rate (the meter or the bus
    /// was away; the volume in between is not attributed to one step).
    pub max_gap_s: f64,
    /// Fuel temperature used while none is measured (°C).
    pub default_temp_c: f64,
}

impl Default for MeterParams {
    fn default() -> Self {
        MeterParams {
            source: RateSource::Rate,
            wrap_ml: 0.0,
            max_rate_ml_s: 50.0,
            window_s: 1.0,
            max_gap_s: 5.0,
            default_temp_c: 15.0,
        }
    }
}

/// One frame's worth of meter readings, in mL/s, mL and °C; `status_ok` false when the meter
/// flags its rate as unreliable.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeterReading {
    /// Flow rate (mL/s).
    pub rate_ml_s: Option<f64>,
    /// Totalised volume as the meter counts it (mL, wrapping).
    pub total_ml: Option<f64>,
    /// Fuel temperature (°C).
    pub temp_c: Option<f64>,
    /// False when the meter's status says the rate is not valid.
    pub status_ok: bool,
}

/// What happened to the totaliser with one reading: why a reading gave no difference, for the
/// health counters and the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TotalStep {
    /// The first reading, or the first after a reset or gap: the new baseline.
    Baseline,
    /// A normal step forwards by this volume (mL).
    Forward(f64),
    /// The counter wrapped; the volume flowed is given (mL).
    Wrapped(f64),
    /// The counter went backwards (or jumped implausibly far forwards): the meter was reset.
    Reset,
    /// Too long since the previous reading to attribute the volume.
    Gap,
}

/// A wrapping, resettable volume counter turned into volume increments.
#[derive(Debug, Clone, PartialEq)]
pub struct Totaliser {
    wrap_ml: f64,
    max_rate_ml_s: f64,
    max_gap_s: f64,
    last: Option<(f64, f64)>,
    /// Counts of wraps and resets seen, for the health report.
    pub wraps: u64,
    /// Resets (counter backwards, implausible jumps) seen.
    pub resets: u64,
    /// Readings too far apart to difference.
    pub gaps: u64,
}

impl Totaliser {
    /// A counter that wraps at `wrap_ml` (0: never) and flows at most `max_rate_ml_s`.
    pub fn new(wrap_ml: f64, max_rate_ml_s: f64, max_gap_s: f64) -> Self {
        Totaliser {
            wrap_ml,
            max_rate_ml_s,
            max_gap_s,
            last: None,
            wraps: 0,
            resets: 0,
            gaps: 0,
        }
    }

    /// Takes the reading `v_ml` at time `t_s` and says how much flowed since the last one.
    pub fn update(&mut self, t_s: f64, v_ml: f64) -> TotalStep {
        if !v_ml.is_finite() || !t_s.is_finite() {
            return TotalStep::Gap;
        }
        let Some((t0, v0)) = self.last.replace((t_s, v_ml)) else {
            return TotalStep::Baseline;
        };
        let dt = t_s - t0;
        if !(0.0..=self.max_gap_s).contains(&dt) {
            self.gaps += 1;
            return TotalStep::Gap;
        }
        // Most volume that can have flowed, with one count of slack for the quantisation.
        let plausible = self.max_rate_ml_s * dt.max(0.0) + 1e-6;
        let d = v_ml - v0;
        if d >= 0.0 {
            if d <= plausible.max(self.max_rate_ml_s * 0.01) {
                TotalStep::Forward(d)
            } else {
                self.resets += 1;
                TotalStep::Reset
            }
        } else if self.wrap_ml > 0.0 && d + self.wrap_ml <= plausible.max(self.max_rate_ml_s * 0.01)
        {
            self.wraps += 1;
            TotalStep::Wrapped(d + self.wrap_ml)
        } else {
            self.resets += 1;
            TotalStep::Reset
        }
    }
}

/// The state of one flow meter: latest fuel temperature, the totaliser and the window of
/// cumulative mass used for the totaliser rate.
#[derive(Debug, Clone)]
pub struct FlowMeter {
    params: MeterParams,
    fuel: Fuel,
    temp_c: Option<f64>,
    totaliser: Totaliser,
    /// Unwrapped mass since start (g), over every difference the totaliser allowed.
    mass_g: f64,
    /// (time, cumulative mass) of recent totaliser readings, for the windowed rate.
    window: VecDeque<(f64, f64)>,
    /// Frames whose status flagged the rate invalid.
    pub invalid_status: u64,
}

impl FlowMeter {
    /// A meter with these parameters, converting with this fuel's density law.
    pub fn new(params: MeterParams, fuel: Fuel) -> Self {
        FlowMeter {
            params,
            fuel,
            temp_c: None,
            totaliser: Totaliser::new(params.wrap_ml, params.max_rate_ml_s, params.max_gap_s),
            mass_g: 0.0,
            window: VecDeque::with_capacity(64),
            invalid_status: 0,
        }
    }

    /// Fuel density now (kg/L, the same number as g/mL).
    pub fn density_kg_per_l(&self) -> f64 {
        self.fuel
            .density_at(self.temp_c.unwrap_or(self.params.default_temp_c))
    }

    /// The totaliser's counters (wraps, resets, gaps).
    pub fn totaliser(&self) -> &Totaliser {
        &self.totaliser
    }

    /// Fuel mass counted by the totaliser since start (g).
    pub fn total_mass_g(&self) -> f64 {
        self.mass_g
    }

    /// Takes one frame's readings at `t_s`; returns the fuel mass rate (g/s) it yields, if any,
    /// and what the totaliser did.
    pub fn update(&mut self, t_s: f64, r: &MeterReading) -> (Option<f64>, Option<TotalStep>) {
        if let Some(temp) = r
            .temp_c
            .filter(|x| x.is_finite() && (-60.0..=150.0).contains(x))
        {
            self.temp_c = Some(temp);
        }
        let rho = self.density_kg_per_l();
        if !r.status_ok {
            self.invalid_status += 1;
        }
        let mut step = None;
        let mut total_rate = None;
        if let Some(v) = r.total_ml {
            let s = self.totaliser.update(t_s, v);
            step = Some(s);
            match s {
                TotalStep::Forward(d) | TotalStep::Wrapped(d) => {
                    self.mass_g += d * rho;
                    self.window.push_back((t_s, self.mass_g));
                }
                TotalStep::Baseline | TotalStep::Reset | TotalStep::Gap => {
                    self.window.clear();
                    self.window.push_back((t_s, self.mass_g));
                }
            }
            // Keep the newest reading at least one window old as the base.
            let w = self.params.window_s;
            while self.window.len() >= 2 && self.window[1].0 <= t_s - w + 1e-9 {
                self.window.pop_front();
            }
            if let (Some(&(ta, ma)), Some(&(tb, mb))) = (self.window.front(), self.window.back()) {
                if tb - ta >= w - 1e-9 && tb > ta {
                    total_rate = Some((mb - ma) / (tb - ta));
                }
            }
        }
        let rate = match self.params.source {
            RateSource::Rate => r
                .rate_ml_s
                .filter(|x| x.is_finite() && r.status_ok)
                .map(|q| q * rho),
            RateSource::Total => total_rate.filter(|_| r.status_ok),
        };
        (rate, step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fuel() -> Fuel {
        Fuel {
            density_kg_per_l: 0.745,
            expansion_per_k: 0.00095,
            lhv_j_per_kg: 42.6e6,
        }
    }

    const WRAP: f64 = 42_949_672.96;

    #[test]
    fn totaliser_survives_wrap_and_reset() {
        let mut t = Totaliser::new(WRAP, 50.0, 5.0);
        assert_eq!(t.update(0.0, WRAP - 0.30), TotalStep::Baseline);
        match t.update(0.1, WRAP - 0.10) {
            TotalStep::Forward(d) => assert!((d - 0.20).abs() < 1e-6, "{d}"),
            other => panic!("{other:?}"),
        }
        // Wraps: from 0.1 mL below the top to 0.2 mL: 0.3 mL flowed.
        match t.update(0.2, 0.20) {
            TotalStep::Wrapped(d) => assert!((d - 0.30).abs() < 1e-6, "{d}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(t.wraps, 1);
        // Backwards by less than a wrap, not near the top: reset.
        assert!(matches!(t.update(0.3, 0.25), TotalStep::Forward(_)));
        assert_eq!(t.update(0.4, 0.0), TotalStep::Reset);
        assert_eq!(t.resets, 1);
        assert!(matches!(t.update(0.5, 0.05), TotalStep::Forward(_)));
        // An implausible jump forwards is a reset too (a meter that came back elsewhere).
        assert_eq!(t.update(0.6, 5000.0), TotalStep::Reset);
        // A gap longer than the limit is not differenced.
        assert_eq!(t.update(10.0, 5001.0), TotalStep::Gap);
        assert!(matches!(t.update(10.1, 5001.5), TotalStep::Forward(_)));
        // Without a wrap modulus, every step backwards is a reset.
        let mut n = Totaliser::new(0.0, 50.0, 5.0);
        n.update(0.0, 10.0);
        assert_eq!(n.update(0.1, 9.0), TotalStep::Reset);
    }

    #[test]
    fn rate_signal_becomes_mass_at_fuel_temperature() {
        let mut m = FlowMeter::new(MeterParams::default(), fuel());
        let r = MeterReading {
            rate_ml_s: Some(2.0),
            temp_c: Some(35.0),
            status_ok: true,
            ..Default::default()
        };
        let (g, _) = m.update(0.0, &r);
        let rho = 0.745 / (1.0 + 0.00095 * 20.0);
        assert!((g.unwrap() - 2.0 * rho).abs() < 1e-12);
        // A bad status gives no rate.
        let bad = MeterReading {
            status_ok: false,
            ..r
        };
        assert_eq!(m.update(0.1, &bad).0, None);
        assert_eq!(m.invalid_status, 1);
    }

    #[test]
    fn totaliser_rate_over_a_window_through_wrap_and_reset() {
        let params = MeterParams {
            source: RateSource::Total,
            wrap_ml: WRAP,
            window_s: 1.0,
            ..Default::default()
        };
        let mut m = FlowMeter::new(params, fuel());
        let rho = fuel().density_at(15.0);
        // 2 mL/s, readings every 50 ms, quantised to 0.01 mL, starting 10 mL below the wrap.
        let mut last = None;
        let mut resets = 0;
        for k in 0..400 {
            let t = k as f64 * 0.05;
            let mut v = (WRAP - 10.0 + 2.0 * t).rem_euclid(WRAP);
            if t >= 12.0 {
                v = 2.0 * (t - 12.0); // the meter was reset at 12 s
            }
            let v = (v * 100.0).round() / 100.0;
            let (g, step) = m.update(
                t,
                &MeterReading {
                    total_ml: Some(v),
                    status_ok: true,
                    ..Default::default()
                },
            );
            if step == Some(TotalStep::Reset) {
                resets += 1;
            }
            if let Some(g) = g {
                assert!((g - 2.0 * rho).abs() < 0.02 * rho, "t {t}: {g}");
                last = Some(g);
            }
        }
        assert!(last.is_some());
        assert_eq!(m.totaliser().wraps, 1);
        assert_eq!(resets, 1);
        // 20 s at 2 mL/s less the 0.05 s step lost at the reset.
        assert!(
            (m.total_mass_g() - 2.0 * rho * 19.9).abs() < 0.05,
            "{}",
            m.total_mass_g()
        );
    }
}
