//! The trained adversary's policy for continuous actions: a diagonal
//! Gaussian whose mean is an MLP of the normalized observation and whose
//! log-std is a free parameter vector (as in CleanRL's
//! `ppo_continuous_action`). Every policy kind is saved inside a checkpoint
//! ([`crate::checkpoint`]) and plays in matches as `run:DIR` (see
//! [`crate::trained`]).

use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use feint_nn::Mlp;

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
        self.obs_rms.save_into(t, "obs_rms");
    }

    /// The policy `save_into` wrote, its mean network of `layers` (observation first).
    pub fn load_from(t: &Tensors, layers: &[usize], clip_obs: f32) -> Result<GaussianPolicy, TensorError> {
        let obs = layers[0];
        let act = *layers.last().expect("at least one layer");
        let n = Mlp::param_count(layers);
        Ok(GaussianPolicy {
            mean: Mlp::from_params(layers, t.f32("policy.mean", Some(n))?.to_vec()),
            logstd: t.f32("policy.logstd", Some(act))?.to_vec(),
            obs_rms: RunningMeanStd::load_checked(t, "obs_rms", obs)?,
            clip_obs,
        })
    }
}
