//! Vehicle parameters: everything the model needs to know about one vehicle, read from
//! `config/vehicles/*.toml`.
//!
//! Parameters are kept apart from state (see [`crate::model::thermal::ThermalState`] and the
//! estimator): a `Vehicle` never changes while a trip runs, so it can be shared, cloned for a
//! finite-difference signature, or written back after a fit. Units are SI unless the field name
//! says otherwise (`_kph`, `_c`, `_kw`, `_rpm`, `_bar`, `_pct`).
//!
//! Every file is parsed with unknown keys rejected, then [`Vehicle::validate`] checks physical
//! ranges and names the offending key, so a typo or an impossible value never runs silently.

use serde::{Deserialize, Serialize};

use crate::model::effects::Effects;
use crate::model::gearbox_params::{ClutchParams, CvtParams};

/// A broken vehicle file: what is wrong and where, phrased so the user knows what to fix.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    /// The file could not be read at all.
    #[error("cannot read vehicle file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax or an unknown/missing key; `toml` names the key and line.
    #[error("vehicle file {path}: {message}")]
    Parse { path: String, message: String },
    /// A value outside its physical range.
    #[error("vehicle file {path}: `{key}` = {value}: {why}")]
    Range {
        path: String,
        key: String,
        value: String,
        why: String,
    },
}

/// One vehicle: body and road load, driveline, engine, accessories, thermal network, fuel and
/// the switches of the on-road effects.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Human-readable name, printed in summaries.
    pub name: String,
    pub body: Body,
    pub driveline: Driveline,
    /// The torque converter of an automatic or a CVT; a manual or dual-clutch gearbox has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_converter: Option<TorqueConverter>,
    pub shift: ShiftSchedule,
    /// Launch speeds of a manual's or dual-clutch's clutch; defaults when left out.
    #[serde(default, skip_serializing_if = "ClutchParams::is_default")]
    pub clutch: ClutchParams,
    /// Economy line of a CVT; defaults when left out.
    #[serde(default, skip_serializing_if = "CvtParams::is_default")]
    pub cvt: CvtParams,
    pub gearbox: GearboxEfficiency,
    pub engine: Engine,
    pub accessories: Accessories,
    pub thermal: Thermal,
    pub fuel: Fuel,
    pub effects: Effects,
}

/// Mass, aerodynamics, tyres.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Body {
    /// Nominal test mass m (kg), the mass of the dynamometer tests; payload above it is the
    /// `vehicle_mass` effect.
    pub mass_kg: f64,
    /// Aerodynamic drag coefficient Cd (-). May be left out when `[body.coastdown]` is given;
    /// it is then derived from the coast-down C (see [`Vehicle::fill_from_coastdown`]).
    #[serde(default = "missing")]
    pub drag_coefficient: f64,
    /// Frontal area A (m²); may be left out with a coast-down (then an estimate, see
    /// [`DEFAULT_FRONTAL_AREA_M2`]).
    #[serde(default = "missing")]
    pub frontal_area_m2: f64,
    /// Rolling-resistance coefficient Crr (-); may be left out with a coast-down (then A/(m·g)).
    #[serde(default = "missing")]
    pub rolling_resistance: f64,
    /// Dynamic wheel radius r (m).
    pub wheel_radius_m: f64,
    /// Rotational inertia of all wheels together, I_w (kg·m²).
    pub wheel_inertia_kg_m2: f64,
    /// Optional coast-down (EPA target) coefficients; when present they replace the Crr and
    /// Cd·A terms.
    #[serde(default)]
    pub coastdown: Option<Coastdown>,
}

/// Road load as F = A + B·v + C·v² from a coast-down test (EPA target coefficients, SI units).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Coastdown {
    /// A (N).
    pub a_n: f64,
    /// B (N·s/m).
    pub b_n_s_per_m: f64,
    /// C (N·s²/m²), the aerodynamic part; scaled with ρ/ρ_ref.
    pub c_n_s2_per_m2: f64,
    /// Air density during the coast-down, ρ_ref (kg/m³).
    pub reference_density_kg_m3: f64,
}

/// A value the file left out, to be derived after parsing; NaN so that nothing can use it
/// unnoticed (validation refuses a NaN and names the key).
fn missing() -> f64 {
    f64::NAN
}

