//! The effect library as diagnosis sees it: for each effect, the one parameter the data cannot
//! supply, its physical bounds, and where to start. Where the data measures what the parameter
//! stands for (temperatures for the thermal effects, pressure or elevation for air density), the
//! effect has no free parameter: switching it on is the whole candidate.

use crate::diagnose::dataset::Dataset;
use crate::model::{Effect, Vehicle};
use crate::signals::Channel;

/// How an effect enters a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub effect: Effect,
    /// Dotted vehicle-file path of the fitted parameter; `None` for a switch-only candidate.
    pub param: Option<&'static str>,
    /// Short name of the parameter in reports (`payload_kg`).
    pub short: &'static str,
    /// Unit of the parameter.
    pub unit: &'static str,
    /// Physical bounds; a fit outside them is rejected.
    pub lo: f64,
    pub hi: f64,
    /// Finite-difference step for the signature.
    pub step: f64,
    /// Starting points of the coarse search.
    pub grid: Vec<f64>,
}

impl Candidate {
    /// The candidate for `effect` on this data.
    pub fn for_effect(effect: Effect, data: &Dataset) -> Candidate {
        let spec = |param, short, unit, lo: f64, hi: f64, step, grid: Vec<f64>| Candidate {
            effect,
            param: Some(param),
            short,
            unit,
            lo,
            hi,
            step,
            grid,
        };
        let switch = || Candidate {
            effect,
            param: None,
            short: "on",
            unit: "",
            lo: 0.0,
            hi: 1.0,
            step: 1.0,
            grid: vec![1.0],
        };
        let temps_measured = data.all_carry(Channel::Coolant) || data.all_carry(Channel::Oil);
        match effect {
            Effect::Grade => spec(
                "effects.grade.scale",
                "scale",
                "-",
                0.0,
                3.0,
                0.05,
                vec![0.5, 1.0, 2.0],
            ),
            Effect::AirDensity => {
                if data.all_carry(Channel::Baro) || data.all_carry(Channel::Elevation) {
                    switch()
                } else {
                    spec(
                        "effects.air_density.elevation_m",
                        "elevation_m",
                        "m",
                        -400.0,
                        5000.0,
                        50.0,
                        vec![500.0, 1500.0, 3000.0],
                    )
                }
            }
            Effect::AirConditioning => spec(
                "effects.air_conditioning.compressor_kw",
                "compressor_kw",
                "kW",
                0.0,
                8.0,
                0.1,
                vec![1.0, 3.0],
            ),
            Effect::EngineThermal => {
                if temps_measured {
                    switch()
                } else {
                    spec(
                        "effects.engine_thermal.start_c",
                        "start_c",
                        "°C",
                        -40.0,
                        100.0,
                        1.0,
                        vec![-20.0, 5.0, 30.0, 60.0],
                    )
                }
            }
            Effect::TransmissionThermal => {
                if data.all_carry(Channel::TransOil) {
                    switch()
                } else {
                    spec(
                        "effects.transmission_thermal.start_c",
                        "start_c",
                        "°C",
                        -40.0,
                        100.0,
                        1.0,
                        vec![-20.0, 5.0, 30.0, 60.0],
                    )
                }
            }
            Effect::Wind => spec(
                "effects.wind.headwind_kph",
                "headwind_kph",
                "km/h",
                -60.0,
                60.0,
                1.0,
                vec![-20.0, 10.0, 30.0],
            ),
            Effect::VehicleMass => spec(
                "effects.vehicle_mass.payload_kg",
                "payload_kg",
                "kg",
                -300.0,
                1500.0,
                10.0,
                vec![150.0, 500.0],
            ),
        }
    }

    /// Every vehicle-file parameter a diagnosis may fit for `effect`, whatever the data (the
    /// candidate of [`Candidate::for_effect`] fits at most one of them), with its unit: what
    /// `--write-vehicle` compares between the input and the found vehicle.
    pub fn parameter_paths(effect: Effect) -> &'static [(&'static str, &'static str)] {
        match effect {
            Effect::Grade => &[("effects.grade.scale", "")],
            Effect::AirDensity => &[("effects.air_density.elevation_m", "m")],
            Effect::AirConditioning => &[("effects.air_conditioning.compressor_kw", "kW")],
            Effect::EngineThermal => &[("effects.engine_thermal.start_c", "°C")],
            Effect::TransmissionThermal => &[("effects.transmission_thermal.start_c", "°C")],
            Effect::Wind => &[("effects.wind.headwind_kph", "km/h")],
            Effect::VehicleMass => &[("effects.vehicle_mass.payload_kg", "kg")],
        }
    }

    /// `vehicle` with this effect switched on at parameter value `x` (ignored for switches).
    pub fn apply(&self, vehicle: &Vehicle, x: f64) -> Vehicle {
        let mut v = vehicle.clone();
        v.effects.set_enabled(self.effect, true);
        if let Some(p) = self.param {
            // Values inside the bounds always validate; clamp so a search step never fails.
            let _ = v.set_param(p, x.clamp(self.lo, self.hi));
        }
        v
    }

    /// `vehicle` with this effect switched off.
    pub fn remove(&self, vehicle: &Vehicle) -> Vehicle {
        let mut v = vehicle.clone();
        v.effects.set_enabled(self.effect, false);
        v
    }
}
