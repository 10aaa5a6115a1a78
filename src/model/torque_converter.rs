//! Torque converter: speed-ratio model with a capacity factor, and the lock-up clutch. The
//! [`Converter`] is also the coupling of a gearbox without one (its launch clutch).
//!
//! Unlocked and driving, with speed ratio SR = ω_t/ω_p, the torque ratio falls linearly from
//! stall to the coupling point, TR = TR_s − (TR_s − 1)·SR/SR_c for SR < SR_c, else 1, and the
//! pump absorbs T_p = T_t/TR at a speed ω_p = max(ω_t/SR_c, K·√T_p, ω_idle), solved in closed
//! form. Efficiency TR·SR
//! stays below one, so the loss T_p·ω_p − T_t·ω_t is never negative. On overrun the wheels drive
//! the engine at ω_p = max(SR_o·ω_t, ω_idle); at standstill or creeping with the engine at idle
//! the pump absorbs the creep torque T_p = (ω_p/K)²·(1 − SR/SR_c), all of it lost as heat.

use crate::model::bounds::EngineLimits;
use crate::model::clutch::Clutch;
use crate::model::float::{at_least, at_most};
use crate::model::params::TorqueConverter;

pub use crate::model::coupling::ConverterOut;

/// The coupling between engine and gearbox, derived once from the vehicle so that the 100 ms
/// step does no division by a parameter: the converter's constants, or, for a gearbox without
/// one (manual, dual-clutch), the launch clutch that [`Converter::run`] hands over to; and the
/// engine's hard limits that the chain holds every step to (see [`crate::model::bounds`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Converter {
    /// The launch clutch of a manual or dual-clutch gearbox, which replaces the converter.
    clutch: Option<Clutch>,
    /// The engine's redline and full-load curve (absent for a bare converter made by
    /// [`Converter::new`]).
    limits: Option<EngineLimits>,
    /// TR_s (-).
    a: f64,
    /// (TR_s − 1)/SR_c (-).
    b: f64,
    /// 1/(2·TR_s).
    inv_2a: f64,
    /// 1/K².
    inv_k2: f64,
    /// 4·TR_s·K², the constant of the capacity quadratic's discriminant.
    four_a_k2: f64,
    /// SR_c and 1/SR_c.
    coupling: f64,
    inv_coupling: f64,
    /// SR_o.
    overrun: f64,
}

impl TorqueConverter {
    /// A tight converter (K = 12, no torque multiplication) that the vehicle defaults use as a
    /// starting point. It no longer stands in for the launch clutch of a manual or dual-clutch
    /// gearbox, which has its own model ([`crate::model::clutch`]). Estimate.
    pub fn launch_clutch() -> TorqueConverter {
        TorqueConverter {
            k_factor: 12.0,
            stall_torque_ratio: 1.0,
            coupling_speed_ratio: 0.9,
            overrun_speed_ratio: 0.97,
            lockup_min_gear: 1,
            lockup_speed_kph: 0.0,
        }
    }
}

impl Converter {
    /// The coupling of `vehicle`: its converter, or its launch clutch when it has none; with the
    /// engine's limits.
    pub fn of(vehicle: &crate::model::params::Vehicle) -> Self {
        let mut c = match &vehicle.torque_converter {
            Some(tc) => Converter::new(tc),
            None => {
                // The converter's constants are unused behind a clutch; any valid ones do.
                let mut c = Converter::new(&TorqueConverter::launch_clutch());
                let manual =
                    vehicle.driveline.kind == crate::model::params::TransmissionKind::Manual;
                c.clutch = Some(Clutch::new(&vehicle.clutch, &vehicle.engine).with_pedal(manual));
                c
            }
        };
        c.limits = Some(EngineLimits::new(&vehicle.engine));
        c
    }

    /// The engine's limits, where this coupling was made for a vehicle.
    #[inline(always)]
    pub fn limits(&self) -> Option<&EngineLimits> {
        self.limits.as_ref()
    }

