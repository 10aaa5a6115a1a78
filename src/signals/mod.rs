//! Which source column (or, with the CAN layer, which DBC signal) feeds which model input; units;
//! resampling to the 10 Hz grid; staleness.

pub(crate) mod channel;
pub(crate) mod column_map;
pub mod csv_input;
pub(crate) mod flow_meter;
pub(crate) mod long_format;
pub(crate) mod plain_rows;
pub(crate) mod plausible;
pub(crate) mod rows;
pub(crate) mod sample;
pub(crate) mod stuck;
pub mod trace;
pub(crate) mod units;

pub use channel::{default_stale_after_s, Channel, CHANNEL_COUNT};
pub use csv_input::{read_csv, ColumnMap};
pub use trace::{Tick, Trace};
