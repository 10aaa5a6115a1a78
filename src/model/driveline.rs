//! Driveline: speeds through final drive and gearbox, the shift schedule and lock-up, and the
//! gearbox plus transaxle mechanical efficiency.

use crate::model::cvt::CvtConstants;
use crate::model::engine::{max_power_w, EngineConstants};
use crate::model::float::within;
use crate::model::params::{GearboxEfficiency, ShiftSchedule, TransmissionKind, Vehicle};

pub use crate::model::constants::{RAD_S_PER_RPM, RPM_PER_RAD_S};

/// Constants of the driveline derived once from the vehicle, so that the 100 ms step divides
/// by no parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrivelineConstants {
    /// i_fd/r (rad/m): speed behind the final drive per unit vehicle speed.
    final_drive_per_m: f64,
    /// 1/(θ_hot − θ_cold) (1/K), the transmission oil's cold fraction per kelvin.
    inv_trans_span: f64,
    /// The economy line and ratio span of a CVT; `None` for a stepped gearbox.
    cvt: Option<CvtConstants>,
    /// The hard-driving hold of the shift schedule; `None` without
    /// `shift.hold_time_constant_s` (or for a CVT, which has no upshifts to hold).
    hold: Option<HoldConstants>,
}

/// Constants of the hard-driving hold (see [`ShiftState::hold`]), derived once from the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HoldConstants {
    /// Load fraction λ_h = P_max(n_up,light)/P_rated (-) above which the hold is set: the
    /// demand the engine cannot meet at the light-load upshift speed.
    from_load: f64,
    /// 1/τ (1/s), the hold's decay rate.
    inv_tau: f64,
}

impl HoldConstants {
    /// The hold of `vehicle`, `None` where its file has no time constant or its box no steps.
    ///
    /// The threshold is a statement about the schedule itself, not a new number: the economy
    /// (light-load) line takes the engine no higher than n_up,light, so a wheel power above the
    /// full-load power there, P_max(n_up,light) = min(T_max·ω, P_rated·x·(2 − x)) with
    /// x = n_up,light/n_rated (the full-load curve of [`crate::model::engine::max_power_w`]), is a
    /// demand the economy schedule cannot serve: the driver is asking for power. For the 2018
    /// Camry (250 N·m, 1,600 rpm) that is 41.9 kW, 28 % of its 151 kW; the D3 UDDS and HWFET
    /// traces peak near 37 and 34 kW at the wheels, US06 near 69 kW. Wheel power is compared
    /// with engine power (the gearbox losses left out), so the hold is set a little late.
    fn of(vehicle: &Vehicle) -> Option<Self> {
        let tau = vehicle.shift.hold_time_constant_s?;
        if vehicle.driveline.kind == TransmissionKind::Cvt || tau.is_nan() || tau <= 0.0 {
            return None;
        }
        let e = &vehicle.engine;
        let rated_w = e.max_power_kw * 1000.0;
        let n = vehicle.shift.upshift_rpm_light;
        let full_w = max_power_w(e, &EngineConstants::new(e), n * RAD_S_PER_RPM);
        let from_load = full_w / rated_w;
        from_load.is_finite().then_some(HoldConstants {
            from_load: from_load.clamp(0.0, 1.0),
            inv_tau: 1.0 / tau,
        })
    }

    /// The hold after a step of `dt` s at load fraction `load` from hold `h` (-): 1 while the
    /// demand is above the threshold, else h·e^(−dt/τ) (the exact solution of dh/dt = −h/τ over
    /// the step, so the decay does not depend on the step length).
    #[inline]
    fn advance(&self, h: f64, load: f64, dt: f64) -> f64 {
        if load > self.from_load {
            1.0
        } else if h > 0.0 {
            let next = h * (-dt * self.inv_tau).exp();
            // Below 10⁻³ the hold moves the upshift line by under 0.1 % of its span (a few
            // rpm): end it, so that a calm trip returns to exactly the memoryless schedule.
            if next < 1e-3 {
                0.0
            } else {
                next
            }
        } else {
            0.0
        }
    }
}

