//! One DBC signal: where its bits sit in the payload, how raw bits become a physical value and
//! back, and its value table.
//!
//! Bit numbering follows the DBC convention. For Intel (little-endian) signals the start bit is
//! the least significant bit, counted `byte * 8 + bit` with bit 0 the LSB of a byte. For
//! Motorola (big-endian) signals the start bit is the *most* significant bit in the same
//! "sawtooth" numbering, and the signal runs towards higher bytes: a 16-bit Motorola signal
//! with start bit 7 is bytes 0 (high) and 1 (low). The layout is worked out once when the DBC
//! is loaded, so decoding is a few shifts and masks over at most 9 bytes.

/// How the bytes of a signal are ordered in the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ByteOrder {
    /// Intel, little endian (`@1` in a DBC).
    LittleEndian,
    /// Motorola, big endian (`@0` in a DBC).
    BigEndian,
}

/// What the raw bits of a signal hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ValueType {
    /// Unsigned integer (`+`).
    Unsigned,
    /// Two's complement integer (`-`).
    Signed,
    /// IEEE 754 single precision (`SIG_VALTYPE_ ... : 1`), 32 bits.
    Float32,
    /// IEEE 754 double precision (`SIG_VALTYPE_ ... : 2`), 64 bits.
    Float64,
}

/// A signal's raw value as read from the frame, before scaling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RawValue {
    /// From an unsigned signal.
    Unsigned(u64),
    /// From a signed signal, sign-extended.
    Signed(i64),
    /// From a float signal.
    Float(f64),
}

impl RawValue {
    /// The raw value as a float (for scaling).
    #[inline]
    pub fn as_f64(self) -> f64 {
        match self {
            RawValue::Unsigned(v) => v as f64,
            RawValue::Signed(v) => v as f64,
            RawValue::Float(v) => v,
        }
    }

    /// The raw value as an integer, truncated for floats (as cantools looks up choices).
    #[inline]
    pub fn as_i128(self) -> i128 {
        match self {
            RawValue::Unsigned(v) => i128::from(v),
            RawValue::Signed(v) => i128::from(v),
            RawValue::Float(v) => v as i128,
        }
    }
}

/// One decoded signal: raw and physical (`raw * factor + offset`) value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalValue {
    /// Raw value from the frame.
    pub raw: RawValue,
    /// Physical value in the signal's unit.
    pub physical: f64,
}

/// When a multiplexed signal is present: its multiplexor switch holds one of `ranges`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MuxCondition {
    /// Index (in the message's signal list) of the multiplexor switch signal.
    pub switch: usize,
    /// Inclusive ranges of switch raw values for which this signal is present.
    pub ranges: Vec<(u64, u64)>,
    /// Slot of the switch among the message's multiplexors (decoder bookkeeping).
    pub(crate) slot: u8,
}

impl MuxCondition {
    /// True when the switch value selects this signal.
    #[inline]
    pub fn selects(&self, switch_raw: u64) -> bool {
        self.ranges
            .iter()
            .any(|&(lo, hi)| lo <= switch_raw && switch_raw <= hi)
    }
}

/// Where a signal's bits are: precomputed from start bit, length and byte order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BitLayout {
    first_byte: u8,
    n_bytes: u8,
    /// Bits to the right of the signal's LSB in the byte window.
    shift: u8,
    len: u8,
    big_endian: bool,
}

impl BitLayout {
    /// Works out the byte window of a signal; fails if it does not fit in 64 bytes.
    pub(crate) fn new(start_bit: u64, len: u64, order: ByteOrder) -> Result<Self, String> {
        if len == 0 || len > 64 {
            return Err(format!("length {len} bits (must be 1..=64)"));
        }
        if start_bit >= 512 {
            return Err(format!("start bit {start_bit} is beyond 64 bytes"));
        }
        let (first, last, shift) = match order {
            ByteOrder::LittleEndian => {
                let last_bit = start_bit + len - 1;
                (start_bit / 8, last_bit / 8, start_bit % 8)
            }
            ByteOrder::BigEndian => {
                let msb = network_bit(start_bit);
                let lsb = msb + len - 1;
                (msb / 8, lsb / 8, 7 - lsb % 8)
            }
        };
        if last >= 64 {
            return Err(format!(
                "start bit {start_bit} with {len} bits runs past byte 63"
            ));
        }
        Ok(Self {
            first_byte: first as u8,
            n_bytes: (last - first + 1) as u8,
            shift: shift as u8,
            len: len as u8,
            big_endian: order == ByteOrder::BigEndian,
        })
    }

