//! The seven on-road effects: named switches with their parameters.
//!
//! With every switch off the model is the paper's baseline: flat road, standard air
//! (1.2 kg/m³), hot engine and transmission, no A/C, no wind, nominal test mass. The names are
//! fixed (code, config and output share them) because other tools read them.

use serde::{Deserialize, Serialize};

/// One on-road effect. The order is the order of every per-effect array in the crate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Effect {
    Grade,
    AirDensity,
    AirConditioning,
    EngineThermal,
    TransmissionThermal,
    Wind,
    VehicleMass,
}

/// Number of effects, the length of per-effect arrays.
pub const EFFECT_COUNT: usize = 7;

impl Effect {
    /// All effects in their fixed order.
    pub const ALL: [Effect; EFFECT_COUNT] = [
        Effect::Grade,
        Effect::AirDensity,
        Effect::AirConditioning,
        Effect::EngineThermal,
        Effect::TransmissionThermal,
        Effect::Wind,
        Effect::VehicleMass,
    ];

    /// The fixed name used in config files, JSON and CSV columns.
    pub fn name(self) -> &'static str {
        match self {
            Effect::Grade => "grade",
            Effect::AirDensity => "air_density",
            Effect::AirConditioning => "air_conditioning",
            Effect::EngineThermal => "engine_thermal",
            Effect::TransmissionThermal => "transmission_thermal",
            Effect::Wind => "wind",
            Effect::VehicleMass => "vehicle_mass",
        }
    }

    /// Index into per-effect arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Parses a fixed effect name; the error lists the valid names.
    pub fn parse(name: &str) -> Result<Effect, String> {
        Effect::ALL
            .iter()
            .copied()
            .find(|e| e.name() == name.trim())
            .ok_or_else(|| {
                let names: Vec<_> = Effect::ALL.iter().map(|e| e.name()).collect();
                format!(
                    "unknown effect `{name}`; the effects are {}",
                    names.join(", ")
                )
            })
    }

    /// Parses a comma-separated list of effect names.
    pub fn parse_list(list: &str) -> Result<Vec<Effect>, String> {
        list.split(',')
            .filter(|s| !s.trim().is_empty())
            .map(Effect::parse)
            .collect()
    }
}

impl std::fmt::Display for Effect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Switches and parameters of all effects, as in the `[effects.*]` tables of a vehicle file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    pub grade: GradeEffect,
    pub air_density: AirDensityEffect,
    pub air_conditioning: AirConditioningEffect,
    pub engine_thermal: EngineThermalEffect,
    pub transmission_thermal: TransmissionThermalEffect,
    pub wind: WindEffect,
    pub vehicle_mass: VehicleMassEffect,
}

/// `grade`: potential-energy term m·g·sin θ·v from the road grade signal (or elevation over
/// distance).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GradeEffect {
    pub enabled: bool,
    /// Multiplier on the measured grade (-); 1 trusts the signal, the diagnosis fits it.
    pub scale: f64,
    /// Smoothing distance for grade from elevation (m).
    pub smoothing_m: f64,
}

/// `air_density`: ρ = p/(R·T) instead of the standard 1.2 kg/m³.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AirDensityEffect {
    pub enabled: bool,
    /// Elevation used when neither a pressure nor an elevation signal is present (m).
    pub elevation_m: f64,
}

/// `air_conditioning`: compressor load while the clutch is engaged.
/// P_ac = P_rated · (1 + k·(θ_amb − 25 °C)), clamped at zero (W).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AirConditioningEffect {
    pub enabled: bool,
    /// Mechanical compressor load with the clutch engaged at 25 °C ambient (kW).
    pub compressor_kw: f64,
    /// Fractional rise of the load per °C of ambient above 25 °C (1/K).
    pub per_c: f64,
    /// Without a clutch signal, the A/C is assumed on at and above this ambient (°C).
    pub assumed_on_above_c: f64,
}

/// `engine_thermal`: viscous friction from oil temperature and enrichment from coolant and
/// catalyst temperatures, from the thermal nodes (or measured temperatures).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EngineThermalEffect {
    pub enabled: bool,
    /// Start temperature of the engine nodes when nothing is measured (°C); absent means soaked
    /// to ambient (a cold start).
    #[serde(default)]
    pub start_c: Option<f64>,
}

/// `transmission_thermal`: gearbox efficiency, upshift and lock-up delay from transmission oil
/// temperature.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TransmissionThermalEffect {
    pub enabled: bool,
    /// Start temperature of the transmission oil when nothing is measured (°C); absent means
    /// soaked to ambient.
    #[serde(default)]
    pub start_c: Option<f64>,
}

/// `wind`: head (positive) or tail (negative) wind in the aero term.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WindEffect {
    pub enabled: bool,
    /// Head wind along the direction of travel (km/h); negative is a tail wind.
    pub headwind_kph: f64,
    /// Half-width of the unmeasured-wind band (km/h); 8.05 km/h is the paper's 5 mph.
    pub band_kph: f64,
}

/// `vehicle_mass`: payload above the nominal test mass.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VehicleMassEffect {
    pub enabled: bool,
    /// Payload above the test mass (kg).
    pub payload_kg: f64,
}