impl DrivelineConstants {
    /// The constants of a vehicle's driveline.
    pub fn new(vehicle: &Vehicle) -> Self {
        let t = &vehicle.thermal;
        DrivelineConstants {
            final_drive_per_m: vehicle.driveline.final_drive_ratio / vehicle.body.wheel_radius_m,
            inv_trans_span: 1.0 / (t.trans_hot_c - t.trans_cold_c),
            cvt: (vehicle.driveline.kind == TransmissionKind::Cvt)
                .then(|| CvtConstants::new(vehicle)),
            hold: HoldConstants::of(vehicle),
        }
    }
}

/// Transmission input (turbine) speed in gear g (1-based), ω_t = v/r · i_fd · i_g (rad/s).
pub fn turbine_speed_rad_s(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    speed_mps: f64,
    gear: u8,
) -> f64 {
    in_gear(vehicle, final_drive_speed_rad_s(k, speed_mps), gear)
}

/// Transmission input speed of any gearbox (rad/s): in gear g of a stepped box
/// ω_t = v/r · i_fd · i_g as [`turbine_speed_rad_s`]; in a CVT the ratio the economy line sets
/// at load fraction λ = P_wheel/P_rated, ω_t = clamp(ω_econ(λ), i_od·ω_fd, i_launch·ω_fd) (see
/// [`crate::model::cvt`]).
#[inline]
pub fn input_speed_rad_s(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    speed_mps: f64,
    gear: u8,
    load: f64,
) -> f64 {
    let fd = final_drive_speed_rad_s(k, speed_mps);
    match &k.cvt {
        Some(c) => c.input_speed_rad_s(fd, load),
        None => in_gear(vehicle, fd, gear),
    }
}

/// The lowest gear at or above `gear` that keeps the engine at or below the redline at this
/// speed behind the final drive (rad/s), or top gear when none does (the engine speed is then
/// held at the redline by [`crate::model::bounds`]): ω_fd·i_g·30/π ≤ n_redline.
pub fn within_redline(vehicle: &Vehicle, final_drive_rad_s: f64, gear: u8) -> u8 {
    let n = vehicle.gears() as u8;
    let redline = vehicle.engine.redline_rpm;
    let mut g = gear.clamp(1, n.max(1));
    while g < n && in_gear(vehicle, final_drive_rad_s, g) * RPM_PER_RAD_S > redline {
        g += 1;
    }
    g
}

/// Speed behind the final drive per unit gear ratio, v · i_fd/r (rad/s): the part of ω_t that
/// does not depend on the gear, computed once when several gears are tried.
#[inline]
pub fn final_drive_speed_rad_s(k: &DrivelineConstants, speed_mps: f64) -> f64 {
    speed_mps.max(0.0) * k.final_drive_per_m
}

/// ω_t = (v/r · i_fd) · i_g from the speed behind the final drive (rad/s); gears outside the
/// box are clamped to first and top.
#[inline]
fn in_gear(vehicle: &Vehicle, final_drive_rad_s: f64, gear: u8) -> f64 {
    let ratios = &vehicle.driveline.gear_ratios;
    let i = (gear.max(1) as usize).min(ratios.len()) - 1;
    final_drive_rad_s * ratios[i]
}

/// Fraction of "cold" of the transmission oil, x = clamp((θ_hot − θ)/(θ_hot − θ_cold), 0, 1).
pub fn trans_cold_fraction(vehicle: &Vehicle, k: &DrivelineConstants, trans_oil_c: f64) -> f64 {
    ((vehicle.thermal.trans_hot_c - trans_oil_c) * k.inv_trans_span).clamp(0.0, 1.0)
}

/// Gearbox + transaxle efficiency η = c0 + c_ω·ω_in + c_T·|T_in| + c_g·g + c_θ·θ_oil,
/// clamped to [min, max] (-).
#[inline]
pub fn gearbox_efficiency(
    g: &GearboxEfficiency,
    input_speed_rad_s: f64,
    input_torque_nm: f64,
    gear: u8,
    oil_c: f64,
) -> f64 {
    let rest = gearbox_efficiency_without_torque(g, input_speed_rad_s, gear, oil_c);
    gearbox_efficiency_at_torque(g, rest, input_torque_nm)
}

