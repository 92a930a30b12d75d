//! A trained policy, whichever kind the run asked for: [`TrainedPolicy`] is
//! the enum of the kinds (the diagonal Gaussian for continuous actions, the
//! categorical for discrete ones, a zoo MLP or zoo LSTM being fine-tuned;
//! more kinds join it as variants), with what the learner and the players
//! need of every kind: sizes, its network (an MLP, or the zoo LSTM's
//! recurrent one, behind [`feint_nn::Net`]), the observation normalizer and
//! how it normalizes, saving into and loading from a checkpoint, and drawing
//! an action with its log-probability from one game's [`PolicyState`] (the
//! LSTM's memory, carried from step to step). [`Trained`] plays one in
//! matches (`run:DIR`), its memory zeroed at each episode's start.

use crate::agent::{Agent, Policy};
use crate::categorical::{self, CategoricalPolicy};
use crate::checkpoint::{self, RunError};
use crate::gaussian::GaussianPolicy;
use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use crate::zoo_lstm::ZooLstmPolicy;
use crate::zoo_mlp::ZooMlpPolicy;
use feint_nn::Net;
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// log √(2π).
pub const LOG_SQRT_2PI: f32 = 0.918_938_5;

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

/// A trained policy of one of the kinds.
#[derive(Debug, Clone)]
pub enum TrainedPolicy {
    Gaussian(GaussianPolicy),
    Categorical(CategoricalPolicy),
    ZooMlp(ZooMlpPolicy),
    ZooLstm(ZooLstmPolicy),
}

/// One game's acting state of a policy: its network's recurrent state
/// (empty for a feed-forward kind) and the buffers a step uses.
#[derive(Debug, Clone)]
pub struct PolicyState {
    pub recurrent: Vec<f32>,
    scratch: Vec<f32>,
    out: Vec<f32>,
}

impl PolicyState {
    /// Zeroes the recurrent state, as at an episode's start.
    pub fn reset(&mut self) {
        self.recurrent.fill(0.0);
    }
}

impl TrainedPolicy {
    pub fn kind(&self) -> PolicyKind {
        match self {
            TrainedPolicy::Gaussian(_) => PolicyKind::Gaussian,
            TrainedPolicy::Categorical(_) => PolicyKind::Categorical,
            TrainedPolicy::ZooMlp(_) => PolicyKind::ZooMlp,
            TrainedPolicy::ZooLstm(_) => PolicyKind::ZooLstm,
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
            TrainedPolicy::ZooLstm(p) => p.act_dim(),
            TrainedPolicy::Categorical(_) => 1,
        }
    }

    /// The network's output size: the Gaussian's mean, the categorical's logits.
    pub fn out_dim(&self) -> usize {
        self.net().outputs()
    }

