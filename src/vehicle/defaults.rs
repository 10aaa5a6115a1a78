//! Completes what a source said of a vehicle into a whole vehicle, from stated defaults by
//! engine size, engine kind and class. Each default says so in its provenance (`estimate: …`),
//! so the written file shows what `calibrate` should replace.
//!
//! The base is the 2011 Fusion's file (the shipped vehicle whose every value is documented):
//! what scales with the engine (friction is per litre already; thermal capacitances, idle,
//! shift speeds) is scaled from it; what does not (converter, gearbox efficiency, effects) is
//! taken as it is and marked as an estimate.

use crate::model::params::{EngineKind, TransmissionKind, Vehicle};
use crate::vehicle::facts::{Drive, Facts, Provenance, Sourced, VehicleClass};

/// The base vehicle every default is taken or scaled from.
const BASE: &str = include_str!("../../config/vehicles/ford-fusion-2011.toml");

/// Displacement of the base engine (L).
const BASE_DISPLACEMENT_L: f64 = 2.5;

/// Peak torque of the base engine (N·m) and its rated speed (rpm), for sizing the converter.
const BASE_MAX_TORQUE_NM: f64 = 233.0;
const BASE_RATED_RPM: f64 = 6000.0;

/// Friction of a current engine against the base file's Heywood correlation (-); see
/// [`complete`].
pub const MODERN_FRICTION_SCALE: f64 = 0.6;

/// Converts mph to m/s (exact, 1 mph = 0.44704 m/s).
pub const MPS_PER_MPH: f64 = 0.44704;

/// Why a vehicle cannot be completed.
#[derive(Debug, thiserror::Error)]
pub enum CompleteError {
    /// The source says too little to make a vehicle at all.
    #[error("{0}")]
    TooLittle(String),
}

/// Fills `slot` with the source's value or the default, and records where it came from.
fn take<T: Clone>(
    prov: &mut Provenance,
    key: &str,
    fact: &Option<Sourced<T>>,
    default: impl FnOnce() -> (T, String),
) -> T {
    match fact {
        Some(s) => {
            prov.set(key, s.source.clone());
            s.value.clone()
        }
        None => {
            let (v, why) = default();
            prov.set(key, format!("estimate: {why}"));
            v
        }
    }
}