    /// Bytes of payload needed for this signal to be complete.
    #[inline]
    pub(crate) fn end_byte(&self) -> usize {
        usize::from(self.first_byte) + usize::from(self.n_bytes)
    }

    #[inline]
    fn mask(&self) -> u64 {
        if self.len >= 64 {
            u64::MAX
        } else {
            (1u64 << self.len) - 1
        }
    }

    /// The raw bits (right-aligned), or `None` if the payload is too short.
    ///
    /// A window of at most 8 bytes in a payload of at least 8 comes out of one word load: the
    /// eight bytes from `first_byte` (or the payload's last eight, where fewer follow it),
    /// shifted so the window's bytes are its low ones in the byte order's significance. The
    /// same bits as [`BitLayout::extract_bytewise`] (tested on every layout), in a few
    /// instructions instead of a loop over the window's bytes in 128 bits.
    #[inline]
    pub(crate) fn extract(&self, data: &[u8]) -> Option<u64> {
        let (first, n) = (usize::from(self.first_byte), usize::from(self.n_bytes));
        if n <= 8 && data.len() >= 8 {
            if first + n > data.len() {
                return None;
            }
            // The word's first byte: the window lies in data[base..base + 8].
            let base = first.min(data.len() - 8);
            let w = crate::numeric::bytes::word_at(data, base)?;
            let off = 8 * (first - base) as u32;
            let acc = if self.big_endian {
                // data[first] most significant: the window's n bytes as a big-endian number.
                (w.swap_bytes() << off) >> (64 - 8 * n as u32)
            } else {
                let low = w >> off;
                if n == 8 {
                    low
                } else {
                    low & ((1u64 << (8 * n)) - 1)
                }
            };
            return Some((acc >> self.shift) & self.mask());
        }
        self.extract_bytewise(data)
    }

    /// [`BitLayout::extract`] byte by byte in 128 bits: windows of up to 9 bytes (a 64-bit
    /// signal off a byte boundary), short payloads, CAN FD.
    #[inline]
    pub(crate) fn extract_bytewise(&self, data: &[u8]) -> Option<u64> {
        let window = data.get(usize::from(self.first_byte)..self.end_byte())?;
        let mut acc: u128 = 0;
        if self.big_endian {
            for &b in window {
                acc = (acc << 8) | u128::from(b);
            }
        } else {
            for &b in window.iter().rev() {
                acc = (acc << 8) | u128::from(b);
            }
        }
        Some(((acc >> self.shift) as u64) & self.mask())
    }

    /// Writes the low `len` bits of `raw` into the payload, leaving other bits alone. Returns
    /// false (and writes nothing) if the payload is too short.
    pub(crate) fn insert(&self, data: &mut [u8], raw: u64) -> bool {
        let Some(window) = data.get_mut(usize::from(self.first_byte)..self.end_byte()) else {
            return false;
        };
        let mask = u128::from(self.mask()) << self.shift;
        let value = u128::from(raw & self.mask()) << self.shift;
        let n = window.len();
        for (k, byte) in window.iter_mut().enumerate() {
            let pos = if self.big_endian { n - 1 - k } else { k };
            let m = ((mask >> (8 * pos)) & 0xFF) as u8;
            let v = ((value >> (8 * pos)) & 0xFF) as u8;
            *byte = (*byte & !m) | (v & m);
        }
        true
    }
}

/// The Motorola start bit in network order (bit 0 = MSB of byte 0), as cantools sorts by.
#[inline]
pub(crate) fn network_bit(sawtooth: u64) -> u64 {
    8 * (sawtooth / 8) + (7 - sawtooth % 8)
}

