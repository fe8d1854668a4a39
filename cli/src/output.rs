//! Output helpers of the command line: numbers in tables and messages.
//! (Files are written all or nothing by the library's
//! [`filippov::write_atomic`].)

/// A number in the shortest form that reads back to the same `f64`: plain
/// decimal for magnitudes in `[1e-4, 1e15)` (and zero), scientific
/// otherwise. `1e-300` prints as `1e-300`, not 300 zeros;
/// `-8.15761525477615e24` not `-8157615254776150000000000`. (The library
/// formats its error messages the same way.)
///
/// ```
/// use filippov_cli::output::num;
/// assert_eq!(num(0.25), "0.25");
/// assert_eq!(num(14.0), "14");
/// assert_eq!(num(1e-300), "1e-300");
/// assert_eq!(num(-8157615254776150000000000.0), "-8.15761525477615e24");
/// assert_eq!(num(f64::NAN), "NaN");
/// for v in [0.1, 1e-5, 123456.789, 1e15, 5e-324, f64::MAX] {
///     assert_eq!(num(v).parse::<f64>().unwrap(), v);
/// }
/// ```
#[must_use]
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) { format!("{v}") } else { format!("{v:e}") }
}