    /// The network: the Gaussian's (or zoo policy's) mean, the categorical's logits.
    pub fn net(&self) -> Net<'_> {
        match self {
            TrainedPolicy::Gaussian(p) => Net::Mlp(&p.mean),
            TrainedPolicy::ZooMlp(p) => Net::Mlp(&p.mean),
            TrainedPolicy::ZooLstm(p) => Net::Lstm(&p.mean),
            TrainedPolicy::Categorical(p) => Net::Mlp(&p.logits),
        }
    }

    /// The network's parameters, mutably.
    pub fn params_mut(&mut self) -> &mut [f32] {
        match self {
            TrainedPolicy::Gaussian(p) => p.mean.params_mut(),
            TrainedPolicy::ZooMlp(p) => p.mean.params_mut(),
            TrainedPolicy::ZooLstm(p) => p.mean.params_mut(),
            TrainedPolicy::Categorical(p) => p.logits.params_mut(),
        }
    }

    /// Whether the network is recurrent (trained on whole sequences).
    pub fn is_recurrent(&self) -> bool {
        self.net().state_len() > 0
    }

    /// The Gaussian's (or zoo policy's) log-stds (empty for a categorical).
    pub fn logstd(&self) -> &[f32] {
        match self {
            TrainedPolicy::Gaussian(p) => &p.logstd,
            TrainedPolicy::ZooMlp(p) => &p.logstd,
            TrainedPolicy::ZooLstm(p) => &p.logstd,
            TrainedPolicy::Categorical(_) => &[],
        }
    }

    pub fn logstd_mut(&mut self) -> &mut [f32] {
        match self {
            TrainedPolicy::Gaussian(p) => &mut p.logstd,
            TrainedPolicy::ZooMlp(p) => &mut p.logstd,
            TrainedPolicy::ZooLstm(p) => &mut p.logstd,
            TrainedPolicy::Categorical(_) => &mut [],
        }
    }

    /// The observation statistics (a zoo policy's: its filter).
    pub fn obs_rms(&self) -> &RunningMeanStd {
        match self {
            TrainedPolicy::Gaussian(p) => &p.obs_rms,
            TrainedPolicy::Categorical(p) => &p.obs_rms,
            TrainedPolicy::ZooMlp(p) => &p.filter,
            TrainedPolicy::ZooLstm(p) => &p.filter,
        }
    }

    pub fn obs_rms_mut(&mut self) -> &mut RunningMeanStd {
        match self {
            TrainedPolicy::Gaussian(p) => &mut p.obs_rms,
            TrainedPolicy::Categorical(p) => &mut p.obs_rms,
            TrainedPolicy::ZooMlp(p) => &mut p.filter,
            TrainedPolicy::ZooLstm(p) => &mut p.filter,
        }
    }

    /// Whether this is a zoo policy being fine-tuned (whose filter stays
    /// frozen unless the run updates it).
    pub fn is_zoo(&self) -> bool {
        matches!(self, TrainedPolicy::ZooMlp(_) | TrainedPolicy::ZooLstm(_))
    }

    /// Bound of the normalized observation.
    pub fn clip_obs(&self) -> f32 {
        match self {
            TrainedPolicy::Gaussian(p) => p.clip_obs,
            TrainedPolicy::Categorical(p) => p.clip_obs,
            TrainedPolicy::ZooMlp(_) | TrainedPolicy::ZooLstm(_) => crate::zoo::ZOO_OBS_CLIP,
        }
    }

    /// Normalizes raw observations (rows of `xs`) in place, as this kind
    /// does: `VecNormalize`'s `(x - mean) / sqrt(var + 1e-8)`, or the zoo's
    /// filter formula for a zoo policy; clipped to ±[`clip_obs`](Self::clip_obs).
    pub fn normalize(&self, xs: &mut [f32]) {
        match self {
            TrainedPolicy::ZooMlp(p) => p.normalize(xs),
            TrainedPolicy::ZooLstm(p) => p.normalize(xs),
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
            TrainedPolicy::ZooLstm(p) => p.save_into(t),
        }
    }

    pub fn load_from(t: &Tensors, meta: &PolicyMeta) -> Result<TrainedPolicy, TensorError> {
        Ok(match meta.kind {
            PolicyKind::Gaussian => TrainedPolicy::Gaussian(GaussianPolicy::load_from(t, &meta.layers, meta.clip_obs)?),
            PolicyKind::Categorical => {
                TrainedPolicy::Categorical(CategoricalPolicy::load_from(t, &meta.layers, meta.clip_obs)?)
            }
            PolicyKind::ZooMlp => TrainedPolicy::ZooMlp(ZooMlpPolicy::load_from(t, &meta.layers)?),
            PolicyKind::ZooLstm => TrainedPolicy::ZooLstm(ZooLstmPolicy::load_from(t, &meta.layers)?),
        })
    }

    /// Loads the latest checkpoint's policy from a run directory.
    pub fn load_run(dir: &Path) -> Result<TrainedPolicy, RunError> {
        let (value, tensors) = checkpoint::read(dir)?;
        let bad = |reason: String| RunError::BadMeta { file: dir.join(checkpoint::META), reason };
        let meta: PolicyMeta =
            serde_json::from_value(value.get("policy").cloned().ok_or_else(|| bad("no `policy` entry".into()))?)
                .map_err(|e| bad(e.to_string()))?;
        if meta.layers.len() < 2 {
            return Err(bad("the policy needs at least an input and an output layer".into()));
        }
        if meta.kind == PolicyKind::ZooLstm && meta.layers.len() != 3 {
            return Err(bad(format!("a zoo LSTM has layers [obs, hidden, act], not {:?}", meta.layers)));
        }
        Ok(TrainedPolicy::load_from(&tensors, &meta)?)
    }

    /// A fresh acting state for one game (recurrent state zero).
    pub fn new_state(&self) -> PolicyState {
        let net = self.net();
        PolicyState {
            recurrent: vec![0.0; net.state_len()],
            scratch: vec![0.0; net.scratch_len()],
            out: vec![0.0; net.outputs()],
        }
    }

    /// Draws an action for the normalized observation `obs` into `action`
    /// (length [`Self::act_dim`]) and returns its log-probability, advancing
    /// `state`'s recurrent part. The Gaussian kinds take one standard normal
    /// per dimension from `rng`, the categorical one uniform;
    /// `deterministic` takes the mean / the most likely allowed action
    /// (log-probability then meaningless).
    pub fn sample(
        &self,
        obs: &[f32],
        mask: Option<&[bool]>,
        deterministic: bool,
        rng: &mut dyn RngCore,
        state: &mut PolicyState,
        action: &mut [f32],
    ) -> f32 {
        let PolicyState { recurrent, scratch, out: net_out } = state;
        self.net().step(obs, recurrent, scratch, net_out);
        self.sample_from(net_out, mask, deterministic, rng, action)
    }

    /// [`Self::sample`]'s draw, from the network's outputs `net_out` for the
    /// observation (which the caller ran, e.g. for several games at once); a
    /// categorical policy turns them into log-probabilities in place.
    pub fn sample_from(
        &self,
        net_out: &mut [f32],
        mask: Option<&[bool]>,
        deterministic: bool,
        rng: &mut dyn RngCore,
        action: &mut [f32],
    ) -> f32 {
        match self {
            TrainedPolicy::Gaussian(_) | TrainedPolicy::ZooMlp(_) | TrainedPolicy::ZooLstm(_) => {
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
    state: PolicyState,
    deterministic: bool,
}

impl Agent for TrainedAgent {
    fn reset(&mut self) {
        self.state.reset();
    }

    /// The recurrent state, little-endian f32 (empty for a feed-forward kind).
    fn save_state(&self) -> Option<Vec<u8>> {
        Some(self.state.recurrent.iter().flat_map(|x| x.to_le_bytes()).collect())
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        let want = 4 * self.state.recurrent.len();
        if state.len() != want {
            return Err(format!("a {} agent's state is {want} bytes, not {}", self.policy.kind().name(), state.len()));
        }
        for (x, c) in self.state.recurrent.iter_mut().zip(state.chunks_exact(4)) {
            *x = f32::from_le_bytes(c.try_into().expect("4 bytes"));
        }
        Ok(())
    }

    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        self.act_masked(obs, None, rng, out);
    }

    fn set_deterministic(&mut self, deterministic: bool) {
        self.deterministic = deterministic;
    }

    fn act_masked(&mut self, obs: &[f32], mask: Option<&[bool]>, rng: &mut dyn RngCore, out: &mut [f32]) {
        let p = &self.policy;
        self.x.copy_from_slice(obs);
        p.normalize(&mut self.x);
        p.sample(&self.x, mask, self.deterministic, rng, &mut self.state, out);
    }
}

impl Policy for Trained {
    fn describe(&self) -> String {
        self.label.clone()
    }

    fn agent(&self, deterministic: bool) -> Box<dyn Agent> {
        let p = &self.policy;
        Box::new(TrainedAgent { policy: p.clone(), x: vec![0.0; p.obs_dim()], state: p.new_state(), deterministic })
    }
}
