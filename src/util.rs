//! Small helpers shared across the crate: [`num`], a number as notes and error messages print
//! it.

use std::borrow::Borrow;
use std::fmt;

/// Significant digits of [`num`].
pub const DIGITS: usize = 5;

/// `x` for a person to read in a note or an error message: [`DIGITS`] significant digits,
/// trailing zeros dropped, in plain decimals from 0.001 to 99999 (`0.0123`, `1.5`, `12346`) and
/// in scientific notation outside (`1.0308e12`, `2.1e11`, `-3.2e-5`); zero, NaN and the
/// infinities as Rust prints them. Not for files: a number written to a file keeps every digit.
///
/// ```
/// use flexjoint::util::num;
/// assert_eq!(num(1030802499999.9999).to_string(), "1.0308e12");
/// assert_eq!(num(0.0123).to_string(), "0.0123");
/// assert_eq!(format!("k = {}", num(&210e9)), "k = 2.1e11");
/// ```
pub fn num(x: impl Borrow<f64>) -> Num {
    Num(*x.borrow())
}

/// A number displayed as [`num`] says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() {
            return write!(f, "{x}");
        }
        // The exponent after rounding to DIGITS significant digits (9.99996 is 1.0000e1).
        let sci = format!("{:.*e}", DIGITS - 1, x);
        let (mantissa, exp) = sci.split_once('e').expect("{:e} has an exponent");
        let exp: i32 = exp.parse().expect("{:e}'s exponent is an integer");
        if (-3..DIGITS as i32).contains(&exp) {
            let decimals = (DIGITS as i32 - 1 - exp).max(0) as usize;
            let fixed = format!("{x:.decimals$}");
            f.write_str(trim_zeros(&fixed))
        } else {
            write!(f, "{}e{exp}", trim_zeros(mantissa))
        }
    }
}

/// `text` without the trailing zeros of its fraction (and without its point if none is left).
fn trim_zeros(text: &str) -> &str {
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn five_significant_digits_plain_or_scientific() {
        for (x, want) in [
            (1030802499999.9999, "1.0308e12"),
            (210e9, "2.1e11"),
            (0.0123, "0.0123"),
            (0.001234567, "0.0012346"),
            (0.00012345, "1.2345e-4"),
            (-3.2e-5, "-3.2e-5"),
            (1e-7, "1e-7"),
            (1.5, "1.5"),
            (200.0, "200"),
            (12345.678, "12346"),
            (99999.7, "1e5"),
            (9.999996, "10"),
            (-0.5, "-0.5"),
            (0.1 + 0.2, "0.3"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(num(x).to_string(), want, "{x:e}");
        }
    }
}
