//! A trained policy, whichever kind the run asked for: [`TrainedPolicy`] is
//! the enum of the kinds (the diagonal Gaussian for continuous actions, the
//! categorical for discrete ones, a zoo MLP being fine-tuned; more kinds
//! join it as variants), with what the learner and the players need of
//! every kind: sizes, its MLP, the observation normalizer and how it
//! normalizes, saving into and loading from a checkpoint, and drawing an
//! action with its log-probability.
//! [`Trained`] plays one in matches (`run:DIR`).

use crate::agent::{Agent, Policy};
use crate::categorical::{self, CategoricalPolicy};
use crate::gaussian::{GaussianPolicy, PolicyKind, PolicyMeta, RunError, read_checkpoint};
use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use crate::zoo_mlp::ZooMlpPolicy;
use feint_nn::Mlp;
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};
use std::path::Path;
use std::sync::Arc;

/// log √(2π).
pub const LOG_SQRT_2PI: f32 = 0.918_938_5;

/// A trained policy of one of the kinds.
#[derive(Debug, Clone)]
pub enum TrainedPolicy {
    Gaussian(GaussianPolicy),
    Categorical(CategoricalPolicy),
    ZooMlp(ZooMlpPolicy),
}

impl TrainedPolicy {
    pub fn kind(&self) -> PolicyKind {
        match self {
            TrainedPolicy::Gaussian(_) => PolicyKind::Gaussian,
            TrainedPolicy::Categorical(_) => PolicyKind::Categorical,
            TrainedPolicy::ZooMlp(_) => PolicyKind::ZooMlp,
        }
    }

    pub fn obs_dim(&self) -> usize {
        self.net().layer_sizes()[0]
    }

    /// Length of the action slice: the Gaussian's dimension, 1 for a categorical.
    pub fn act_dim(&self) -> usize {
        match self {
            TrainedPolicy::Gaussian(p) => p.act_dim(),
            TrainedPolicy::ZooMlp(p) => p.act_dim(),
            TrainedPolicy::Categorical(_) => 1,
        }
    }

    /// The network's output size: the Gaussian's mean, the categorical's logits.
    pub fn out_dim(&self) -> usize {
        *self.net().layer_sizes().last().expect("at least one layer")
    }

    /// The MLP: the Gaussian's (or zoo MLP's) mean, the categorical's logits.
    pub fn net(&self) -> &Mlp {
        match self {
            TrainedPolicy::Gaussian(p) => &p.mean,
            TrainedPolicy::ZooMlp(p) => &p.mean,
            TrainedPolicy::Categorical(p) => &p.logits,
        }
    }

    pub fn net_mut(&mut self) -> &mut Mlp {
        match self {
            TrainedPolicy::Gaussian(p) => &mut p.mean,
            TrainedPolicy::ZooMlp(p) => &mut p.mean,
            TrainedPolicy::Categorical(p) => &mut p.logits,
        }
    }

    /// The Gaussian's (or zoo MLP's) log-stds (empty for a categorical).
    pub fn logstd(&self) -> &[f32] {
        match self {
            TrainedPolicy::Gaussian(p) => &p.logstd,
            TrainedPolicy::ZooMlp(p) => &p.logstd,
            TrainedPolicy::Categorical(_) => &[],
        }
    }

    pub fn logstd_mut(&mut self) -> &mut [f32] {
        match self {
            TrainedPolicy::Gaussian(p) => &mut p.logstd,
            TrainedPolicy::ZooMlp(p) => &mut p.logstd,
            TrainedPolicy::Categorical(_) => &mut [],
        }
    }

    /// The observation statistics (a zoo MLP's: its filter).
    pub fn obs_rms(&self) -> &RunningMeanStd {
        match self {
            TrainedPolicy::Gaussian(p) => &p.obs_rms,
            TrainedPolicy::Categorical(p) => &p.obs_rms,
            TrainedPolicy::ZooMlp(p) => &p.filter,
        }
    }

    pub fn obs_rms_mut(&mut self) -> &mut RunningMeanStd {
        match self {
            TrainedPolicy::Gaussian(p) => &mut p.obs_rms,
            TrainedPolicy::Categorical(p) => &mut p.obs_rms,
            TrainedPolicy::ZooMlp(p) => &mut p.filter,
        }
    }

    /// Bound of the normalized observation.
    pub fn clip_obs(&self) -> f32 {
        match self {
            TrainedPolicy::Gaussian(p) => p.clip_obs,
            TrainedPolicy::Categorical(p) => p.clip_obs,
            TrainedPolicy::ZooMlp(_) => crate::zoo::ZOO_OBS_CLIP,
        }
    }

    /// Normalizes raw observations (rows of `xs`) in place, as this kind
    /// does: `VecNormalize`'s `(x - mean) / sqrt(var + 1e-8)`, or the zoo's
    /// filter formula for a zoo MLP; clipped to ±[`clip_obs`](Self::clip_obs).
    pub fn normalize(&self, xs: &mut [f32]) {
        match self {
            TrainedPolicy::ZooMlp(p) => p.normalize(xs),
            _ => self.obs_rms().normalize(xs, self.clip_obs()),
        }
    }

