//! The other direction: physical values to frame bytes, for writing simulated candump logs and
//! for transmitting fueltwin's own output per `dbc/fueltwin.dbc`.
//!
//! Values are given per signal index (`None`: leave the bits at zero). Each value becomes
//! `round_half_even((physical - offset) / factor)`, clamped to what the bits can hold; the
//! result says how many were clamped. A multiplexed signal may only be given when its switch
//! is given a value that selects it.

use thiserror::Error;

use super::dbc::MessageDef;
use super::frame::{CanFrame, FrameError};

/// Why a message could not be encoded; names the message and signal.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// The value slice does not have one entry per signal.
    #[error("message {message}: {got} values given for {expected} signals")]
    ValueCount {
        /// Message name.
        message: String,
        /// Values given.
        got: usize,
        /// Signals in the message.
        expected: usize,
    },
    /// The payload buffer is smaller than the message.
    #[error("message {message}: payload buffer of {got} bytes, the message needs {need}")]
    BufferTooShort {
        /// Message name.
        message: String,
        /// Buffer length.
        got: usize,
        /// DBC length.
        need: usize,
    },
    /// NaN or infinite value.
    #[error("message {message}, signal {signal}: value is not a finite number")]
    NotFinite {
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
    },
    /// A multiplexed signal given without its switch selecting it.
    #[error("message {message}, signal {signal}: its multiplexor {switch} is not set to a value that selects it")]
    NotSelected {
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
        /// Multiplexor name.
        switch: String,
    },
    /// No signal of that name in the message.
    #[error("message {message}: no signal named {signal}")]
    UnknownSignal {
        /// Message name.
        message: String,
        /// The name asked for.
        signal: String,
    },
}

/// What [`MessageDef::encode`] produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Encoded {
    /// Payload length written (the DBC length).
    pub len: usize,
    /// Signals whose value was outside the raw range and was clamped.
    pub clamped: usize,
}

impl MessageDef {
    /// Encodes physical values (one `Option` per signal, by index) into `data[..size_bytes]`,
    /// which is zeroed first. Allocates nothing.
    pub fn encode(&self, values: &[Option<f64>], data: &mut [u8]) -> Result<Encoded, EncodeError> {
        if values.len() != self.signals.len() {
            return Err(EncodeError::ValueCount {
                message: self.name.clone(),
                got: values.len(),
                expected: self.signals.len(),
            });
        }
        let Some(payload) = data.get_mut(..self.size_bytes) else {
            return Err(EncodeError::BufferTooShort {
                message: self.name.clone(),
                got: data.len(),
                need: self.size_bytes,
            });
        };
        payload.fill(0);
        let mut clamped = 0usize;
        for (i, (signal, value)) in self.signals.iter().zip(values).enumerate() {
            let Some(value) = *value else { continue };
            if let Some(blocker) = self.unselected_switch(i, values) {
                return Err(EncodeError::NotSelected {
                    message: self.name.clone(),
                    signal: signal.name.clone(),
                    switch: self.signals[blocker].name.clone(),
                });
            }
            let Some((bits, was_clamped)) = signal.bits_from_physical(value) else {
                return Err(EncodeError::NotFinite {
                    message: self.name.clone(),
                    signal: signal.name.clone(),
                });
            };
            clamped += usize::from(was_clamped);
            // Signals past the DBC length cannot be written; the DBC check at load time allows
            // them (cantools would refuse the file), so skip rather than fail.
            signal.insert_bits(payload, bits);
        }
        Ok(Encoded {
            len: self.size_bytes,
            clamped,
        })
    }

    /// The switch (walking up nested multiplexors) that does not select signal `i` given
    /// `values`, or `None` when `i` is selected.
    fn unselected_switch(&self, i: usize, values: &[Option<f64>]) -> Option<usize> {
        let mut current = i;
        // Depth is bounded by the number of multiplexors (the load check rules out cycles).
        for _ in 0..=self.signals.len() {
            let cond = self.signals[current].multiplexed_by.as_ref()?;
            let switch = &self.signals[cond.switch];
            let selected = values[cond.switch]
                .and_then(|v| switch.bits_from_physical(v))
                .is_some_and(|(bits, _)| cond.selects(bits));
            if !selected {
                return Some(cond.switch);
            }
            current = cond.switch;
        }
        None
    }

