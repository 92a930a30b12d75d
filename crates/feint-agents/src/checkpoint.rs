//! The checkpoint format of a run directory, its one home: the file names,
//! the format number, what every reader finds in the description
//! (`checkpoint.json`: [`RunInfo`], the tensors file it names) and the two
//! operations, [`write`] and [`read`]. Format 2 is one unit of two files that
//! name each other: `checkpoint-UPDATE.safetensors`, which holds the update
//! it was taken after (`checkpoint.update`), and `checkpoint.json`, which
//! names that file with its SHA-256. The tensors are written first and the
//! description last, so its rename is the commit; only then are older tensors
//! files removed, and [`read`] refuses a pair that does not belong together.
//! Format 1 (`checkpoint.safetensors`, named by nothing) is read unchecked.
//! What goes into a checkpoint is its writer's: the trainer's state
//! (`feint_ppo::checkpoint`), of which the players read the policy
//! ([`crate::trained`], `run:DIR`).

use crate::tensors::{TensorError, Tensors};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The checkpoint's description: from format 2 on it names its tensors file.
pub const META: &str = "checkpoint.json";
/// Format 1's tensors file.
pub const LEGACY_TENSORS: &str = "checkpoint.safetensors";
/// The newest checkpoint format this feint reads and writes (it reads 1 on).
pub const FORMAT: u32 = 2;

/// The tensors file of the format-2 checkpoint taken after update `update`.
pub fn tensors_file(update: usize) -> String {
    format!("checkpoint-{update:08}.safetensors")
}

/// Whether `name` is one of a checkpoint's files (or a write of one cut short).
pub fn is_checkpoint_file(name: &str) -> bool {
    name.starts_with("checkpoint") && [".json", ".safetensors", ".partial"].iter().any(|ext| name.ends_with(ext))
}

/// SHA-256 of `bytes`, lower-case hex.
fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().fold(String::with_capacity(64), |mut s, b| {
        s.push_str(&format!("{b:02x}"));
        s
    })
}

/// What is trained against what (the description's `run`), recorded so a
/// checkpoint is self-describing (and a resume with other players is
/// refused, naming them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub game: String,
    /// The fixed players of the other seat: an attack's victim, or a
    /// retraining's mix with its weights (`A=0.5 + B=0.5`). Runs before the
    /// name was true call it `victim`.
    #[serde(alias = "victim")]
    pub opponents: String,
    /// The seat trained: an attack's adversary, a retrained victim's own
    /// seat (which `run:DIR` plays). Runs before the name was true call it
    /// `adversary_seat`.
    #[serde(alias = "adversary_seat")]
    pub trained_seat: usize,
    pub physics: String,
    /// What the trained seat started from: a retrained zoo victim's player
    /// (`zoo:1`); absent for a fresh network (every run before retraining).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    /// An external game's name, from its hello: its identity apart from the
    /// command line (which may choose the game's own victim), so `run:DIR`
    /// plays in any external game of that name. Absent for built-in games.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub game_name: Option<String>,
}

/// The tensors file a checkpoint description names (its `tensors`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TensorsFile {
    pub file: String,
    pub sha256: String,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "{dir} holds no checkpoint ({META} is missing)\n  fix: point at the --out directory of a `feint attack` run that has finished at least one update"
    )]
    NoCheckpoint { dir: PathBuf },
    #[error("{file} is not a valid checkpoint description: {reason}\n  fix: restore it, or retrain")]
    BadMeta { file: PathBuf, reason: String },
    #[error(
        "{tensors} does not belong to {meta} ({reason}): the checkpoint is inconsistent\n  fix: restore both files from a backup, or retrain"
    )]
    Mismatch { meta: PathBuf, tensors: PathBuf, reason: String },
    #[error(transparent)]
    Tensors(#[from] TensorError),
    #[error("{0}\n  fix: check that you may write there (permissions, free space), or choose another folder")]
    Write(std::io::Error),
}

/// What a run's policy was trained for (the checkpoint's `run.game` and
/// `run.trained_seat`, `run.adversary_seat` in runs from before that name).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedFor {
    pub game: String,
    pub seat: usize,
    /// An external game's name from its hello (`run.game_name`), if recorded.
    pub game_name: Option<String>,
}