    pub fn meta(&self) -> PolicyMeta {
        PolicyMeta { layers: self.net().layer_sizes().to_vec(), clip_obs: self.clip_obs(), kind: self.kind() }
    }

    pub fn save_into(&self, t: &mut Tensors) {
        match self {
            TrainedPolicy::Gaussian(p) => p.save_into(t),
            TrainedPolicy::Categorical(p) => p.save_into(t),
            TrainedPolicy::ZooMlp(p) => p.save_into(t),
        }
    }

    pub fn load_from(t: &Tensors, meta: &PolicyMeta) -> Result<TrainedPolicy, TensorError> {
        Ok(match meta.kind {
            PolicyKind::Gaussian => TrainedPolicy::Gaussian(GaussianPolicy::load_from(t, meta)?),
            PolicyKind::Categorical => {
                TrainedPolicy::Categorical(CategoricalPolicy::load_from(t, &meta.layers, meta.clip_obs)?)
            }
            PolicyKind::ZooMlp => TrainedPolicy::ZooMlp(ZooMlpPolicy::load_from(t, &meta.layers)?),
        })
    }

    /// Loads the latest checkpoint's policy from a run directory.
    pub fn load_run(dir: &Path) -> Result<TrainedPolicy, RunError> {
        let (value, tensors) = read_checkpoint(dir)?;
        let bad = |reason: String| RunError::BadMeta { file: dir.join(crate::gaussian::CHECKPOINT_META), reason };
        let meta: PolicyMeta =
            serde_json::from_value(value.get("policy").cloned().ok_or_else(|| bad("no `policy` entry".into()))?)
                .map_err(|e| bad(e.to_string()))?;
        if meta.layers.len() < 2 {
            return Err(bad("the policy needs at least an input and an output layer".into()));
        }
        Ok(TrainedPolicy::load_from(&tensors, &meta)?)
    }

    /// Draws an action for the normalized observation `obs` into `action`
    /// (length [`Self::act_dim`]) and returns its log-probability; `net_out`
    /// (length [`Self::out_dim`]) and `scratch` are the network's buffers.
    /// The Gaussian takes one standard normal per dimension from `rng`, the
    /// categorical one uniform; `deterministic` takes the mean / the most
    /// likely allowed action (log-probability then meaningless).
    #[allow(clippy::too_many_arguments)]
    pub fn sample(
        &self,
        obs: &[f32],
        mask: Option<&[bool]>,
        deterministic: bool,
        rng: &mut dyn RngCore,
        scratch: &mut [f32],
        net_out: &mut [f32],
        action: &mut [f32],
    ) -> f32 {
        self.net().forward_into(obs, 1, scratch, net_out);
        match self {
            TrainedPolicy::Gaussian(_) | TrainedPolicy::ZooMlp(_) => {
                if deterministic {
                    action.copy_from_slice(net_out);
                    return 0.0;
                }
                let logstd = self.logstd();
                let mut logp: f32 = logstd.iter().map(|l| -l - LOG_SQRT_2PI).sum();
                for j in 0..action.len() {
                    let z: f32 = StandardNormal.sample(rng);
                    logp -= 0.5 * z * z;
                    action[j] = net_out[j] + logstd[j].exp() * z;
                }
                logp
            }
            TrainedPolicy::Categorical(_) => {
                let logits = net_out.to_vec();
                categorical::log_softmax(&logits, mask, net_out);
                let a = categorical::sample(net_out, deterministic, rng);
                action[0] = a as f32;
                net_out[a]
            }
        }
    }
}

/// A trained policy bound to a label, playable in matches.
pub struct Trained {
    pub label: String,
    pub policy: Arc<TrainedPolicy>,
}

struct TrainedAgent {
    policy: Arc<TrainedPolicy>,
    x: Vec<f32>,
    scratch: Vec<f32>,
    out: Vec<f32>,
    deterministic: bool,
}

impl Agent for TrainedAgent {
    fn reset(&mut self) {}

    fn save_state(&self) -> Option<Vec<u8>> {
        Some(Vec::new())
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        crate::agent::load_stateless(state)
    }

    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        self.act_masked(obs, None, rng, out);
    }

    fn act_masked(&mut self, obs: &[f32], mask: Option<&[bool]>, rng: &mut dyn RngCore, out: &mut [f32]) {
        let p = &self.policy;
        self.x.copy_from_slice(obs);
        p.normalize(&mut self.x);
        p.sample(&self.x, mask, self.deterministic, rng, &mut self.scratch, &mut self.out, out);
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
            scratch: vec![0.0; p.net().scratch_len(1)],
            out: vec![0.0; p.out_dim()],
            deterministic,
        })
    }
}