/// A signal of a DBC message, with its layout precomputed.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalDef {
    /// Signal name as in the DBC.
    pub name: String,
    /// Start bit as written in the DBC (LSB for Intel, MSB for Motorola; sawtooth numbering).
    pub start_bit: u16,
    /// Length in bits (1..=64).
    pub length_bits: u8,
    /// Intel or Motorola.
    pub byte_order: ByteOrder,
    /// Unsigned, signed or float.
    pub value_type: ValueType,
    /// Physical = raw * factor + offset.
    pub factor: f64,
    /// Physical = raw * factor + offset.
    pub offset: f64,
    /// Physical minimum from the DBC (0 and 0 in both means "not given").
    pub min: f64,
    /// Physical maximum from the DBC.
    pub max: f64,
    /// Unit text (may be empty).
    pub unit: String,
    /// True if this signal selects which multiplexed signals are present.
    pub is_multiplexor: bool,
    /// For a multiplexed signal: which switch and which values select it.
    pub multiplexed_by: Option<MuxCondition>,
    /// Value table (`VAL_`): raw value and name, sorted by raw value.
    pub choices: Vec<(i64, String)>,
    pub(crate) layout: BitLayout,
    /// Slot among the message's multiplexors if this is one.
    pub(crate) mux_slot: Option<u8>,
    /// Integer factor and offset when both are whole numbers on an integer signal: the
    /// physical value is then an exact integer (cantools prints it without a decimal point).
    pub(crate) int_scaling: Option<(i128, i128)>,
}

