//! Engine, spark or compression ignition: friction from oil viscosity, indicated efficiency,
//! enrichment, fuel cut-off and idle.
//!
//! A compression-ignition engine (`engine.kind = "compression"`) differs in three terms: it has
//! no throttle, so its pumping MEP p_pump is small (validation refuses more than
//! [`crate::model::params::MAX_DIESEL_PUMPING_BAR`]); it has no catalyst light-off enrichment
//! (e_cat acts as 0 whatever the file says: a diesel's oxidation catalyst lights off on lean
//! exhaust); and it burns diesel, whose density and lower heating value the vehicle file's
//! `[fuel]` gives. Its friction and idle are the file's (a diesel's FMEP is higher; see
//! [`DIESEL_FMEP_BAR`] for stated defaults).
//!
//! Fuel power is a Willans line in indicated power:
//! P_fuel = P_ind / η_i · (1 + e_cat·x_cat + e_cold·x_cold), with P_ind = P_b + P_f; where the
//! vehicle gives an efficiency map or full-load enrichment, η_i becomes η_i(N, BMEP) and a
//! full-load factor multiplies ([`crate::model::engine_map`]).
//! Friction power P_f = FMEP·V_d·ω/(4π) (four-stroke), where
//! FMEP = s·[(f0 + f1·N + f2·N²)·(ν(θ_oil)/ν(θ_hot))^n + p_pump], N in 1000 rpm, and the
//! Vogel law gives ν(θ)/ν(θ_hot) = exp(θ1·(1/(θ + θ2) − 1/(θ_hot + θ2))).
//! With a closed pedal on overrun above the cut-off speed, P_ind = max(P_b + P_f, 0): the
//! wheels turn the engine and no fuel flows. Otherwise the engine fires at least against its
//! own friction, P_ind = P_f + max(P_b, 0), and any surplus overrun power goes to the brakes.
//!
//! Throttling (`engine.manifold_bar_per_imep` k > 0, spark ignition): a throttled engine's
//! pumping MEP is the exhaust back pressure less the intake manifold pressure,
//! PMEP = p_e − p_i (Heywood, *Internal Combustion Engine Fundamentals*, §13.2 and the
//! pumping term of the Patton–Nitschke–Heywood friction model, SAE 890836), and at part load
//! the manifold pressure is proportional to the charge, hence to the gross indicated MEP:
//! p_i = k·IMEP_g, with k = R·T_i·AFR/(η_v·η_i·LHV) (the air per cycle η_v·p_i·V_d/(R·T_i)
//! burns AFR times less fuel, whose heat at η_i gives IMEP_g·V_d). With the floor PMEP ≥ s·p_pump
//! (the file's `pumping_bar`, the valve-flow loss left at wide-open throttle):
//! IMEP_g = BMEP + FMEP + max(p_e − k·IMEP_g, s·p_pump), solved as
//! IMEP_g = max((BMEP + FMEP + p_e)/(1 + k), BMEP + FMEP + s·p_pump) (bar), where FMEP is the
//! friction polynomial above. Light loads pump most: with the importers' k ≈ 0.09 a hot idle
//! has p_i near 0.15 bar and a pumping MEP near 0.9 bar, five times the 0.18 bar constant it
//! replaces (real engines idle at 0.25–0.4 bar of manifold pressure, with a lower idle η_i
//! than this one-efficiency model carries); a large engine spends more of the FTP there.

use crate::model::constants::{RAD_S_PER_RPM, RPM_PER_RAD_S};
use crate::model::engine_map::load_factor;
use crate::model::float::at_least;
use crate::model::params::{Engine, EngineKind};

/// Engine speed in 1000 rpm per rad/s, 30/(1000·π): the FMEP polynomial's speed unit, as a
/// constant so that no step divides by π.
pub const KRPM_PER_RAD_S: f64 = 30.0 / std::f64::consts::PI / 1000.0;

/// 1/(4π) (1/rad): a four-stroke cylinder fires once per 4π rad of crank angle, so the
/// friction power of a mean effective pressure is FMEP·V_d·ω/(4π); a constant so that no step
/// divides by π.
const INV_FOUR_PI_PER_RAD: f64 = 0.25 / std::f64::consts::PI;

