//! An `f64` written exactly as `format!("{x}")` writes it (the shortest digits that read back
//! to `x`, in plain decimal notation), about ten times faster: the digits come from `zmij`.

// Both produce the shortest digit string that rounds back to x and, of those, the one closest to
// x (Rust's Grisu with its Dragon fallback, zmij's Schubfach): the same digits, except when x lies
// exactly halfway between two shortest candidates (Rust rounds the tie up, zmij to even). Such an
// x is d5 x 10^k with d the shortest digits (at most 17), so its exact decimal expansion has at
// most 18 digits; an x = m 2^-p with odd m and p > 25 has more (5^p alone has more than 18), so
// only multiples of 2^-25 can tie, and those are left to `write!` (integers among them). Then
// only the layout can differ: zmij's fixed notation (1e-5 <= |x| < 1e16) is Display's but for the
// ".0" of integers; elsewhere zmij writes "1.2e-7" where Rust writes "0.00000012", so the digits and
// the decimal exponent are read back out of zmij's text and laid out as Rust lays them out.

/// 2^25: x times it is an integer exactly when x is a multiple of 2^-25.
const TIE_SCALE: f64 = 33_554_432.0;

/// Appends `x` to `out` as `write!(out, "{x}")` would.
pub(crate) fn push_f64(out: &mut String, x: f64) {
    // (Integers, 2^53 and beyond included, and everything that is not finite.)
    if !x.is_finite() || x.abs() >= 2f64.powi(53) || (x * TIE_SCALE).fract() == 0.0 {
        use std::fmt::Write;
        // Writing to a String cannot fail.
        let _ = write!(out, "{x}");
        return;
    }
    let mut buffer = zmij::Buffer::new();
    let text = buffer.format_finite(x);
    if !text.contains('e') {
        out.push_str(text);
        return;
    }
    let text = text.as_bytes();
    let (negative, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    let (mantissa, exponent) = match text.iter().position(|&c| c == b'e') {
        Some(e) => (&text[..e], parse_exponent(&text[e + 1..])),
        None => (text, 0),
    };
    // The significant digits d1 d2 ... and `point`, so that |x| = 0.d1d2... x 10^point.
    let mut digits = [0u8; 32];
    let mut len = 0;
    let mut point = exponent;
    let mut seen_point = false;
    for &c in mantissa {
        match c {
            b'.' => seen_point = true,
            b'0' if len == 0 => {
                if seen_point {
                    point -= 1;
                }
            }
            _ => {
                if len < digits.len() {
                    digits[len] = c;
                    len += 1;
                }
                if !seen_point {
                    point += 1;
                }
            }
        }
    }
    while len > 0 && digits[len - 1] == b'0' {
        len -= 1;
    }
    if negative {
        out.push('-');
    }
    if len == 0 {
        out.push('0');
        return;
    }
    // zmij writes only ASCII digits.
    let digits = std::str::from_utf8(&digits[..len]).unwrap_or("0");
    if point <= 0 {
        out.push_str("0.");
        push_zeros(out, point.unsigned_abs());
        out.push_str(digits);
    } else if (point as usize) < len {
        let (whole, fraction) = digits.split_at(point as usize);
        out.push_str(whole);
        out.push('.');
        out.push_str(fraction);
    } else {
        out.push_str(digits);
        push_zeros(out, point.unsigned_abs() - len as u32);
    }
}

/// The exponent after zmij's `e`: an optional sign and decimal digits.
fn parse_exponent(text: &[u8]) -> i32 {
    let (sign, digits) = match text.split_first() {
        Some((b'-', rest)) => (-1, rest),
        Some((b'+', rest)) => (1, rest),
        _ => (1, text),
    };
    sign * digits
        .iter()
        .fold(0i32, |e, &d| e * 10 + i32::from(d - b'0'))
}

fn push_zeros(out: &mut String, count: u32) {
    out.extend(std::iter::repeat_n('0', count as usize));
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn check(x: f64) {
        let mut ours = String::new();
        push_f64(&mut ours, x);
        assert_eq!(ours, format!("{x}"), "bits {:#018x}", x.to_bits());
    }

    #[test]
    fn edge_values_as_display_writes_them() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.001,
            1e-7,
            1.5e-5,
            123456.0,
            1e15,
            1e16,
            1e21,
            1e22,
            1.7976931348623157e308,
            f64::MIN_POSITIVE,
            5e-324,
            -2.2250738585072014e-308,
            0.30000000000000004,
            2.9979e8,
            9007199254740993.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            // Exactly halfway between two shortest candidates: Rust rounds these up.
            f64::from_bits(0xc3085cd96238060a),
            1.0 + 2f64.powi(-17),
            0.5 + 2f64.powi(-25),
        ] {
            check(x);
        }
    }

    #[test]
    fn a_demonstration_s_times_and_angles_as_display_writes_them() {
        // The times of 1 kHz and 100 Hz demonstrations and angles rounded to a few digits.
        for l in 0..200_000u32 {
            check(f64::from(l) * 0.001);
            check(f64::from(l) / 100.0);
            check((f64::from(l) * 0.37).sin() * 1.3);
            check(f64::from(l) * 1e-4 - 10.0);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200_000))]
        #[test]
        fn every_bit_pattern_as_display_writes_it(bits in any::<u64>()) {
            check(f64::from_bits(bits));
        }

        #[test]
        fn angles_as_display_writes_them(x in -10.0f64..10.0) {
            check(x);
        }

        #[test]
        fn short_binary_fractions_as_display_writes_them(m in 1u64..(1 << 40), p in 20i32..70) {
            // Few significant bits: the values closest to a tie that zmij writes.
            check(m as f64 * 2f64.powi(-p));
        }
    }
}
