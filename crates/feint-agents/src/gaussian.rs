//! The trained adversary's policy for continuous actions: a diagonal
//! Gaussian whose mean is an MLP of the normalized observation and whose
//! log-std is a free parameter vector (as in CleanRL's
//! `ppo_continuous_action`); and the run directory's checkpoint as the
//! players read it (`read_checkpoint`, the one reader of checkpoint files,
//! [`TrainedFor`], [`PolicyMeta`]). Every policy kind is saved inside a
//! checkpoint and plays in matches as `run:DIR` (see [`crate::trained`]).

use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use feint_nn::Mlp;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File names inside a run directory: the checkpoint's description, which
/// (from format 2 on) names its tensors file, and format 1's tensors file.
pub const CHECKPOINT_META: &str = "checkpoint.json";
pub const CHECKPOINT_TENSORS: &str = "checkpoint.safetensors";
/// The newest checkpoint format this feint reads and writes (it reads 1 on).
pub const CHECKPOINT_FORMAT: u32 = 2;

/// The tensors file of the format-2 checkpoint taken after update `update`.
pub fn checkpoint_tensors_file(update: usize) -> String {
    format!("checkpoint-{update:08}.safetensors")
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().fold(String::with_capacity(64), |mut s, b| {
        s.push_str(&format!("{b:02x}"));
        s
    })
}

/// The policy's shape, stored in the checkpoint's JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyMeta {
    /// Layer sizes of the network (the Gaussian's mean, the categorical's
    /// logits), observation first.
    pub layers: Vec<usize>,
    pub clip_obs: f32,
    /// Absent in checkpoints from before discrete actions: Gaussian.
    #[serde(default)]
    pub kind: PolicyKind,
}

/// The kinds of trained policy, chosen from the game's action space.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// Diagonal Gaussian, for a box of continuous actions.
    #[default]
    Gaussian,
    /// Categorical with an optional action mask, for discrete actions.
    Categorical,
    /// A zoo MLP being fine-tuned (retraining a victim): a diagonal Gaussian
    /// in the zoo's architecture, with the zoo's observation filter.
    ZooMlp,
    /// A zoo LSTM being fine-tuned: the same, with the zoo's recurrent
    /// policy branch (`layers` are `[obs, hidden, act]`).
    ZooLstm,
}

impl PolicyKind {
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Gaussian => "gaussian",
            PolicyKind::Categorical => "categorical",
            PolicyKind::ZooMlp => "zoo MLP",
            PolicyKind::ZooLstm => "zoo LSTM",
        }
    }
}

pub(crate) fn put_obs_rms(t: &mut Tensors, r: &RunningMeanStd) {
    t.put_f64("obs_rms.mean", &r.mean);
    t.put_f64("obs_rms.var", &r.var);
    t.put_f64("obs_rms.count", &[r.count]);
}

pub(crate) fn get_obs_rms(t: &Tensors, obs: usize) -> Result<RunningMeanStd, TensorError> {
    Ok(RunningMeanStd {
        mean: t.f64("obs_rms.mean", Some(obs))?.to_vec(),
        var: t.f64("obs_rms.var", Some(obs))?.to_vec(),
        count: t.f64("obs_rms.count", Some(1))?[0],
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "{dir} holds no checkpoint ({CHECKPOINT_META} is missing)\n  fix: point at the --out directory of a `feint attack` run that has finished at least one update"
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
    let meta_file = dir.join(CHECKPOINT_META);
    let text = std::fs::read_to_string(&meta_file).map_err(|_| RunError::NoCheckpoint { dir: dir.to_path_buf() })?;
    let value = serde_json::from_str(&text)
        .map_err(|e| RunError::BadMeta { file: meta_file.clone(), reason: e.to_string() })?;
    Ok((meta_file, value))
}

/// Diagonal-Gaussian MLP policy with its (frozen at play time) observation normalizer.
#[derive(Debug, Clone)]
pub struct GaussianPolicy {
    pub mean: Mlp,
    pub logstd: Vec<f32>,
    pub obs_rms: RunningMeanStd,
    pub clip_obs: f32,
}

impl GaussianPolicy {
    pub fn obs_dim(&self) -> usize {
        self.mean.layer_sizes()[0]
    }

    pub fn act_dim(&self) -> usize {
        self.logstd.len()
    }

    /// Adds this policy's tensors to `t` (names `policy.*`, `obs_rms.*`).
    pub fn save_into(&self, t: &mut Tensors) {
        t.put_f32("policy.mean", self.mean.params());
        t.put_f32("policy.logstd", &self.logstd);
        put_obs_rms(t, &self.obs_rms);
    }

    pub fn load_from(t: &Tensors, meta: &PolicyMeta) -> Result<GaussianPolicy, TensorError> {
        let obs = meta.layers[0];
        let act = *meta.layers.last().expect("at least one layer");
        let n = Mlp::param_count(&meta.layers);
        Ok(GaussianPolicy {
            mean: Mlp::from_params(&meta.layers, t.f32("policy.mean", Some(n))?.to_vec()),
            logstd: t.f32("policy.logstd", Some(act))?.to_vec(),
            obs_rms: get_obs_rms(t, obs)?,
            clip_obs: meta.clip_obs,
        })
    }
}

/// The latest checkpoint of a run directory: its description and its
/// tensors, checked to belong together. From format 2 on the description
/// names its tensors file and that file's SHA-256, and the file holds the
/// update it was taken after (`checkpoint.update`); a format-1 checkpoint
/// (`checkpoint.safetensors`, which names nothing) is read unchecked.
pub fn read_checkpoint(dir: &Path) -> Result<(serde_json::Value, Tensors), RunError> {
    let meta_file = dir.join(CHECKPOINT_META);
    let text = std::fs::read_to_string(&meta_file).map_err(|_| RunError::NoCheckpoint { dir: dir.to_path_buf() })?;
    let bad = |reason: String| RunError::BadMeta { file: meta_file.clone(), reason };
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    match value.get("format").and_then(|f| f.as_u64()) {
        Some(f) if (1..=u64::from(CHECKPOINT_FORMAT)).contains(&f) => {}
        f => {
            let f = f.map_or("none".to_string(), |f| f.to_string());
            return Err(bad(format!(
                "its checkpoint format is {f}; this feint reads formats 1 to {CHECKPOINT_FORMAT} (did a newer \
                 feint write it? then play it with that one)"
            )));
        }
    }
    let Some(named) = value.get("tensors") else {
        return Ok((value, Tensors::load(&dir.join(CHECKPOINT_TENSORS))?));
    };
    let field = |key: &str| named.get(key).and_then(|v| v.as_str()).ok_or_else(|| bad(format!("no `tensors.{key}`")));
    let (file, sha256) = (field("file")?, field("sha256")?);
    let update = value.get("update").and_then(|u| u.as_u64()).ok_or_else(|| bad("no `update`".into()))?;
    if file != checkpoint_tensors_file(update as usize) {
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