/// Reciprocals of the engine's constants, derived once from its parameters so that the 100 ms
/// step divides by no parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineConstants {
    /// 1/(θ_hot + θ2) (1/K), the hot end of the Vogel law.
    inv_hot_vogel: f64,
    /// n·θ1 (K), the Vogel law's exponent per 1/(θ + θ2).
    vogel_n_theta1: f64,
    /// 1/(θ_end − θ_full) (1/K), cold enrichment per kelvin.
    inv_enrich_span: f64,
    /// 1/n_rated (1/rpm).
    inv_max_power_rpm: f64,
}

impl EngineConstants {
    /// The constants of engine `e`.
    pub fn new(e: &Engine) -> Self {
        EngineConstants {
            inv_hot_vogel: 1.0 / (e.hot_oil_c + e.vogel_theta2_c),
            vogel_n_theta1: e.viscosity_exponent * e.vogel_theta1_c,
            inv_enrich_span: 1.0 / (e.enrich_end_c - e.enrich_full_c),
            inv_max_power_rpm: 1.0 / e.max_power_rpm,
        }
    }
}

/// Friction-viscosity factor (ν(θ)/ν(θ_hot))^n by the Vogel law (-); θ clamped to ≥ −40 °C:
/// φ = exp(n·θ1·(1/(θ + θ2) − 1/(θ_hot + θ2))).
pub fn viscosity_factor(e: &Engine, k: &EngineConstants, oil_c: f64) -> f64 {
    let t = oil_c.max(-40.0);
    (k.vogel_n_theta1 * (1.0 / (t + e.vogel_theta2_c) - k.inv_hot_vogel)).exp()
}

/// The viscosity factor of [`viscosity_factor`] followed from step to step, so that the 100 ms
/// step needs no exponential: the oil temperature moves little between steps, and
/// φ(θ₁) = φ(θ₀)·e^y with y = n·θ1·(1/(θ₁ + θ2) − 1/(θ₀ + θ2)). For |y| ≤ 10⁻³ the factor
/// e^y − 1 is its series to y⁴ (truncation below 10⁻¹⁷); otherwise, and every
/// [`ViscosityTracker::RESYNC_STEPS`] updates, φ is computed exactly, so the rounding the
/// updates carry stays below 10⁻¹³ of φ. Part of the estimator's state, not a parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViscosityTracker {
    /// Oil temperature the factor is for, clamped as in [`viscosity_factor`] (°C).
    oil_c: f64,
    /// 1/(θ + θ2) at that temperature (1/K).
    inv_vogel: f64,
    /// φ (-).
    factor: f64,
    /// Updates since φ was last computed exactly.
    since_exact: u32,
}

impl ViscosityTracker {
    /// Updates between exact evaluations; each update adds at most about one rounding
    /// (1.1·10⁻¹⁶ of φ).
    pub const RESYNC_STEPS: u32 = 256;
    /// Largest exponent step taken by the series.
    const SERIES_MAX: f64 = 1.0e-3;

    /// The factor at `oil_c`, computed exactly.
    pub fn new(e: &Engine, k: &EngineConstants, oil_c: f64) -> Self {
        let t = oil_c.max(-40.0);
        let inv_vogel = 1.0 / (t + e.vogel_theta2_c);
        ViscosityTracker {
            oil_c: t,
            inv_vogel,
            factor: (k.vogel_n_theta1 * (inv_vogel - k.inv_hot_vogel)).exp(),
            since_exact: 0,
        }
    }