/// Frontal area assumed for a coast-down-only vehicle (m²): a mid-size passenger car. Estimate;
/// it only splits the coast-down's C into Cd·A, which the model does not need apart.
pub const DEFAULT_FRONTAL_AREA_M2: f64 = 2.2;

/// The kind of gearbox, which decides how engine speed follows wheel speed.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum TransmissionKind {
    /// Stepped automatic behind a torque converter with a lock-up clutch.
    #[default]
    Automatic,
    /// Manual gearbox: a dry clutch that slips only at launch.
    Manual,
    /// Dual-clutch gearbox: stepped, clutch slip at launch, no converter.
    DualClutch,
    /// Continuously variable: the ratio moves between the two values of `gear_ratios`.
    Cvt,
}

impl TransmissionKind {
    /// The default kind is not written out, so existing files stay as they are.
    pub fn is_automatic(&self) -> bool {
        *self == TransmissionKind::Automatic
    }

    /// Does this kind have a torque converter (and so need `[torque_converter]`)?
    pub fn has_converter(&self) -> bool {
        matches!(self, TransmissionKind::Automatic | TransmissionKind::Cvt)
    }
}

/// The kind of engine, which decides throttling, catalyst heating and the fuel.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum EngineKind {
    /// Spark ignition (gasoline): throttled at part load, catalyst light-off enrichment.
    #[default]
    Spark,
    /// Compression ignition (diesel): unthrottled, no light-off enrichment.
    Compression,
}

impl EngineKind {
    /// The default kind is not written out, so existing files stay as they are.
    pub fn is_spark(&self) -> bool {
        *self == EngineKind::Spark
    }
}

/// Largest pumping mean effective pressure accepted for a compression-ignition engine (bar): an
/// unthrottled diesel pumps only against its intake and exhaust (turbocharger, EGR), a few
/// hundredths of a bar; a throttled gasoline engine at part load pumps some tenths.
pub const MAX_DIESEL_PUMPING_BAR: f64 = 0.2;

/// Final drive and gearbox ratios.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Driveline {
    /// Gearbox kind; `automatic` when left out.
    #[serde(default, skip_serializing_if = "TransmissionKind::is_automatic")]
    pub kind: TransmissionKind,
    /// Final-drive ratio (-).
    pub final_drive_ratio: f64,
    /// Gear ratios, first gear first (-). For a CVT exactly two: the lowest ratio's value
    /// (largest, launch) and the overdrive's (smallest).
    pub gear_ratios: Vec<f64>,
}

/// Torque converter: speed-ratio model with a capacity (K) factor, plus lock-up clutch.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TorqueConverter {
    /// Capacity factor K = ω_pump/√T_pump ((rad/s)/√(N·m)).
    pub k_factor: f64,
    /// Torque ratio at stall, TR(SR = 0) (-).
    pub stall_torque_ratio: f64,
    /// Speed ratio at the coupling point, above which TR = 1 (-).
    pub coupling_speed_ratio: f64,
    /// Speed ratio turbine/pump when the vehicle drives the engine (overrun), unlocked (-).
    pub overrun_speed_ratio: f64,
    /// Lowest gear in which the lock-up clutch may close.
    pub lockup_min_gear: u8,
    /// Vehicle speed above which the lock-up clutch closes when the oil is warm (km/h).
    pub lockup_speed_kph: f64,
}

/// Shift schedule: engine-speed thresholds that rise with load, delayed by cold oil.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShiftSchedule {
    /// Upshift when the engine would exceed this speed at light load (rpm).
    pub upshift_rpm_light: f64,
    /// Upshift engine speed at full load (rpm).
    pub upshift_rpm_full: f64,
    /// Downshift when the engine falls below this speed at light load (rpm).
    pub downshift_rpm_light: f64,
    /// Downshift engine speed at full load (rpm).
    pub downshift_rpm_full: f64,
    /// Minimum time between shifts (s).
    pub min_dwell_s: f64,
    /// Fractional rise of the upshift and lock-up thresholds with fully cold oil (-).
    pub cold_delay: f64,
    /// Time constant τ of the hard-driving hold (s): after the driver asks for more wheel
    /// power than the engine can give at the light-load upshift speed, P_wheel >
    /// P_max(n_up,light), the upshift line is read at load λ + h·(1 − λ) with a hold state h
    /// set to 1 and decaying as dh/dt = −h/τ once the demand falls back (the shift memory of
    /// adaptive automatics such as Toyota's AI-SHIFT; see [`crate::model::driveline`]).
    /// Left out (or `None`): no hold, the schedule depends on the present step alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_time_constant_s: Option<f64>,
}

