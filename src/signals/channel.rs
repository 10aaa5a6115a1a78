//! The model's input channels: canonical CSV names, units and how each is resampled.

/// One input of the estimator, named as in the canonical CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    Speed,
    EngineRpm,
    Pedal,
    Gear,
    EngineTorque,
    Coolant,
    Oil,
    TransOil,
    Catalyst,
    Ambient,
    Baro,
    Elevation,
    Grade,
    AcOn,
    FuelRate,
}

/// Number of channels, the length of per-channel arrays.
pub const CHANNEL_COUNT: usize = 15;

impl Channel {
    /// Every channel in the fixed order of per-channel arrays.
    pub const ALL: [Channel; CHANNEL_COUNT] = [
        Channel::Speed,
        Channel::EngineRpm,
        Channel::Pedal,
        Channel::Gear,
        Channel::EngineTorque,
        Channel::Coolant,
        Channel::Oil,
        Channel::TransOil,
        Channel::Catalyst,
        Channel::Ambient,
        Channel::Baro,
        Channel::Elevation,
        Channel::Grade,
        Channel::AcOn,
        Channel::FuelRate,
    ];

    /// Canonical CSV column name (fixed: other tools read it).
    pub fn column(self) -> &'static str {
        match self {
            Channel::Speed => "speed_kph",
            Channel::EngineRpm => "engine_rpm",
            Channel::Pedal => "pedal_pct",
            Channel::Gear => "gear",
            Channel::EngineTorque => "engine_torque_nm",
            Channel::Coolant => "coolant_c",
            Channel::Oil => "oil_c",
            Channel::TransOil => "trans_oil_c",
            Channel::Catalyst => "catalyst_c",
            Channel::Ambient => "ambient_c",
            Channel::Baro => "baro_kpa",
            Channel::Elevation => "elevation_m",
            Channel::Grade => "grade_pct",
            Channel::AcOn => "ac_on",
            Channel::FuelRate => "fuel_rate_gps",
        }
    }

    /// Short name used for signal-age columns (`age_<name>_s`).
    pub fn short(self) -> &'static str {
        match self {
            Channel::Speed => "speed",
            Channel::EngineRpm => "engine_rpm",
            Channel::Pedal => "pedal",
            Channel::Gear => "gear",
            Channel::EngineTorque => "engine_torque",
            Channel::Coolant => "coolant",
            Channel::Oil => "oil",
            Channel::TransOil => "trans_oil",
            Channel::Catalyst => "catalyst",
            Channel::Ambient => "ambient",
            Channel::Baro => "baro",
            Channel::Elevation => "elevation",
            Channel::Grade => "grade",
            Channel::AcOn => "ac_on",
            Channel::FuelRate => "fuel_rate",
        }
    }

    /// Index into per-channel arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The channel of a canonical column name.
    pub fn from_column(name: &str) -> Option<Channel> {
        Channel::ALL.iter().copied().find(|c| c.column() == name)
    }

    /// Discrete channels are held between samples; continuous ones are interpolated.
    pub fn is_discrete(self) -> bool {
        matches!(self, Channel::Gear | Channel::AcOn)
    }

    /// Physical range a sample must lie in (canonical units); outside it the sample is
    /// rejected as a sensor fault.
    pub fn valid_range(self) -> (f64, f64) {
        match self {
            Channel::Speed => (-1.0, 400.0),
            Channel::EngineRpm => (0.0, 12_000.0),
            Channel::Pedal => (-5.0, 105.0),
            Channel::Gear => (0.0, 12.0),
            Channel::EngineTorque => (-500.0, 2_000.0),
            Channel::Coolant | Channel::Oil | Channel::TransOil => (-50.0, 200.0),
            Channel::Catalyst => (-50.0, 1_200.0),
            Channel::Ambient => (-60.0, 70.0),
            Channel::Baro => (30.0, 120.0),
            Channel::Elevation => (-500.0, 9_000.0),
            Channel::Grade => (-40.0, 40.0),
            Channel::AcOn => (0.0, 1.0),
            Channel::FuelRate => (-5.0, 100.0),
        }
    }
}
