//! Bounds for the 100 ms step's hottest arithmetic, one x86-64 instruction per bound.
//!
//! `f64::max` and `f64::min` also return the other operand when the bound is NaN, which x86-64's
//! baseline (SSE2) can only do with four more instructions per call; `f64::clamp` also asserts
//! that its bounds are ordered, a compare and branch per call when they are parameters. The
//! bounds used with these helpers are constants or validated parameters, never NaN and always
//! ordered, so the plain compare-and-select is the same function. As with `f64::max`, a NaN
//! `x` gives the bound (and, as with `f64::clamp`, stays NaN in [`within`]).

/// max(x, floor): `x` where it exceeds `floor`, else `floor`.
#[inline(always)]
pub fn at_least(x: f64, floor: f64) -> f64 {
    if x > floor {
        x
    } else {
        floor
    }
}

/// min(x, ceiling): `x` where it is below `ceiling`, else `ceiling`.
#[inline(always)]
pub fn at_most(x: f64, ceiling: f64) -> f64 {
    if x < ceiling {
        x
    } else {
        ceiling
    }
}

/// `x` limited to [lo, hi], for lo ≤ hi; a NaN `x` stays NaN, as with `f64::clamp`.
#[inline(always)]
pub fn within(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The helpers agree with the standard library's functions wherever the bounds are
    /// numbers, including a NaN `x` and infinities.
    #[test]
    fn agree_with_std_for_numeric_bounds() {
        let xs = [
            f64::NAN,
            f64::NEG_INFINITY,
            -1e300,
            -2.5,
            -0.0,
            0.0,
            1e-300,
            0.7,
            1.0,
            3.0,
            f64::INFINITY,
        ];
        let same = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
        for &x in &xs {
            for &b in xs.iter().filter(|b| !b.is_nan()) {
                assert!(
                    same(at_least(x, b), x.max(b)) || x == b,
                    "at_least({x}, {b})"
                );
                assert!(same(at_most(x, b), x.min(b)) || x == b, "at_most({x}, {b})");
                if b <= 1.0 {
                    assert!(
                        same(within(x, b, 1.0), x.clamp(b, 1.0)),
                        "within({x}, {b}, 1)"
                    );
                }
            }
        }
    }
}