/// Gearbox plus transaxle mechanical efficiency, linear in input speed, torque, gear and oil
/// temperature (the form of the paper's fit): η = c0 + c_ω·ω_in + c_T·T_in + c_g·gear + c_θ·θ_oil.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GearboxEfficiency {
    /// c0 (-).
    pub c0: f64,
    /// c_ω per rad/s of input speed.
    pub per_rad_s: f64,
    /// c_T per N·m of input torque.
    pub per_nm: f64,
    /// c_g per gear number.
    pub per_gear: f64,
    /// c_θ per °C of transmission oil temperature.
    pub per_c: f64,
    /// Physical lower clamp (-).
    pub min: f64,
    /// Physical upper clamp (-).
    pub max: f64,
}

/// Engine (spark ignition unless `kind` says otherwise): Willans-type fuel power with oil-viscosity-dependent friction.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Engine {
    /// Engine kind; `spark` when left out.
    #[serde(default, skip_serializing_if = "EngineKind::is_spark")]
    pub kind: EngineKind,
    /// Swept volume V_d (L).
    pub displacement_l: f64,
    /// Rated power (kW).
    pub max_power_kw: f64,
    /// Speed of rated power (rpm).
    pub max_power_rpm: f64,
    /// Peak torque (N·m).
    pub max_torque_nm: f64,
    /// Speed of peak torque (rpm).
    pub max_torque_rpm: f64,
    /// Hot idle speed (rpm).
    pub idle_rpm: f64,
    /// Extra idle speed with a fully cold coolant (rpm).
    pub fast_idle_rpm: f64,
    /// Highest engine speed (rpm).
    pub redline_rpm: f64,
    /// Indicated efficiency η_i (-); 1/η_i is the Willans-line slope.
    pub indicated_efficiency: f64,
    /// Hot friction mean effective pressure, FMEP = f0 + f1·N + f2·N², N in 1000 rpm (bar).
    pub fmep_f0_bar: f64,
    pub fmep_f1_bar: f64,
    pub fmep_f2_bar: f64,
    /// Pumping mean effective pressure at part load (bar).
    pub pumping_bar: f64,
    /// Multiplier on all friction (calibration handle, 1 = as given) (-).
    pub friction_scale: f64,
    /// Vogel law of oil viscosity ν = ν_ref·exp(θ1/(T+θ2)), θ1 (°C).
    pub vogel_theta1_c: f64,
    /// Vogel θ2 (°C).
    pub vogel_theta2_c: f64,
    /// Exponent n in FMEP ∝ (ν/ν_hot)^n (-).
    pub viscosity_exponent: f64,
    /// Oil temperature of the hot, calibrated state (°C).
    pub hot_oil_c: f64,
    /// Coolant temperature of the hot state (°C).
    pub hot_coolant_c: f64,
    /// Engine speed above which a closed pedal cuts the fuel (rpm).
    pub fuel_cutoff_rpm: f64,
    /// Catalyst light-off temperature (°C).
    pub catalyst_lightoff_c: f64,
    /// Fractional extra fuel while the catalyst is cold (spark retard for catalyst heating) (-).
    pub enrich_catalyst: f64,
    /// Fractional extra fuel with a fully cold coolant (wall wetting, cold enrichment) (-).
    pub enrich_cold: f64,
    /// Coolant temperature at and above which cold enrichment ends (°C).
    pub enrich_end_c: f64,
    /// Coolant temperature at and below which cold enrichment is full (°C).
    pub enrich_full_c: f64,
    /// Throttling: intake manifold pressure per gross indicated MEP of a throttled spark engine
    /// at part load, k = p_i/IMEP_g (-), so that its pumping MEP p_e − p_i falls as the load
    /// rises ([`crate::model::engine`]); 0 (left out) = the constant `pumping_bar`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub manifold_bar_per_imep: f64,
    /// Full-load enrichment e_fl: fractional extra fuel at full-load power (-); 0 = none (see
    /// [`crate::model::engine_map`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub full_load_enrichment: f64,
    /// Fraction x₀ of full-load power where full-load enrichment begins (-).
    #[serde(
        default = "crate::model::efficiency_map::full_load_from_default",
        skip_serializing_if = "is_default_full_load_from"
    )]
    pub full_load_from: f64,
    /// Indicated efficiency as a map over speed × BMEP in place of the single Willans slope
    /// (`[engine.map]`); absent = the Willans line.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<crate::model::efficiency_map::EfficiencyMap>,
}

