//! Fuzz-style test of the `filippov` binary: generated command lines (the
//! real flag names with junk, extreme, negative, empty and very long
//! values, unwritable paths, repeated flags) must never panic or abort,
//! must fail with exactly one `error: ...` line, must exit 0 only when every
//! input was valid, and must respect the step budget: `--max-steps` is
//! always capped, and a finished run with `--stats` reports at most that
//! many steps. A command line that has not ended after 120 s is killed and
//! reported as a hang (a guard against hangs, not a speed limit).
//!
//! Default: 1,500 command lines. Deeper:
//!
//! ```text
//! FILIPPOV_FUZZ_CASES=50000 FILIPPOV_FUZZ_SEED=7 cargo test --release -p filippov-cli --test it fuzz -- --nocapture
//! ```

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use filippov_cli::catalogue::{self, CATALOGUE, Entry};

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// A value and whether the CLI must accept it.
type Value = (OsString, bool);

/// Junk that is never a valid value of anything.
fn junk(r: &mut Rng) -> Value {
    let s: OsString = match r.below(9) {
        0 => "".into(),
        1 => "abc".into(),
        2 => "nan".into(),
        3 => "inf".into(),
        4 => "-inf".into(),
        5 => "1e400".into(),
        6 => "x".repeat(5000 + r.below(5000)).into(),
        7 => "--".into(),
        _ => {
            #[cfg(unix)]
            {
                use std::os::unix::ffi::OsStringExt;
                OsString::from_vec(vec![0xff, 0xfe, b'1'])
            }
            #[cfg(not(unix))]
            {
                "\u{fffd}".into()
            }
        }
    };
    (s, false)
}

fn num(v: f64) -> OsString {
    OsString::from(if r_fmt_sci(v) { format!("{v:e}") } else { format!("{v}") })
}

fn r_fmt_sci(v: f64) -> bool {
    v != 0.0 && (v.abs() < 1e-4 || v.abs() >= 1e15)
}

/// A positive-finite flag value (tolerance, step, time): good, extreme,
/// zero, negative or junk.
fn positive(r: &mut Rng, good: &[f64]) -> Value {
    match r.below(10) {
        0..=4 => (num(*r.pick(good)), true),
        5 => (num(*r.pick(&[1e308, f64::MIN_POSITIVE, 5e-324])), true),
        6 => (num(0.0), false),
        7 => (num(-*r.pick(&[1.0, 1e-9, 1e308, 5e-324])), false),
        8 => ("-0".into(), false),
        _ => junk(r),
    }
}

/// A file path: writable (in the case's temporary directory), or not.
fn path(r: &mut Rng, dir: &std::path::Path, name: &str) -> Value {
    match r.below(8) {
        0..=4 => (dir.join(name).into_os_string(), true),
        5 => (dir.join("missing").join(name).into_os_string(), false),
        6 => ("".into(), false),
        _ => (dir.as_os_str().to_owned(), false), // a directory
    }
}

struct Case {
    args: Vec<OsString>,
    valid: bool,
}