    /// Constants of a converter.
    pub fn new(tc: &TorqueConverter) -> Self {
        let a = tc.stall_torque_ratio;
        Converter {
            clutch: None,
            limits: None,
            a,
            b: (a - 1.0) / tc.coupling_speed_ratio,
            inv_2a: 0.5 / a,
            inv_k2: 1.0 / (tc.k_factor * tc.k_factor),
            four_a_k2: 4.0 * a * (tc.k_factor * tc.k_factor),
            coupling: tc.coupling_speed_ratio,
            inv_coupling: 1.0 / tc.coupling_speed_ratio,
            overrun: tc.overrun_speed_ratio,
        }
    }

    /// TR(SR) = TR_s − (TR_s − 1)·SR/SR_c below the coupling point, else 1.
    fn torque_ratio(&self, sr: f64) -> f64 {
        if sr < self.coupling {
            self.a - self.b * sr
        } else {
            1.0
        }
    }

    /// Pump torque T_p = T_t/TR(ω_t/ω_p) (N·m) for turbine torque T_t at speeds ω_t, ω_p
    /// (rad/s), given which bound set ω_p, so that the common cases need no division:
    /// - capacity bound, ω_p = ω_cap: ω_p² = K²·T_t/TR by construction, so T_p = ω_p²/K²;
    /// - coupling bound, ω_p = ω_t/SR_c: SR = SR_c, TR = 1, so T_p = T_t;
    /// - idle bound: TR = TR_s − (TR_s − 1)·SR/SR_c with SR = ω_t/ω_p as written.
    #[inline]
    fn pump_torque_nm(&self, tt: f64, wt: f64, wp: f64, w_capacity: f64, w_coupling: f64) -> f64 {
        if wp == w_capacity {
            wp * wp * self.inv_k2
        } else if wp == w_coupling {
            tt
        } else {
            tt / self.torque_ratio(wt / wp)
        }
    }

    /// The converter on one step, from the turbine speed ω_t (rad/s), its inverse (1/ω_t, zero
    /// at standstill) and the turbine power P_t (W). Always inlined: each chain of the step
    /// runs it (up to four a step), and a call passed its result through memory.
    #[inline(always)]
    pub fn run(
        &self,
        turbine_speed_rad_s: f64,
        inv_turbine_speed: f64,
        turbine_power_w: f64,
        locked: bool,
        idle_rad_s: f64,
    ) -> ConverterOut {
        if let Some(c) = &self.clutch {
            return c.run(
                turbine_speed_rad_s,
                inv_turbine_speed,
                turbine_power_w,
                locked,
                idle_rad_s,
            );
        }
        let wt = at_least(turbine_speed_rad_s, 0.0);
        if locked && wt >= idle_rad_s {
            return ConverterOut {
                pump_speed_rad_s: wt,
                pump_power_w: turbine_power_w,
                loss_w: 0.0,
                brake_w: 0.0,
            };
        }
        if turbine_power_w > 0.0 && wt > 0.0 {
            let tt = turbine_power_w * inv_turbine_speed;
            // Below the coupling point TR = a − b·SR with SR = ω_t/ω_p, and the pump runs at
            // its capacity, ω_p² = K²·T_t/TR. Together: a·ω_p² − b·ω_t·ω_p − K²·T_t = 0, solved
            // in closed form (no iteration in the 100 ms step).
            let bw = self.b * wt;
            let w_capacity = (bw + (bw * bw + self.four_a_k2 * tt).sqrt()) * self.inv_2a;
            let w_coupling = wt * self.inv_coupling;
            let wp = at_least(at_least(w_capacity, w_coupling), idle_rad_s);
            let tp = self.pump_torque_nm(tt, wt, wp, w_capacity, w_coupling);
            let pump = tp * wp;
            return ConverterOut {
                pump_speed_rad_s: wp,
                pump_power_w: pump,
                loss_w: at_least(pump - turbine_power_w, 0.0),
                brake_w: 0.0,
            };
        }
        // Overrun, creep or standstill.
        let wp = at_least(self.overrun * wt, idle_rad_s);
        if wp < wt && wt > 0.0 {
            // The wheels drive the engine through the fluid: T_p = T_t, loss T_t·(ω_p − ω_t) ≥ 0.
            let pump = turbine_power_w * inv_turbine_speed * wp;
            return ConverterOut {
                pump_speed_rad_s: wp,
                pump_power_w: pump,
                loss_w: pump - turbine_power_w,
                brake_w: 0.0,
            };
        }
        let sr = at_most(wt / wp, 1.0);
        let creep_nm = wp * wp * self.inv_k2 * at_least(1.0 - sr * self.inv_coupling, 0.0);
        let creep_w = creep_nm * wp;
        ConverterOut {
            pump_speed_rad_s: wp,
            pump_power_w: creep_w + at_least(turbine_power_w, 0.0),
            loss_w: creep_w,
            brake_w: -at_most(turbine_power_w, 0.0),
        }
    }
}

