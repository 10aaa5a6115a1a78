//! What the vehicle could physically do, as bounds on its inputs: a value that passes its
//! signal's range in the DBC or the CSV but no car of this kind could show (a flow meter's
//! 60 mL/s read as 44 g/s from an engine whose full load burns 15, a 200 km/h speed spike in
//! town traffic) is rejected and counted like a value out of range, so the model never sees it.
//!
//! Two kinds of bound, both from the vehicle file:
//! * a ceiling per input: vehicle speed below the power-limited top speed, engine speed below
//!   the redline, fuel rate below the full-load fuel flow, engine torque below its peak, each
//!   with a margin so that a real car at its limit is never refused;
//! * a rate bound on vehicle speed: between two samples of one source the speed changes by at
//!   most [`MAX_ACCEL_MPS2`]·Δt (plus one quantisation step), which no tyre on a road exceeds.
//!
//! Used by the CAN decoder (live and offline: the same decoder reads candump logs) and by
//! offline replay for CSV files ([`Plausible::retain`]), so the daemon and replay agree.

use crate::model::road_load::{road_load, RoadConditions};
use crate::model::Vehicle;
use crate::signals::channel::{Channel, CHANNEL_COUNT};
use crate::signals::sample::MAX_SOURCES;
use crate::signals::Trace;

/// Largest believable change of vehicle speed between two samples (m/s²): about 1.2 g, above
/// any braking or launch on a road tyre (a road car brakes at up to about 1.1 g).
pub const MAX_ACCEL_MPS2: f64 = 12.0;

/// Speed change always allowed between two samples, whatever Δt (km/h): the quantisation of
/// a speed signal and two jittered time stamps.
const SPEED_SLACK_KPH: f64 = 1.0;

/// Margin on the ceilings: a car at its limit (top speed on a downhill, a redline overshoot,
/// full-load enrichment) stays inside.
const MARGIN: f64 = 1.25;

/// A floor on the brake efficiency at full load for the fuel ceiling (-): the fuel at rated
/// power is at most P_max/(η_floor·LHV). Spark-ignition engines run at 0.25–0.35 there.
const FULL_LOAD_EFFICIENCY_FLOOR: f64 = 0.20;

/// The bounds, and the speed-rate state per source (canonical units: km/h, rpm, g/s, N·m).
#[derive(Debug, Clone, PartialEq)]
pub struct Plausible {
    /// Highest believable value per input (canonical units); infinite where there is none.
    pub ceiling: [f64; CHANNEL_COUNT],
    /// The last accepted vehicle speed per source: (time s, km/h).
    last_speed: [Option<(f64, f64)>; MAX_SOURCES],
}

impl Default for Plausible {
    /// No vehicle known: no ceilings, only the speed-rate bound.
    fn default() -> Self {
        Plausible {
            ceiling: [f64::INFINITY; CHANNEL_COUNT],
            last_speed: [None; MAX_SOURCES],
        }
    }
}

impl Plausible {
    /// The bounds of `v`.
    pub fn for_vehicle(v: &Vehicle) -> Plausible {
        let mut p = Plausible::default();
        p.ceiling[Channel::Speed.index()] = MARGIN * top_speed_mps(v) * 3.6;
        p.ceiling[Channel::EngineRpm.index()] = MARGIN * v.engine.redline_rpm;
        // ṁ_max = P_max/(η_floor·LHV) (g/s).
        p.ceiling[Channel::FuelRate.index()] = MARGIN * v.engine.max_power_kw * 1e3
            / (FULL_LOAD_EFFICIENCY_FLOOR * v.fuel.lhv_j_per_kg)
            * 1e3;
        p.ceiling[Channel::EngineTorque.index()] = MARGIN * v.engine.max_torque_nm;
        p
    }

    /// Whether `value` of `channel` from source `priority` at `t_s` is believable; an accepted
    /// speed becomes the source's reference for the rate bound.
    pub fn accept(&mut self, channel: Channel, priority: u8, t_s: f64, value: f64) -> bool {
        if value > self.ceiling[channel.index()] {
            return false;
        }
        if channel != Channel::Speed {
            return true;
        }
        let slot = &mut self.last_speed[usize::from(priority).min(MAX_SOURCES - 1)];
        if let Some((t0, v0)) = *slot {
            let dt = (t_s - t0).abs();
            let allowed = MAX_ACCEL_MPS2 * 3.6 * dt + SPEED_SLACK_KPH;
            if (value - v0).abs() > allowed {
                return false;
            }
        }
        *slot = Some((t_s, value));
        true
    }

    /// Drops the unbelievable samples of a trace read from a file (one source per channel),
    /// with one warning per channel naming the first one; returns how many were dropped.
    pub fn retain(&mut self, trace: &mut Trace) -> usize {
        let mut tally = Tally::default();
        self.retain_from(trace, [0; CHANNEL_COUNT], &mut tally);
        tally.report(self, trace)
    }