fn simulate_case(r: &mut Rng, dir: &std::path::Path) -> Case {
    let mut args: Vec<OsString> = vec!["simulate".into()];
    let mut valid = true;
    let entry: Option<&Entry> = if r.chance(0.9) { Some(r.pick(CATALOGUE)) } else { None };
    match entry {
        Some(e) => args.push(e.name.into()),
        None => {
            let (v, _) = junk(r);
            args.push(v);
            valid = false;
        }
    }
    let t_end_default = entry.map_or(10.0, |e| e.t_end);
    let mut t_end = t_end_default;
    let mut set: BTreeMap<String, f64> = BTreeMap::new();
    let mut method = "dp5".to_string();
    let mut has_h = false;
    let mut grid: Option<f64> = None;
    let mut seen: Vec<&str> = Vec::new();
    let flags = ["--set", "--init", "--t-end", "--method", "--rtol", "--atol", "--h", "--grid", "--switching"];
    for _ in 0..r.below(6) {
        let flag = *r.pick(&flags);
        if !matches!(flag, "--set" | "--init") {
            if seen.contains(&flag) {
                continue;
            }
            seen.push(flag);
        }
        let (v, ok): Value = match flag {
            "--set" => match entry {
                Some(e) if r.chance(0.8) && !e.params.is_empty() => {
                    let p = r.pick(e.params);
                    let value = match r.below(6) {
                        0 => -1000.0,
                        1 => 0.0,
                        2 => 1e308,
                        3 => -1e-300,
                        _ if p.default.is_finite() => p.default * (0.5 + r.below(100) as f64 / 100.0),
                        _ => 1.0,
                    };
                    set.insert(p.name.to_string(), value);
                    (format!("{}={}", p.name, num(value).to_string_lossy()).into(), true) // checked below
                }
                _ => {
                    let (j, _) = junk(r);
                    let mut s = OsString::from(if r.chance(0.5) { "nosuch=" } else { "" });
                    s.push(j);
                    (s, false)
                }
            },
            "--init" => match entry {
                Some(e) if r.chance(0.8) => {
                    let s = r.pick(e.states);
                    let v = *r.pick(&[0.0, 0.3, -1.0, 1e3]);
                    (format!("{s}={v}").into(), true)
                }
                _ => ("nosuch=1".into(), false),
            },
            "--t-end" => {
                let v = positive(r, &[0.5, 1.0, 5.0, 20.0, 1e3]);
                if v.1 {
                    t_end = v.0.to_string_lossy().parse().unwrap();
                }
                v
            }
            "--method" => {
                let m = *r.pick(&["rk4", "dp5", "dop853", "ros4", "euler", ""]);
                method = m.to_string();
                (m.into(), !matches!(m, "euler" | ""))
            }
            "--rtol" => positive(r, &[1e-3, 1e-6, 1e-8]),
            "--atol" => positive(r, &[1e-6, 1e-9, 1e-12]),
            "--h" => {
                has_h = true;
                positive(r, &[1e-3, 1e-2, 0.05])
            }
            "--grid" => {
                let v = match r.below(6) {
                    0 => (num(*r.pick(&[1e-300, 1e-12, 1e-9])), true), // valid spacing, too many points
                    _ => positive(r, &[0.01, 0.5, 7.0, 100.0]),
                };
                if v.1 {
                    grid = Some(v.0.to_string_lossy().parse().unwrap());
                }
                v
            }
            _ => {
                // --switching
                let choices: &[(&str, bool)] = &[
                    ("exact", true),
                    ("naive", true),
                    ("tanh:1e-3", true),
                    ("tanh:0.02", true),
                    ("tanh:-1", false),
                    ("tanh:0", false),
                    ("tanh:", false),
                    ("tanh:nan", false),
                    ("bogus", false),
                ];
                let (s, ok) = *r.pick(choices);
                (s.into(), ok)
            }
        };
        valid &= ok;
        push(&mut args, flag, v);
    }
    // parameters: the catalogue's declared ranges decide
    if let Some(e) = entry {
        if catalogue::resolve(e, &set).is_err() {
            valid = false;
        }
    }
    if method == "rk4" && !has_h {
        valid = false;
    }
    if let Some(dt) = grid {
        if t_end / dt >= 1e7 {
            valid = false;
        }
        if t_end / dt > 1e5 {
            // a valid but big grid: keep the run short
            valid = false;
            args.push("--grid".into()); // a repeated flag: refused at parse time
            args.push("1".into());
        }
    }
    // the step budget: always capped, sometimes invalid
    match r.below(12) {
        0 => {
            args.push("--max-steps".into());
            args.push((*r.pick(&["-1", "0", "abc", "1e99", "", "1.5"])).into());
            valid = false;
        }
        _ => {
            args.push("--max-steps".into());
            args.push((*r.pick(&["1", "10", "1000", "5000"])).into());
        }
    }
    for (flag, name) in [("--out", "o.csv"), ("--events", "e.csv"), ("--plot", "p.svg")] {
        if r.chance(0.3) {
            let (v, ok) = path(r, dir, name);
            valid &= ok;
            args.push(flag.into());
            args.push(v);
        }
    }
    if r.chance(0.2) {
        args.push("--stats".into());
    }
    if r.chance(0.05) {
        args.push("--frobnicate".into());
        valid = false;
    }
    Case { args, valid }
}