/// serde: a zero full-load enrichment is left out of a written vehicle file.
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// serde: the default full-load threshold is left out of a written vehicle file.
fn is_default_full_load_from(x: &f64) -> bool {
    *x == crate::model::efficiency_map::FULL_LOAD_FROM
}

/// Accessory loads on the crankshaft (the A/C compressor is the `air_conditioning` effect).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Accessories {
    /// Alternator mechanical load (W).
    pub alternator_w: f64,
}

/// Parameters of the four lumped thermal nodes.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Thermal {
    /// Lumped block + coolant capacitance C_e (J/K).
    pub engine_capacitance_j_per_k: f64,
    /// Share of the combustion waste heat (fuel − indicated) that goes to the block (-);
    /// the rest leaves with the exhaust.
    pub waste_heat_to_coolant: f64,
    /// Block convection to ambient (W/K).
    pub engine_ua_ambient_w_per_k: f64,
    /// Radiator conductance fully open at standstill (fan) (W/K).
    pub radiator_ua_w_per_k: f64,
    /// Radiator conductance gain with vehicle speed (W/K per m/s).
    pub radiator_ua_per_mps: f64,
    /// Thermostat starts to open (°C).
    pub thermostat_open_c: f64,
    /// Thermostat fully open (°C).
    pub thermostat_full_c: f64,
    /// Engine oil capacitance (J/K).
    pub oil_capacitance_j_per_k: f64,
    /// Share of friction heat that goes into the oil (-); the rest into the block.
    pub friction_heat_to_oil: f64,
    /// Oil to block/coolant conductance (W/K).
    pub oil_ua_coolant_w_per_k: f64,
    /// Catalyst capacitance (J/K).
    pub catalyst_capacitance_j_per_k: f64,
    /// Heat-exchange effectiveness exhaust gas to catalyst (-).
    pub catalyst_effectiveness: f64,
    /// Catalyst loss to ambient (W/K).
    pub catalyst_ua_ambient_w_per_k: f64,
    /// Air–fuel mass ratio of the exhaust flow (-).
    pub air_fuel_ratio: f64,
    /// Exhaust specific heat (J/(kg·K)).
    pub exhaust_cp_j_per_kg_k: f64,
    /// Transmission oil capacitance (J/K).
    pub trans_capacitance_j_per_k: f64,
    /// Transmission oil cooler conductance to coolant (W/K).
    pub trans_ua_coolant_w_per_k: f64,
    /// Transmission case loss to ambient at standstill (W/K).
    pub trans_ua_ambient_w_per_k: f64,
    /// Gain of the case loss with vehicle speed (W/K per m/s).
    pub trans_ua_per_mps: f64,
    /// Transmission oil temperature of the hot, calibrated state (°C).
    pub trans_hot_c: f64,
    /// Catalyst temperature of the hot state (°C).
    pub catalyst_hot_c: f64,
    /// Transmission oil temperature at and below which the oil counts as fully cold (°C).
    pub trans_cold_c: f64,
}

/// Fuel properties.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fuel {
    /// Density at 15 °C (kg/L).
    pub density_kg_per_l: f64,
    /// Volumetric thermal expansion coefficient (1/K); density falls as temperature rises.
    pub expansion_per_k: f64,
    /// Lower heating value (J/kg).
    pub lhv_j_per_kg: f64,
}

