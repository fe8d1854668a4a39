//! Output helpers of the command line: numbers in tables and messages,
//! files written all or nothing.

use std::io::Write as _;
use std::path::Path;

use filippov::OutputError;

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

/// Write a file all or nothing: `write` fills a temporary file beside
/// `path` (same directory, so the rename cannot cross file systems), which
/// is renamed onto `path` only when everything was written and flushed. On
/// any failure the temporary file is removed and `path` is untouched; the
/// error names `path` and keeps the I/O error as its source.
///
/// # Errors
///
/// [`OutputError`] naming `path`, with the I/O error as its source, if
/// the temporary file cannot be created, written, flushed or renamed (or
/// `path` has no file name). `path` is then untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    // temporary names no other writer uses: process id and a per-process counter
    static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let fail = |e| OutputError::new(path, e);
    let name = path.file_name().ok_or_else(|| {
        fail(std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name (ends in '..' or '/')"))
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.{k}.tmp", std::process::id()));
    let tmp = dir.join(tmp_name);
    let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(fail)?;
    let result = (|| {
        let mut w = std::io::BufWriter::new(&file);
        write(&mut w)?;
        w.flush()?;
        drop(w);
        file.sync_data()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        drop(file);
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(e));
    }
    Ok(())
}
