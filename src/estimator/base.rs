//! The base chain's inputs: how warm the engine and transmission are, the accessory load, the
//! shift schedules and the chain context of a gear. The step composes them into the estimate;
//! the attribution lanes ([`super::lanes`]) reuse them with one effect left out.

use crate::model::accessories::ac_engaged;
use crate::model::cabin::{self, CabinLoad};
use crate::model::driveline::{
    input_speed_rad_s, locked_up, shift, shift_at_colds, trans_cold_fraction, DrivelineConstants,
    ShiftState, RAD_S_PER_RPM,
};
use crate::model::engine::{cold_fraction, enrichment, idle_speed_rad_s, ViscosityTracker};
use crate::model::powertrain::ChainContext;
use crate::model::thermal::ThermalState;
use crate::model::Vehicle;

use super::derived::Derived;
use super::Inputs;

/// The viscosity factor of hot oil (-): friction as the baseline has it.
pub(super) const HOT_VISCOSITY: f64 = 1.0;

/// What the thermal effects make of this step's temperatures: the engine's friction and
/// enrichment, its idle speed warm and as it is, and the transmission oil's temperature and
/// cold fraction. Hot values where an effect is off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Warmth {
    /// Oil viscosity over hot oil's (-).
    pub viscosity: f64,
    /// Fuel enrichment factor (-), 1 when warm.
    pub enrichment: f64,
    /// Idle speed at this coolant temperature and hot (rad/s).
    pub idle_rad_s: f64,
    pub idle_hot_rad_s: f64,
    /// Transmission oil temperature for the gearbox (°C).
    pub trans_oil_c: f64,
    /// How cold the transmission oil is, 0 hot to 1 at its cold reference (-).
    pub trans_cold: f64,
}

impl Warmth {
    /// The warmth of thermal state `th`; `viscosity` follows the oil from step to step and is
    /// created when the engine-thermal effect first needs it. Always inlined, as the other
    /// parts of the step called once a step: out of line each call passed its inputs and its
    /// result through memory.
    #[inline(always)]
    pub fn of(
        v: &Vehicle,
        d: &Derived,
        viscosity: &mut Option<ViscosityTracker>,
        th: &ThermalState,
    ) -> Self {
        let (visc, enrich, eng_cold) = if v.effects.engine_thermal.enabled {
            let c = cold_fraction(&v.engine, &d.engine, th.coolant_c);
            let visc = viscosity
                .get_or_insert_with(|| ViscosityTracker::new(&v.engine, &d.engine, th.oil_c))
                .at(&v.engine, &d.engine, th.oil_c);
            let enrich = enrichment(&v.engine, &d.engine, th.coolant_c, th.catalyst_c);
            (visc, enrich, c)
        } else {
            (HOT_VISCOSITY, 1.0, 0.0)
        };
        let trans_oil_c = if v.effects.transmission_thermal.enabled {
            th.trans_oil_c
        } else {
            v.thermal.trans_hot_c
        };
        Warmth {
            viscosity: visc,
            enrichment: enrich,
            idle_rad_s: idle_speed_rad_s(&v.engine, eng_cold),
            idle_hot_rad_s: idle_speed_rad_s(&v.engine, 0.0),
            trans_oil_c,
            trans_cold: trans_cold_fraction(v, &d.driveline, trans_oil_c),
        }
    }
}

/// The A/C this step: the cabin's cooling and the compressor's load on the crankshaft (W) at
/// cabin temperature `cabin_c`; zero with the effect off or the clutch open.
#[inline]
pub(super) fn ac_load(
    v: &Vehicle,
    d: &Derived,
    x: &Inputs,
    ambient_c: f64,
    cabin_c: f64,
) -> CabinLoad {
    let ac = &v.effects.air_conditioning;
    if ac.enabled && ac_engaged(ac, x.ac_on, ambient_c) {
        cabin::load(ac, &d.cabin, cabin_c, ambient_c)
    } else {
        CabinLoad::default()
    }
}

/// The modelled shift schedule and the one warm oil would follow (for the transmission
/// attribution).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Shifts {
    pub modelled: ShiftState,
    pub hot: ShiftState,
}

impl Shifts {
    /// Advances both schedules by `dt` at speed `v1` and load fraction `load`, the modelled one
    /// at cold fraction `trans_cold`. From one state (the usual case) both advance in one pass;
    /// they part only around an upshift that cold oil delays, and with warm oil they are one.
    /// Always inlined (once a step).
    #[inline(always)]
    pub fn advance(
        &mut self,
        v: &Vehicle,
        k: &DrivelineConstants,
        v1: f64,
        load: f64,
        trans_cold: f64,
        dt: f64,
    ) {
        if self.hot == self.modelled && trans_cold == 0.0 {
            // Warm oil: the modelled schedule is the hot one (n_up·(1 + k_cold·0)), so one
            // pass gives both (most steps of a trip once the box is warm).
            let [next] = shift_at_colds(v, k, self.modelled, v1, load, [0.0], dt);
            self.modelled = next;
            self.hot = next;
        } else if self.hot == self.modelled {
            let [modelled, hot] =
                shift_at_colds(v, k, self.modelled, v1, load, [trans_cold, 0.0], dt);
            self.modelled = modelled;
            self.hot = hot;
        } else {
            self.modelled = shift(v, k, self.modelled, v1, load, trans_cold, dt);
            self.hot = shift(v, k, self.hot, v1, load, 0.0, dt);
        }
    }
}

/// What every chain context of one step shares (speed, pedal, measured engine speed), so that
/// the estimate and a lane in another gear build theirs alike.
#[derive(Debug, Clone, Copy)]
pub(super) struct Contexts<'a> {
    v: &'a Vehicle,
    k: &'a DrivelineConstants,
    mean_v: f64,
    /// Demanded load fraction (-), which sets a CVT's ratio.
    load: f64,
    pedal_closed: bool,
    engine_speed_override_rad_s: Option<f64>,
}

impl<'a> Contexts<'a> {
    /// The contexts of a step at mean speed `mean_v` (m/s); observer mode takes the measured
    /// engine speed over the converter's.
    #[inline]
    pub fn new(
        v: &'a Vehicle,
        k: &'a DrivelineConstants,
        x: &Inputs,
        observer: bool,
        mean_v: f64,
        load: f64,
    ) -> Self {
        Contexts {
            v,
            k,
            mean_v,
            load,
            pedal_closed: x.pedal_pct.is_none_or(|p| p < 0.5),
            engine_speed_override_rad_s: if observer {
                x.engine_rpm.map(|r| r.max(0.0) * RAD_S_PER_RPM)
            } else {
                None
            },
        }
    }

    /// Lock-up in `gear` at transmission cold fraction `cold`.
    #[inline]
    pub fn locked(&self, gear: u8, cold: f64) -> bool {
        gear > 0 && locked_up(self.v, gear, self.mean_v, cold)
    }

    /// The context in `gear` at transmission cold fraction `cold`. Always inlined (the
    /// estimate's and the transmission lane's contexts, every step).
    #[inline(always)]
    pub fn at(&self, gear: u8, cold: f64) -> ChainContext {
        let wt = input_speed_rad_s(self.v, self.k, self.mean_v, gear, self.load);
        ChainContext {
            gear,
            locked: self.locked(gear, cold),
            turbine_speed_rad_s: wt,
            inv_turbine_speed: if wt > 0.0 { 1.0 / wt } else { 0.0 },
            pedal_closed: self.pedal_closed,
            engine_speed_override_rad_s: self.engine_speed_override_rad_s,
        }
    }
}
