//! Numbers printed the way Python prints them, so that `fueltwin decode` output matches
//! `cantools decode` character for character.
//!
//! Python's `repr(float)` is the shortest string that reads back to the same double (as Rust's
//! `{}` and `{:e}` are), but it switches to exponent form below 1e-4 and from 1e16 up, and
//! always shows a fractional part in fixed form: `250.0`, `0.0001`, `1e-05`, `1e+16`,
//! `1234567890123456.0`, `-0.0`, `inf`, `nan`.

use std::io::{self, Write};

/// Appends `x` formatted as Python's `repr(float)`.
pub fn write_float(out: &mut Vec<u8>, x: f64) {
    if x.is_nan() {
        out.extend_from_slice(b"nan");
        return;
    }
    if x.is_infinite() {
        out.extend_from_slice(if x > 0.0 { b"inf" } else { b"-inf" });
        return;
    }
    if x == 0.0 {
        out.extend_from_slice(if x.is_sign_negative() {
            b"-0.0"
        } else {
            b"0.0"
        });
        return;
    }
    // Shortest round-trip digits with exponent, e.g. "-1.2345e-7".
    let mut tmp = [0u8; 40];
    let mut cursor = io::Cursor::new(&mut tmp[..]);
    // A f64 in `{:e}` form is at most 24 bytes; the buffer cannot overflow.
    let _ = write!(cursor, "{:e}", x);
    let n = cursor.position() as usize;
    let s = &tmp[..n];
    let (negative, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    let e_pos = s.iter().position(|&b| b == b'e').unwrap_or(s.len());
    let (mantissa, exp_part) = s.split_at(e_pos);
    let exp: i32 = std::str::from_utf8(exp_part.get(1..).unwrap_or(b"0"))
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(0);
    let mut digits = [0u8; 24];
    let mut nd = 0usize;
    for &b in mantissa {
        if b.is_ascii_digit() && nd < digits.len() {
            digits[nd] = b;
            nd += 1;
        }
    }
    let digits = &digits[..nd];
    // Position of the decimal point relative to the digits (Python's `decpt`).
    let decpt = exp + 1;
    if negative {
        out.push(b'-');
    }
    if -4 < decpt && decpt <= 16 {
        if decpt <= 0 {
            out.extend_from_slice(b"0.");
            for _ in 0..(-decpt) {
                out.push(b'0');
            }
            out.extend_from_slice(digits);
        } else {
            let d = decpt as usize;
            if d >= digits.len() {
                out.extend_from_slice(digits);
                for _ in digits.len()..d {
                    out.push(b'0');
                }
                out.extend_from_slice(b".0");
            } else {
                out.extend_from_slice(&digits[..d]);
                out.push(b'.');
                out.extend_from_slice(&digits[d..]);
            }
        }
    } else {
        out.push(digits[0]);
        if digits.len() > 1 {
            out.push(b'.');
            out.extend_from_slice(&digits[1..]);
        }
        out.push(b'e');
        out.push(if exp < 0 { b'-' } else { b'+' });
        let a = exp.unsigned_abs();
        if a < 10 {
            out.push(b'0');
        }
        let _ = write!(out, "{a}");
    }
}

/// Appends an integer as Python's `str(int)` (plain decimal).
pub fn write_int(out: &mut Vec<u8>, v: i128) {
    let _ = write!(out, "{v}");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(x: f64) -> String {
        let mut v = Vec::new();
        write_float(&mut v, x);
        String::from_utf8(v).unwrap()
    }

    #[test]
    fn matches_python_repr() {
        // Expected strings are Python 3's repr() of the same doubles.
        let cases: &[(f64, &str)] = &[
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (250.55, "250.55"),
            (232.34, "232.34"),
            (230.973_796_699_999_98, "230.97379669999998"),
            (3_276.700_000_000_000_3, "3276.7000000000003"),
            (0.1, "0.1"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (1.5e-7, "1.5e-07"),
            (-2.5e-5, "-2.5e-05"),
            (1e16, "1e+16"),
            (1.234_567_890_123_456e15, "1234567890123456.0"),
            (9_999_999_999_999_998.0, "9999999999999998.0"),
            (1.5e16, "1.5e+16"),
            (1e100, "1e+100"),
            (5e-324, "5e-324"),
            (f64::MAX, "1.7976931348623157e+308"),
            (123_456_789.0, "123456789.0"),
            (-131_072.0, "-131072.0"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "nan"),
        ];
        for &(x, want) in cases {
            assert_eq!(f(x), want, "{x:e}");
        }
    }

    #[test]
    fn ints_are_plain_decimal() {
        let mut v = Vec::new();
        write_int(&mut v, -170);
        assert_eq!(v, b"-170");
    }
}
