//! Validation of a vehicle file's values against their physical ranges, apart from the
//! parameter types in [`super::params`] so that each stays readable: every check names the
//! dotted key and says what range it must lie in, so a typo or an impossible value never runs
//! silently.

use crate::model::params::{
    EngineKind, ParamError, TransmissionKind, Vehicle, MAX_DIESEL_PUMPING_BAR,
};

impl Vehicle {
    /// Checks every value against its physical range; the error names the key.
    pub fn validate(&self, origin: &str) -> Result<(), ParamError> {
        let err = |key: &str, value: f64, why: &str| ParamError::Range {
            path: origin.to_string(),
            key: key.to_string(),
            value: format!("{value}"),
            why: why.to_string(),
        };
        // No vehicle quantity here reaches 10⁹ in its unit; larger is a typo or garbage.
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v < 1e9 {
                Ok(())
            } else {
                Err(err(key, v, "must be a number above zero (and below 1e9)"))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && (0.0..1e9).contains(&v) {
                Ok(())
            } else {
                Err(err(
                    key,
                    v,
                    "must be a number, zero or above (and below 1e9)",
                ))
            }
        };
        let fraction = |key: &str, v: f64| {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(err(key, v, "must lie between 0 and 1"))
            }
        };
        let finite = |key: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(err(key, v, "must be a finite number"))
            }
        };
        let b = &self.body;
        for (key, v) in [
            ("body.drag_coefficient", b.drag_coefficient),
            ("body.frontal_area_m2", b.frontal_area_m2),
            ("body.rolling_resistance", b.rolling_resistance),
        ] {
            if v.is_nan() && b.coastdown.is_none() {
                return Err(err(
                    key,
                    v,
                    "is missing: give it, or give [body.coastdown] (A, B, C) instead",
                ));
            }
        }
        positive("body.mass_kg", b.mass_kg)?;
        positive("body.drag_coefficient", b.drag_coefficient)?;
        positive("body.frontal_area_m2", b.frontal_area_m2)?;
        non_negative("body.rolling_resistance", b.rolling_resistance)?;
        positive("body.wheel_radius_m", b.wheel_radius_m)?;
        non_negative("body.wheel_inertia_kg_m2", b.wheel_inertia_kg_m2)?;
        if let Some(c) = &b.coastdown {
            non_negative("body.coastdown.a_n", c.a_n)?;
            finite("body.coastdown.b_n_s_per_m", c.b_n_s_per_m)?;
            non_negative("body.coastdown.c_n_s2_per_m2", c.c_n_s2_per_m2)?;
            positive(
                "body.coastdown.reference_density_kg_m3",
                c.reference_density_kg_m3,
            )?;
        }
        let d = &self.driveline;
        positive("driveline.final_drive_ratio", d.final_drive_ratio)?;
        if d.gear_ratios.is_empty() || d.gear_ratios.len() > 12 {
            return Err(err(
                "driveline.gear_ratios",
                d.gear_ratios.len() as f64,
                "needs between 1 and 12 gears",
            ));
        }
        for (i, &r) in d.gear_ratios.iter().enumerate() {
            positive(&format!("driveline.gear_ratios[{i}]"), r)?;
            if i > 0 && r >= d.gear_ratios[i - 1] {
                return Err(err(
                    &format!("driveline.gear_ratios[{i}]"),
                    r,
                    "gear ratios must fall from first gear to top gear",
                ));
            }
        }
        if d.kind == TransmissionKind::Cvt && d.gear_ratios.len() != 2 {
            return Err(err(
                "driveline.gear_ratios",
                d.gear_ratios.len() as f64,
                "a CVT needs exactly two ratios: the launch ratio, then the overdrive ratio",
            ));
        }
        match (&self.torque_converter, d.kind.has_converter()) {
            (None, true) => {
                return Err(err(
                    "torque_converter",
                    f64::NAN,
                    "is missing: an automatic or a CVT needs a [torque_converter] section",
                ))
            }
            (Some(_), false) => {
                return Err(err(
                    "torque_converter",
                    f64::NAN,
                    "is given, but a manual or dual-clutch gearbox has no torque converter; \
                     remove the section or set driveline.kind",
                ))
            }
            _ => {}
        }
        if let Some(t) = &self.torque_converter {
            positive("torque_converter.k_factor", t.k_factor)?;
            if !(1.0..=4.0).contains(&t.stall_torque_ratio) {
                return Err(err(
                    "torque_converter.stall_torque_ratio",
                    t.stall_torque_ratio,
                    "must lie between 1 and 4",
                ));
            }
            if !(0.5..1.0).contains(&t.coupling_speed_ratio) {
                return Err(err(
                    "torque_converter.coupling_speed_ratio",
                    t.coupling_speed_ratio,
                    "must lie in [0.5, 1)",
                ));
            }
            if !(0.5..=1.0).contains(&t.overrun_speed_ratio) {
                return Err(err(
                    "torque_converter.overrun_speed_ratio",
                    t.overrun_speed_ratio,
                    "must lie in [0.5, 1]",
                ));
            }
            if t.lockup_min_gear == 0 || t.lockup_min_gear as usize > d.gear_ratios.len() {
                return Err(err(
                    "torque_converter.lockup_min_gear",
                    t.lockup_min_gear as f64,
                    "must name one of the gears",
                ));
            }
            non_negative("torque_converter.lockup_speed_kph", t.lockup_speed_kph)?;
        }
        let s = &self.shift;
        positive("shift.upshift_rpm_light", s.upshift_rpm_light)?;
        positive("shift.upshift_rpm_full", s.upshift_rpm_full)?;
        positive("shift.downshift_rpm_light", s.downshift_rpm_light)?;
        positive("shift.downshift_rpm_full", s.downshift_rpm_full)?;
        if s.downshift_rpm_light >= s.upshift_rpm_light
            || s.downshift_rpm_full >= s.upshift_rpm_full
        {
            return Err(err(
                "shift.downshift_rpm_light",
                s.downshift_rpm_light,
                "downshift speeds must lie below upshift speeds",
            ));
        }
        non_negative("shift.min_dwell_s", s.min_dwell_s)?;
        non_negative("shift.cold_delay", s.cold_delay)?;
        if let Some(tau) = s.hold_time_constant_s {
            if !(tau.is_finite() && tau > 0.0 && tau <= 3600.0) {
                return Err(err(
                    "shift.hold_time_constant_s",
                    tau,
                    "must be a time constant in (0, 3600] s",
                ));
            }
        }
        let g = &self.gearbox;
        for (k, v) in [
            ("gearbox.c0", g.c0),
            ("gearbox.per_rad_s", g.per_rad_s),
            ("gearbox.per_nm", g.per_nm),
            ("gearbox.per_gear", g.per_gear),
            ("gearbox.per_c", g.per_c),
        ] {
            finite(k, v)?;
        }
        fraction("gearbox.min", g.min)?;
        fraction("gearbox.max", g.max)?;
        if g.min <= 0.0 || g.min >= g.max {
            return Err(err(
                "gearbox.min",
                g.min,
                "must be above 0 and below gearbox.max",
            ));
        }
        let e = &self.engine;
        positive("engine.displacement_l", e.displacement_l)?;
        positive("engine.max_power_kw", e.max_power_kw)?;
        positive("engine.max_power_rpm", e.max_power_rpm)?;
        positive("engine.max_torque_nm", e.max_torque_nm)?;
        positive("engine.max_torque_rpm", e.max_torque_rpm)?;
        positive("engine.idle_rpm", e.idle_rpm)?;
        non_negative("engine.fast_idle_rpm", e.fast_idle_rpm)?;
        if e.redline_rpm <= e.idle_rpm + e.fast_idle_rpm {
            return Err(err(
                "engine.redline_rpm",
                e.redline_rpm,
                "must lie above idle_rpm + fast_idle_rpm",
            ));
        }
        fraction("engine.indicated_efficiency", e.indicated_efficiency)?;
        positive("engine.indicated_efficiency", e.indicated_efficiency)?;
        non_negative("engine.fmep_f0_bar", e.fmep_f0_bar)?;
        non_negative("engine.fmep_f1_bar", e.fmep_f1_bar)?;
        non_negative("engine.fmep_f2_bar", e.fmep_f2_bar)?;
        non_negative("engine.pumping_bar", e.pumping_bar)?;
        positive("engine.friction_scale", e.friction_scale)?;
        positive("engine.vogel_theta1_c", e.vogel_theta1_c)?;
        if !(e.vogel_theta2_c.is_finite() && e.vogel_theta2_c > 40.0) {
            return Err(err(
                "engine.vogel_theta2_c",
                e.vogel_theta2_c,
                "must be above 40 °C so the law stays finite down to -40 °C",
            ));
        }
        fraction("engine.viscosity_exponent", e.viscosity_exponent)?;
        finite("engine.hot_oil_c", e.hot_oil_c)?;
        finite("engine.hot_coolant_c", e.hot_coolant_c)?;
        non_negative("engine.fuel_cutoff_rpm", e.fuel_cutoff_rpm)?;
        finite("engine.catalyst_lightoff_c", e.catalyst_lightoff_c)?;
        fraction("engine.enrich_catalyst", e.enrich_catalyst)?;
        fraction("engine.enrich_cold", e.enrich_cold)?;
        if e.enrich_full_c >= e.enrich_end_c {
            return Err(err(
                "engine.enrich_full_c",
                e.enrich_full_c,
                "must lie below engine.enrich_end_c",
            ));
        }
        fraction("engine.full_load_enrichment", e.full_load_enrichment)?;
        fraction("engine.manifold_bar_per_imep", e.manifold_bar_per_imep)?;
        if e.kind == EngineKind::Compression && e.manifold_bar_per_imep > 0.0 {
            return Err(err(
                "engine.manifold_bar_per_imep",
                e.manifold_bar_per_imep,
                "must be 0 for a compression-ignition engine: it has no throttle",
            ));
        }
        if !(e.full_load_from.is_finite() && (0.3..=0.99).contains(&e.full_load_from)) {
            return Err(err(
                "engine.full_load_from",
                e.full_load_from,
                "must lie between 0.3 and 0.99 of full-load power",
            ));
        }
        if let Some(m) = &e.map {
            m.check()
                .map_err(|(key, value, why)| err(&key, value, &why))?;
        }
        non_negative("accessories.alternator_w", self.accessories.alternator_w)?;
        let th = &self.thermal;
        positive(
            "thermal.engine_capacitance_j_per_k",
            th.engine_capacitance_j_per_k,
        )?;
        fraction("thermal.waste_heat_to_coolant", th.waste_heat_to_coolant)?;
        non_negative(
            "thermal.engine_ua_ambient_w_per_k",
            th.engine_ua_ambient_w_per_k,
        )?;
        non_negative("thermal.radiator_ua_w_per_k", th.radiator_ua_w_per_k)?;
        non_negative("thermal.radiator_ua_per_mps", th.radiator_ua_per_mps)?;
        if th.thermostat_open_c >= th.thermostat_full_c {
            return Err(err(
                "thermal.thermostat_open_c",
                th.thermostat_open_c,
                "must lie below thermal.thermostat_full_c",
            ));
        }
        positive(
            "thermal.oil_capacitance_j_per_k",
            th.oil_capacitance_j_per_k,
        )?;
        fraction("thermal.friction_heat_to_oil", th.friction_heat_to_oil)?;
        non_negative("thermal.oil_ua_coolant_w_per_k", th.oil_ua_coolant_w_per_k)?;
        positive(
            "thermal.catalyst_capacitance_j_per_k",
            th.catalyst_capacitance_j_per_k,
        )?;
        fraction("thermal.catalyst_effectiveness", th.catalyst_effectiveness)?;
        non_negative(
            "thermal.catalyst_ua_ambient_w_per_k",
            th.catalyst_ua_ambient_w_per_k,
        )?;
        positive("thermal.air_fuel_ratio", th.air_fuel_ratio)?;
        positive("thermal.exhaust_cp_j_per_kg_k", th.exhaust_cp_j_per_kg_k)?;
        positive(
            "thermal.trans_capacitance_j_per_k",
            th.trans_capacitance_j_per_k,
        )?;
        non_negative(
            "thermal.trans_ua_coolant_w_per_k",
            th.trans_ua_coolant_w_per_k,
        )?;
        non_negative(
            "thermal.trans_ua_ambient_w_per_k",
            th.trans_ua_ambient_w_per_k,
        )?;
        non_negative("thermal.trans_ua_per_mps", th.trans_ua_per_mps)?;
        finite("thermal.trans_hot_c", th.trans_hot_c)?;
        finite("thermal.catalyst_hot_c", th.catalyst_hot_c)?;
        if th.trans_cold_c >= th.trans_hot_c {
            return Err(err(
                "thermal.trans_cold_c",
                th.trans_cold_c,
                "must lie below thermal.trans_hot_c",
            ));
        }
        positive("fuel.density_kg_per_l", self.fuel.density_kg_per_l)?;
        if !(0.4..=1.2).contains(&self.fuel.density_kg_per_l) {
            return Err(err(
                "fuel.density_kg_per_l",
                self.fuel.density_kg_per_l,
                "a liquid fuel lies between 0.4 and 1.2 kg/L",
            ));
        }
        non_negative("fuel.expansion_per_k", self.fuel.expansion_per_k)?;
        positive("fuel.lhv_j_per_kg", self.fuel.lhv_j_per_kg)?;
        self.effects
            .validate()
            .map_err(|(key, value, why)| err(&key, value, &why))?;
        self.clutch
            .validate()
            .and_then(|_| self.cvt.validate())
            .map_err(|(key, value, why)| err(&key, value, &why))?;
        if e.kind == EngineKind::Compression && e.pumping_bar > MAX_DIESEL_PUMPING_BAR {
            return Err(err(
                "engine.pumping_bar",
                e.pumping_bar,
                "is a throttled engine's: a compression-ignition engine has no throttle, and \
                 its pumping loss is small (0.05 bar is typical; at most 0.2)",
            ));
        }
        Ok(())
    }
}