impl Default for Effects {
    /// All effects off (the baseline) with neutral parameters.
    fn default() -> Self {
        Effects {
            grade: GradeEffect {
                enabled: false,
                scale: 1.0,
                smoothing_m: 50.0,
            },
            air_density: AirDensityEffect {
                enabled: false,
                elevation_m: 0.0,
            },
            air_conditioning: AirConditioningEffect {
                enabled: false,
                compressor_kw: 2.0,
                per_c: 0.03,
                assumed_on_above_c: 26.0,
            },
            engine_thermal: EngineThermalEffect {
                enabled: false,
                start_c: None,
            },
            transmission_thermal: TransmissionThermalEffect {
                enabled: false,
                start_c: None,
            },
            wind: WindEffect {
                enabled: false,
                headwind_kph: 0.0,
                band_kph: 8.05,
            },
            vehicle_mass: VehicleMassEffect {
                enabled: false,
                payload_kg: 0.0,
            },
        }
    }
}

impl Effects {
    /// Is this effect switched on?
    pub fn enabled(&self, e: Effect) -> bool {
        match e {
            Effect::Grade => self.grade.enabled,
            Effect::AirDensity => self.air_density.enabled,
            Effect::AirConditioning => self.air_conditioning.enabled,
            Effect::EngineThermal => self.engine_thermal.enabled,
            Effect::TransmissionThermal => self.transmission_thermal.enabled,
            Effect::Wind => self.wind.enabled,
            Effect::VehicleMass => self.vehicle_mass.enabled,
        }
    }

    /// Switches an effect on or off.
    pub fn set_enabled(&mut self, e: Effect, on: bool) {
        match e {
            Effect::Grade => self.grade.enabled = on,
            Effect::AirDensity => self.air_density.enabled = on,
            Effect::AirConditioning => self.air_conditioning.enabled = on,
            Effect::EngineThermal => self.engine_thermal.enabled = on,
            Effect::TransmissionThermal => self.transmission_thermal.enabled = on,
            Effect::Wind => self.wind.enabled = on,
            Effect::VehicleMass => self.vehicle_mass.enabled = on,
        }
    }

    /// Switches every effect off: the paper's baseline.
    pub fn all_off(&mut self) {
        for e in Effect::ALL {
            self.set_enabled(e, false);
        }
    }

    /// The effects now switched on, in the fixed order.
    pub fn active(&self) -> Vec<Effect> {
        Effect::ALL
            .iter()
            .copied()
            .filter(|&e| self.enabled(e))
            .collect()
    }

    /// Checks parameter ranges; returns (key, value, why) for the first bad one.
    pub fn validate(&self) -> Result<(), (String, f64, String)> {
        let bad = |k: &str, v: f64, why: &str| Err((k.to_string(), v, why.to_string()));
        let g = &self.grade;
        if !(g.scale.is_finite() && (0.0..=5.0).contains(&g.scale)) {
            return bad("effects.grade.scale", g.scale, "must lie between 0 and 5");
        }
        if !(g.smoothing_m.is_finite() && g.smoothing_m >= 0.0) {
            return bad(
                "effects.grade.smoothing_m",
                g.smoothing_m,
                "must be zero or above",
            );
        }
        let a = &self.air_density;
        if !(a.elevation_m.is_finite() && (-500.0..=6000.0).contains(&a.elevation_m)) {
            return bad(
                "effects.air_density.elevation_m",
                a.elevation_m,
                "must lie between -500 and 6000 m",
            );
        }
        let c = &self.air_conditioning;
        if !(c.compressor_kw.is_finite() && (0.0..=15.0).contains(&c.compressor_kw)) {
            return bad(
                "effects.air_conditioning.compressor_kw",
                c.compressor_kw,
                "must lie between 0 and 15 kW",
            );
        }
        if !(c.per_c.is_finite() && (-0.2..=0.2).contains(&c.per_c)) {
            return bad(
                "effects.air_conditioning.per_c",
                c.per_c,
                "must lie between -0.2 and 0.2 per K",
            );
        }
        if !c.assumed_on_above_c.is_finite() {
            return bad(
                "effects.air_conditioning.assumed_on_above_c",
                c.assumed_on_above_c,
                "must be finite",
            );
        }
        for (k, v) in [
            (
                "effects.engine_thermal.start_c",
                self.engine_thermal.start_c,
            ),
            (
                "effects.transmission_thermal.start_c",
                self.transmission_thermal.start_c,
            ),
        ] {
            if let Some(t) = v {
                if !(t.is_finite() && (-50.0..=150.0).contains(&t)) {
                    return bad(k, t, "must lie between -50 and 150 °C");
                }
            }
        }
        let w = &self.wind;
        if !(w.headwind_kph.is_finite() && w.headwind_kph.abs() <= 150.0) {
            return bad(
                "effects.wind.headwind_kph",
                w.headwind_kph,
                "must lie between -150 and 150 km/h",
            );
        }
        if !(w.band_kph.is_finite() && (0.0..=100.0).contains(&w.band_kph)) {
            return bad(
                "effects.wind.band_kph",
                w.band_kph,
                "must lie between 0 and 100 km/h",
            );
        }
        let m = &self.vehicle_mass;
        if !(m.payload_kg.is_finite() && (-500.0..=5000.0).contains(&m.payload_kg)) {
            return bad(
                "effects.vehicle_mass.payload_kg",
                m.payload_kg,
                "must lie between -500 and 5000 kg",
            );
        }
        Ok(())
    }
}