/// The terms of the gearbox efficiency that do not depend on torque,
/// c0 + c_ω·ω_in + c_g·g + c_θ·θ_oil (-): fixed within one step's lanes at one gear.
#[inline]
pub fn gearbox_efficiency_without_torque(
    g: &GearboxEfficiency,
    input_speed_rad_s: f64,
    gear: u8,
    oil_c: f64,
) -> f64 {
    g.c0 + g.per_rad_s * input_speed_rad_s + g.per_gear * gear as f64 + g.per_c * oil_c
}

/// The gearbox efficiency from its torque-free terms `rest`,
/// η = clamp(rest + c_T·|T_in|, min, max) (-).
#[inline]
pub fn gearbox_efficiency_at_torque(g: &GearboxEfficiency, rest: f64, input_torque_nm: f64) -> f64 {
    within(rest + g.per_nm * input_torque_nm.abs(), g.min, g.max)
}

/// Power at the transmission input for a power P_out at the wheels (W), and the loss (W).
/// Driving: P_in = P_out/η; overrun: P_in = P_out·η. The loss P_in − P_out is never negative.
#[inline]
pub fn gearbox_input_power(p_out_w: f64, efficiency: f64) -> (f64, f64) {
    let p_in = if p_out_w >= 0.0 {
        p_out_w / efficiency
    } else {
        p_out_w * efficiency
    };
    (p_in, p_in - p_out_w)
}

/// The state the shift logic keeps between steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftState {
    /// Gear engaged, 1-based (1 at standstill).
    pub gear: u8,
    /// Time since the last shift (s).
    pub since_shift_s: f64,
    /// Hard-driving hold h (-), 0 to 1: the memory of a recent demand above the economy
    /// schedule's reach, which moves the upshift line from its load λ toward the full-load line,
    /// read at λ + h·(1 − λ) (see `shift.hold_time_constant_s`). Always 0 without the key.
    pub hold: f64,
}

impl Default for ShiftState {
    fn default() -> Self {
        ShiftState {
            gear: 1,
            since_shift_s: 0.0,
            hold: 0.0,
        }
    }
}

/// Upshift and downshift thresholds at load fraction λ and cold fraction x (rpm):
/// n_up = (n_up,light + λ·(n_up,full − n_up,light))·(1 + k_cold·x),
/// n_dn = n_dn,light + λ·(n_dn,full − n_dn,light).
pub fn shift_thresholds_rpm(s: &ShiftSchedule, load: f64, cold: f64) -> (f64, f64) {
    let l = load.clamp(0.0, 1.0);
    let up = (s.upshift_rpm_light + l * (s.upshift_rpm_full - s.upshift_rpm_light))
        * (1.0 + s.cold_delay * cold);
    let dn = s.downshift_rpm_light + l * (s.downshift_rpm_full - s.downshift_rpm_light);
    (up, dn)
}

/// Metres per second per mile per hour (exact: 1 mph = 1609.344 m / 3600 s).
const MPS_PER_MPH: f64 = 0.44704;

/// Lowest vehicle speed at which a manual gearbox is shifted out of each gear, from first
/// upwards (mph). A manual is driven on the dynamometer at the shift speeds its maker
/// recommends to the buyer (40 CFR 86.128, "Transmissions"), which owner's manuals print as a
/// vehicle speed per upshift. Tables found: 2015 Mitsubishi Mirage 15/28/36/45 mph when
/// accelerating and 15/19/33/45 when cruising; 2006 Dodge Viper 17/–/–/27/42 (a skip shift
/// from first to fourth); a GM 2.4 L five-speed (Polaris Slingshot) 17/24/35/41/50. A maker
/// sets its recommendation for economy, so the earliest speed printed for each upshift is
/// taken: 15, 19, 33, 27, 42 (the fourth is no constraint past the third's 33). Estimate for a
/// car whose own table is not known; above fifth gear the engine-speed schedule alone decides.
pub const MANUAL_UPSHIFT_MPH: [f64; 5] = [15.0, 19.0, 33.0, 27.0, 42.0];