impl Fuel {
    /// Density at fuel temperature θ: ρ(θ) = ρ15 / (1 + β·(θ − 15)) (kg/L).
    pub fn density_at(&self, temp_c: f64) -> f64 {
        self.density_kg_per_l / (1.0 + self.expansion_per_k * (temp_c - 15.0))
    }
}

impl Vehicle {
    /// Parses and validates vehicle TOML; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Vehicle, ParamError> {
        let v: Vehicle = toml::from_str(text).map_err(|e| ParamError::Parse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let mut v = v;
        v.fill_from_coastdown();
        v.validate(origin)?;
        Ok(v)
    }

    /// Writes the vehicle as TOML (the form `diagnose` and `calibrate` write back).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Vehicle always serialises")
    }

    /// Derives the body values a coast-down-only file leaves out: Crr = A/(m·g) and
    /// Cd = 2·C/(ρ_ref·A_f), with the frontal area A_f an estimate
    /// ([`DEFAULT_FRONTAL_AREA_M2`]) when it is missing too. With a coast-down the model uses
    /// A, B and C, so these only describe the vehicle; without one nothing is filled and
    /// validation names the missing key.
    pub fn fill_from_coastdown(&mut self) {
        let b = &mut self.body;
        let Some(c) = &b.coastdown else { return };
        if b.rolling_resistance.is_nan() {
            b.rolling_resistance = c.a_n / (b.mass_kg * crate::model::constants::G_MPS2);
        }
        if b.frontal_area_m2.is_nan() {
            b.frontal_area_m2 = DEFAULT_FRONTAL_AREA_M2;
        }
        if b.drag_coefficient.is_nan() {
            b.drag_coefficient =
                2.0 * c.c_n_s2_per_m2 / (c.reference_density_kg_m3 * b.frontal_area_m2);
        }
    }

    /// Number of forward gears.
    pub fn gears(&self) -> usize {
        self.driveline.gear_ratios.len()
    }
}

impl Vehicle {
    /// A numeric parameter by its dotted path as in the vehicle file
    /// (`engine.indicated_efficiency`, `effects.wind.headwind_kph`, `driveline.gear_ratios.2`).
    /// Fitting code (calibrate, diagnose) names parameters this way; it is not used per step.
    pub fn param(&self, path: &str) -> Option<f64> {
        // Keys a written file leaves out at their defaults.
        match path {
            "engine.full_load_enrichment" => return Some(self.engine.full_load_enrichment),
            "engine.manifold_bar_per_imep" => return Some(self.engine.manifold_bar_per_imep),
            "engine.full_load_from" => return Some(self.engine.full_load_from),
            _ => {}
        }
        let value = toml::Value::try_from(self).ok()?;
        let mut node = &value;
        for key in path.split('.') {
            node = match node {
                toml::Value::Table(t) => t.get(key)?,
                toml::Value::Array(a) => a.get(key.parse::<usize>().ok()?)?,
                _ => return None,
            };
        }
        match node {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        }
    }

