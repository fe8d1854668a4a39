//! Where `--out` writes: regular files replaced all or nothing, and what
//! is not a plain file (pipes, devices, symbolic and hard links, long
//! names, permissions) kept what it is (`filippov::write_atomic`).

use crate::commands::filippov;
use std::path::Path;

fn tmpdir() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("filippov-out-").tempdir().unwrap()
}

/// A short run of the pendulum with its trace written to `path`.
fn simulate_to(path: &Path) -> (i32, String, String) {
    filippov(&["simulate", "pendulum", "--t-end", "1", "--grid", "0.5", "--out", path.to_str().unwrap()])
}

const HEADER: &str = "t,theta,omega\n";

#[test]
fn a_254_character_file_name_is_written() {
    let dir = tmpdir();
    let name = format!("{}.csv", "a".repeat(250));
    assert_eq!(name.len(), 254);
    let path = dir.path().join(&name);
    let (code, _, err) = simulate_to(&path);
    assert_eq!(code, 0, "{err}");
    assert!(std::fs::read_to_string(&path).unwrap().starts_with(HEADER));
    // nothing else left beside it
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn out_dev_stdout_writes_the_trace_to_stdout() {
    let (code, out, err) = filippov(&["simulate", "pendulum", "--t-end", "1", "--grid", "0.5", "--out", "/dev/stdout"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with(HEADER), "{out}");
    assert_eq!(out.lines().count(), 4, "{out}");
}

#[cfg(unix)]
mod unix {
    use super::{HEADER, simulate_to, tmpdir};
    use std::os::unix::fs::{FileTypeExt as _, MetadataExt as _, PermissionsExt as _};
    use std::path::Path;

    #[test]
    fn a_named_pipe_is_written_through_not_replaced() {
        let dir = tmpdir();
        let fifo = dir.path().join("trace.fifo");
        let status = std::process::Command::new("mkfifo").arg(&fifo).status().expect("mkfifo runs");
        assert!(status.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
        };
        let (code, _, err) = simulate_to(&fifo);
        assert_eq!(code, 0, "{err}");
        let read = reader.join().unwrap();
        assert!(read.starts_with(HEADER), "{read}");
        assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn dev_null_stays_a_character_device() {
        let (code, _, err) = simulate_to(Path::new("/dev/null"));
        assert_eq!(code, 0, "{err}");
        assert!(std::fs::symlink_metadata("/dev/null").unwrap().file_type().is_char_device());
    }

    #[test]
    fn a_symlink_stays_a_symlink_and_its_target_gets_the_content() {
        let dir = tmpdir();
        let other = dir.path().join("elsewhere");
        std::fs::create_dir(&other).unwrap();
        let target = other.join("real.csv");
        std::fs::write(&target, "old").unwrap();
        let link = dir.path().join("link.csv");
        // relative: resolved from the link's directory, not the working one
        std::os::unix::fs::symlink("elsewhere/real.csv", &link).unwrap();
        let (code, _, err) = simulate_to(&link);
        assert_eq!(code, 0, "{err}");
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_link(&link).unwrap(), Path::new("elsewhere/real.csv"));
        assert!(std::fs::read_to_string(&target).unwrap().starts_with(HEADER));
        // no temporary left in either directory
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        assert_eq!(std::fs::read_dir(&other).unwrap().count(), 1);
    }

    #[test]
    fn a_dangling_symlink_creates_its_target() {
        let dir = tmpdir();
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink("new.csv", &link).unwrap();
        let (code, _, err) = simulate_to(&link);
        assert_eq!(code, 0, "{err}");
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert!(std::fs::read_to_string(dir.path().join("new.csv")).unwrap().starts_with(HEADER));
    }

    #[test]
    fn a_0600_file_stays_0600() {
        let dir = tmpdir();
        let path = dir.path().join("secret.csv");
        std::fs::write(&path, "old").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        let (code, _, err) = simulate_to(&path);
        assert_eq!(code, 0, "{err}");
        let meta = std::fs::metadata(&path).unwrap();
        assert_eq!(meta.permissions().mode() & 0o7777, 0o600);
        assert!(std::fs::read_to_string(&path).unwrap().starts_with(HEADER));
    }

    #[test]
    fn a_hard_link_keeps_sharing_the_content() {
        let dir = tmpdir();
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
        std::fs::write(&a, "old content, longer than nothing").unwrap();
        std::fs::hard_link(&a, &b).unwrap();
        let (code, _, err) = simulate_to(&a);
        assert_eq!(code, 0, "{err}");
        let (ca, cb) = (std::fs::read_to_string(&a).unwrap(), std::fs::read_to_string(&b).unwrap());
        assert!(ca.starts_with(HEADER), "{ca}");
        assert_eq!(ca, cb);
        assert_eq!(std::fs::metadata(&a).unwrap().nlink(), 2);
        assert_eq!(std::fs::metadata(&a).unwrap().ino(), std::fs::metadata(&b).unwrap().ino());
    }

    #[test]
    fn the_library_api_follows_the_same_rules() {
        use std::io::Write as _;
        let dir = tmpdir();
        let target = dir.path().join("t.txt");
        std::fs::write(&target, "old").unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o640)).unwrap();
        let link = dir.path().join("l.txt");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        filippov::write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(std::fs::metadata(&target).unwrap().permissions().mode() & 0o7777, 0o640);
        // a failed write leaves the regular file as it was
        let e = filippov::write_atomic(&target, |_| Err(std::io::Error::other("disk full"))).unwrap_err();
        assert_eq!(e.path(), target);
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}