impl SignalDef {
    /// Builds a signal and its layout; `Err` says what is wrong with it.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        name: String,
        start_bit: u64,
        length_bits: u64,
        byte_order: ByteOrder,
        value_type: ValueType,
        factor: f64,
        offset: f64,
        min: f64,
        max: f64,
        unit: String,
    ) -> Result<Self, String> {
        let layout = BitLayout::new(start_bit, length_bits, byte_order)?;
        match value_type {
            ValueType::Float32 if length_bits != 32 => {
                return Err(format!("float signal of {length_bits} bits (must be 32)"))
            }
            ValueType::Float64 if length_bits != 64 => {
                return Err(format!("double signal of {length_bits} bits (must be 64)"))
            }
            _ => {}
        }
        if !factor.is_finite() || !offset.is_finite() || factor == 0.0 {
            return Err(format!("factor {factor} / offset {offset} unusable"));
        }
        let integer = matches!(value_type, ValueType::Unsigned | ValueType::Signed);
        let whole = |x: f64| x.fract() == 0.0 && x.abs() < 1e30;
        let int_scaling =
            (integer && whole(factor) && whole(offset)).then_some((factor as i128, offset as i128));
        Ok(Self {
            name,
            start_bit: start_bit as u16,
            length_bits: length_bits as u8,
            byte_order,
            value_type,
            factor,
            offset,
            min,
            max,
            unit,
            is_multiplexor: false,
            multiplexed_by: None,
            choices: Vec::new(),
            layout,
            mux_slot: None,
            int_scaling,
        })
    }

    /// Payload bytes this signal needs to be decoded.
    #[inline]
    pub fn end_byte(&self) -> usize {
        self.layout.end_byte()
    }

    /// The position cantools sorts signals by: the start bit for Intel, the MSB in network
    /// order for Motorola.
    pub fn sort_bit(&self) -> u64 {
        match self.byte_order {
            ByteOrder::LittleEndian => u64::from(self.start_bit),
            ByteOrder::BigEndian => network_bit(u64::from(self.start_bit)),
        }
    }

    /// Extracts the raw bits from a payload (right-aligned, not sign-extended).
    #[inline]
    pub fn extract_bits(&self, data: &[u8]) -> Option<u64> {
        self.layout.extract(data)
    }

    /// Interprets raw bits by the value type.
    #[inline]
    pub fn raw_from_bits(&self, bits: u64) -> RawValue {
        match self.value_type {
            ValueType::Unsigned => RawValue::Unsigned(bits),
            ValueType::Signed => {
                let unused = 64 - u32::from(self.length_bits);
                RawValue::Signed(((bits << unused) as i64) >> unused)
            }
            ValueType::Float32 => RawValue::Float(f64::from(f32::from_bits(bits as u32))),
            ValueType::Float64 => RawValue::Float(f64::from_bits(bits)),
        }
    }

    /// Scales a raw value to the physical value, computing as cantools does (exact integer
    /// arithmetic for whole factor and offset, otherwise `raw * factor + offset` in doubles).
    #[inline]
    pub fn physical(&self, raw: RawValue) -> f64 {
        if self.factor == 1.0 && self.offset == 0.0 {
            return raw.as_f64();
        }
        // The exact integer in 64 bits where the raw value, the factor, the offset and each
        // step fit (every signal of the shipped DBCs): the same integer as in 128 bits, and an
        // integer's conversion to f64 rounds its value to nearest whatever its type, so the
        // same double, without the 128-bit multiply and the library call that converts it.
        if let Some(x) = self.exact_integer_i64(raw) {
            return x as f64;
        }
        if let Some(exact) = self.exact_integer(raw) {
            return exact as f64;
        }
        raw.as_f64() * self.factor + self.offset
    }

    /// The physical value as an exact integer when cantools would compute one (integer signal,
    /// whole factor and offset); `None` otherwise or on overflow.
    #[inline]
    pub fn exact_integer(&self, raw: RawValue) -> Option<i128> {
        let (f, o) = self.int_scaling?;
        let r = match raw {
            RawValue::Unsigned(v) => i128::from(v),
            RawValue::Signed(v) => i128::from(v),
            RawValue::Float(_) => return None,
        };
        r.checked_mul(f)?.checked_add(o)
    }

    /// [`SignalDef::exact_integer`] where every number and step fits in `i64`; `None` both
    /// where there is no exact integer and where 64 bits do not hold it (then the 128-bit
    /// form decides).
    #[inline]
    fn exact_integer_i64(&self, raw: RawValue) -> Option<i64> {
        let (f, o) = self.int_scaling?;
        let (f, o) = (i64::try_from(f).ok()?, i64::try_from(o).ok()?);
        let r = match raw {
            RawValue::Unsigned(v) => i64::try_from(v).ok()?,
            RawValue::Signed(v) => v,
            RawValue::Float(_) => return None,
        };
        r.checked_mul(f)?.checked_add(o)
    }

    /// Decodes this signal from a payload, if the payload holds all its bits.
    #[inline]
    pub fn decode(&self, data: &[u8]) -> Option<SignalValue> {
        let raw = self.raw_from_bits(self.extract_bits(data)?);
        Some(SignalValue {
            raw,
            physical: self.physical(raw),
        })
    }

    /// The value-table name for a raw value, if any.
    pub fn choice(&self, raw: RawValue) -> Option<&str> {
        if self.choices.is_empty() {
            return None;
        }
        let key = raw.as_i128();
        let key = i64::try_from(key).ok()?;
        self.choices
            .binary_search_by_key(&key, |(v, _)| *v)
            .ok()
            .map(|i| self.choices[i].1.as_str())
    }

    /// The raw value for a value-table name, if any.
    pub fn choice_value(&self, name: &str) -> Option<i64> {
        self.choices
            .iter()
            .find(|(_, n)| n == name)
            .map(|(v, _)| *v)
    }

    /// Smallest and largest raw integer the bits can hold.
    pub fn raw_range(&self) -> (i128, i128) {
        let n = u32::from(self.length_bits);
        match self.value_type {
            ValueType::Signed => (-(1i128 << (n - 1)), (1i128 << (n - 1)) - 1),
            _ => (0, (1i128 << n) - 1),
        }
    }

    /// Converts a physical value to the raw bits to put in the frame: `(physical - offset) /
    /// factor` rounded half to even (as Python's `round`), clamped to the raw range. Returns
    /// the bits and whether clamping happened; `None` for a non-finite value.
    pub fn bits_from_physical(&self, physical: f64) -> Option<(u64, bool)> {
        if !physical.is_finite() {
            return None;
        }
        let scaled = (physical - self.offset) / self.factor;
        match self.value_type {
            ValueType::Float32 => Some((u64::from((scaled as f32).to_bits()), false)),
            ValueType::Float64 => Some((scaled.to_bits(), false)),
            ValueType::Unsigned | ValueType::Signed => {
                let rounded = match self.int_scaling {
                    // Exact integer path, as cantools' LinearIntegerConversion.
                    Some((f, o)) if (physical - o as f64) % f as f64 == 0.0 => {
                        ((physical - o as f64) / f as f64).round_ties_even()
                    }
                    _ => scaled.round_ties_even(),
                };
                let (lo, hi) = self.raw_range();
                let (raw, clamped) = if rounded < lo as f64 {
                    (lo, true)
                } else if rounded > hi as f64 {
                    (hi, true)
                } else {
                    // In range of i128 here (|raw| <= 2^64).
                    (rounded as i128, false)
                };
                let raw = raw.clamp(lo, hi);
                Some(((raw as u128 & u128::from(u64::MAX)) as u64, clamped))
            }
        }
    }

    /// Writes raw bits into a payload; false if the payload is too short for this signal.
    #[inline]
    pub fn insert_bits(&self, data: &mut [u8], bits: u64) -> bool {
        self.layout.insert(data, bits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-word extraction gives the bytewise one's bits (or its `None`) for every layout
    /// a DBC can give (each start bit of 64 bytes that fits, every length, both byte orders)
    /// over random payloads of every classic length and some CAN FD ones.
    #[test]
    fn word_extraction_matches_the_bytewise_one() {
        // The project's seeded generator (SplitMix64), as every test's random payloads.
        let mut rng = crate::numeric::rng::Rng::new(0x2545_F491_4F6C_DD1Du64);
        let mut next = move || rng.next_u64();
        let mut checked = 0usize;
        for order in [ByteOrder::LittleEndian, ByteOrder::BigEndian] {
            for start in 0..128u64 {
                for len in 1..=64u64 {
                    let Ok(l) = BitLayout::new(start, len, order) else {
                        continue;
                    };
                    for n in [0usize, 1, 3, 5, 7, 8, 8, 8, 9, 12, 16, 20] {
                        let data: Vec<u8> = (0..n).map(|_| next() as u8).collect();
                        assert_eq!(
                            l.extract(&data),
                            l.extract_bytewise(&data),
                            "{order:?} start {start} len {len} payload {data:02x?}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 50_000, "{checked}");
    }

    fn sig(start: u64, len: u64, order: ByteOrder, vt: ValueType) -> SignalDef {
        SignalDef::new(
            "s".into(),
            start,
            len,
            order,
            vt,
            1.0,
            0.0,
            0.0,
            0.0,
            String::new(),
        )
        .unwrap()
    }

    #[test]
    fn motorola_start_bit_is_the_msb_in_sawtooth_numbering() {
        // 16 bits from start bit 7: byte 0 is the high byte, byte 1 the low byte.
        let s = sig(7, 16, ByteOrder::BigEndian, ValueType::Unsigned);
        assert_eq!(s.extract_bits(&[0x12, 0x34, 0xFF]), Some(0x1234));
        assert_eq!(s.end_byte(), 2);
        // 13 bits from start bit 7 (Ford EngAout_N_Actl): byte 0 and the top 5 bits of byte 1.
        let s = sig(7, 13, ByteOrder::BigEndian, ValueType::Unsigned);
        assert_eq!(s.extract_bits(&[0xFF, 0xF8]), Some(0x1FFF));
        assert_eq!(s.extract_bits(&[0x00, 0x08]), Some(1));
        // 4 bits from start bit 3: the low nibble of byte 0.
        let s = sig(3, 4, ByteOrder::BigEndian, ValueType::Unsigned);
        assert_eq!(s.extract_bits(&[0xA5]), Some(0x5));
        // 10 bits from start bit 1 (Ford AirAmb_Te_Actl): bits 1..0 of byte 0, all of byte 1.
        let s = sig(1, 10, ByteOrder::BigEndian, ValueType::Unsigned);
        assert_eq!(s.extract_bits(&[0b0000_0011, 0xFF]), Some(0x3FF));
        assert_eq!(s.extract_bits(&[0b0000_0010, 0x01]), Some(0x201));
        assert_eq!(s.sort_bit(), 6);
    }

    #[test]
    fn intel_start_bit_is_the_lsb() {
        let s = sig(4, 12, ByteOrder::LittleEndian, ValueType::Unsigned);
        // bits 4..15: high nibble of byte 0 is the low nibble of the value.
        assert_eq!(s.extract_bits(&[0xA0, 0xBC]), Some(0xBCA));
        let s = sig(0, 64, ByteOrder::LittleEndian, ValueType::Unsigned);
        assert_eq!(
            s.extract_bits(&[1, 2, 3, 4, 5, 6, 7, 8]),
            Some(0x0807_0605_0403_0201)
        );
    }

    #[test]
    fn unaligned_64_bit_signals_span_nine_bytes() {
        let le = sig(4, 64, ByteOrder::LittleEndian, ValueType::Unsigned);
        let mut data = [0u8; 9];
        assert!(le.insert_bits(&mut data, 0xFEDC_BA98_7654_3210));
        assert_eq!(data[0], 0x00);
        assert_eq!(le.extract_bits(&data), Some(0xFEDC_BA98_7654_3210));
        let be = sig(3, 64, ByteOrder::BigEndian, ValueType::Unsigned);
        let mut data = [0xFFu8; 9];
        assert!(be.insert_bits(&mut data, 0x0123_4567_89AB_CDEF));
        assert_eq!(be.extract_bits(&data), Some(0x0123_4567_89AB_CDEF));
        assert_eq!(data[0], 0xF0);
        assert_eq!(data[8], 0xFF);
    }

    #[test]
    fn signed_values_are_sign_extended() {
        let s = sig(0, 12, ByteOrder::LittleEndian, ValueType::Signed);
        assert_eq!(s.decode(&[0xFF, 0x0F]).unwrap().raw, RawValue::Signed(-1));
        assert_eq!(
            s.decode(&[0x00, 0x08]).unwrap().raw,
            RawValue::Signed(-2048)
        );
        assert_eq!(s.decode(&[0xFF, 0x07]).unwrap().raw, RawValue::Signed(2047));
        let s = sig(0, 64, ByteOrder::LittleEndian, ValueType::Signed);
        assert_eq!(s.decode(&[0xFF; 8]).unwrap().raw, RawValue::Signed(-1));
    }

    #[test]
    fn floats_are_reinterpreted() {
        let s = sig(0, 32, ByteOrder::LittleEndian, ValueType::Float32);
        assert_eq!(s.decode(&1.5f32.to_le_bytes()).unwrap().physical, 1.5);
        let s = sig(7, 64, ByteOrder::BigEndian, ValueType::Float64);
        assert_eq!(s.decode(&(-2.25f64).to_be_bytes()).unwrap().physical, -2.25);
        assert!(SignalDef::new(
            "f".into(),
            0,
            16,
            ByteOrder::LittleEndian,
            ValueType::Float32,
            1.0,
            0.0,
            0.0,
            0.0,
            String::new()
        )
        .is_err());
    }

    #[test]
    fn short_payloads_do_not_decode() {
        let s = sig(7, 16, ByteOrder::BigEndian, ValueType::Unsigned);
        assert_eq!(s.extract_bits(&[0x12]), None);
        let mut d = [0u8; 1];
        assert!(!s.insert_bits(&mut d, 1));
    }

    #[test]
    fn layout_rejects_signals_past_64_bytes() {
        assert!(BitLayout::new(510, 8, ByteOrder::LittleEndian).is_err());
        assert!(BitLayout::new(511, 8, ByteOrder::BigEndian).is_ok());
        assert!(BitLayout::new(0, 0, ByteOrder::LittleEndian).is_err());
        assert!(BitLayout::new(0, 65, ByteOrder::LittleEndian).is_err());
    }

    #[test]
    fn physical_to_raw_rounds_half_even_and_clamps() {
        let mut s = sig(0, 8, ByteOrder::LittleEndian, ValueType::Unsigned);
        s.factor = 0.5;
        s.int_scaling = None;
        assert_eq!(s.bits_from_physical(1.25), Some((2, false))); // 2.5 -> 2
        assert_eq!(s.bits_from_physical(1.75), Some((4, false))); // 3.5 -> 4
        assert_eq!(s.bits_from_physical(1000.0), Some((255, true)));
        assert_eq!(s.bits_from_physical(-3.0), Some((0, true)));
        assert_eq!(s.bits_from_physical(f64::NAN), None);
        let s = sig(0, 8, ByteOrder::LittleEndian, ValueType::Signed);
        assert_eq!(
            s.bits_from_physical(-1.0),
            Some((0xFFFF_FFFF_FFFF_FFFF, false))
        );
        assert!(s.bits_from_physical(-200.0).unwrap().1);
    }

    #[test]
    fn integer_scaling_is_exact() {
        let mut s = sig(0, 64, ByteOrder::LittleEndian, ValueType::Unsigned);
        s.factor = 3.0;
        s.offset = 1.0;
        s.int_scaling = Some((3, 1));
        let raw = RawValue::Unsigned(u64::MAX);
        assert_eq!(s.exact_integer(raw), Some(i128::from(u64::MAX) * 3 + 1));
    }
}
