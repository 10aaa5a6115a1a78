//! Input conditioning: what the step makes of its raw inputs before the powertrain runs —
//! measured temperatures over the modelled ones, the grade (from the grade signal, or elevation
//! over distance, smoothed), the air density (remembered while its signals hold still), and
//! from these and the effects' switches the road conditions of the step.

use crate::model::ambient::{density_from_signals, STANDARD_DENSITY_KG_M3};
use crate::model::effects::{AirDensityEffect, Effects};
use crate::model::road_load::{RoadConditions, G_MPS2};
use crate::model::thermal::ThermalState;
use crate::model::Vehicle;

use super::derived::Derived;
use super::Inputs;

/// The air-density signals of the last step and the density they gave: density needs a
/// division (and, from elevation, a power), and the signals often hold still for many steps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DensityMemo {
    /// Ambient temperature used (°C).
    ambient_c: f64,
    /// Barometric pressure signal (Pa).
    baro_pa: Option<f64>,
    /// Elevation signal (m).
    elevation_m: Option<f64>,
    /// The density these gave (kg/m³).
    density_kg_m3: f64,
}

/// The conditioning state carried from step to step: the grade filter, the last elevation
/// seen, and the density of the last air-density signals.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Conditioning {
    /// Smoothed grade, rise over run (-).
    grade_filtered: f64,
    /// Elevation of the last step that had one (m).
    prev_elevation_m: Option<f64>,
    density_memo: Option<DensityMemo>,
}

/// Puts each measured temperature of `x` in place of the modelled one in `state`.
#[inline]
pub(super) fn take_measured(state: &mut ThermalState, x: &Inputs) {
    if let Some(t) = x.coolant_c {
        state.coolant_c = t;
    }
    if let Some(t) = x.oil_c {
        state.oil_c = t;
    }
    if let Some(t) = x.catalyst_c {
        state.catalyst_c = t;
    }
    if let Some(t) = x.trans_oil_c {
        state.trans_oil_c = t;
    }
}

impl Conditioning {
    /// The state at the first step: its elevation is where grade from elevation starts.
    pub fn start(x: &Inputs) -> Self {
        Conditioning {
            prev_elevation_m: x.elevation_m,
            ..Conditioning::default()
        }
    }

    /// The road conditions of a step of `ds` metres: mass, grade, air density and head wind,
    /// each the baseline's where its effect is off. Always inlined (once a step).
    #[inline(always)]
    pub fn road(
        &mut self,
        v: &Vehicle,
        d: &Derived,
        x: &Inputs,
        ambient_c: f64,
        ds: f64,
    ) -> RoadConditions {
        let fx: &Effects = &v.effects;
        let measured_grade = self.grade(x, ds, fx.grade.smoothing_m);
        let mass_nominal = v.body.mass_kg;
        let mass = if fx.vehicle_mass.enabled {
            mass_nominal + fx.vehicle_mass.payload_kg
        } else {
            mass_nominal
        };
        let grade = if fx.grade.enabled {
            measured_grade * fx.grade.scale
        } else {
            0.0
        };
        let rho = if fx.air_density.enabled {
            self.density(x, ambient_c, &fx.air_density)
        } else {
            STANDARD_DENSITY_KG_M3
        };
        RoadConditions {
            mass_kg: mass,
            grade,
            density_kg_m3: rho,
            headwind_mps: if fx.wind.enabled { d.headwind_mps } else { 0.0 },
            g_mps2: G_MPS2,
        }
    }

    /// Grade: the signal if given, else elevation over distance, smoothed over
    /// `smoothing_m` of distance (-). Followed whether or not the grade effect is on, so that
    /// switching it on mid-trip starts from a settled filter.
    #[inline]
    fn grade(&mut self, x: &Inputs, ds: f64, smoothing_m: f64) -> f64 {
        let raw_grade = match (x.grade, x.elevation_m, self.prev_elevation_m) {
            (Some(g), _, _) => Some(g),
            (None, Some(h), Some(h0)) if ds > 0.01 => Some((h - h0) / ds),
            _ => None,
        };
        if x.elevation_m.is_some() {
            self.prev_elevation_m = x.elevation_m;
        }
        if let Some(g) = raw_grade {
            if x.grade.is_some() || smoothing_m <= 0.0 {
                self.grade_filtered = g;
            } else {
                let a = ds / (ds + smoothing_m);
                self.grade_filtered += a * (g.clamp(-0.3, 0.3) - self.grade_filtered);
            }
        }
        self.grade_filtered
    }

    /// Air density from ambient temperature and pressure or elevation (kg/m³), recomputed only
    /// when a signal changed.
    #[inline]
    fn density(&mut self, x: &Inputs, ambient_c: f64, fx: &AirDensityEffect) -> f64 {
        match self.density_memo {
            Some(m)
                if m.ambient_c == ambient_c
                    && m.baro_pa == x.baro_pa
                    && m.elevation_m == x.elevation_m =>
            {
                m.density_kg_m3
            }
            _ => {
                let rho = density_from_signals(ambient_c, x.baro_pa, x.elevation_m, fx.elevation_m);
                self.density_memo = Some(DensityMemo {
                    ambient_c,
                    baro_pa: x.baro_pa,
                    elevation_m: x.elevation_m,
                    density_kg_m3: rho,
                });
                rho
            }
        }
    }
}