/// `--flag value`, or `--flag=value` for the flags of even length (both
/// spellings are exercised, deterministically).
fn push(args: &mut Vec<OsString>, flag: &str, v: OsString) {
    if flag.len() % 2 == 0 {
        let mut s = OsString::from(flag);
        s.push("=");
        s.push(&v);
        args.push(s);
    } else {
        args.push(flag.into());
        args.push(v);
    }
}

fn compare_case(r: &mut Rng, dir: &std::path::Path) -> Case {
    let mut args: Vec<OsString> = vec!["compare".into()];
    let mut valid = true;
    if r.chance(0.8) {
        args.push("lesson".into());
    } else {
        args.push(junk(r).0);
        valid = false;
    }
    let (eps, ok): (&str, bool) = *r.pick(&[
        ("1e-2", true),
        ("2e-2,1e-3", true),
        ("1e-300", true),
        ("-1e-3", false),
        ("", false),
        ("1e-2,x", false),
        ("1e7", false),
        ("0", false),
    ]);
    args.push("--eps".into());
    args.push(eps.into());
    valid &= ok;
    if r.chance(0.3) {
        let (m, ok) = *r.pick(&[("dp5", true), ("dop853", true), ("ros4", true), ("rk4", false), ("x", false)]);
        args.push("--method".into());
        args.push(m.into());
        valid &= ok;
    }
    if r.chance(0.3) {
        let (v, ok) = *r.pick(&[("1e-6", true), ("-1", false), ("0", false), ("nan", false)]);
        args.push("--rtol".into());
        args.push(v.into());
        valid &= ok;
    }
    let (p, ok) = match r.below(5) {
        0 => ("/proc/filippov-fuzz/sub".into(), false), // not creatable, even by root
        _ => (dir.join("cmp").into_os_string(), true),
    };
    args.push("--out-dir".into());
    args.push(p);
    valid &= ok;
    Case { args, valid }
}

fn case(r: &mut Rng, dir: &std::path::Path) -> Case {
    match r.below(20) {
        0 => Case { args: vec!["models".into()], valid: true },
        1 => Case { args: vec![junk(r).0], valid: false },
        2 => Case { args: vec!["models".into(), "--t-end".into(), "-1".into()], valid: false },
        3 | 4 => compare_case(r, dir),
        _ => simulate_case(r, dir),
    }
}

/// A command line still running after this long is killed and reported as
/// a hang. Not a speed limit: the runs are capped by `--max-steps`.
const HANG_GUARD: Duration = Duration::from_secs(120);

struct Run {
    /// exit code (`None`: killed by a signal)
    code: Option<i32>,
    stderr: Vec<u8>,
    /// still running after `HANG_GUARD` (then killed)
    hung: bool,
}