    /// The factor at `oil_c` (-), moving the tracker there.
    #[inline]
    pub fn at(&mut self, e: &Engine, k: &EngineConstants, oil_c: f64) -> f64 {
        let t = oil_c.max(-40.0);
        if t == self.oil_c {
            return self.factor;
        }
        let inv_vogel = 1.0 / (t + e.vogel_theta2_c);
        let y = k.vogel_n_theta1 * (inv_vogel - self.inv_vogel);
        if self.since_exact < Self::RESYNC_STEPS && y.abs() <= Self::SERIES_MAX {
            // e^y − 1 = y + y²·(1/2 + y/6) + y⁴/24 + O(y⁵), grouped (Estrin) so that the
            // terms are computed side by side: the factor is on the path from one step's oil
            // temperature to the next step's.
            let y2 = y * y;
            let em1 = y + y2 * (0.5 + y * (1.0 / 6.0)) + y2 * y2 * (1.0 / 24.0);
            self.factor += self.factor * em1;
            self.since_exact += 1;
        } else {
            self.factor = (k.vogel_n_theta1 * (inv_vogel - k.inv_hot_vogel)).exp();
            self.since_exact = 0;
        }
        self.oil_c = t;
        self.inv_vogel = inv_vogel;
        self.factor
    }
}

/// Friction (plus pumping) power at engine speed ω (rad/s) with viscosity factor φ (W).
#[inline]
pub fn friction_power_w(e: &Engine, speed_rad_s: f64, visc_factor: f64) -> f64 {
    let n_krpm = speed_rad_s * KRPM_PER_RAD_S;
    let fmep_bar = e.friction_scale
        * ((e.fmep_f0_bar + e.fmep_f1_bar * n_krpm + e.fmep_f2_bar * n_krpm * n_krpm)
            * visc_factor
            + e.pumping_bar);
    fmep_bar * 1.0e5 * e.displacement_l * 1.0e-3 * speed_rad_s * INV_FOUR_PI_PER_RAD
}

/// Exhaust back pressure p_e of a spark engine at part load (bar): the test cell's
/// atmosphere (1.013 bar) plus about 0.04 bar across the catalyst and silencers at the low
/// exhaust flow of part load (Heywood, §6.2: exhaust manifold pressure a few kPa above
/// atmospheric at part load). Estimate; used by the throttling term (module doc).
pub const EXHAUST_BAR: f64 = 1.05;

/// Friction (plus pumping) power of [`friction_power_w`] at one viscosity factor φ, multiplied
/// out as a cubic in engine speed so that the lanes of a step evaluate it in five operations:
/// P_f(ω) = ω·(a₀ + ω·(a₁ + ω·a₂)) (W), with K = 10⁵·V_d·10⁻³/(4π) (J/(rad·bar)),
/// N = 30/(1000·π) (krpm per rad/s), a₀ = K·s·(f0·φ + p_pump), a₁ = K·s·f1·φ·N and
/// a₂ = K·s·f2·φ·N². With throttling (module doc) it also carries 1/(1 + k) and
/// K·(p_e − s·p_pump), so that the step divides by no parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionCurve {
    /// a₀ (W/(rad/s)).
    a0: f64,
    /// a₁ (W/(rad/s)²).
    a1: f64,
    /// a₂ (W/(rad/s)³).
    a2: f64,
    /// 1/(1 + k), k = p_i/IMEP_g (-); 1 without throttling.
    throttle_gain: f64,
    /// K·(p_e − s·p_pump) (W/(rad/s)): the pumping the throttled term adds above the floor at
    /// zero load; 0 without throttling.
    exhaust_w_per_rad_s: f64,
}

impl FrictionCurve {
    /// The curve of engine `e` at viscosity factor φ (-).
    pub fn new(e: &Engine, visc_factor: f64) -> Self {
        let k_unscaled = 1.0e5 * e.displacement_l * 1.0e-3 * INV_FOUR_PI_PER_RAD;
        let k = k_unscaled * e.friction_scale;
        let throttled = e.manifold_bar_per_imep > 0.0 && e.kind != EngineKind::Compression;
        FrictionCurve {
            a0: k * (e.fmep_f0_bar * visc_factor + e.pumping_bar),
            a1: k * e.fmep_f1_bar * visc_factor * KRPM_PER_RAD_S,
            a2: k * e.fmep_f2_bar * visc_factor * KRPM_PER_RAD_S * KRPM_PER_RAD_S,
            throttle_gain: if throttled {
                1.0 / (1.0 + e.manifold_bar_per_imep)
            } else {
                1.0
            },
            exhaust_w_per_rad_s: if throttled {
                k_unscaled * (EXHAUST_BAR - e.friction_scale * e.pumping_bar).max(0.0)
            } else {
                0.0
            },
        }
    }