/// Vehicle speed below which a manual's driver has the clutch pressed on overrun (mph): on
/// decelerations to a stop the clutch is pressed once the speed drops below 15 mph (40 CFR
/// 86.128).
pub const MANUAL_DECLUTCH_MPH: f64 = 15.0;

/// Vehicle speed below which a manual gearbox stays in `gear` however light the load (m/s):
/// [`MANUAL_UPSHIFT_MPH`] for the first five gears, none above; 1 mph = 0.44704 m/s. Above
/// it the upshift still waits for the load-dependent upshift speed of the schedule.
#[inline]
pub fn manual_upshift_speed_mps(gear: u8) -> f64 {
    match MANUAL_UPSHIFT_MPH.get(usize::from(gear.max(1)) - 1) {
        Some(mph) => mph * MPS_PER_MPH,
        None => 0.0,
    }
}

/// Advances the shift schedule by one step. Upshifts go one gear at a time after the dwell
/// time; downshifts (kick-down) go straight to the highest gear that keeps the engine above
/// the downshift speed. Below 2 km/h the box is in first.
#[inline]
pub fn shift(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    state: ShiftState,
    speed_mps: f64,
    load: f64,
    cold: f64,
    dt: f64,
) -> ShiftState {
    let [next] = shift_at_colds(vehicle, k, state, speed_mps, load, [cold], dt);
    next
}

/// [`shift`] from one state at several cold fractions at once, each result exactly what
/// [`shift`] gives at that fraction: the estimator advances the modelled schedule and the
/// hot-oil one (for the transmission attribution) from the same state on most steps, and the
/// two differ only in the upshift speed, n_up·(1 + k_cold·x). Always inlined, with
/// [`shift_stepped`]: the step runs it every step, and out of line the two calls cost about
/// 15 M instructions of a UDDS×10 replay.
#[inline(always)]
pub fn shift_at_colds<const N: usize>(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    state: ShiftState,
    speed_mps: f64,
    load: f64,
    colds: [f64; N],
    dt: f64,
) -> [ShiftState; N] {
    let n = vehicle.gears() as u8;
    let next = ShiftState {
        gear: state.gear.clamp(1, n),
        since_shift_s: state.since_shift_s + dt,
        hold: match &k.hold {
            Some(h) => h.advance(state.hold, load, dt),
            None => state.hold,
        },
    };
    if k.cvt.is_some() {
        // A CVT has no steps: "gear" 1 is drive, the ratio is set by `input_speed_rad_s`.
        return [ShiftState { gear: 1, ..next }; N];
    }
    let picked = shift_stepped(vehicle, k, next, speed_mps, load, colds);
    // No shift may over-speed the engine: a gear that would is left for the next one up at
    // once, whatever the dwell (a driver or controller would never select it).
    let behind_final_drive = final_drive_speed_rad_s(k, speed_mps);
    // In place rather than `array::map`, which the compiler left as an out-of-line drain
    // once the state grew the hold (about 5 M instructions a UDDS×10 replay).
    let mut picked = picked;
    for s in picked.iter_mut() {
        let g = within_redline(vehicle, behind_final_drive, s.gear);
        if g != s.gear {
            *s = ShiftState {
                gear: g,
                since_shift_s: 0.0,
                ..*s
            };
        }
    }
    picked
}