impl TrainedFor {
    /// Reads it from a run directory's checkpoint description.
    pub fn read(dir: &Path) -> Result<TrainedFor, RunError> {
        let (meta_file, value) = read_meta(dir)?;
        let run = &value["run"];
        let seat = run["trained_seat"].as_u64().or_else(|| run["adversary_seat"].as_u64());
        match (run["game"].as_str(), seat) {
            (Some(game), Some(seat @ 0..=1)) => Ok(TrainedFor {
                game: game.to_string(),
                seat: seat as usize,
                game_name: run["game_name"].as_str().map(String::from),
            }),
            _ => Err(RunError::BadMeta {
                file: meta_file,
                reason: "no `run.game` and `run.trained_seat` (0 or 1) entries".into(),
            }),
        }
    }
}

/// A run directory's `checkpoint.json`, parsed: its path and contents.
fn read_meta(dir: &Path) -> Result<(PathBuf, serde_json::Value), RunError> {
    let meta_file = dir.join(META);
    let text = std::fs::read_to_string(&meta_file).map_err(|_| RunError::NoCheckpoint { dir: dir.to_path_buf() })?;
    let value = serde_json::from_str(&text)
        .map_err(|e| RunError::BadMeta { file: meta_file.clone(), reason: e.to_string() })?;
    Ok((meta_file, value))
}

/// Writes the checkpoint taken after update `update` into `dir`: `tensors`
/// (with `checkpoint.update` added) first, then the description `describe`
/// makes for the tensors file it is given (pretty JSON), each through
/// `write` (an atomic write; tests inject failures there); then, committed,
/// removes the tensors files of earlier checkpoints and of killed writes.
pub fn write<M: Serialize>(
    dir: &Path,
    update: usize,
    mut tensors: Tensors,
    describe: impl FnOnce(TensorsFile) -> M,
    write: &mut dyn FnMut(&Path, &[u8]) -> std::io::Result<()>,
) -> std::io::Result<()> {
    tensors.put_f64("checkpoint.update", &[update as f64]);
    let bytes = tensors.to_bytes();
    let file = tensors_file(update);
    let meta = describe(TensorsFile { file: file.clone(), sha256: sha256_hex(&bytes) });
    let mut json = serde_json::to_string_pretty(&meta)?;
    json.push('\n');
    for (name, content) in [(file.as_str(), &bytes[..]), (META, json.as_bytes())] {
        let path = dir.join(name);
        write(&path, content)
            .map_err(|e| std::io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display())))?;
    }
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let stale = name.starts_with("checkpoint")
            && (name.ends_with(".safetensors") || name.ends_with(".safetensors.partial"))
            && name != file;
        if stale {
            std::fs::remove_file(&path)?;
        }
    }
    Ok(())
}

/// The description entry of an exported policy ([`Export`]): where it came from.
pub const EXPORTED: &str = "exported";

/// The description entries that only a resumed training reads: each
/// training game's snapshot, the RNG state, Adam's step counts.
const TRAINING_STATE: [&str; 3] = ["envs", "rng", "adam_steps"];

/// Whether a checkpoint's tensor is one a player reads ([`crate::trained`]):
/// the policy network and its observation filter.
fn played(name: &str) -> bool {
    name.starts_with("policy.") || name.starts_with("obs_rms.")
}

/// The policy of a run's latest checkpoint as a format-2 checkpoint of its
/// own ([`Export::of`], then [`Export::write`]): the tensors a player reads
/// (the policy and its observation filter) and the description without the
/// training state (no games, RNG, value networks' or optimizer's state), with
/// `exported` naming the tensors file and update it came from. It plays as
/// `run:OUT` exactly as the run does, at a tenth of the size; training
/// cannot resume from it.
#[derive(Debug, Clone)]
pub struct Export {
    pub update: usize,
    description: serde_json::Value,
    tensors: Tensors,
    /// The size of the run's checkpoint (description and tensors), in bytes.
    pub run_bytes: u64,
}

