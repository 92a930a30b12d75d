//! The trained adversary's policy: a diagonal Gaussian whose mean is an MLP
//! of the normalized observation and whose log-std is a free parameter
//! vector (as in CleanRL's `ppo_continuous_action`). It is saved inside a run
//! directory's checkpoint and plays in matches as `run:DIR`.

use crate::agent::{Agent, Policy};
use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use feint_nn::Mlp;
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// File names inside a run directory.
pub const CHECKPOINT_TENSORS: &str = "checkpoint.safetensors";
pub const CHECKPOINT_META: &str = "checkpoint.json";

/// The policy's shape, stored in the checkpoint's JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyMeta {
    /// Layer sizes of the mean network, observation first.
    pub layers: Vec<usize>,
    pub clip_obs: f32,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "{dir} holds no checkpoint ({CHECKPOINT_META} is missing)\n  fix: point at the --out directory of a `feint attack` run that has finished at least one update"
    )]
    NoCheckpoint { dir: PathBuf },
    #[error("{file} is not a valid checkpoint description: {reason}\n  fix: restore it, or retrain")]
    BadMeta { file: PathBuf, reason: String },
    #[error(transparent)]
    Tensors(#[from] TensorError),
}

/// What a run's policy was trained for (the checkpoint's `run.game` and
/// `run.adversary_seat`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedFor {
    pub game: String,
    pub seat: usize,
}

impl TrainedFor {
    /// Reads it from a run directory's checkpoint description.
    pub fn read(dir: &Path) -> Result<TrainedFor, RunError> {
        let (meta_file, value) = read_meta(dir)?;
        let run = &value["run"];
        match (run["game"].as_str(), run["adversary_seat"].as_u64()) {
            (Some(game), Some(seat @ 0..=1)) => Ok(TrainedFor { game: game.to_string(), seat: seat as usize }),
            _ => Err(RunError::BadMeta {
                file: meta_file,
                reason: "no `run.game` and `run.adversary_seat` (0 or 1) entries".into(),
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

    pub fn meta(&self) -> PolicyMeta {
        PolicyMeta { layers: self.mean.layer_sizes().to_vec(), clip_obs: self.clip_obs }
    }

    /// Adds this policy's tensors to `t` (names `policy.*`, `obs_rms.*`).
    pub fn save_into(&self, t: &mut Tensors) {
        t.put_f32("policy.mean", self.mean.params());
        t.put_f32("policy.logstd", &self.logstd);
        t.put_f64("obs_rms.mean", &self.obs_rms.mean);
        t.put_f64("obs_rms.var", &self.obs_rms.var);
        t.put_f64("obs_rms.count", &[self.obs_rms.count]);
    }

    pub fn load_from(t: &Tensors, meta: &PolicyMeta) -> Result<GaussianPolicy, TensorError> {
        let obs = meta.layers[0];
        let act = *meta.layers.last().expect("at least one layer");
        let n = Mlp::param_count(&meta.layers);
        Ok(GaussianPolicy {
            mean: Mlp::from_params(&meta.layers, t.f32("policy.mean", Some(n))?.to_vec()),
            logstd: t.f32("policy.logstd", Some(act))?.to_vec(),
            obs_rms: RunningMeanStd {
                mean: t.f64("obs_rms.mean", Some(obs))?.to_vec(),
                var: t.f64("obs_rms.var", Some(obs))?.to_vec(),
                count: t.f64("obs_rms.count", Some(1))?[0],
            },
            clip_obs: meta.clip_obs,
        })
    }

    /// Loads the latest checkpoint's policy from a run directory.
    pub fn load_run(dir: &Path) -> Result<GaussianPolicy, RunError> {
        let (meta_file, value) = read_meta(dir)?;
        let bad = |reason: String| RunError::BadMeta { file: meta_file.clone(), reason };
        let meta: PolicyMeta =
            serde_json::from_value(value.get("policy").cloned().ok_or_else(|| bad("no `policy` entry".into()))?)
                .map_err(|e| bad(e.to_string()))?;
        if meta.layers.len() < 2 {
            return Err(bad("the policy needs at least an input and an output layer".into()));
        }
        let tensors = Tensors::load(&dir.join(CHECKPOINT_TENSORS))?;
        Ok(GaussianPolicy::load_from(&tensors, &meta)?)
    }
}

/// A trained policy bound to a label, playable in matches.
pub struct Trained {
    pub label: String,
    pub policy: Arc<GaussianPolicy>,
}

struct TrainedAgent {
    policy: Arc<GaussianPolicy>,
    x: Vec<f32>,
    scratch: Vec<f32>,
    deterministic: bool,
}

impl Agent for TrainedAgent {
    fn reset(&mut self) {}

    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        let p = &self.policy;
        self.x.copy_from_slice(obs);
        p.obs_rms.normalize(&mut self.x, p.clip_obs);
        p.mean.forward_into(&self.x, 1, &mut self.scratch, out);
        if !self.deterministic {
            for (a, &ls) in out.iter_mut().zip(&p.logstd) {
                let n: f32 = StandardNormal.sample(rng);
                *a += ls.exp() * n;
            }
        }
    }
}

impl Policy for Trained {
    fn describe(&self) -> String {
        self.label.clone()
    }

    fn agent(&self, deterministic: bool) -> Box<dyn Agent> {
        let p = &self.policy;
        Box::new(TrainedAgent {
            policy: p.clone(),
            x: vec![0.0; p.obs_dim()],
            scratch: vec![0.0; p.mean.scratch_len(1)],
            deterministic,
        })
    }
}
