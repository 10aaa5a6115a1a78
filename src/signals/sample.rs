//! One decoded value of one input from one of its sources, the unit of exchange between the
//! CAN decoders and the stores (offline trace, daemon latest values, the stuck rule), in its
//! own file so that each of those imports it without importing the others.

use crate::signals::Channel;

/// Most sources one input may list (priorities are small numbers).
pub const MAX_SOURCES: usize = 8;

/// One value for one input, from one source: the unit of exchange between decoders and the
/// stores (offline trace, daemon latest values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The input.
    pub channel: Channel,
    /// Its source's priority (0 is the first listed).
    pub priority: u8,
    /// Time (s) on the caller's clock.
    pub t_s: f64,
    /// Value in canonical units.
    pub value: f64,
}
