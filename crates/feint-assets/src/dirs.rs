//! Folders feint writes into (run folders, experiment folders): a marker file
//! says feint made the folder, so a non-empty folder without one is refused
//! rather than overwritten, and an OS file lock (released when the process
//! dies) keeps a second process from writing the same folder at once.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file inside a claimed folder; it holds the writer's pid.
pub const LOCK_FILE: &str = ".feint.lock";

#[derive(Debug, thiserror::Error)]
pub enum DirError {
    #[error(
        "{dir} is not empty and was not made by feint (it has no {marker}), so feint will not write into it\n  \
         fix: choose a new or empty folder for --out"
    )]
    Foreign { dir: PathBuf, marker: &'static str },
    #[error(
        "{dir} is {what} that feint made, not {wanted}, so feint will not write into it\n  fix: choose a new or empty \
         folder for --out (e.g. a folder inside it, or beside it)"
    )]
    Other { dir: PathBuf, what: &'static str, wanted: &'static str },
    #[error(
        "{dir} is being written by another feint process (pid {pid})\n  fix: wait for it to finish, stop it, or \
         choose another folder"
    )]
    Locked { dir: PathBuf, pid: String },
    #[error("{dir} exists and is not a folder\n  fix: choose a folder path for --out")]
    NotADir { dir: PathBuf },
    #[error(
        "cannot use {path}: {source}\n  fix: check that you may write there (permissions, free space), or choose \
         another folder"
    )]
    Io { path: PathBuf, source: std::io::Error },
}

/// A folder this process holds the write lock of, until it is dropped.
#[derive(Debug)]
pub struct ClaimedDir {
    dir: PathBuf,
    _lock: File,
}

impl ClaimedDir {
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

/// The folders feint makes, by their marker: what each is.
pub const KINDS: [(&str, &str); 5] = [
    (".feint-run", "a run folder (of `feint attack`, `feint retrain` or an experiment)"),
    (".feint-policy", "an exported policy (of `feint export`)"),
    (".feint-experiment", "an experiment folder (of `feint experiment`)"),
    (".feint-analysis", "an analysis folder (of `feint analyze`)"),
    (".feint-report", "a report folder (of `feint report`)"),
];

fn kind_of(marker: &str) -> &'static str {
    KINDS.iter().find(|(m, _)| *m == marker).map_or("a folder of this kind", |(_, what)| what)
}

/// Whether `dir` was made by feint with this `marker`.
pub fn is_marked(dir: &Path, marker: &str) -> bool {
    dir.join(marker).is_file()
}

/// Claims `dir` for writing: creates it if missing, refuses a non-empty folder
/// without `marker` (feint did not make it) and a folder another process
/// holds, then writes the marker and this process's pid.
pub fn claim(dir: &Path, marker: &'static str) -> Result<ClaimedDir, DirError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DirError::Io { path, source }
    };
    if dir.exists() && !dir.is_dir() {
        return Err(DirError::NotADir { dir: dir.to_path_buf() });
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    if !is_marked(dir, marker) && std::fs::read_dir(dir).map_err(io(dir))?.next().is_some() {
        // A folder feint made for something else is named as what it is.
        if let Some((_, what)) = KINDS.iter().find(|(m, _)| *m != marker && is_marked(dir, m)) {
            return Err(DirError::Other { dir: dir.to_path_buf(), what, wanted: kind_of(marker) });
        }
        return Err(DirError::Foreign { dir: dir.to_path_buf(), marker });
    }
    let lock_path = dir.join(LOCK_FILE);
    let mut lock = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&lock_path)
        .map_err(io(&lock_path))?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut pid = String::new();
            lock.read_to_string(&mut pid).map_err(io(&lock_path))?;
            let pid = if pid.trim().is_empty() { "unknown".into() } else { pid.trim().to_string() };
            return Err(DirError::Locked { dir: dir.to_path_buf(), pid });
        }
        Err(TryLockError::Error(e)) => return Err(DirError::Io { path: lock_path, source: e }),
    }
    lock.set_len(0).map_err(io(&lock_path))?;
    lock.rewind().map_err(io(&lock_path))?;
    write!(lock, "{}", std::process::id()).map_err(io(&lock_path))?;
    lock.flush().map_err(io(&lock_path))?;
    if !is_marked(dir, marker) {
        crate::write_atomic(&dir.join(marker), b"made by feint; do not delete\n").map_err(io(dir))?;
    }
    Ok(ClaimedDir { dir: dir.to_path_buf(), _lock: lock })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("feint-dirs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// issue 33: `--out` naming a folder feint made for something else (a
    /// report into an experiment folder) says what it is, not "not made by feint".
    #[test]
    fn a_folder_feint_made_for_something_else_is_named_as_such() {
        let dir = scratch("other-kind");
        drop(claim(&dir, ".feint-experiment").unwrap());
        let err = claim(&dir, ".feint-report").unwrap_err().to_string();
        assert!(
            err.contains("is an experiment folder (of `feint experiment`) that feint made, not a report folder"),
            "{err}"
        );
        assert!(!err.contains("not made by feint") && err.contains("fix: choose a new or empty folder"), "{err}");
        let err = claim(&dir, ".feint-analysis").unwrap_err().to_string();
        assert!(err.contains("not an analysis folder (of `feint analyze`)"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_claimed_folder_refuses_a_second_writer_until_released() {
        let dir = scratch("lock");
        let held = claim(&dir, ".feint-test").unwrap();
        let err = claim(&dir, ".feint-test").unwrap_err();
        assert!(matches!(&err, DirError::Locked { pid, .. } if *pid == std::process::id().to_string()), "{err}");
        assert!(err.to_string().contains(&format!("pid {}", std::process::id())), "{err}");
        drop(held);
        claim(&dir, ".feint-test").unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_foreign_folder_is_refused_and_left_alone() {
        let dir = scratch("foreign");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        let err = claim(&dir, ".feint-test").unwrap_err();
        assert!(matches!(err, DirError::Foreign { .. }), "{err}");
        assert!(err.to_string().contains(&dir.display().to_string()), "{err}");
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["notes.txt"]);
        // An empty folder, or one feint made, is fine.
        let empty = scratch("empty");
        std::fs::create_dir_all(&empty).unwrap();
        drop(claim(&empty, ".feint-test").unwrap());
        std::fs::write(empty.join("metrics.csv"), "x").unwrap();
        drop(claim(&empty, ".feint-test").unwrap());
        let file = empty.join("metrics.csv");
        assert!(matches!(claim(&file, ".feint-test"), Err(DirError::NotADir { .. })));
        // A folder that cannot be made says so, and what to do.
        let err = claim(&file.join("below"), ".feint-test").unwrap_err();
        assert!(matches!(err, DirError::Io { .. }) && err.to_string().contains("\n  fix: "), "{err}");
        for d in [dir, empty] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
