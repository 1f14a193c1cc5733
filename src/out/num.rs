//! Numbers as people read them in check lines, captions, tables and summaries: short, plain where
//! that is exact, never a run of 16 digits.

/// A number to 4 significant digits: integers plainly, others without trailing zeros, very large
/// or small ones in `1.230e-7` form, non-finite values by name (`NaN`, `inf`, `-inf`).
pub fn fmt_num(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "NaN".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    if x == x.trunc() && x.abs() < 1e15 {
        // + 0.0: -0 prints as 0
        return format!("{:.0}", x + 0.0);
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// A chart's tick label: whole numbers 1 ..= 1000 plainly, others as `1e−4`, `2.5e3`, with
/// U+2212 MINUS SIGN (the hyphen is a short dash in the charts' font, and `1e-4` reads `1e·4`).
pub fn fmt_tick(x: f64) -> String {
    if x == x.trunc() && (1.0..=1e3).contains(&x.abs()) {
        return fmt_num(x).replace('-', "\u{2212}");
    }
    let s = format!("{x:.1e}");
    // 1.0e-4 → 1e-4: a decade tick needs no mantissa digits
    s.replace(".0e", "e").replace('-', "\u{2212}")
}

/// A file size: `812 B`, `14.2 KiB`, `3.1 MiB`.
pub fn fmt_bytes(n: u64) -> String {
    const KIB: f64 = 1024.0;
    let x = n as f64;
    if x < KIB {
        format!("{n} B")
    } else if x < KIB * KIB {
        format!("{:.1} KiB", x / KIB)
    } else {
        format!("{:.1} MiB", x / (KIB * KIB))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_shown_short() {
        assert_eq!(fmt_num(3.0), "3");
        assert_eq!(fmt_num(-0.0), "0");
        assert_eq!(fmt_num(0.042317), "0.04232");
        assert_eq!(fmt_num(1.5), "1.5");
        assert_eq!(fmt_num(123.456), "123.5");
        assert_eq!(fmt_num(1.23e-7), "1.230e-7");
        assert_eq!(fmt_num(f64::NAN), "NaN");
        assert_eq!(fmt_num(f64::NEG_INFINITY), "-inf");
        assert_eq!(fmt_num(-0.25), "-0.25");
        // what `tune` printed as 0.7479399053475722
        assert_eq!(fmt_num(0.7479399053475722), "0.7479");
    }

    #[test]
    fn sizes_are_in_binary_units() {
        assert_eq!(fmt_bytes(812), "812 B");
        assert_eq!(fmt_bytes(14_541), "14.2 KiB");
        assert_eq!(fmt_bytes(3_250_586), "3.1 MiB");
    }

    #[test]
    fn tick_labels_are_whole_numbers_or_short_exponents() {
        assert_eq!(fmt_tick(1e-4), "1e\u{2212}4");
        assert_eq!(fmt_tick(2.5e-6), "2.5e\u{2212}6");
        assert_eq!(fmt_tick(0.5), "5e\u{2212}1");
        assert_eq!(fmt_tick(-20.0), "\u{2212}20");
        assert_eq!(fmt_tick(20.0), "20");
        assert_eq!(fmt_tick(1e5), "1e5");
    }
}
