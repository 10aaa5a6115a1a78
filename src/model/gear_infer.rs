//! Gear inference for loggers that report no gear (OBD-II does not): from the measured engine
//! speed over the wheel speed and the vehicle's ratios, and the gear the step uses in observer
//! mode, checked against the redline.
//!
//! The measured overall ratio is R = ω_e/ω_fd, with ω_e the engine speed and ω_fd = v·i_fd/r the
//! speed behind the final drive (rad/s), so that in gear g with the clutch closed R = i_g.
//! With q_g = R/i_g:
//! - a gear fits when |q_g − 1| ≤ [`FIT_TOLERANCE`] (tyre radius, rpm noise, resampling lag); the
//!   gear of the last step is kept while it fits within [`STAY_TOLERANCE`], so that noise does
//!   not flip between neighbours;
//! - behind a torque converter the engine turns faster than the turbine when unlocked:
//!   1 ≤ q_g ≤ 1/SR_min with SR_min = [`MIN_SLIP_SPEED_RATIO`], and the gear with the smallest
//!   such q_g is taken (converter slip);
//! - a clutch that slips at launch puts the engine above first gear's speed, q_1 > 1, below
//!   [`LAUNCH_MAX_KPH`]: first gear, slipping;
//! - an engine near idle, |n_e − n_idle| ≤ max([`IDLE_BAND_RPM`], 0.2·n_idle), that fits no gear
//!   is decoupled: clutch open or neutral, gear 0 (e.g. coasting to a stop, waiting at lights);
//! - nothing else fits: no inference (the model's gear is used).
//!
//! A CVT has no steps: it is in drive (1) unless the engine idles decoupled below what the
//! overdrive ratio would turn it at.

use crate::model::driveline::{final_drive_speed_rad_s, within_redline, DrivelineConstants};
use crate::model::driveline::{RAD_S_PER_RPM, RPM_PER_RAD_S};
use crate::model::params::{TransmissionKind, Vehicle};

/// Relative mismatch within which a measured overall ratio fits a gear (-).
pub const FIT_TOLERANCE: f64 = 0.07;
/// Relative mismatch within which the last step's gear is kept (-).
pub const STAY_TOLERANCE: f64 = 0.12;
/// Lowest converter speed ratio ω_t/ω_e taken as slip rather than a mismatch (-).
pub const MIN_SLIP_SPEED_RATIO: f64 = 0.6;
/// Half-width of the idle band for a decoupled engine, at least (rpm).
pub const IDLE_BAND_RPM: f64 = 150.0;
/// Vehicle speed below which an engine faster than first gear is a slipping launch (km/h).
pub const LAUNCH_MAX_KPH: f64 = 25.0;
/// Vehicle speed below which nothing is inferred from the ratio: the wheel speed is too small
/// to divide by (km/h).
pub const STANDSTILL_KPH: f64 = 3.0;

/// The inference's memory: the gear of the last step it inferred.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GearInference {
    last: Option<u8>,
}

impl GearInference {
    /// The gear at vehicle speed v (m/s) and measured engine speed (rpm): `Some(0)` for a
    /// decoupled engine (clutch open, neutral), `Some(g)` for gear g, `None` without a measured
    /// engine speed or where nothing fits.
    pub fn infer(
        &mut self,
        vehicle: &Vehicle,
        k: &DrivelineConstants,
        speed_mps: f64,
        engine_rpm: Option<f64>,
    ) -> Option<u8> {
        let g = engine_rpm
            .filter(|r| r.is_finite() && *r >= 0.0)
            .and_then(|rpm| infer_gear(vehicle, k, speed_mps, rpm, self.last));
        self.last = g;
        g
    }
}