/// The stepped schedule of [`shift_at_colds`] from the state `next` (gear clamped, dwell
/// advanced), before the redline check. Always inlined (see [`shift_at_colds`]).
#[inline(always)]
fn shift_stepped<const N: usize>(
    vehicle: &Vehicle,
    k: &DrivelineConstants,
    next: ShiftState,
    speed_mps: f64,
    load: f64,
    colds: [f64; N],
) -> [ShiftState; N] {
    let n = vehicle.gears() as u8;
    if speed_mps < 2.0 / 3.6 {
        let first = if next.gear != 1 {
            ShiftState {
                gear: 1,
                since_shift_s: 0.0,
                ..next
            }
        } else {
            next
        };
        return [first; N];
    }
    let (_, dn) = shift_thresholds_rpm(&vehicle.shift, load, 0.0);
    let behind_final_drive = final_drive_speed_rad_s(k, speed_mps);
    let rpm = |g: u8| in_gear(vehicle, behind_final_drive, g) * RPM_PER_RAD_S;
    let rpm_now = rpm(next.gear);
    if rpm_now < dn && next.gear > 1 {
        let mut g = next.gear - 1;
        while g > 1 && rpm(g) < dn {
            g -= 1;
        }
        return [ShiftState {
            gear: g,
            since_shift_s: 0.0,
            ..next
        }; N];
    }
    let may_upshift = next.since_shift_s >= vehicle.shift.min_dwell_s
        && next.gear < n
        && rpm(next.gear + 1) > dn * 1.1
        && (vehicle.driveline.kind != TransmissionKind::Manual
            || speed_mps >= manual_upshift_speed_mps(next.gear));
    // The hold reads the upshift line nearer the full-load one, λ_up = λ + h·(1 − λ); without
    // a hold (h = 0 always) λ_up is λ itself.
    let load_up = if next.hold > 0.0 {
        load + next.hold * (1.0 - load.clamp(0.0, 1.0))
    } else {
        load
    };
    let mut out = [next; N];
    for (o, cold) in out.iter_mut().zip(colds) {
        let (up, _) = shift_thresholds_rpm(&vehicle.shift, load_up, cold);
        if may_upshift && rpm_now > up {
            *o = ShiftState {
                gear: next.gear + 1,
                since_shift_s: 0.0,
                ..next
            };
        }
    }
    out
}