    /// Gross indicated power of a firing engine delivering brake power P_b ≥ 0 at speed ω
    /// with friction power P_f (W): P_b + P_f without throttling, else
    /// max((P_b + P_f + K·(p_e − s·p_pump)·ω)/(1 + k), P_b + P_f) (module doc).
    #[inline]
    pub fn firing_indicated_w(&self, brake_w: f64, friction_w: f64, speed_rad_s: f64) -> f64 {
        let floor = friction_w + brake_w;
        let throttled = (floor + self.exhaust_w_per_rad_s * speed_rad_s) * self.throttle_gain;
        if throttled > floor {
            throttled
        } else {
            floor
        }
    }

    /// P_f(ω) = ω·(a₀ + ω·(a₁ + ω·a₂)) (W) at engine speed ω (rad/s).
    #[inline]
    pub fn power_w(&self, speed_rad_s: f64) -> f64 {
        speed_rad_s * (self.a0 + speed_rad_s * (self.a1 + speed_rad_s * self.a2))
    }
}

/// Hot friction MEP of a passenger-car diesel as (f0, f1, f2) in FMEP = f0 + f1·N + f2·N², N in
/// 1000 rpm (bar), for vehicle files that know no better: about 15 % above the spark-ignition
/// correlation at 2,000 rpm (higher compression, heavier pistons and bearings, the injection
/// pump). Estimate, for `calibrate` to replace.
pub const DIESEL_FMEP_BAR: (f64, f64, f64) = (1.1, 0.2, 0.05);

/// Hot idle speed of a passenger-car diesel (rpm). Estimate.
pub const DIESEL_IDLE_RPM: f64 = 800.0;

/// Pumping MEP of an unthrottled passenger-car diesel (bar). Estimate.
pub const DIESEL_PUMPING_BAR: f64 = 0.05;

/// Enrichment multiplier 1 + e_cat·x_cat + e_cold·x_cold (-), with
/// x_cat = clamp((θ_lo − θ_cat)/100 K, 0, 1) and
/// x_cold = clamp((θ_end − θ_cool)/(θ_end − θ_full), 0, 1); e_cat = 0 for a compression-ignition
/// engine (no light-off enrichment).
pub fn enrichment(e: &Engine, k: &EngineConstants, coolant_c: f64, catalyst_c: f64) -> f64 {
    let e_cat = if e.kind == EngineKind::Compression {
        0.0
    } else {
        e.enrich_catalyst
    };
    1.0 + e_cat * ((e.catalyst_lightoff_c - catalyst_c) * 0.01).clamp(0.0, 1.0)
        + e.enrich_cold * cold_fraction(e, k, coolant_c)
}

/// How cold the coolant is for enrichment and fast idle, 0 (warm) to 1 (fully cold),
/// x_cold = clamp((θ_end − θ_cool)/(θ_end − θ_full), 0, 1).
pub fn cold_fraction(e: &Engine, k: &EngineConstants, coolant_c: f64) -> f64 {
    ((e.enrich_end_c - coolant_c) * k.inv_enrich_span).clamp(0.0, 1.0)
}

/// Idle speed with fast idle on a cold engine, ω_idle = (n_idle + n_fast·x_cold)·2π/60 (rad/s).
pub fn idle_speed_rad_s(e: &Engine, cold: f64) -> f64 {
    (e.idle_rpm + e.fast_idle_rpm * cold) * RAD_S_PER_RPM
}

/// Engine power flows of one step (W).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngineOut {
    /// Indicated power P_ind.
    pub indicated_w: f64,
    /// Friction power P_f.
    pub friction_w: f64,
    /// Overrun power the engine cannot absorb, to the service brakes.
    pub brake_w: f64,
    /// Fuel power P_fuel (chemical, at the lower heating value).
    pub fuel_w: f64,
}