    /// Sets a numeric parameter by its dotted path and validates the result; the error names
    /// the path.
    pub fn set_param(&mut self, path: &str, value: f64) -> Result<(), ParamError> {
        let bad = |why: &str| ParamError::Range {
            path: "(parameter)".to_string(),
            key: path.to_string(),
            value: format!("{value}"),
            why: why.to_string(),
        };
        let mut root = toml::Value::try_from(&*self).map_err(|e| bad(&e.to_string()))?;
        let mut node = &mut root;
        let keys: Vec<&str> = path.split('.').collect();
        for (i, key) in keys.iter().enumerate() {
            let last = i + 1 == keys.len();
            let next = match node {
                toml::Value::Table(t) => {
                    if last
                        && !t.contains_key(*key)
                        && (path.ends_with("start_c")
                            || path == "engine.full_load_enrichment"
                            || path == "engine.manifold_bar_per_imep"
                            || path == "engine.full_load_from")
                    {
                        // Optional start temperatures may be absent from the file.
                        t.insert(key.to_string(), toml::Value::Float(value));
                    }
                    t.get_mut(*key)
                }
                toml::Value::Array(a) => key.parse::<usize>().ok().and_then(|k| a.get_mut(k)),
                _ => None,
            };
            node = next.ok_or_else(|| bad("no such parameter in the vehicle file"))?;
        }
        match node {
            toml::Value::Float(f) => *f = value,
            toml::Value::Integer(i) => *i = value.round() as i64,
            _ => return Err(bad("not a numeric parameter")),
        }
        let v: Vehicle = root
            .try_into()
            .map_err(|e: toml::de::Error| bad(&e.to_string()))?;
        v.validate("(parameter)")?;
        *self = v;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fusion() -> Vehicle {
        Vehicle::from_toml(
            include_str!("../../config/vehicles/ford-fusion-2011.toml"),
            "fusion",
        )
        .unwrap()
    }

    #[test]
    fn params_by_path() {
        let mut v = fusion();
        assert_eq!(v.param("body.mass_kg"), Some(1644.27));
        assert_eq!(v.param("driveline.gear_ratios.5"), Some(0.75));
        assert_eq!(v.param("nope.x"), None);
        v.set_param("effects.vehicle_mass.payload_kg", 250.0)
            .unwrap();
        assert_eq!(v.effects.vehicle_mass.payload_kg, 250.0);
        v.set_param("effects.engine_thermal.start_c", -7.0).unwrap();
        assert_eq!(v.effects.engine_thermal.start_c, Some(-7.0));
        let e = v.set_param("engine.indicated_efficiency", 1.5).unwrap_err();
        assert!(e.to_string().contains("engine.indicated_efficiency"), "{e}");
        assert!(v.set_param("engine.nope", 1.0).is_err());
    }

    #[test]
    fn round_trips_through_toml() {
        let v = fusion();
        let again = Vehicle::from_toml(&v.to_toml(), "again").unwrap();
        assert_eq!(v, again);
    }

    /// A coast-down-only body needs no Cd, area or Crr (they are derived), one without a
    /// coast-down does and is told which; a converter is needed exactly by the kinds that
    /// have one.
    #[test]
    fn coastdown_only_bodies_and_converter_presence() {
        let text = include_str!("../../config/vehicles/ford-fusion-2011.toml");
        let strip = |t: &str, keys: &[&str]| {
            t.lines()
                .filter(|l| !keys.iter().any(|k| l.starts_with(k)))
                .collect::<Vec<_>>()
                .join("\n")
        };
        let bare = strip(
            text,
            &["drag_coefficient", "frontal_area_m2", "rolling_resistance"],
        );
        let e = Vehicle::from_toml(&bare, "bare.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("body.drag_coefficient") && e.contains("coastdown"),
            "{e}"
        );
        let with_cd = bare.replace(
            "[driveline]",
            "[body.coastdown]\na_n = 130.0\nb_n_s_per_m = 2.0\nc_n_s2_per_m2 = 0.42\n\
             reference_density_kg_m3 = 1.17\n\n[driveline]",
        );
        let v = Vehicle::from_toml(&with_cd, "cd.toml").unwrap();
        assert!((v.body.rolling_resistance - 130.0 / (1644.27 * 9.80665)).abs() < 1e-12);
        assert!(
            (v.body.drag_coefficient * v.body.frontal_area_m2 - 2.0 * 0.42 / 1.17).abs() < 1e-12
        );
        let manual = text.replace("[driveline]", "[driveline]\nkind = \"manual\"");
        let e = Vehicle::from_toml(&manual, "m.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("torque_converter") && e.contains("manual"),
            "{e}"
        );
        let tc_start = manual.find("[torque_converter]").unwrap();
        let tc_end = manual.find("[shift]").unwrap();
        let manual = format!("{}{}", &manual[..tc_start], &manual[tc_end..]);
        let v = Vehicle::from_toml(&manual, "m.toml").unwrap();
        assert_eq!(v.driveline.kind, TransmissionKind::Manual);
        assert!(v.torque_converter.is_none());
        let back = Vehicle::from_toml(&v.to_toml(), "again").unwrap();
        assert_eq!(back, v);
        let automatic_without = manual.replace("kind = \"manual\"", "");
        let e = Vehicle::from_toml(&automatic_without, "a.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("[torque_converter]"), "{e}");
    }
}