/// Converter on one step, from the turbine speed ω_t (rad/s) and turbine power P_t (W): the
/// constants made and applied at once, as the tests want them (the step keeps its constants).
#[cfg(test)]
pub fn converter(
    tc: &TorqueConverter,
    turbine_speed_rad_s: f64,
    turbine_power_w: f64,
    locked: bool,
    idle_rad_s: f64,
) -> ConverterOut {
    let inv = if turbine_speed_rad_s > 0.0 {
        1.0 / turbine_speed_rad_s
    } else {
        0.0
    };
    Converter::new(tc).run(
        turbine_speed_rad_s,
        inv,
        turbine_power_w,
        locked,
        idle_rad_s,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tc() -> TorqueConverter {
        TorqueConverter {
            k_factor: 22.0,
            stall_torque_ratio: 2.0,
            coupling_speed_ratio: 0.9,
            overrun_speed_ratio: 0.97,
            lockup_min_gear: 3,
            lockup_speed_kph: 40.0,
        }
    }

    #[test]
    fn energy_never_created() {
        for &wt in &[0.0, 5.0, 50.0, 150.0, 400.0] {
            for &p in &[-30_000.0, -1000.0, 0.0, 500.0, 5_000.0, 60_000.0] {
                for locked in [false, true] {
                    let o = converter(&tc(), wt, p, locked, 73.0);
                    assert!(o.loss_w >= -1e-9, "wt {wt} p {p}: {o:?}");
                    let balance = o.pump_power_w - (p + o.loss_w + o.brake_w);
                    assert!(balance.abs() < 1e-6, "wt {wt} p {p}: {o:?}");
                    assert!(o.pump_speed_rad_s >= 73.0 - 1e-9 || locked);
                }
            }
        }
    }

    #[test]
    fn capacity_point_is_consistent() {
        // Where the capacity binds, ω_p = K·√(T_t/TR(ω_t/ω_p)) holds exactly.
        let c = tc();
        let o = converter(&c, 40.0, 20_000.0, false, 73.0);
        let tt = 20_000.0 / 40.0;
        let tr = Converter::new(&c).torque_ratio(40.0 / o.pump_speed_rad_s);
        assert!(
            (o.pump_speed_rad_s - c.k_factor * (tt / tr).sqrt()).abs() < 1e-9,
            "{o:?}"
        );
    }

    #[test]
    fn slip_grows_with_torque() {
        let light = converter(&tc(), 150.0, 3_000.0, false, 73.0);
        let heavy = converter(&tc(), 150.0, 40_000.0, false, 73.0);
        assert!(heavy.pump_speed_rad_s > light.pump_speed_rad_s);
        assert!(heavy.loss_w / 40_000.0 > light.loss_w / 3_000.0 * 0.99);
    }
}