/// The whole vehicle from `facts`, and where each value came from. Needs at least the engine's
/// displacement or rated power; everything else has a stated default.
pub fn complete(facts: &Facts) -> Result<(Vehicle, Provenance), CompleteError> {
    let mut v = Vehicle::from_toml(BASE, "(built-in) ford-fusion-2011.toml")
        .map_err(|e| CompleteError::TooLittle(format!("the base vehicle is broken: {e}")))?;
    let mut p = Provenance::default();
    let truck = facts.class == VehicleClass::LightTruck;
    v.name = facts.name.clone();

    // Engine size first: most defaults scale with it.
    let (disp, power) = match (&facts.displacement_l, &facts.max_power_kw) {
        (None, None) => {
            return Err(CompleteError::TooLittle(format!(
                "{}: neither the engine's displacement nor its rated power is given; \
                 one of them is needed to size the engine",
                facts.name
            )))
        }
        _ => (
            take(
                &mut p,
                "engine.displacement_l",
                &facts.displacement_l,
                || {
                    let kw = facts.max_power_kw.as_ref().map_or(130.0, |s| s.value);
                    (kw / 55.0, format!("{kw:.0} kW at 55 kW per litre"))
                },
            ),
            take(&mut p, "engine.max_power_kw", &facts.max_power_kw, || {
                let l = facts.displacement_l.as_ref().map_or(2.5, |s| s.value);
                (l * 55.0, format!("{l:.1} L at 55 kW per litre"))
            }),
        ),
    };
    let kind = take(&mut p, "engine.kind", &facts.engine_kind, || {
        (
            EngineKind::Spark,
            "spark ignition unless a source says otherwise".into(),
        )
    });
    let diesel = kind == EngineKind::Compression;
    let e = &mut v.engine;
    e.kind = kind;
    e.displacement_l = disp;
    e.max_power_kw = power;
    e.max_power_rpm = take(&mut p, "engine.max_power_rpm", &facts.max_power_rpm, || {
        if diesel {
            (4000.0, "typical of a passenger-car diesel".into())
        } else {
            (6000.0, "typical of a passenger-car gasoline engine".into())
        }
    });
    let rated_rpm = e.max_power_rpm;
    e.max_torque_nm = take(&mut p, "engine.max_torque_nm", &facts.max_torque_nm, || {
        let t = power * 1000.0 / (rated_rpm * std::f64::consts::TAU / 60.0) * 1.25;
        (t, "25 % above the torque at rated power".into())
    });
    e.max_torque_rpm = 0.7 * rated_rpm;
    p.set("engine.max_torque_rpm", "estimate: 70 % of the rated speed");
    e.redline_rpm = rated_rpm + 500.0;
    p.set(
        "engine.redline_rpm",
        "estimate: 500 rpm above the rated speed",
    );
    e.idle_rpm = if diesel { 750.0 } else { 700.0 };
    p.set("engine.idle_rpm", "estimate: typical hot idle");
    if diesel {
        e.indicated_efficiency = 0.42;
        p.set("engine.indicated_efficiency", "estimate: diesel; calibrate");
        e.pumping_bar = 0.05;
        p.set(
            "engine.pumping_bar",
            "estimate: an unthrottled diesel pumps little",
        );
        e.enrich_catalyst = 0.0;
        p.set(
            "engine.enrich_catalyst",
            "a diesel has no light-off enrichment",
        );
        v.fuel.density_kg_per_l = 0.832;
        p.set(
            "fuel.density_kg_per_l",
            "EN 590 diesel at 15 °C (0.820–0.845)",
        );
        v.fuel.lhv_j_per_kg = 43.1e6;
        p.set("fuel.lhv_j_per_kg", "diesel, handbook value");
        v.fuel.expansion_per_k = 0.00083;
        p.set(
            "fuel.expansion_per_k",
            "diesel volumetric expansion, handbook value",
        );
        v.thermal.air_fuel_ratio = 14.5;
        p.set("thermal.air_fuel_ratio", "stoichiometric diesel");
    }
    let scale = disp / BASE_DISPLACEMENT_L;
    v.thermal.engine_capacitance_j_per_k *= scale;
    v.thermal.oil_capacitance_j_per_k *= scale;
    p.set(
        "thermal.engine_capacitance_j_per_k",
        format!("estimate: the Fusion's scaled by displacement ({scale:.2}×)"),
    );
    p.set(
        "thermal.oil_capacitance_j_per_k",
        format!("estimate: the Fusion's scaled by displacement ({scale:.2}×)"),
    );

    // Body.
    let b = &mut v.body;
    b.mass_kg = take(&mut p, "body.mass_kg", &facts.mass_kg, || {
        if truck {
            (2100.0, "a mid-size light truck".into())
        } else {
            (1600.0, "a mid-size car".into())
        }
    });
    b.wheel_radius_m = take(&mut p, "body.wheel_radius_m", &facts.wheel_radius_m, || {
        if truck {
            (0.37, "a light truck's tyre".into())
        } else {
            (0.32, "a passenger car's tyre".into())
        }
    });
    let awd = facts.drive.as_ref().is_some_and(|d| d.value == Drive::All);
    b.wheel_inertia_kg_m2 = take(
        &mut p,
        "body.wheel_inertia_kg_m2",
        &facts.wheel_inertia_kg_m2,
        || {
            let per = if truck { 1.3 } else { 0.82 };
            let k = if awd { 1.15 } else { 1.0 };
            (4.0 * per * k, format!("4 wheels of {per} kg·m²"))
        },
    );
    b.coastdown = facts.coastdown.as_ref().map(|c| {
        for k in [
            "a_n",
            "b_n_s_per_m",
            "c_n_s2_per_m2",
            "reference_density_kg_m3",
        ] {
            p.set(&format!("body.coastdown.{k}"), c.source.clone());
        }
        c.value.clone()
    });
    let cd = b.coastdown.is_some();
    // With a coast-down these are left out unless a source gives them (the file need not hold
    // numbers nobody measured); without one they are needed.
    let body_default = |v: f64, why: &str| {
        if cd {
            (f64::NAN, String::new())
        } else {
            (v, why.into())
        }
    };
    b.drag_coefficient = take(
        &mut p,
        "body.drag_coefficient",
        &facts.drag_coefficient,
        || body_default(if truck { 0.38 } else { 0.30 }, "typical of the class"),
    );
    b.frontal_area_m2 = take(
        &mut p,
        "body.frontal_area_m2",
        &facts.frontal_area_m2,
        || body_default(if truck { 2.8 } else { 2.2 }, "typical of the class"),
    );
    b.rolling_resistance = take(
        &mut p,
        "body.rolling_resistance",
        &facts.rolling_resistance,
        || body_default(0.008, "typical passenger-car tyres"),
    );

    // Driveline.
    let tkind = take(&mut p, "driveline.kind", &facts.transmission, || {
        (
            TransmissionKind::Automatic,
            "an automatic unless a source says otherwise".into(),
        )
    });
    v.driveline.kind = tkind;
    let radius = v.body.wheel_radius_m;
    let ratios = take(&mut p, "driveline.gear_ratios", &facts.gear_ratios, || {
        let (mut r, mut why) = default_ratios(tkind, facts.gears.as_ref().map(|g| g.value));
        // With both the axle ratio and the N/V ratio the top gear is known: engine speed per
        // vehicle speed in top gear is N/V, so the overall ratio is
        // i_top·i_axle = N/V·(2π/60)·r/0.44704 whatever the radius (the radius cancels in
        // engine speed against vehicle speed). The lower gears keep the typical first gear.
        if let (Some(fd), Some(nv)) = (&facts.final_drive_ratio, &facts.n_v_rpm_per_mph) {
            let overall = nv.value * std::f64::consts::TAU / 60.0 * radius / MPS_PER_MPH;
            let top = overall / fd.value;
            let first = r[0];
            if top > 0.2 && top < first {
                r = top_matched(first, top, r.len());
                why = format!(
                    "{why}, top gear {top:.3} from the N/V ratio ({}) over the axle ratio",
                    nv.source
                );
            }
        }
        (r, why)
    });
    let top = ratios.last().copied().unwrap_or(1.0);
    v.driveline.gear_ratios = ratios;
    v.driveline.final_drive_ratio = match (&facts.final_drive_ratio, &facts.n_v_rpm_per_mph) {
        (Some(f), _) => {
            p.set("driveline.final_drive_ratio", f.source.clone());
            f.value
        }
        (None, Some(nv)) => {
            // Engine ω per wheel ω in top gear: N/V·(2π/60)·r/0.44704, over the top gear.
            let overall = nv.value * std::f64::consts::TAU / 60.0 * radius / MPS_PER_MPH;
            p.set(
                "driveline.final_drive_ratio",
                format!(
                    "from the N/V ratio ({}), the top gear and the wheel radius",
                    nv.source
                ),
            );
            overall / top
        }
        (None, None) => {
            p.set(
                "driveline.final_drive_ratio",
                "estimate: typical of the class",
            );
            3.5
        }
    };
    let e_torque = v.engine.max_torque_nm;
    if tkind.has_converter() {
        let tc = v
            .torque_converter
            .get_or_insert_with(crate::model::params::TorqueConverter::launch_clutch);
        // Converter capacity sized to this engine: at stall the pump turns at ω = K·√T, so the
        // base's stall speed relative to its rated speed is kept with
        // K = K_base·(n_rated/n_base)·√(T_base/T_max). An unscaled K lets a large engine's
        // converter slip far past its rated speed at every launch.
        tc.k_factor *= (rated_rpm / BASE_RATED_RPM) * (BASE_MAX_TORQUE_NM / e_torque).sqrt();
        p.set(
            "torque_converter.k_factor",
            "estimate: the Fusion's, scaled to the same relative stall speed for this engine's \
             torque and rated speed",
        );
        let n = v.driveline.gear_ratios.len() as u8;
        tc.lockup_min_gear = if tkind == TransmissionKind::Cvt {
            1
        } else {
            3.min(n)
        };
        if tkind == TransmissionKind::Cvt {
            // A CVT has no gears to multiply torque at launch, so its converter is locked
            // from a walking pace up (JATCO's and Toyota's CVTs lock up from about 15–20 km/h
            // and slip-control the clutch below), where a stepped automatic waits for third.
            tc.lockup_speed_kph = CVT_LOCKUP_KPH;
            p.set(
                "torque_converter.lockup_speed_kph",
                format!("estimate: a CVT's converter locks up from about {CVT_LOCKUP_KPH} km/h"),
            );
        }
        if facts.lockup.as_ref().is_some_and(|l| !l.value) {
            tc.lockup_min_gear = n;
            tc.lockup_speed_kph = 250.0;
            p.set(
                "torque_converter.lockup_speed_kph",
                "no lock-up clutch (source)",
            );
        }
    } else {
        v.torque_converter = None;
    }
    v.shift.upshift_rpm_full = 0.9 * rated_rpm;
    p.set(
        "shift.upshift_rpm_full",
        "estimate: 90 % of the rated speed",
    );
    if diesel {
        v.shift.upshift_rpm_light = 1500.0;
        v.shift.downshift_rpm_light = 1000.0;
    }
    // A light-load upshift as early as the next gear allows: after the upshift the engine turns
    // n_up/s, with s the largest step between neighbouring gears, and that speed is kept 10 %
    // above the light-load downshift speed so the two do not hunt:
    // n_up = 1.1·n_down·s. For the Fusion's six speeds (largest step 1.55) that is 1,870 rpm
    // against its 1,800; close-ratio eight- to ten-speed boxes upshift near 1,500 rpm.
    if facts.gears.is_some() && tkind != TransmissionKind::Cvt {
        let r = &v.driveline.gear_ratios;
        let step = r.windows(2).map(|w| w[0] / w[1]).fold(1.0_f64, f64::max);
        if r.len() > 1 {
            let up = 1.1 * v.shift.downshift_rpm_light * step;
            v.shift.upshift_rpm_light = up.min(0.5 * v.shift.upshift_rpm_full);
            p.set(
                "shift.upshift_rpm_light",
                format!(
                    "estimate: 10 % above the light-load downshift speed after the largest step ({step:.2}) between gears"
                ),
            );
        }
    }
    // Engine friction by technology. The base file's friction is Heywood's correlation of
    // motored friction (0.97 + 0.15·N + 0.05·N² bar, N in 1000 rpm), measured on engines of
    // the 1970s and 1980s; engines of the 2010s and 2020s (roller-finger valve trains,
    // low-tension rings, 0W-20 oil, variable oil pumps) have about 40 % less, FMEP about 0.9
    // rather than 1.5 bar at 2,000 rpm. The 2018 Camry of the ANL D3 data (README,
    // Calibration) fits lower still (0.28, traded against its efficiency).
    if !diesel {
        v.engine.friction_scale = MODERN_FRICTION_SCALE;
        p.set(
            "engine.friction_scale",
            "estimate: a 2010s-2020s low-friction engine, 0.6 of Heywood's motored-friction correlation; calibrate",
        );
    }
    if !diesel {
        spark_engine_by_technology(facts, &mut v, &mut p);
    }
    v.shift.downshift_rpm_full = v.shift.downshift_rpm_full.min(0.6 * rated_rpm);
    // A stepped automatic whose source says it is one gets the hard-driving hold of adaptive
    // shift logic (Toyota's AI-SHIFT, the adaptive schedules of other makers): after a demand
    // above what the engine gives at the light-load upshift speed, upshifts wait nearer the
    // full-load line and come back with a time constant. A source that does not name the
    // gearbox (FASTSim's files, whose vehicles have no such logic) keeps the memoryless
    // schedule.
    if tkind == TransmissionKind::Automatic && facts.transmission.is_some() {
        v.shift.hold_time_constant_s = Some(HOLD_TIME_CONSTANT_S);
        p.set(
            "shift.hold_time_constant_s",
            format!(
                "estimate: a hold lasting about one full-pedal acceleration ({HOLD_TIME_CONSTANT_S} s), as adaptive automatics (Toyota's AI-SHIFT) keep a lower gear after hard pedal use"
            ),
        );
    }
    v.accessories.alternator_w = take(
        &mut p,
        "accessories.alternator_w",
        &facts.accessory_w,
        || {
            (
                400.0,
                "250 W electrical at 60 % alternator efficiency".into(),
            )
        },
    );
    Ok((v, p))
}

