//! Eight bytes at a time: the word tricks the CSV row splitter (`signals::rows`) and the
//! candump line parser (`can::candump`) share to find delimiters and blanks in a line without
//! a test per byte.

/// `b` in every byte of a word.
#[inline]
pub(crate) const fn splat(b: u8) -> u64 {
    0x0101_0101_0101_0101 * b as u64
}

/// The high bit of each byte of `v` that is zero, and nothing else. Exact for every byte (no
/// borrow runs from one byte into the next, unlike the shorter `(v - 0x01..) & !v & 0x80..`):
/// `(x & 0x7f) + 0x7f` has its high bit set where the low seven bits are not all zero, `| x`
/// adds the high bit itself. `zero_bytes(w ^ splat(b))` marks the bytes of `w` equal to `b`.
#[inline]
pub(crate) const fn zero_bytes(v: u64) -> u64 {
    let low7 = 0x7f7f_7f7f_7f7f_7f7f;
    !(((v & low7) + low7) | v | low7)
}

/// The little-endian word of the eight bytes at `s[i..i + 8]`, `None` past the end.
#[inline]
pub(crate) fn word_at(s: &[u8], i: usize) -> Option<u64> {
    let c = s.get(i..i.checked_add(8)?)?;
    let mut w = [0u8; 8];
    w.copy_from_slice(c);
    Some(u64::from_le_bytes(w))
}

/// The high bit of each byte of `v` that is at least `lo` (1 to 0x80), where every byte of `v`
/// is below 0x80: `x + (0x80 - lo)` then stays below 0x100 in every byte, so no carry runs
/// into the next byte, and its high bit is set exactly when `x ≥ lo`.
#[inline]
const fn at_least(v: u64, lo: u8) -> u64 {
    v.wrapping_add(splat(0x80 - lo)) & splat(0x80)
}

/// The high bit of each byte of `v` that is an ASCII decimal digit, where every byte of `v` is
/// below 0x80.
#[inline]
const fn digit_bytes(v: u64) -> u64 {
    at_least(v, b'0') & !at_least(v, b'9' + 1)
}

/// The eight ASCII hex digits of `w` (the first in the low byte, as [`word_at`] loads them)
/// as the four bytes they spell, the first pair in the low byte (`"A5..."` → `0xA5` first);
/// `None` unless all eight bytes are hex digits (either case). The candump parser's data bytes,
/// four at a time: each byte's range is tested without a borrow across bytes, a digit's value
/// is its low nibble (plus 9 for a letter), and the nibbles are packed by shifts.
#[inline(always)]
pub(crate) const fn hex8(w: u64) -> Option<u32> {
    if w & splat(0x80) != 0 {
        return None;
    }
    let lower = w | splat(0x20);
    let alpha = at_least(lower, b'a') & !at_least(lower, b'f' + 1);
    if digit_bytes(w) | alpha != splat(0x80) {
        return None;
    }
    // Each byte's value 0..=15; 9 added to the letters, one byte at a time (no carry).
    let nib = (w & splat(0x0f)) + (alpha >> 7) * 9;
    // Byte 2k: first digit of pair k in the high nibble, second in the low.
    let t = (nib << 4) | (nib >> 8);
    let mut u = t & 0x00FF_00FF_00FF_00FF;
    u = (u | (u >> 8)) & 0x0000_FFFF_0000_FFFF;
    u = (u | (u >> 16)) & 0xFFFF_FFFF;
    Some(u as u32)
}

/// The eight ASCII decimal digits of `w` (the first in the low byte) as their number (up to
/// 99,999,999); `None` unless all eight are digits. Pairs, then fours, then the eight are
/// combined by one multiply each (every lane stays below its width, so no carry between
/// lanes): the candump time stamp's seconds and microseconds.
#[inline(always)]
pub(crate) const fn decimal8(w: u64) -> Option<u64> {
    if w & splat(0x80) != 0 || digit_bytes(w) != splat(0x80) {
        return None;
    }
    let d = w - splat(b'0');
    let v = (d * 10 + (d >> 8)) & 0x00FF_00FF_00FF_00FF;
    let v = (v * 100 + (v >> 16)) & 0x0000_FFFF_0000_FFFF;
    Some((v * 10_000 + (v >> 32)) & 0xFFFF_FFFF)
}

