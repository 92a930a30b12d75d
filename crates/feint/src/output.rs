//! Writing results and showing progress: every file is written to a
//! temporary sibling and renamed into place, so a reader never sees half a
//! file and a crash loses nothing that was already there; output paths are
//! checked before any work starts; progress is a bar on a terminal and plain
//! lines otherwise; stdout lines (`say!`) survive a reader that stopped
//! reading. Thread and job counts from the command line are checked here.

use anyhow::{Context, Result};
use std::io::IsTerminal;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    feint_assets::write_atomic(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    feint_assets::write_json(path, value).with_context(|| format!("cannot write {}", path.display()))
}

/// Checks, before any work, that the output `path` of option `flag` can be
/// written: its folder is created and a temporary sibling written and removed.
pub fn check_writable(flag: &str, path: &Path) -> Result<()> {
    let fail = |e: &dyn std::fmt::Display| {
        anyhow::anyhow!("cannot write {flag} {}: {e}\n  fix: choose a path you can write", path.display())
    };
    if path.is_dir() {
        return Err(fail(&"it is a directory"));
    }
    let mut probe = path.as_os_str().to_owned();
    probe.push(".partial");
    feint_assets::write_atomic(Path::new(&probe), b"").map_err(|e| fail(&e))?;
    std::fs::remove_file(&probe).map_err(|e| fail(&e))
}

/// Prints a line to stdout (the `say!` macro), as `println!` does, except
/// that a failed write is no panic: a reader who stopped reading (`feint ...
/// | head`) is no error (the rest of the output is dropped), and any other
/// failure (`> /dev/full`: no space left) is kept for [`stdout_failure`],
/// which `main` reports as the command's error. Either way the work goes on
/// to the end, so its files are written and a run's state stays whole (a
/// retraining still checks its robustness and writes its files).
pub fn say(line: std::fmt::Arguments) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{line}").and_then(|()| out.flush()) {
        note_stdout_error(e);
    }
}

static STDOUT_FAILURE: std::sync::OnceLock<String> = std::sync::OnceLock::new();

fn note_stdout_error(e: std::io::Error) {
    if e.kind() != std::io::ErrorKind::BrokenPipe {
        let _ = STDOUT_FAILURE.set(e.to_string());
    }
}

/// Why the command's output could not be written to stdout, if it could
/// not (after a last flush): the error `main` exits with.
pub fn stdout_failure() -> Option<String> {
    use std::io::Write;
    if let Err(e) = std::io::stdout().lock().flush() {
        note_stdout_error(e);
    }
    STDOUT_FAILURE.get().map(|e| {
        format!(
            "cannot write the output to stdout: {e} (the work itself is done and its files are written)\n  \
             fix: send stdout where there is room (a file on a disk with space, or a terminal)"
        )
    })
}

/// The cores of this machine.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The thread count of a `--threads` option: all cores by default, else
/// 1 to the number of cores (more only time-share them).
pub fn threads(requested: Option<usize>) -> Result<usize> {
    per_core("--threads", requested)
}

/// A count of option `flag` that things run at once on this machine's
/// cores (`--threads`, `--jobs`): all cores by default, else 1 to the number
/// of cores (more only time-share them, and use memory each).
pub fn per_core(flag: &str, requested: Option<usize>) -> Result<usize> {
    let cores = cores();
    match requested {
        None => Ok(cores),
        Some(n) if (1..=cores).contains(&n) => Ok(n),
        Some(n) => anyhow::bail!(
            "{flag} {n} is out of range: 1 to {cores} (the cores of this machine)\n  fix: pass a count in that \
             range, or leave {flag} out to use all {cores}"
        ),
    }
}

/// Whether progress goes to a file or pipe (plain lines) rather than a terminal (a bar).
pub fn plain_progress() -> bool {
    !std::io::stderr().is_terminal()
}

/// A rate as a person reads it: whole numbers from 100 up, else three significant digits.
pub fn rate(per_sec: f64) -> String {
    if !per_sec.is_finite() {
        "-".into()
    } else if per_sec >= 100.0 {
        format!("{per_sec:.0}/s")
    } else if per_sec >= 10.0 {
        format!("{per_sec:.1}/s")
    } else {
        format!("{per_sec:.2}/s")
    }
}

/// A command line that works as pasted: the program as invoked (or
/// `$FEINT_COMMAND`, which `./x` sets to `./x feint`), then `args`.
pub fn command(args: &[String]) -> String {
    let program = std::env::var("FEINT_COMMAND")
        .ok()
        .filter(|c| !c.is_empty())
        .or_else(|| std::env::args().next())
        .unwrap_or_else(|| "feint".into());
    let quote = |a: &String| if a.contains(char::is_whitespace) { format!("'{a}'") } else { a.clone() };
    std::iter::once(program).chain(args.iter().map(quote)).collect::<Vec<_>>().join(" ")
}

/// A progress bar in feint's style (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({rate}, eta {eta})")
            .expect("a valid template")
            .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(&rate(s.per_sec()));
            })
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_read_sanely() {
        assert_eq!(rate(1832.1164), "1832/s");
        assert_eq!(rate(23.456), "23.5/s");
        assert_eq!(rate(0.5), "0.50/s");
    }

    #[test]
    fn thread_and_job_counts_are_checked() {
        assert_eq!(threads(None).unwrap(), cores());
        assert_eq!(threads(Some(1)).unwrap(), 1);
        for bad in [0, 100_000] {
            let err = threads(Some(bad)).unwrap_err().to_string();
            assert!(err.contains(&format!("--threads {bad} is out of range: 1 to {}", cores())), "{err}");
            let err = per_core("--jobs", Some(bad)).unwrap_err().to_string();
            assert!(err.contains(&format!("--jobs {bad} is out of range: 1 to {}", cores())), "{err}");
        }
    }

    #[test]
    fn unwritable_outputs_are_named_before_any_work() {
        let dir = std::env::temp_dir().join(format!("feint-output-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        check_writable("--json", &dir.join("sub/results.json")).unwrap();
        assert!(!dir.join("sub/results.json.partial").exists());
        let err = check_writable("--json", &dir).unwrap_err().to_string();
        assert!(err.contains(&format!("--json {}", dir.display())) && err.contains("directory"), "{err}");
        let file = dir.join("file");
        std::fs::write(&file, b"x").unwrap();
        let err = check_writable("--episodes-out", &file.join("below.csv")).unwrap_err().to_string();
        assert!(err.contains("--episodes-out") && err.contains("below.csv"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
