//! Compact number formatting for the library's messages.

/// A number in the shortest form that reads back to the same `f64`: plain
/// decimal for magnitudes in `[1e-4, 1e15)` (and zero), scientific
/// otherwise. `1e-300` prints as `1e-300`, not 300 zeros;
/// `-8.15761525477615e24` not `-8157615254776150000000000`.
///
/// (The CLI has its own copy for its tables.)
#[must_use]
pub(crate) fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) { format!("{v}") } else { format!("{v:e}") }
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn shortest_round_trip_forms() {
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(14.0), "14");
        assert_eq!(num(1e-300), "1e-300");
        assert_eq!(num(-8157615254776150000000000.0), "-8.15761525477615e24");
        assert_eq!(num(f64::NAN), "NaN");
        for v in [0.1, 1e-5, 123456.789, 1e15, 5e-324, f64::MAX] {
            assert_eq!(num(v).parse::<f64>().unwrap(), v);
        }
    }
}