/// Whether byte `i` (0 to 7) of `w` is an ASCII decimal digit.
#[inline]
pub(crate) const fn is_digit_at(w: u64, i: u32) -> bool {
    ((w >> (8 * i)) as u8).is_ascii_digit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn marks(v: u64, b: u8) -> u64 {
        v.to_le_bytes()
            .iter()
            .enumerate()
            .filter(|(_, &x)| x == b)
            .fold(0u64, |m, (i, _)| m | 0x80 << (8 * i))
    }

    #[test]
    fn zero_bytes_marks_exactly_the_zero_bytes() {
        for v in [
            0u64,
            1,
            0x0100,
            0x8000_0000_0000_0000,
            u64::MAX,
            0x00ff_0001_8000_7f00,
        ] {
            assert_eq!(zero_bytes(v), marks(v, 0), "{v:#x}");
        }
        assert_eq!(
            word_at(b"abcdefghi", 1),
            Some(u64::from_le_bytes(*b"bcdefghi"))
        );
        assert_eq!(word_at(b"abcdefghi", 2), None);
    }

    /// Words of hex digits with one byte anywhere of any value, against the digits one by
    /// one; and every run of eight from a random mixture of digits and other bytes.
    #[test]
    fn hex8_and_decimal8_read_as_the_digits_one_by_one() {
        fn hex_slow(b: &[u8; 8]) -> Option<u32> {
            let mut out = [0u8; 4];
            for k in 0..4 {
                let hi = char::from(b[2 * k]).to_digit(16)?;
                let lo = char::from(b[2 * k + 1]).to_digit(16)?;
                out[k] = (hi * 16 + lo) as u8;
            }
            Some(u32::from_le_bytes(out))
        }
        fn dec_slow(b: &[u8; 8]) -> Option<u64> {
            b.iter().try_fold(0u64, |m, &c| {
                Some(m * 10 + u64::from(char::from(c).to_digit(10)?))
            })
        }
        let digits = b"0123456789abcdefABCDEF";
        // The project's seeded generator (SplitMix64), as every test's random payloads.
        let mut rng = crate::numeric::rng::Rng::new(0x9E37_79B9_7F4A_7C15u64);
        let mut next = move || rng.next_u64();
        let mut n = 0;
        for pos in 0..8 {
            for b in 0..=255u8 {
                for _ in 0..4 {
                    let mut w = [0u8; 8];
                    for c in &mut w {
                        *c = digits[(next() % 22) as usize];
                    }
                    w[pos] = b;
                    let v = u64::from_le_bytes(w);
                    assert_eq!(hex8(v), hex_slow(&w), "{w:?}");
                    let mut d = w;
                    for c in &mut d {
                        *c = b'0' + (*c % 10);
                    }
                    d[pos] = b;
                    assert_eq!(decimal8(u64::from_le_bytes(d)), dec_slow(&d), "{d:?}");
                    n += 1;
                }
            }
        }
        for _ in 0..20_000 {
            let w: [u8; 8] = std::array::from_fn(|_| {
                let r = next();
                if r % 4 == 0 {
                    (r >> 8) as u8
                } else {
                    digits[((r >> 8) % 22) as usize]
                }
            });
            assert_eq!(hex8(u64::from_le_bytes(w)), hex_slow(&w), "{w:?}");
            assert_eq!(decimal8(u64::from_le_bytes(w)), dec_slow(&w), "{w:?}");
        }
        assert_eq!(hex8(u64::from_le_bytes(*b"A5ff0010")), Some(0x1000_FFA5));
        assert_eq!(decimal8(u64::from_le_bytes(*b"17000000")), Some(17_000_000));
        assert!(n > 8_000);
    }

    proptest! {
        #[test]
        fn equal_bytes_are_marked_exactly(v in any::<u64>(), b in any::<u8>(), at in 0usize..8) {
            // Put `b` at one place at least, so that the test sees marks.
            let v = (v & !(0xff << (8 * at))) | u64::from(b) << (8 * at);
            prop_assert_eq!(zero_bytes(v ^ splat(b)), marks(v, b));
        }
    }
}