/// Engine on one step: brake power demand P_b (W) at speed ω (rad/s), with the friction curve
/// of this step's oil viscosity; `fuel_per_indicated` is enrich/η_i, computed once per step.
/// Always inlined: every chain of the step and the engine-only lanes evaluate it, and out of
/// line each call passed its inputs and its result through memory (with the converter and the
/// thermal step, about 23 M instructions of a UDDS×10 replay's 278 M in the step).
#[inline(always)]
pub fn engine(
    e: &Engine,
    brake_power_w: f64,
    speed_rad_s: f64,
    friction: &FrictionCurve,
    fuel_per_indicated: f64,
    pedal_closed: bool,
) -> EngineOut {
    let curve_w = friction.power_w(speed_rad_s);
    let cut =
        pedal_closed && brake_power_w < 0.0 && speed_rad_s * RPM_PER_RAD_S >= e.fuel_cutoff_rpm;
    let (indicated_w, friction_w) = if cut {
        (at_least(brake_power_w + curve_w, 0.0), curve_w)
    } else {
        // Friction plus the pumping the load leaves (module doc: throttling).
        // Without throttling (or at high load) exactly P_f + max(P_b, 0) and P_f.
        let delivered = at_least(brake_power_w, 0.0);
        let ind = friction.firing_indicated_w(delivered, curve_w, speed_rad_s);
        let floor = curve_w + delivered;
        if ind > floor {
            (ind, ind - delivered)
        } else {
            (floor, curve_w)
        }
    };
    EngineOut {
        indicated_w,
        friction_w,
        brake_w: indicated_w - friction_w - brake_power_w,
        // η_i,ref/η_i(N, BMEP)·m_fl of an efficiency map and full-load enrichment; exactly 1
        // for a Willans engine (see `engine_map`).
        fuel_w: indicated_w * fuel_per_indicated * load_factor(e, speed_rad_s, brake_power_w),
    }
}