/// Time constant of the hard-driving hold of a stepped automatic's shift schedule (s), see
/// `shift.hold_time_constant_s`. Estimate from the length of the manoeuvre the hold serves: a
/// full-pedal acceleration of a passenger car from rest to 100 km/h takes about 6 to 10 s
/// (the 2018 Camry 2.5 L about 8 s), and a hold that outlasts it by much would keep a
/// low gear into the cruise that follows, one that lasts much less would let the box upshift
/// between the tip-ins of one manoeuvre. Not fitted: the same value was put in the D3 Camry's
/// file before it was measured (README, "Engine side").
pub const HOLD_TIME_CONSTANT_S: f64 = 10.0;

/// Vehicle speed from which a CVT's converter is locked (km/h). Estimate.
pub const CVT_LOCKUP_KPH: f64 = 20.0;

/// Cylinder volume of the friction correlation's reference engine (L): a 2.0 L four, the upper
/// end of the 845–2,000 cm³ four-cylinder engines of Heywood's correlation and today's most
/// common cylinder.
pub const REFERENCE_CYLINDER_L: f64 = 0.5;

/// Compression ratio of a naturally aspirated gasoline engine of the 2010s–2020s (-): 10.5 to
/// 14 (Honda K24 10.5–11.1, GM Ecotec 11.5, Hyundai Smartstream 12.5, Mazda Skyactiv-G and
/// Toyota Dynamic Force 13–14). Estimate, the middle.
pub const NA_COMPRESSION_RATIO: f64 = 12.0;