/// One inference as [`GearInference::infer`] describes, from the last step's gear `last`.
pub fn infer_gear(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    speed_mps: f64,
    engine_rpm: f64,
    last: Option<u8>,
) -> Option<u8> {
    let e = &vehicle.engine;
    let near_idle = (engine_rpm - e.idle_rpm).abs() <= IDLE_BAND_RPM.max(0.2 * e.idle_rpm)
        || engine_rpm < e.idle_rpm;
    let kph = speed_mps * 3.6;
    let kind = vehicle.driveline.kind;
    let converter = kind.has_converter();
    if kph.is_nan() || kph < STANDSTILL_KPH {
        // Standing: a decoupled engine for a clutch; behind a converter drive or neutral look
        // alike, so the model decides.
        return if converter { None } else { Some(0) };
    }
    let fd = final_drive_speed_rad_s(k, speed_mps);
    let ratio = engine_rpm * RAD_S_PER_RPM / fd;
    let ratios = &vehicle.driveline.gear_ratios;
    if kind == TransmissionKind::Cvt {
        let od = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        return if near_idle && ratio < od * (1.0 - FIT_TOLERANCE) {
            Some(0)
        } else {
            Some(1)
        };
    }
    let q = |g: u8| ratio / ratios[usize::from(g) - 1];
    let n = ratios.len() as u8;
    if let Some(g) = last.filter(|g| (1..=n).contains(g)) {
        if (q(g) - 1.0).abs() <= STAY_TOLERANCE {
            return Some(g);
        }
    }
    let best = (1..=n).min_by(|&a, &b| (q(a) - 1.0).abs().total_cmp(&(q(b) - 1.0).abs()))?;
    if (q(best) - 1.0).abs() <= FIT_TOLERANCE {
        return Some(best);
    }
    if converter {
        // Near idle an unlocked converter creeps or overruns at any speed ratio: no gear can be
        // told from the engine speed, and a converter never decouples the engine while rolling.
        if near_idle {
            return None;
        }
        // Unlocked: the engine is faster than the turbine by the converter's slip.
        let slipping = (1..=n)
            .filter(|&g| (1.0..=1.0 / MIN_SLIP_SPEED_RATIO).contains(&q(g)))
            .min_by(|&a, &b| q(a).total_cmp(&q(b)));
        return slipping;
    }
    if near_idle {
        return Some(0);
    }
    if q(1) > 1.0 && kph < LAUNCH_MAX_KPH {
        return Some(1);
    }
    None
}

/// Does the model's gear agree with the measured engine speed (rpm) at vehicle speed v (m/s)?
/// With the clutch closed q = R/i_g within [`STAY_TOLERANCE`] of 1; behind a converter also any
/// slip, q ≥ 1 − tol (see [`infer_gear`]).
pub fn gear_agrees(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    speed_mps: f64,
    engine_rpm: f64,
    gear: u8,
) -> bool {
    if gear == 0 || usize::from(gear) > vehicle.gears() {
        return false;
    }
    let fd = final_drive_speed_rad_s(k, speed_mps);
    let q =
        engine_rpm * RAD_S_PER_RPM / (fd * vehicle.driveline.gear_ratios[usize::from(gear) - 1]);
    if (q - 1.0).abs() <= STAY_TOLERANCE {
        return true;
    }
    // Behind an unlocked converter the engine may run any amount faster than the turbine (at
    // stall the turbine stands).
    vehicle.driveline.kind.has_converter() && q >= 1.0 - STAY_TOLERANCE
}

/// The gear a step uses and whether the logged gear had to be replaced. In observer mode: the
/// logged gear (if the box has it); without one, the model's gear while it agrees with the
/// measured engine speed ([`gear_agrees`]), else the inferred one; else the model's. In
/// simulation mode the model's. A logged or inferred gear that would turn the engine above the
/// redline at this speed is replaced by the lowest gear that does not ([`within_redline`]) and
/// flagged; a CVT's drive is "gear" 1. Always inlined: the step calls it once a step.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn gear_for_step(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    observer: bool,
    logged: Option<u8>,
    inferred: Option<u8>,
    engine_rpm: Option<f64>,
    modelled: u8,
    speed_mps: f64,
) -> (u8, bool) {
    let chosen = match (observer, logged, inferred) {
        (true, Some(g), _) if usize::from(g) <= vehicle.gears() => g,
        (true, None, Some(g))
            if g != modelled
                && !engine_rpm.is_some_and(|r| gear_agrees(vehicle, k, speed_mps, r, modelled)) =>
        {
            g
        }
        _ => return (modelled, false),
    };
    if chosen == 0 {
        return (0, false);
    }
    if vehicle.driveline.kind == TransmissionKind::Cvt {
        return (1, false);
    }
    let fd = final_drive_speed_rad_s(k, speed_mps);
    let g = within_redline(vehicle, fd, chosen);
    (g, g != chosen)
}