/// Runs the binary with `args`, draining its output, killing it after
/// `HANG_GUARD`.
fn run_guarded(args: &[OsString]) -> Run {
    let mut child = Command::new(env!("CARGO_BIN_EXE_filippov"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            pipe.read_to_end(&mut buf).unwrap();
            buf
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let (status, hung) = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break (status, false);
        }
        if start.elapsed() > HANG_GUARD {
            child.kill().unwrap();
            break (child.wait().unwrap(), true);
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let _ = out.join().unwrap();
    Run { code: status.code(), stderr: err.join().unwrap(), hung }
}

/// The `--max-steps` value of a command line, if it is a valid count.
fn max_steps(args: &[OsString]) -> Option<usize> {
    let i = args.iter().position(|a| a == "--max-steps")?;
    args.get(i + 1)?.to_str()?.parse().ok()
}

/// The `"steps"` of the `--stats` line on stderr, if there is one.
fn reported_steps(err: &str) -> Option<usize> {
    let line = err.lines().find(|l| l.starts_with("{\"rhs_evals\""))?;
    let rest = &line[line.find("\"steps\": ")? + "\"steps\": ".len()..];
    rest[..rest.find(',')?].parse().ok()
}

#[test]
fn generated_command_lines_never_panic_and_fail_in_one_line() {
    let cases: usize = std::env::var("FILIPPOV_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1500);
    let seed: u64 = std::env::var("FILIPPOV_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(9);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get()).min(4);
    let failures = std::sync::Mutex::new(Vec::<String>::new());
    let stats = std::sync::Mutex::new((0usize, 0usize, 0usize));
    std::thread::scope(|s| {
        for k in 0..threads {
            let (failures, stats) = (&failures, &stats);
            s.spawn(move || {
                let mut r = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(k as u64 + 1) | 1);
                for _ in (k..cases).step_by(threads) {
                    let dir = tempfile::tempdir().unwrap();
                    let c = case(&mut r, dir.path());
                    let run = run_guarded(&c.args);
                    let err = String::from_utf8_lossy(&run.stderr);
                    let code = run.code;
                    let shown: Vec<String> = c
                        .args
                        .iter()
                        .map(|a| {
                            let s = a.to_string_lossy();
                            if s.len() > 40 { format!("{}...({} chars)", &s[..40], s.len()) } else { s.into_owned() }
                        })
                        .collect();
                    let mut problem = None;
                    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with('{')).collect();
                    // no subcommand (`filippov --`): the help, exit 2
                    let help = c.args.iter().all(|a| a == "--")
                        && code == Some(2)
                        && err.contains("Usage: filippov <COMMAND>");
                    let budget = max_steps(&c.args);
                    let mut checked = 0;
                    let steps = reported_steps(&err);
                    if help {
                    } else if run.hung {
                        problem = Some(format!("hang: killed after {HANG_GUARD:?}"));
                    } else if code.is_none() || code == Some(101) || code == Some(134) || err.contains("panicked") {
                        problem = Some(format!("crashed ({code:?})"));
                    } else if code == Some(0) && !c.valid {
                        problem = Some("exit 0 on invalid input".into());
                    } else if code != Some(0) && !(lines.len() == 1 && lines[0].starts_with("error: ")) {
                        problem = Some("not one error line".into());
                    } else if lines.iter().any(|l| l.chars().count() > 500) {
                        problem = Some("error line too long".into());
                    } else if let (Some(0), Some(steps), Some(budget)) = (code, steps, budget) {
                        checked += 1;
                        if steps > budget {
                            problem = Some(format!("{steps} steps reported, --max-steps {budget}"));
                        }
                    }
                    if let Some(p) = problem {
                        failures
                            .lock()
                            .unwrap()
                            .push(format!("{p}: {shown:?} -> exit {code:?}, stderr {:?}", &err[..err.len().min(300)]));
                    }
                    let mut st = stats.lock().unwrap();
                    st.0 += 1;
                    st.1 += usize::from(code == Some(0));
                    st.2 += checked;
                }
            });
        }
    });
    let (n, ok, checked) = *stats.lock().unwrap();
    println!("{n} command lines (seed {seed}), {ok} exited 0, {checked} step counts checked against --max-steps");
    let failures = failures.into_inner().unwrap();
    assert!(failures.is_empty(), "{} of {n} failed:\n{}", failures.len(), failures.join("\n"));
    assert!(ok > n / 10, "the generator should produce valid runs too: {ok} of {n}");
    assert!(checked > 0, "the generator should produce finished runs with --stats too");
}