/// Compression ratio of a turbocharged direct-injection gasoline engine (-): 9.2 to 11
/// (GM LTG 9.5, Ford EcoBoost 9.7–10.5, VW EA888 9.6–11.65, BMW B48 10.2–11), lower than a
/// naturally aspirated engine's to stay off knock under boost. Estimate, the middle.
pub const TURBO_COMPRESSION_RATIO: f64 = 10.0;

/// Rated specific power (kW/L) up to which a gasoline engine is taken as naturally aspirated,
/// and from which as boosted: naturally aspirated road engines reach 55–65 kW/L (about 75–90
/// hp/L; high-revving sports engines more), turbocharged ones 75–110 kW/L. Between the two
/// the compression ratio is interpolated. Estimates.
pub const NA_MAX_KW_PER_L: f64 = 65.0;
pub const BOOSTED_MIN_KW_PER_L: f64 = 85.0;

/// Ratio of specific heats of the burning charge in the Otto efficiency (-): Heywood's
/// fuel–air cycle is close to the Otto cycle with γ ≈ 1.3.
pub const CHARGE_GAMMA: f64 = 1.3;

/// Gross indicated efficiency of a naturally aspirated engine at r = 12 (-), from its peak
/// brake efficiency: 2010s–2020s naturally aspirated gasoline engines peak at 35–40 % brake
/// efficiency (Toyota's Dynamic Force 2.5 L 40 %, others lower); taking 36 % at 3,000 rpm
/// and 10 bar BMEP, with this file's friction there (0.6 × Heywood, 1.12 bar) and 0.18 bar of
/// pumping at that load, η_i = 0.36·(10 + 1.12 + 0.18)/10 = 0.407. Estimate; calibrate.
pub const NA_INDICATED_EFFICIENCY: f64 = 0.407;