    /// Encodes values given by signal name (allocates; for tools and tests, not per frame).
    pub fn encode_named(
        &self,
        values: &[(&str, f64)],
        data: &mut [u8],
    ) -> Result<Encoded, EncodeError> {
        let mut by_index = vec![None; self.signals.len()];
        for &(name, v) in values {
            let i = self
                .signal_index(name)
                .ok_or_else(|| EncodeError::UnknownSignal {
                    message: self.name.clone(),
                    signal: name.to_owned(),
                })?;
            by_index[i] = Some(v);
        }
        self.encode(&by_index, data)
    }

    /// A frame for this message carrying `payload`: CAN FD (no flags) when the DBC length is
    /// above 8 bytes, classic otherwise.
    pub fn to_frame(&self, payload: &[u8]) -> Result<CanFrame, FrameError> {
        if self.is_fd() {
            CanFrame::new_fd(self.id, self.extended, payload, 0)
        } else {
            CanFrame::new_classic(self.id, self.extended, payload)
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::can::dbc::Dbc;

    const DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: A

BO_ 2147483905 Out: 8 A
 SG_ Page M : 0|2@1+ (1,0) [0|3] "" A
 SG_ RateA m0 : 8|16@1+ (0.001,0) [0|65.535] "g/s" A
 SG_ RateB m1 : 8|16@1- (0.001,0) [-32.768|32.767] "g/s" A
 SG_ Temp : 39|12@0- (0.1,0) [-204.8|204.7] "degC" A
 SG_ Count : 56|8@1+ (1,0) [0|255] "" A
"#;

    #[test]
    fn encodes_and_decodes_back() {
        let d = Dbc::from_text(DBC, "t.dbc").unwrap();
        let m = d.message(0x101, true).unwrap();
        let mut data = [0xFFu8; 8];
        let r = m
            .encode_named(
                &[
                    ("Page", 1.0),
                    ("RateB", -1.2345),
                    ("Temp", -40.05),
                    ("Count", 300.0),
                ],
                &mut data,
            )
            .unwrap();
        assert_eq!(r.len, 8);
        assert_eq!(r.clamped, 1);
        let mut got = std::collections::HashMap::new();
        m.decode(&data, |_, s, v| {
            got.insert(s.name.clone(), v.physical);
        });
        assert_eq!(got.len(), 4);
        assert_eq!(got["Page"], 1.0);
        assert!((got["Temp"] - -40.0).abs() < 1e-9); // -400.49999999999994 -> -400
        assert_eq!(got["Count"], 255.0);
        assert!((got["RateB"] - -1.234).abs() < 1e-9); // -1234.5 rounds half to even: -1234
        let f = m.to_frame(&data).unwrap();
        assert!(f.is_extended() && !f.is_fd());
        assert_eq!(f.id(), 0x101);
    }

    #[test]
    fn multiplexed_signals_need_their_switch() {
        let d = Dbc::from_text(DBC, "t.dbc").unwrap();
        let m = d.message(0x101, true).unwrap();
        let mut data = [0u8; 8];
        let e = m.encode_named(&[("RateA", 1.0)], &mut data).unwrap_err();
        assert!(e.to_string().contains("multiplexor Page"), "{e}");
        let e = m
            .encode_named(&[("Page", 1.0), ("RateA", 1.0)], &mut data)
            .unwrap_err();
        assert!(matches!(e, super::EncodeError::NotSelected { .. }));
        assert!(m
            .encode_named(&[("Page", 0.0), ("RateA", 1.0)], &mut data)
            .is_ok());
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let d = Dbc::from_text(DBC, "t.dbc").unwrap();
        let m = d.message(0x101, true).unwrap();
        let mut short = [0u8; 4];
        assert!(m.encode(&[None; 5], &mut short).is_err());
        let mut data = [0u8; 8];
        assert!(m.encode(&[None; 4], &mut data).is_err());
        assert!(m.encode_named(&[("Nope", 1.0)], &mut data).is_err());
        assert!(m.encode_named(&[("Temp", f64::NAN)], &mut data).is_err());
    }
}