    /// [`Plausible::retain`] on the samples of each channel from `from` on (those a reader
    /// added since the last call), the dropped ones counted in `tally`, whose
    /// [`Tally::report`] gives the warnings once the trace is read: a trace read and replayed
    /// piece by piece is filtered as the whole one would be (each channel's samples are
    /// checked in order, and only the speed's rate bound has a state, kept here).
    pub fn retain_from(
        &mut self,
        trace: &mut Trace,
        from: [usize; CHANNEL_COUNT],
        tally: &mut Tally,
    ) {
        for ch in Channel::ALL {
            // Without a ceiling only the speed has a bound to check (the rate): every sample
            // of another channel is accepted, so its series is not walked.
            if ch != Channel::Speed && self.ceiling[ch.index()] == f64::INFINITY {
                continue;
            }
            let (n, first) = &mut tally.dropped[ch.index()];
            let this = &mut *self;
            trace.retain_samples_from(ch, from[ch.index()], |t, v| {
                let ok = this.accept(ch, 0, t, v);
                if !ok {
                    *n += 1;
                    first.get_or_insert((t, v));
                }
                ok
            });
        }
    }
}

/// The samples [`Plausible::retain_from`] dropped per channel: how many, and the first (time
/// s, value).
#[derive(Debug, Clone, Default)]
pub struct Tally {
    dropped: [(usize, Option<(f64, f64)>); CHANNEL_COUNT],
}

impl Tally {
    /// One warning per channel with dropped samples, naming the first; returns how many
    /// were dropped in all.
    pub fn report(&self, p: &Plausible, trace: &mut Trace) -> usize {
        let mut dropped = 0;
        for ch in Channel::ALL {
            let (n, first) = self.dropped[ch.index()];
            if let Some((t, v)) = first {
                dropped += n;
                let why = if v > p.ceiling[ch.index()] {
                    format!(
                        "above what this vehicle can do ({:.1})",
                        p.ceiling[ch.index()]
                    )
                } else {
                    format!("a jump of more than {MAX_ACCEL_MPS2} m/s²")
                };
                let origin = trace.origin.clone();
                trace.warn(format!(
                    "{origin}: {} {n} implausible value{} dropped, the first {v:.2} at {t:.2} s: {why}",
                    ch.column(),
                    if n == 1 { "" } else { "s" }
                ));
            }
        }
        dropped
    }
}

/// Top speed on a flat road in still standard air where the road load takes the rated power
/// (m/s), by bisection on P(v) = F(v)·v, which rises with v.
fn top_speed_mps(v: &Vehicle) -> f64 {
    let cond = RoadConditions {
        mass_kg: v.body.mass_kg,
        grade: 0.0,
        density_kg_m3: 1.2,
        headwind_mps: 0.0,
        g_mps2: 9.81,
    };
    let p_max = v.engine.max_power_kw * 1e3;
    let power = |s: f64| road_load(&v.body, &cond, s, s, 1.0).total_w();
    let (mut lo, mut hi) = (0.0_f64, 150.0_f64);
    if power(hi) < p_max {
        return hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if power(mid) < p_max {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fusion() -> Vehicle {
        crate::config::catalogue::vehicle(None).unwrap()
    }

    #[test]
    fn ceilings_of_the_fusion_are_physical() {
        let p = Plausible::for_vehicle(&fusion());
        let top_kph = p.ceiling[Channel::Speed.index()] / MARGIN;
        // A 130 kW mid-size saloon: a top speed of about 200 km/h.
        assert!((180.0..240.0).contains(&top_kph), "{top_kph}");
        let fuel = p.ceiling[Channel::FuelRate.index()];
        assert!((12.0..25.0).contains(&fuel), "{fuel}");
        assert!(fuel < 44.4, "the 60 mL/s meter reading is refused");
    }

    #[test]
    fn a_speed_spike_is_refused_and_the_trace_goes_on() {
        let mut p = Plausible::for_vehicle(&fusion());
        assert!(p.accept(Channel::Speed, 0, 0.00, 50.0));
        assert!(p.accept(Channel::Speed, 0, 0.01, 50.2));
        assert!(!p.accept(Channel::Speed, 0, 0.02, 200.0), "spike");
        assert!(p.accept(Channel::Speed, 0, 0.03, 50.3), "back to the road");
        // Hard braking at 1 g over a second is fine; another source has its own reference.
        assert!(p.accept(Channel::Speed, 0, 1.03, 50.3 - 35.0));
        assert!(p.accept(Channel::Speed, 1, 1.03, 120.0));
        assert!(!p.accept(Channel::FuelRate, 0, 2.0, 44.4));
        assert!(p.accept(Channel::FuelRate, 0, 2.0, 4.4));
    }

    #[test]
    fn a_trace_loses_only_its_implausible_samples() {
        let mut t = Trace::new("x.csv");
        for k in 0..100 {
            let time = f64::from(k) * 0.1;
            let speed = if k == 50 { 200.0 } else { 40.0 };
            t.push(Channel::Speed, time, speed);
            t.push(Channel::FuelRate, time, if k == 70 { 44.4 } else { 1.5 });
        }
        let n = Plausible::for_vehicle(&fusion()).retain(&mut t);
        assert_eq!(n, 2);
        assert_eq!(t.series(Channel::Speed).len(), 99);
        assert_eq!(t.series(Channel::FuelRate).len(), 99);
        assert_eq!(t.warning_count, 2);
        assert!(t.warnings[0].contains("speed_kph") && t.warnings[0].contains("x.csv"));
    }
}