/// Compression ratio by the rated specific power P/V_d (kW/L): [`NA_COMPRESSION_RATIO`] up to
/// [`NA_MAX_KW_PER_L`], [`TURBO_COMPRESSION_RATIO`] from [`BOOSTED_MIN_KW_PER_L`], linear
/// between (-).
pub fn compression_ratio(kw_per_l: f64) -> f64 {
    let x =
        ((kw_per_l - NA_MAX_KW_PER_L) / (BOOSTED_MIN_KW_PER_L - NA_MAX_KW_PER_L)).clamp(0.0, 1.0);
    NA_COMPRESSION_RATIO + x * (TURBO_COMPRESSION_RATIO - NA_COMPRESSION_RATIO)
}

/// Otto-cycle efficiency η = 1 − r^(1−γ) at compression ratio r, γ = [`CHARGE_GAMMA`] (-):
/// how the indicated efficiency scales with the compression ratio.
pub fn otto_efficiency(r: f64) -> f64 {
    1.0 - r.powf(1.0 - CHARGE_GAMMA)
}

/// Exponent n of FMEP ∝ (ν/ν_hot)^n for imported spark engines (-): warm-up studies of
/// motored and fired engines (Shayler, Leong & Murphy, SAE 2005-01-1654, and the cold-start
/// literature that follows it) find total friction at 20 °C about 1.5 to 2.5 times fully warm;
/// with the base file's 5W-20 Vogel law (ν 13.4 times the hot value at 20 °C) n = 0.25 gives
/// 1.9 times. The base file's 0.12 gives 1.4 times. Estimate.
pub const SPARK_VISCOSITY_EXPONENT: f64 = 0.25;