/// Engine speed of gear g at vehicle speed v with the clutch closed (rpm), for reports and
/// tests: n = v/r·i_fd·i_g·30/π.
pub fn gear_rpm(vehicle: &Vehicle, k: &DrivelineConstants, speed_mps: f64, gear: u8) -> f64 {
    let i = usize::from(gear.max(1)).min(vehicle.gears()) - 1;
    final_drive_speed_rad_s(k, speed_mps) * vehicle.driveline.gear_ratios[i] * RPM_PER_RAD_S
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manual() -> Vehicle {
        let text = include_str!("../../config/vehicles/ford-fusion-2011.toml");
        let start = text.find("[torque_converter]").unwrap();
        let end = text.find("[shift]").unwrap();
        let text = format!("{}{}", &text[..start], &text[end..])
            .replace("[driveline]", "[driveline]\nkind = \"manual\"");
        Vehicle::from_toml(&text, "manual.toml").unwrap()
    }

    /// Each gear is found from its own engine speed, also with a few percent of error; an
    /// idling engine while rolling is decoupled; a launch is first gear; a speed that fits no
    /// gear and is not idle gives nothing.
    #[test]
    fn gears_from_engine_speed() {
        let v = manual();
        let k = DrivelineConstants::new(&v);
        let speed = 60.0 / 3.6;
        for g in 1..=6u8 {
            for err in [0.97, 1.0, 1.04] {
                let rpm = gear_rpm(&v, &k, speed, g) * err;
                assert_eq!(infer_gear(&v, &k, speed, rpm, None), Some(g), "{g} {err}");
            }
        }
        assert_eq!(infer_gear(&v, &k, 80.0 / 3.6, 700.0, None), Some(0));
        assert_eq!(infer_gear(&v, &k, 0.0, 1500.0, None), Some(0));
        let launch = gear_rpm(&v, &k, 8.0 / 3.6, 1) * 1.8;
        assert_eq!(infer_gear(&v, &k, 8.0 / 3.6, launch, None), Some(1));
        // Between 5th (1.00) and 6th (0.75): 0.87 fits neither within 7 %.
        let between = gear_rpm(&v, &k, 100.0 / 3.6, 5) * 0.87;
        assert_eq!(infer_gear(&v, &k, 100.0 / 3.6, between, None), None);
    }

    /// A logged gear that would over-speed the engine is replaced and flagged; a fitting one is
    /// kept; simulation mode uses the model's.
    #[test]
    fn logged_gear_is_checked_against_the_redline() {
        let v = manual();
        let k = DrivelineConstants::new(&v);
        let speed = 150.0 / 3.6;
        let (g, flagged) = gear_for_step(&v, &k, true, Some(1), None, None, 5, speed);
        assert!(g > 1 && flagged, "{g}");
        assert!(gear_rpm(&v, &k, speed, g) <= v.engine.redline_rpm);
        assert_eq!(
            gear_for_step(&v, &k, true, Some(5), None, None, 3, speed),
            (5, false)
        );
        assert_eq!(
            gear_for_step(&v, &k, false, Some(1), None, None, 4, speed),
            (4, false)
        );
        let sixth = gear_rpm(&v, &k, speed, 6);
        assert_eq!(
            gear_for_step(&v, &k, true, None, Some(6), Some(sixth), 3, speed),
            (6, false)
        );
        // The model's gear is kept while it agrees with the engine speed.
        let third = gear_rpm(&v, &k, speed, 3);
        assert_eq!(
            gear_for_step(&v, &k, true, None, Some(4), Some(third), 3, speed),
            (3, false)
        );
    }
}