/// Maximum brake power at engine speed ω (W): a parabola through the rated point, capped by
/// peak torque, P_max(n) = min(T_max·ω, P_rated·(n/n_rated)·(2 − n/n_rated)·c), a smooth
/// full-load curve good enough for the driver's limit and the load fraction.
pub fn max_power_w(e: &Engine, k: &EngineConstants, speed_rad_s: f64) -> f64 {
    let n = speed_rad_s * RPM_PER_RAD_S;
    let x = (n * k.inv_max_power_rpm).clamp(0.0, 1.2);
    let curve = e.max_power_kw * 1000.0 * x * (2.0 - x);
    curve.min(e.max_torque_nm * speed_rad_s).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fusion_engine() -> Engine {
        crate::model::Vehicle::from_toml(
            include_str!("../../config/vehicles/ford-fusion-2011.toml"),
            "fusion",
        )
        .unwrap()
        .engine
    }

    /// The multiplied-out cubic is the FMEP law it was derived from, to rounding, over the
    /// engine's speed range and from hot to very cold oil.
    #[test]
    fn friction_curve_is_the_fmep_law() {
        let e = fusion_engine();
        for visc in [1.0, 1.7, 4.0, 12.0] {
            let curve = FrictionCurve::new(&e, visc);
            for rpm in [0.0, 600.0, 800.0, 1500.0, 3000.0, 6500.0] {
                let w = rpm * RAD_S_PER_RPM;
                let law = friction_power_w(&e, w, visc);
                let cubic = curve.power_w(w);
                assert!(
                    (cubic - law).abs() <= 1e-12 * law.abs().max(1.0),
                    "φ {visc}, {rpm} rpm: law {law}, cubic {cubic}"
                );
            }
        }
    }

    /// Without throttling the firing engine burns exactly P_f + max(P_b, 0) (the older model,
    /// bit for bit); with it, the pumping at zero load is p_e less the manifold pressure
    /// k·IMEP_g, falls as the load rises, and gives way to the floor s·p_pump towards full
    /// load; the indicated power is continuous and rises with the load.
    #[test]
    fn throttled_pumping_falls_with_load() {
        let mut e = fusion_engine();
        let w = 2000.0 * RAD_S_PER_RPM;
        let plain = FrictionCurve::new(&e, 1.0);
        for p_b in [0.0, 5_000.0, 60_000.0] {
            let out = engine(&e, p_b, w, &plain, 1.0, false);
            assert_eq!(out.indicated_w, plain.power_w(w) + p_b);
            assert_eq!(out.friction_w, plain.power_w(w));
        }
        e.manifold_bar_per_imep = 0.1;
        let c = FrictionCurve::new(&e, 1.0);
        // K = 10⁵·V_d/(4π) per rad/s: MEP (bar) = power/(K·ω).
        let k_w = 1.0e5 * e.displacement_l * 1.0e-3 * INV_FOUR_PI_PER_RAD * w;
        let mech_bar =
            e.friction_scale * (e.fmep_f0_bar + e.fmep_f1_bar * 2.0 + e.fmep_f2_bar * 4.0);
        let idle = engine(&e, 0.0, w, &c, 1.0, false);
        let imep0 = idle.indicated_w / k_w;
        assert!(
            (imep0 - (mech_bar + EXHAUST_BAR) / 1.1).abs() < 1e-9,
            "{imep0}"
        );
        let pumping0 = idle.friction_w / k_w - mech_bar;
        assert!((pumping0 - (EXHAUST_BAR - 0.1 * imep0)).abs() < 1e-9);
        assert!(
            pumping0 > 2.5 * e.friction_scale * e.pumping_bar,
            "{pumping0}"
        );
        let mut last_ind = idle.indicated_w;
        let mut last_pump = pumping0;
        for i in 1..=60 {
            let p_b = 1_000.0 * i as f64;
            let out = engine(&e, p_b, w, &c, 1.0, false);
            let pump = out.friction_w / k_w - mech_bar;
            assert!(out.indicated_w > last_ind, "{p_b}");
            assert!(pump <= last_pump + 1e-12, "{p_b}: {pump} > {last_pump}");
            assert!(pump >= e.friction_scale * e.pumping_bar - 1e-12);
            assert!(
                (out.indicated_w - out.friction_w - p_b).abs() < 1e-6,
                "the ledger closes"
            );
            last_ind = out.indicated_w;
            last_pump = pump;
        }
        assert!((last_pump - e.friction_scale * e.pumping_bar).abs() < 1e-9);
        // Overrun with the fuel cut: the wheels turn the engine, no fuel, as before.
        let cut = engine(&e, -30_000.0, w, &c, 1.0, true);
        assert_eq!(cut.indicated_w, 0.0);
    }

    /// The tracked factor is the Vogel law to 10⁻¹³ through a cold start's warm-up in small
    /// steps, a measured temperature that jumps, and a cool-down; and it moves the right way.
    #[test]
    fn viscosity_tracker_follows_the_vogel_law() {
        let e = fusion_engine();
        let k = EngineConstants::new(&e);
        let mut tracker = ViscosityTracker::new(&e, &k, -7.0);
        let mut temps: Vec<f64> = (0..20_000).map(|i| -7.0 + 0.005 * i as f64).collect();
        temps.extend([60.0, 20.0, 20.0, 95.0, -60.0, -40.0]);
        // Steps near the series' limit (y ≈ 10⁻³ at 0.14 K around 20 °C).
        temps.extend((0..700).map(|i| -7.0 + 0.14 * i as f64));
        temps.extend((0..5_000).map(|i| 95.0 - 0.01 * i as f64));
        let mut worst: f64 = 0.0;
        let mut last = tracker.at(&e, &k, -7.0);
        for (i, &t) in temps.iter().enumerate() {
            let got = tracker.at(&e, &k, t);
            let exact = viscosity_factor(&e, &k, t);
            worst = worst.max((got - exact).abs() / exact);
            if (1..20_000).contains(&i) {
                assert!(got < last, "warming oil thins: {t} °C");
            }
            last = got;
        }
        assert!(worst < 1e-13, "worst relative error {worst:e}");
        assert_eq!(tracker.at(&e, &k, 95.0), viscosity_factor(&e, &k, 95.0));
    }
}