/// What a spark engine's technology says beyond its size: the indicated efficiency by the
/// compression ratio its specific power implies, friction by cylinder size, friction's
/// dependence on oil viscosity, and throttled pumping. Each is a stated estimate.
fn spark_engine_by_technology(facts: &Facts, v: &mut Vehicle, p: &mut Provenance) {
    let e = &mut v.engine;
    let kw_per_l = e.max_power_kw / e.displacement_l;
    let r = compression_ratio(kw_per_l);
    // η_i ∝ 1 − r^(1−γ): the fuel–air cycle's gain with compression, which real engines follow
    // (Heywood, §5.7). A boosted engine's lower ratio costs it about 5 % of its efficiency.
    e.indicated_efficiency =
        NA_INDICATED_EFFICIENCY * otto_efficiency(r) / otto_efficiency(NA_COMPRESSION_RATIO);
    p.set(
        "engine.indicated_efficiency",
        format!(
            "estimate: {NA_INDICATED_EFFICIENCY} (36 % peak brake efficiency, naturally aspirated, r = {NA_COMPRESSION_RATIO}) × (1 − r^−0.3)/(1 − 12^−0.3) at r = {r:.1}, the compression ratio of {kw_per_l:.0} kW/L; calibrate"
        ),
    );
    // Friction by cylinder size: the ring, skirt and bearing terms of the Patton–Nitschke–
    // Heywood friction model (SAE 890836) scale with the bore as FMEP ∝ 1/B, and at a fixed
    // bore-to-stroke ratio B ∝ (V_d/n_c)^(1/3); so FMEP ∝ (V_ref/V_cyl)^(1/3) about a 0.5 L
    // cylinder. Smaller cylinders rub more per litre.
    if let Some(n) = facts.cylinders.as_ref().filter(|n| n.value >= 1) {
        let v_cyl = e.displacement_l / f64::from(n.value);
        let f = (REFERENCE_CYLINDER_L / v_cyl).cbrt();
        e.friction_scale = MODERN_FRICTION_SCALE * f;
        p.set(
            "engine.friction_scale",
            format!(
                "estimate: 0.6 of Heywood's motored-friction correlation (a 2010s-2020s low-friction engine) × (0.5 L/{v_cyl:.3} L per cylinder)^(1/3) = {f:.3} ({} cylinders: {}); calibrate",
                n.value, n.source
            ),
        );
    }
    e.viscosity_exponent = SPARK_VISCOSITY_EXPONENT;
    p.set(
        "engine.viscosity_exponent",
        "estimate: friction at 20 °C about twice fully warm, as warm-up studies find (SAE 2005-01-1654)",
    );
    // An Atkinson or Miller engine trims its charge by closing the intake valves late, its
    // throttle far more open than a conventional engine's at the same load, so the manifold
    // stays near atmospheric and the throttling work is largely saved (the reason such engines
    // are built): no throttled term, only the file's constant valve-flow pumping `pumping_bar`.
    if let Some(a) = facts.atkinson.as_ref().filter(|a| a.value) {
        v.engine.manifold_bar_per_imep = 0.0;
        p.set(
            "engine.manifold_bar_per_imep",
            format!(
                "{}: an Atkinson or Miller cycle engine, its part-load charge set by late intake valve closing rather than the throttle, so no throttled pumping (only pumping_bar)",
                a.source
            ),
        );
        return;
    }
    v.engine.manifold_bar_per_imep = manifold_bar_per_imep(v);
    p.set(
        "engine.manifold_bar_per_imep",
        format!(
            "estimate: k = R·T_i·AFR/(η_v·η_i·LHV) with T_i {INTAKE_K} K, η_v {PART_LOAD_VOLUMETRIC_EFFICIENCY}, this file's η_i, AFR and LHV: throttled pumping; 0 for an Atkinson or Miller cycle engine (`vehicle new --atkinson`)"
        ),
    );
}

/// Gas constant of air (J/(kg·K)).
const R_AIR_J_PER_KG_K: f64 = 287.05;

/// Intake manifold air temperature at part load (K): a 24 °C test cell's air warmed about
/// 10 K by the engine bay and the intake runners. Estimate.
pub const INTAKE_K: f64 = 308.0;

/// Fresh-charge volumetric efficiency at part load, relative to the manifold's density (-):
/// residual gas and valve timing leave about 0.85 of the swept volume to fresh air
/// (Heywood, §6.2–6.4). Estimate.
pub const PART_LOAD_VOLUMETRIC_EFFICIENCY: f64 = 0.85;

/// Manifold pressure per gross indicated MEP of a throttled spark engine,
/// k = p_i/IMEP_g = R·T_i·AFR/(η_v·η_i·LHV) (-): the air per cycle η_v·p_i·V_d/(R·T_i) at the
/// air-fuel ratio AFR carries fuel whose heat LHV at η_i is IMEP_g·V_d (see
/// [`crate::model::engine`], throttling). About 0.09 for gasoline at η_i 0.40.
pub fn manifold_bar_per_imep(v: &Vehicle) -> f64 {
    // p_i in Pa per IMEP_g in Pa: the ratio is the same in bar.
    R_AIR_J_PER_KG_K * INTAKE_K * v.thermal.air_fuel_ratio
        / (PART_LOAD_VOLUMETRIC_EFFICIENCY * v.engine.indicated_efficiency * v.fuel.lhv_j_per_kg)
}