/// Is the lock-up clutch closed? Gear at or above the lock-up gear (any "gear" of a CVT) and
/// vehicle speed above the lock-up speed, raised by cold oil: v > v_lock·(1 + k_cold·x).
/// Without a converter (manual, dual-clutch) this is the launch clutch past the launch (see
/// [`crate::model::clutch`]): in first gear once the input shaft turns at the light launch
/// speed, ω_t ≥ ω_L,light; in the other gears once it turns above idle, ω_t ≥ ω_idle, with
/// ω_t = v/r · i_fd · i_g. A manual's clutch is not closed below [`MANUAL_DECLUTCH_MPH`]
/// either: on overrun its driver has the pedal down, and driving it slips only where the
/// launch speed is above the shaft's. Compared in m/s: the vehicle file's km/h is converted,
/// not the step's speed back to km/h (one conversion per quantity).
pub fn locked_up(vehicle: &Vehicle, gear: u8, speed_mps: f64, cold: f64) -> bool {
    let Some(tc) = &vehicle.torque_converter else {
        let e = &vehicle.engine;
        let ratio = vehicle
            .driveline
            .gear_ratios
            .get(usize::from(gear.max(1)) - 1)
            .copied()
            .unwrap_or(1.0)
            * vehicle.driveline.final_drive_ratio;
        let input_rpm = speed_mps.max(0.0) / vehicle.body.wheel_radius_m * ratio * RPM_PER_RAD_S;
        let closes_rpm = if gear <= 1 {
            within(vehicle.clutch.launch_rpm_light, e.idle_rpm, e.redline_rpm)
        } else {
            e.idle_rpm
        };
        let pedal_up = vehicle.driveline.kind != TransmissionKind::Manual
            || speed_mps >= MANUAL_DECLUTCH_MPH * MPS_PER_MPH;
        return pedal_up && input_rpm >= closes_rpm;
    };
    (gear >= tc.lockup_min_gear || vehicle.driveline.kind == TransmissionKind::Cvt)
        && speed_mps > tc.lockup_speed_kph / 3.6 * (1.0 + vehicle.shift.cold_delay * cold)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The D3 Camry with the efficiency map, whose file sets the hold (τ = 10 s).
    fn camry_with_hold() -> Vehicle {
        Vehicle::from_toml(
            include_str!("../../config/vehicles/toyota-camry-2018-map.toml"),
            "camry-map",
        )
        .unwrap()
    }

    /// Runs the schedule for `secs` at constant speed and load in steps of `dt`.
    fn run(
        v: &Vehicle,
        mut s: ShiftState,
        speed_mps: f64,
        load: f64,
        secs: f64,
        dt: f64,
    ) -> ShiftState {
        let k = DrivelineConstants::new(v);
        let steps = (secs / dt).round() as usize;
        for _ in 0..steps {
            s = shift(v, &k, s, speed_mps, load, 0.0, dt);
        }
        s
    }

    /// The threshold is the full-load power at the light-load upshift speed over rated power:
    /// for the Camry min(250 N·m · 1,600 rpm · π/30, 151 kW · x(2 − x)) = 41.9 kW, 27.7 %.
    #[test]
    fn hold_threshold_is_the_full_load_power_at_the_light_upshift_speed() {
        let v = camry_with_hold();
        let h = HoldConstants::of(&v).unwrap();
        let expected = 250.0 * 1600.0 * RAD_S_PER_RPM / 151_000.0;
        assert!((h.from_load - expected).abs() < 1e-12, "{}", h.from_load);
        assert!((h.inv_tau - 0.1).abs() < 1e-12);
    }

    /// The hold is 1 while the demand is above the threshold, then decays as e^(−t/τ) whatever
    /// the step length, and is 0 for ever without the key.
    #[test]
    fn hold_decays_with_its_time_constant_and_is_off_without_the_key() {
        let v = camry_with_hold();
        let start = ShiftState::default();
        let set = run(&v, start, 15.0, 0.5, 1.0, 0.1);
        assert_eq!(set.hold, 1.0);
        let fine = run(&v, set, 15.0, 0.05, 5.0, 0.1);
        let coarse = run(&v, set, 15.0, 0.05, 5.0, 1.0);
        assert!((fine.hold - (-0.5f64).exp()).abs() < 1e-9, "{}", fine.hold);
        assert!((fine.hold - coarse.hold).abs() < 1e-9);
        // Long after, it is exactly zero (no residue moves a threshold).
        assert_eq!(run(&v, set, 15.0, 0.05, 120.0, 0.1).hold, 0.0);
        let mut off = v.clone();
        off.shift.hold_time_constant_s = None;
        assert_eq!(run(&off, start, 15.0, 0.9, 5.0, 0.1).hold, 0.0);
        // A demand below the threshold never sets it.
        assert_eq!(run(&v, start, 15.0, 0.2, 5.0, 0.1).hold, 0.0);
    }

    /// After a hard demand the box holds a lower gear at a light cruise, and upshifts once the
    /// hold has decayed; without the key it upshifts at once. 50 km/h at 5 % of rated power:
    /// the light-load line is 1,820 rpm, which third gear (2,290 rpm) is above.
    #[test]
    fn a_hold_delays_the_light_load_upshift_until_it_decays() {
        let v = camry_with_hold();
        let mut off = v.clone();
        off.shift.hold_time_constant_s = None;
        let start = ShiftState {
            gear: 3,
            since_shift_s: 5.0,
            hold: 0.0,
        };
        let speed = 50.0 / 3.6;
        let k = DrivelineConstants::new(&v);
        let hard = shift(&v, &k, start, speed, 0.5, 0.0, 0.1);
        assert_eq!(hard.hold, 1.0);
        // Without the key: the light cruise upshifts out of third within the dwell.
        let free = run(&off, start, speed, 0.05, 2.0, 0.1);
        assert!(free.gear > 3, "{free:?}");
        // With the hold: still in third two seconds later, out of it after a few τ.
        let held = run(&v, hard, speed, 0.05, 2.0, 0.1);
        assert_eq!(held.gear, 3, "{held:?}");
        let later = run(&v, hard, speed, 0.05, 40.0, 0.1);
        assert!(later.gear > 3, "{later:?}");
    }

    /// A CVT has no upshifts to hold: the key is ignored there.
    #[test]
    fn a_cvt_has_no_hold() {
        let mut v = camry_with_hold();
        v.driveline.kind = TransmissionKind::Cvt;
        assert!(HoldConstants::of(&v).is_none());
    }
}