fn size(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

impl Export {
    /// Reads `dir`'s latest checkpoint (with [`read`]'s checks) and keeps what a player needs.
    pub fn of(dir: &Path) -> Result<Export, RunError> {
        let (mut description, mut tensors) = read(dir)?;
        let bad = |reason: &str| RunError::BadMeta { file: dir.join(META), reason: reason.into() };
        let update = description.get("update").and_then(|u| u.as_u64()).ok_or_else(|| bad("no `update`"))? as usize;
        if description.get("policy").is_none() {
            return Err(bad("no `policy` entry"));
        }
        let from = description.get("tensors").cloned().unwrap_or_else(|| serde_json::json!({ "file": LEGACY_TENSORS }));
        let run_bytes = size(&dir.join(META)) + size(&dir.join(from["file"].as_str().unwrap_or(LEGACY_TENSORS)));
        let object = description.as_object_mut().ok_or_else(|| bad("not a JSON object"))?;
        for key in TRAINING_STATE {
            object.remove(key);
        }
        object.insert("format".into(), FORMAT.into());
        object.insert(EXPORTED.into(), serde_json::json!({ "from": from, "update": update }));
        tensors.retain(played);
        Ok(Export { update, description, tensors, run_bytes })
    }

    /// Writes it into `out` through `write`; returns the bytes written.
    pub fn write(
        self,
        out: &Path,
        write: &mut dyn FnMut(&Path, &[u8]) -> std::io::Result<()>,
    ) -> Result<u64, RunError> {
        let Export { update, mut description, tensors, .. } = self;
        let describe = |file| {
            description["tensors"] = serde_json::to_value(file).expect("a tensors file is JSON");
            description
        };
        self::write(out, update, tensors, describe, write).map_err(RunError::Write)?;
        Ok(size(&out.join(META)) + size(&out.join(tensors_file(update))))
    }
}

/// The latest checkpoint of a run directory: its description and its
/// tensors, checked to belong together. From format 2 on the description
/// names its tensors file and that file's SHA-256, and the file holds the
/// update it was taken after (`checkpoint.update`); a format-1 checkpoint
/// (`checkpoint.safetensors`, which names nothing) is read unchecked.
pub fn read(dir: &Path) -> Result<(serde_json::Value, Tensors), RunError> {
    let (meta_file, value) = read_meta(dir)?;
    let bad = |reason: String| RunError::BadMeta { file: meta_file.clone(), reason };
    match value.get("format").and_then(|f| f.as_u64()) {
        Some(f) if (1..=u64::from(FORMAT)).contains(&f) => {}
        f => {
            let f = f.map_or("none".to_string(), |f| f.to_string());
            return Err(bad(format!(
                "its checkpoint format is {f}; this feint reads formats 1 to {FORMAT} (did a newer \
                 feint write it? then play it with that one)"
            )));
        }
    }
    let Some(named) = value.get("tensors") else {
        return Ok((value, Tensors::load(&dir.join(LEGACY_TENSORS))?));
    };
    let field = |key: &str| named.get(key).and_then(|v| v.as_str()).ok_or_else(|| bad(format!("no `tensors.{key}`")));
    let (file, sha256) = (field("file")?, field("sha256")?);
    let update = match value.get("update") {
        None => return Err(bad("no `update`".into())),
        Some(u) => u
            .as_u64()
            .filter(|&u| usize::try_from(u).is_ok())
            .ok_or_else(|| bad(format!("`update` is {u}, not a count of updates (a whole number from 0)")))?,
    };
    if file != tensors_file(update as usize) {
        return Err(bad(format!("update {update} names tensors file {file}")));
    }
    let path = dir.join(file);
    let mismatch = |reason: String| RunError::Mismatch { meta: meta_file.clone(), tensors: path.clone(), reason };
    let bytes = std::fs::read(&path).map_err(|source| TensorError::Io { file: path.clone(), source })?;
    let actual = sha256_hex(&bytes);
    if actual != sha256 {
        return Err(mismatch(format!("its sha256 is {actual}, the description expects {sha256}")));
    }
    let tensors = Tensors::from_bytes(&bytes, &path)?;
    let saved = tensors.f64("checkpoint.update", Some(1))?[0];
    if saved != update as f64 {
        return Err(mismatch(format!("it was taken after update {saved}, the description after {update}")));
    }
    Ok((value, tensors))
}