/// `n` ratios spread geometrically from `first` down to `top` (a CVT's two are just these).
fn top_matched(first: f64, top: f64, n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![top];
    }
    let step = (top / first).powf(1.0 / (n as f64 - 1.0));
    (0..n).map(|i| first * step.powi(i as i32)).collect()
}

/// Typical ratios when the source gives only the number of gears (or nothing): a geometric
/// spread from first to top gear, or a CVT's span.
fn default_ratios(kind: TransmissionKind, gears: Option<usize>) -> (Vec<f64>, String) {
    if kind == TransmissionKind::Cvt {
        return (vec![2.6, 0.4], "a typical CVT span (2.6 to 0.4)".into());
    }
    let n = gears.unwrap_or(6).clamp(1, 12);
    let (first, last) = match n {
        1 => (1.0, 1.0),
        2..=4 => (2.9, 0.75),
        5 => (3.6, 0.8),
        6 => (4.5, 0.7),
        _ => (4.8 + 0.1 * (n as f64 - 7.0), 0.65),
    };
    let step = if n > 1 {
        (last / first).powf(1.0 / (n as f64 - 1.0))
    } else {
        1.0
    };
    let ratios = (0..n).map(|i| first * step.powi(i as i32)).collect();
    (
        ratios,
        format!("{n} gears spread geometrically from {first} to {last}"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts(gears: usize, diesel: bool) -> Facts {
        Facts {
            name: "t".into(),
            displacement_l: Some(Sourced::new(2.0, "test")),
            gears: Some(Sourced::new(gears, "test")),
            engine_kind: diesel.then(|| Sourced::new(EngineKind::Compression, "test")),
            ..Default::default()
        }
    }

    /// A stepped automatic named by its source gets the hard-driving hold; one the source does
    /// not name (a FASTSim file: no gearbox, the automatic is this module's own default), a
    /// CVT, a manual and a dual-clutch box do not.
    #[test]
    fn the_hold_is_set_for_a_named_stepped_automatic_only() {
        let with = |kind: Option<TransmissionKind>| {
            let f = Facts {
                transmission: kind.map(|k| Sourced::new(k, "test")),
                ..facts(8, false)
            };
            let (v, p) = complete(&f).unwrap();
            (
                v.shift.hold_time_constant_s,
                p.get("shift.hold_time_constant_s").is_some(),
            )
        };
        assert_eq!(
            with(Some(TransmissionKind::Automatic)),
            (Some(HOLD_TIME_CONSTANT_S), true)
        );
        assert_eq!(with(None), (None, false));
        for k in [
            TransmissionKind::Cvt,
            TransmissionKind::Manual,
            TransmissionKind::DualClutch,
        ] {
            assert_eq!(with(Some(k)), (None, false), "{k:?}");
        }
    }

    /// The light-load upshift is 1.1 × the light-load downshift × the largest gear step, so
    /// that after the upshift the engine stays 10 % above the downshift speed; more gears,
    /// smaller steps, earlier upshifts.
    #[test]
    fn upshift_follows_the_largest_gear_step() {
        let mut last = f64::INFINITY;
        for n in [5, 6, 8, 10] {
            let (v, p) = complete(&facts(n, false)).unwrap();
            let r = &v.driveline.gear_ratios;
            let step = r.windows(2).map(|w| w[0] / w[1]).fold(1.0, f64::max);
            let up = v.shift.upshift_rpm_light;
            assert!(
                (up - 1.1 * v.shift.downshift_rpm_light * step).abs() < 1e-9,
                "{n}"
            );
            assert!(up / step > v.shift.downshift_rpm_light, "{n}");
            assert!(up < last, "{n}: {up} ≥ {last}");
            last = up;
            assert!(p
                .get("shift.upshift_rpm_light")
                .unwrap()
                .contains("largest step"));
        }
    }

    /// A spark engine by its technology: a boosted engine's specific power implies a lower
    /// compression ratio and so a lower indicated efficiency (by the Otto ratio); small
    /// cylinders rub more per litre; friction follows oil viscosity with n = 0.25; and the
    /// throttled pumping's k is about 0.09, which puts the hot idle's manifold pressure in the
    /// 0.1–0.5 bar of real engines. A diesel has none of it.
    #[test]
    fn spark_engine_by_technology() {
        let engine = |litres: f64, kw: f64, cyl: u32| {
            let f = Facts {
                name: "t".into(),
                displacement_l: Some(Sourced::new(litres, "test")),
                max_power_kw: Some(Sourced::new(kw, "test")),
                cylinders: Some(Sourced::new(cyl, "test")),
                gears: Some(Sourced::new(8, "test")),
                ..Default::default()
            };
            complete(&f).unwrap()
        };
        let (na, p) = engine(2.5, 150.0, 4); // 60 kW/L
        let (turbo, _) = engine(2.0, 190.0, 4); // 95 kW/L
        assert_eq!(compression_ratio(60.0), NA_COMPRESSION_RATIO);
        assert_eq!(compression_ratio(95.0), TURBO_COMPRESSION_RATIO);
        assert!((compression_ratio(75.0) - 11.0).abs() < 1e-12);
        assert_eq!(na.engine.indicated_efficiency, NA_INDICATED_EFFICIENCY);
        let ratio = turbo.engine.indicated_efficiency / na.engine.indicated_efficiency;
        assert!((ratio - otto_efficiency(10.0) / otto_efficiency(12.0)).abs() < 1e-12);
        assert!(ratio > 0.93 && ratio < 0.97, "{ratio}");
        assert!(p
            .get("engine.indicated_efficiency")
            .unwrap()
            .contains("compression ratio"));
        // Friction by cylinder size: 2.0 L four = the reference; a 1.0 L three and a 6.2 L V8.
        assert!((turbo.engine.friction_scale - MODERN_FRICTION_SCALE).abs() < 1e-12);
        let (three, _) = engine(1.0, 60.0, 3);
        let (v8, _) = engine(6.2, 300.0, 8);
        assert!(three.engine.friction_scale > 1.1 * MODERN_FRICTION_SCALE);
        assert!(v8.engine.friction_scale < 0.9 * MODERN_FRICTION_SCALE);
        assert_eq!(na.engine.viscosity_exponent, SPARK_VISCOSITY_EXPONENT);
        // Throttling: k and the hot idle's manifold pressure p_i = k·IMEP_g.
        let e = &na.engine;
        let k = e.manifold_bar_per_imep;
        assert!(k > 0.07 && k < 0.12, "{k}");
        let w = e.idle_rpm * crate::model::constants::RAD_S_PER_RPM;
        let c = crate::model::engine::FrictionCurve::new(e, 1.0);
        let out = crate::model::engine::engine(e, na.accessories.alternator_w, w, &c, 1.0, false);
        let imep = out.indicated_w
            / (1.0e5 * e.displacement_l * 1.0e-3 * w / (4.0 * std::f64::consts::PI));
        assert!(
            k * imep > 0.1 && k * imep < 0.5,
            "idle manifold {} bar",
            k * imep
        );
        let (d, _) = complete(&facts(6, true)).unwrap();
        assert_eq!(d.engine.manifold_bar_per_imep, 0.0);
    }

    /// An Atkinson or Miller engine (`vehicle new --atkinson`) gets no throttled pumping and
    /// says why; everything else of its engine is the conventional engine's.
    #[test]
    fn an_atkinson_engine_is_not_throttled() {
        let f = Facts {
            name: "t".into(),
            displacement_l: Some(Sourced::new(2.5, "test")),
            max_power_kw: Some(Sourced::new(151.0, "test")),
            gears: Some(Sourced::new(8, "test")),
            ..Default::default()
        };
        let (plain, _) = complete(&f).unwrap();
        let atkinson = Facts {
            atkinson: Some(Sourced::new(true, "given: --atkinson")),
            ..f
        };
        let (a, p) = complete(&atkinson).unwrap();
        assert!(plain.engine.manifold_bar_per_imep > 0.07);
        assert_eq!(a.engine.manifold_bar_per_imep, 0.0);
        assert!(p
            .get("engine.manifold_bar_per_imep")
            .unwrap()
            .starts_with("given: --atkinson"));
        let mut same = a.engine.clone();
        same.manifold_bar_per_imep = plain.engine.manifold_bar_per_imep;
        assert_eq!(same, plain.engine);
    }

    /// Spark engines get the current-technology friction; a diesel keeps the base file's.
    #[test]
    fn friction_by_technology() {
        let (v, p) = complete(&facts(6, false)).unwrap();
        assert_eq!(v.engine.friction_scale, MODERN_FRICTION_SCALE);
        assert!(p.get("engine.friction_scale").unwrap().contains("Heywood"));
        let (d, _) = complete(&facts(6, true)).unwrap();
        assert_eq!(d.engine.friction_scale, 1.0);
    }
}
