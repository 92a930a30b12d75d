//! The learner's state — policy, V^α, V^v, their Adam states, the reward
//! normalizers, the RNG and the counters — and one PPO update over a rollout
//! batch (Algorithm 1, lines 9-11): GAE for both value functions, then
//! epochs of shuffled minibatches, each taking one clipped-gradient Adam step
//! on the policy + V^α and one on V^v. The policy is of the kind the game's
//! action space asks for (a Gaussian for a box, a categorical with its
//! action mask for discrete actions), or a zoo MLP or LSTM being fine-tuned
//! (a Gaussian too, with the zoo's value branch as V^α: [`Learner::from_zoo`]);
//! one loop trains every kind, only the log-likelihood and its chain rule
//! differ ([`policy_logp`], [`policy_backward`]). V^α is a [`Network`]:
//! recurrent exactly when the policy is (a zoo LSTM's value branch). A
//! recurrent policy learns by truncated backpropagation through time: its
//! minibatches are whole games' segments (a shuffled subset of the games,
//! `num_envs / num_minibatches` per minibatch, as CleanRL's
//! `ppo_atari_lstm.py`), each run again from the state the rollout recorded
//! at the segment's start, reset where an episode started.

use crate::config::TrainConfig;
use crate::gae::Advantages;
use crate::objective::{Weights, normalize, policy_loss, value_loss};
use feint_agents::categorical::{entropy, log_softmax};
use feint_agents::trained::LOG_SQRT_2PI;
use feint_agents::{
    Arch, CategoricalPolicy, GaussianPolicy, PolicyKind, RunningMeanStd, Sb2Adversary, TrainedPolicy, ZooLstmPolicy,
    ZooMlpPolicy, ZooPolicy,
};
use feint_nn::{Adam, FirstLayers, Mlp, Net, NetCache, Network, Sequences, clip_grad_norm, gather_rows};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A fresh Adam with the run's learning rate and eps.
pub fn adam(n: usize, cfg: &TrainConfig) -> Adam {
    Adam::new(n, f64::from(cfg.ppo.learning_rate), f64::from(cfg.ppo.adam_eps))
}

/// Everything that must survive a checkpoint.
#[derive(Debug, Clone)]
pub struct Learner {
    pub policy: TrainedPolicy,
    /// V^α: an MLP, or (for a recurrent policy) an LSTM.
    pub value: Network,
    pub victim_value: Mlp,
    /// V^d, the value of the reward difference r^α - r^v (runs with
    /// `diff_weight`): never trained, as in Guo et al.'s code (their
    /// `_train_value1` step is built but never run), so Â^d is the GAE of
    /// that reward against a fixed network, at its initialization or as a
    /// released adversary holds it.
    pub diff_value: Option<Mlp>,
    pub opt_policy: Adam,
    pub opt_logstd: Adam,
    pub opt_value: Adam,
    pub opt_victim_value: Adam,
    /// Running std of the discounted return, for the adversary's / victim's
    /// / reward difference's reward (the last two: one, or one per game).
    pub ret_rms: RunningMeanStd,
    pub victim_ret_rms: RunningMeanStd,
    pub diff_ret_rms: RunningMeanStd,
    pub rng: ChaCha8Rng,
    pub global_step: u64,
    pub update: usize,
}

impl Learner {
    /// A fresh learner whose policy of `kind` has `out` outputs: the
    /// Gaussian's action dimension, or the categorical's number of actions.
    ///
    /// # Panics
    /// For the zoo kinds, which start from their file ([`Learner::from_zoo`]).
    pub fn new(cfg: &TrainConfig, obs_dim: usize, kind: PolicyKind, out: usize) -> Learner {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let layers = |hidden: &[usize], out: usize| -> Vec<usize> {
            std::iter::once(obs_dim).chain(hidden.iter().copied()).chain(std::iter::once(out)).collect()
        };
        let p = &cfg.ppo;
        let net = Mlp::new(&layers(&p.hidden, out), 0.01, &mut rng);
        let value = Mlp::new(&layers(&p.hidden, 1), 1.0, &mut rng);
        let victim_value = Mlp::new(&layers(&p.victim_value_hidden, 1), 1.0, &mut rng);
        let (obs_rms, clip_obs) = (RunningMeanStd::new(obs_dim), p.clip_obs);
        let policy = match kind {
            PolicyKind::Gaussian => {
                TrainedPolicy::Gaussian(GaussianPolicy { mean: net, logstd: vec![0.0; out], obs_rms, clip_obs })
            }
            PolicyKind::Categorical => TrainedPolicy::Categorical(CategoricalPolicy { logits: net, obs_rms, clip_obs }),
            PolicyKind::ZooMlp | PolicyKind::ZooLstm => {
                panic!("a zoo policy starts from its zoo file: Learner::from_zoo")
            }
        };
        Learner::with(cfg, policy, Network::Mlp(value), victim_value, rng)
    }

    /// A learner that continues a released adversary (Guo et al.'s
    /// stable-baselines 2 files, [`Sb2Adversary`]): its policy and filter,
    /// V^α, V^v (the first further value network of its file) where the
    /// objective uses one, and the adversary's return statistics; Adam
    /// starts afresh (its step count at 0, so its bias correction is that of
    /// a first step). The networks must have the configuration's sizes.
    pub fn from_released(cfg: &TrainConfig, adversary: &Sb2Adversary) -> Result<Learner, String> {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let p = &cfg.ppo;
        let obs = adversary.obs_dim();
        let sizes = |hidden: &[usize]| -> Vec<usize> {
            std::iter::once(obs).chain(hidden.iter().copied()).chain(std::iter::once(1)).collect()
        };
        let hidden = &adversary.value.layer_sizes()[1..adversary.value.layer_sizes().len() - 1];
        if hidden != p.hidden.as_slice() || adversary.policy.mean.layer_sizes()[1..3] != p.hidden[..] {
            return Err(format!(
                "its policy and value networks have hidden layers {hidden:?}, the configuration's ppo.hidden {:?}",
                p.hidden
            ));
        }
        if adversary.policy.clip_obs != p.clip_obs {
            return Err(format!(
                "it clips observations at {}, ppo.clip_obs is {}",
                adversary.policy.clip_obs, p.clip_obs
            ));
        }
        let want = sizes(&p.victim_value_hidden);
        let victim_value = match adversary.extra_values.first() {
            Some(v) if v.layer_sizes() == want.as_slice() => v.clone(),
            found if cfg.objective.uses_victim_value() => {
                return Err(format!(
                    "objective {} needs the victim's value network of layers {want:?}, and the file holds {}",
                    cfg.objective.name(),
                    found.map_or("none".into(), |v| format!("one of layers {:?}", v.layer_sizes()))
                ));
            }
            _ => Mlp::new(&want, 1.0, &mut rng),
        };
        let policy = TrainedPolicy::Gaussian(adversary.policy.clone());
        let mut learner = Learner::with(cfg, policy, Network::Mlp(adversary.value.clone()), victim_value, rng);
        if let Some(r) = &adversary.ret_rms {
            learner.ret_rms = r.clone();
        }
        if learner.diff_value.is_some() {
            match adversary.extra_values.get(1) {
                Some(d) if d.layer_sizes() == want.as_slice() => learner.diff_value = Some(d.clone()),
                found => {
                    return Err(format!(
                        "diff_weight {} needs the reward difference's value network of layers {want:?}, and the file \
                         holds {}",
                        cfg.diff_weight,
                        found.map_or("none".into(), |v| format!("one of layers {:?}", v.layer_sizes()))
                    ));
                }
            }
        }
        Ok(learner)
    }

    /// A learner that fine-tunes the zoo MLP or LSTM `zoo` (retraining a
    /// victim): its policy branch and log-stds as the policy, its filter as
    /// the observation normalizer, and its value branch (recurrent for an
    /// LSTM) as V^α. The branch
    /// predicts the value in the zoo's return-filter units, (V - mean) / std;
    /// the learner's returns are scaled by the running std of the
    /// discounted return, a like scale, so it is a start the value loss
    /// corrects, not a fixed target. V^v is fresh (an own-reward run does
    /// not use it).
    pub fn from_zoo(cfg: &TrainConfig, zoo: &ZooPolicy) -> Result<Learner, String> {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let (policy, value) = match zoo.layout().arch {
            Arch::Mlp => {
                let (policy, value) = ZooMlpPolicy::from_zoo(zoo)?;
                (TrainedPolicy::ZooMlp(policy), Network::Mlp(value))
            }
            Arch::Lstm => {
                let (policy, value) = ZooLstmPolicy::from_zoo(zoo)?;
                (TrainedPolicy::ZooLstm(policy), Network::Lstm(value))
            }
        };
        let layers: Vec<usize> = std::iter::once(zoo.obs_dim())
            .chain(cfg.ppo.victim_value_hidden.iter().copied())
            .chain(std::iter::once(1))
            .collect();
        let victim_value = Mlp::new(&layers, 1.0, &mut rng);
        Ok(Learner::with(cfg, policy, value, victim_value, rng))
    }

    fn with(
        cfg: &TrainConfig,
        policy: TrainedPolicy,
        value: Network,
        victim_value: Mlp,
        mut rng: ChaCha8Rng,
    ) -> Learner {
        let diff_value = cfg.uses_diff_value().then(|| Mlp::new(victim_value.layer_sizes(), 1.0, &mut rng));
        Learner {
            opt_policy: adam(policy.net().num_params(), cfg),
            opt_logstd: adam(policy.logstd().len(), cfg),
            opt_value: adam(value.net().num_params(), cfg),
            opt_victim_value: adam(victim_value.num_params(), cfg),
            policy,
            value,
            victim_value,
            diff_value,
            ret_rms: RunningMeanStd::new(1),
            victim_ret_rms: RunningMeanStd::new(victim_return_dims(cfg)),
            diff_ret_rms: RunningMeanStd::new(victim_return_dims(cfg)),
            rng,
            global_step: 0,
            update: 0,
        }
    }

    /// The length of one game's recurrent state: the policy's, then V^α's
    /// (0 for feed-forward networks).
    pub fn memory_len(&self) -> usize {
        self.policy.net().state_len() + self.value.net().state_len()
    }
}

/// One rollout's data, step-major ([step][env]).
#[derive(Debug, Default)]
pub struct Batch {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    /// Each step's action mask (a categorical policy in a masked game;
    /// otherwise empty), `out_dim` per step.
    pub masks: Vec<bool>,
    pub logp: Vec<f32>,
    pub values: Vec<f32>,
    pub victim_values: Vec<f32>,
    /// V^d and the scaled reward difference (empty without it).
    pub diff_values: Vec<f32>,
    pub rewards: Vec<f32>,
    pub victim_rewards: Vec<f32>,
    pub diff_rewards: Vec<f32>,
    pub dones: Vec<bool>,
    /// Each game's recurrent state at the rollout's start (policy, then
    /// V^α: [`Learner::memory_len`] per game; empty for feed-forward networks).
    pub start_states: Vec<f32>,
}

impl Batch {
    pub fn clear(&mut self) {
        self.obs.clear();
        self.actions.clear();
        self.masks.clear();
        self.logp.clear();
        self.values.clear();
        self.victim_values.clear();
        self.diff_values.clear();
        self.rewards.clear();
        self.victim_rewards.clear();
        self.diff_rewards.clear();
        self.dones.clear();
        self.start_states.clear();
    }
}

/// Statistics of one update, under CleanRL's metric names.
#[derive(Debug, Clone, Copy, Default)]
pub struct UpdateStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub victim_value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub old_approx_kl: f64,
    pub clipfrac: f64,
    pub explained_variance: f64,
    pub victim_explained_variance: f64,
    /// V^d's against the reward difference's returns (NaN without it).
    pub diff_explained_variance: f64,
    pub grad_norm: f64,
    /// Pearson correlation of the batch's Â^α and Â^v (-1: zero-sum).
    pub adv_victim_corr: f64,
    /// Share of samples outside the trust region whose victim term still has
    /// a gradient, and share where it drives ρ further out.
    pub victim_grad_outside_frac: f64,
    pub victim_push_out_frac: f64,
    /// Seconds spent in the minibatches' forward and backward passes (for
    /// a recurrent policy: its backpropagation through time), summed.
    pub gradient_seconds: f64,
}

impl UpdateStats {
    /// Adds one minibatch of `samples`: its totals as means per sample, its
    /// entropy and its gradient norm before clipping.
    fn add_minibatch(&mut self, t: &Totals, samples: usize, entropy: f64, grad_norm: f32) {
        let m = samples as f64;
        self.policy_loss += t.policy_loss / m;
        self.value_loss += t.value_loss / m;
        self.victim_value_loss += t.victim_value_loss / m;
        self.entropy += entropy;
        self.approx_kl += t.approx_kl / m;
        self.old_approx_kl += t.old_approx_kl / m;
        self.clipfrac += t.clipped as f64 / m;
        self.victim_grad_outside_frac += t.victim_grad_outside as f64 / m;
        self.victim_push_out_frac += t.victim_push_out as f64 / m;
        self.grad_norm += f64::from(grad_norm);
    }

    /// The means over `minibatches` of what [`add_minibatch`](Self::add_minibatch) summed.
    fn average(&mut self, minibatches: f64) {
        for x in [
            &mut self.policy_loss,
            &mut self.value_loss,
            &mut self.victim_value_loss,
            &mut self.entropy,
            &mut self.approx_kl,
            &mut self.old_approx_kl,
            &mut self.clipfrac,
            &mut self.victim_grad_outside_frac,
            &mut self.victim_push_out_frac,
            &mut self.grad_norm,
        ] {
            *x /= minibatches.max(1.0);
        }
    }
}

/// Pearson correlation of two equally long samples (NaN if either is constant).
fn correlation(x: &[f32], y: &[f32]) -> f64 {
    let n = x.len() as f64;
    let mean = |v: &[f32]| v.iter().map(|&a| f64::from(a)).sum::<f64>() / n;
    let (mx, my) = (mean(x), mean(y));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (&a, &b) in x.iter().zip(y) {
        let (dx, dy) = (f64::from(a) - mx, f64::from(b) - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    sxy / (sxx * syy).sqrt()
}

fn explained_variance(pred: &[f32], target: &[f32]) -> f64 {
    let n = target.len() as f64;
    let var = |xs: Vec<f64>| {
        let m = xs.iter().sum::<f64>() / n;
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n
    };
    let var_y = var(target.iter().map(|&y| f64::from(y)).collect());
    let var_res = var(target.iter().zip(pred).map(|(&y, &p)| f64::from(y - p)).collect());
    if var_y == 0.0 { f64::NAN } else { 1.0 - var_res / var_y }
}

/// Gradients and statistics of one task of a minibatch ([`Task`]).
#[derive(Debug, Default)]
struct Part {
    cache: NetCache,
    obs: Vec<f32>,
    /// The networks' first layers on `obs`, run together (feed-forward only).
    first: Vec<f32>,
    /// A recurrent slice's episode starts and the initial states of its
    /// games (policy, V^α), sequence after sequence.
    resets: Vec<bool>,
    init_policy: Vec<f32>,
    init_value: Vec<f32>,
    act: Vec<f32>,
    /// The policy network's outputs (Gaussian: means; categorical: log-probabilities).
    out: Vec<f32>,
    d_out: Vec<f32>,
    d_logp: Vec<f32>,
    g_policy: Vec<f32>,
    g_logstd: Vec<f32>,
    g_value: Vec<f32>,
    g_victim: Vec<f32>,
    totals: Totals,
}

/// Sums over samples of what an update reports: each slice of a minibatch
/// adds its samples', the minibatch sums its slices' in slice order, and
/// [`UpdateStats`] averages them per sample, then over minibatches.
#[derive(Debug, Default, Clone, Copy)]
struct Totals {
    /// The objective and the value losses, each sample's share.
    policy_loss: f64,
    value_loss: f64,
    victim_value_loss: f64,
    /// A categorical policy's sample entropies (the Gaussian's is the same
    /// for every sample and taken from its log-stds).
    entropy: f64,
    approx_kl: f64,
    old_approx_kl: f64,
    /// Samples outside the trust region; of those, samples whose victim term
    /// still has a gradient and samples where it pushes ρ further out
    /// ([`crate::objective::PolicyLoss`]).
    clipped: usize,
    victim_grad_outside: usize,
    victim_push_out: usize,
}

impl std::ops::AddAssign<&Totals> for Totals {
    fn add_assign(&mut self, o: &Totals) {
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.victim_value_loss += o.victim_value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.old_approx_kl += o.old_approx_kl;
        self.clipped += o.clipped;
        self.victim_grad_outside += o.victim_grad_outside;
        self.victim_push_out += o.victim_push_out;
    }
}

impl Part {
    /// Sizes the gradients for `l`'s networks (V^v's only if `victim`: the
    /// minibatch trains it) and zeroes the sums. What `task` computes is
    /// written over its buffer ([`Net::gradient`]); the rest are zeroed, since
    /// the parts' gradients are summed: the log-stds' (which the policy's
    /// samples add to), and for a recurrent slice's task the other task's.
    fn reset(&mut self, l: &Learner, task: Task, victim: bool) {
        let (policy, values) = (task != Task::Values, task != Task::Policy);
        for (g, n, written) in [
            (&mut self.g_policy, l.policy.net().num_params(), policy),
            (&mut self.g_logstd, l.policy.logstd().len(), false),
            (&mut self.g_value, l.value.net().num_params(), values),
            (&mut self.g_victim, if victim { l.victim_value.num_params() } else { 0 }, values),
        ] {
            if !written {
                g.clear();
            }
            g.resize(n, 0.0);
        }
        self.totals = Totals::default();
    }
}

/// At most this many tasks each minibatch is cut into: slices of
/// ⌈size / 16⌉ samples, or for a recurrent policy slices of ⌈games / 8⌉
/// games but at least two, each two tasks ([`Task`]). The cut is a function
/// of the configuration alone: the pool computes the tasks' gradients in
/// parallel and they are summed in task order, so an update gives the same
/// bits on any `--threads`. 16 keeps up to 16 threads busy.
const GRADIENT_SLICES: usize = 16;

/// Scratch buffers reused across updates: one [`Part`] per task of a minibatch.
#[derive(Debug, Default)]
pub struct UpdateScratch {
    parts: Vec<Part>,
    /// The first layers of the feed-forward networks, side by side.
    first_layers: FirstLayers,
}

/// Dimensions of the victim's return statistics: one, or one per game
/// ([`crate::config::RewardNorm::PerGame`]).
pub fn victim_return_dims(cfg: &TrainConfig) -> usize {
    match cfg.ppo.victim_reward_norm {
        crate::config::RewardNorm::Shared => 1,
        crate::config::RewardNorm::PerGame => cfg.ppo.num_envs,
    }
}

/// What every slice of a minibatch reads.
struct Minibatch<'a> {
    batch: &'a Batch,
    /// Games in the batch (it is step-major: sample `t · envs + game`).
    envs: usize,
    /// Normalized advantages of the whole minibatch, in `idx` order.
    adv: &'a [f32],
    victim_adv: &'a [f32],
    /// The reward difference's (empty without it).
    diff_adv: &'a [f32],
    returns: &'a [f32],
    victim_returns: &'a [f32],
    /// Size of the whole minibatch (losses are means over it).
    size: usize,
    /// Where every network is feed-forward: their first layers side by
    /// side (the policy, V^α, then V^v if used), which each slice runs
    /// together ([`forward`]).
    first_layers: Option<&'a FirstLayers>,
}

/// The learner's first layers side by side into `joined` where every
/// network is feed-forward with a hidden layer (the policy, V^α, then V^v
/// if `victim`), for [`Minibatch::first_layers`]; false where one is not.
fn join_first_layers(l: &Learner, victim: bool, joined: &mut FirstLayers) -> bool {
    let nets = [Some(l.policy.net()), Some(l.value.net()), victim.then_some(Net::Mlp(&l.victim_value))];
    let mut mlps = Vec::with_capacity(3);
    for net in nets.into_iter().flatten() {
        match net {
            Net::Mlp(m) if m.num_layers() > 1 => mlps.push(m),
            _ => return false,
        }
    }
    joined.join(&mlps);
    true
}

/// The training pass of a slice's network `i` (0 the policy, 1 V^α, 2
/// V^v): from the first layers the slice ran together where it did (the
/// same bits as on its own, one matrix product less per network), else on
/// its own.
fn forward<'c>(
    (net, i): (Net, usize),
    seqs: Option<&Sequences>,
    mb: &Minibatch,
    (obs, first): (&[f32], &[f32]),
    cache: &'c mut NetCache,
) -> &'c [f32] {
    match (net, mb.first_layers) {
        (Net::Mlp(m), Some(joined)) => m.forward_from(joined, i, first, cache.mlp()),
        _ => net.forward(obs, seqs, cache),
    }
}

/// Which networks a task of a minibatch slice trains: a feed-forward
/// slice is one task for all of them; a recurrent slice's games are two
/// tasks, the policy and the value functions, so that each task runs its
/// games' sequences together (the recurrence then multiplies several rows by
/// each load of a kernel) and the pool still has a task per thread when a
/// minibatch holds only two games.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Task {
    All,
    Policy,
    Values,
}

impl Task {
    /// The tasks of one slice.
    fn of_slice(recurrent: bool) -> &'static [Task] {
        if recurrent { &[Task::Policy, Task::Values] } else { &[Task::All] }
    }
}

/// Forward and backward passes of the networks `task` trains (the policy,
/// V^α and, if used, V^v) on the samples `idx` (at offset `offset` of the
/// minibatch), writing gradients of the minibatch's mean losses into
/// `part`. For a recurrent policy `idx` is whole games' segments, one after
/// another.
fn part_gradients(
    l: &Learner,
    cfg: &TrainConfig,
    mb: &Minibatch,
    (idx, offset): (&[usize], usize),
    task: Task,
    part: &mut Part,
) {
    let p = &cfg.ppo;
    let (obs_dim, act_dim, k) = (l.policy.obs_dim(), l.policy.act_dim(), idx.len());
    part.obs.clear();
    part.act.clear();
    gather_rows(&mb.batch.obs, obs_dim, idx, &mut part.obs);
    gather_rows(&mb.batch.actions, act_dim, idx, &mut part.act);
    let recurrent = l.policy.is_recurrent();
    if recurrent {
        segments(l, mb, idx, part);
    }
    if let Some(joined) = mb.first_layers {
        joined.forward(&part.obs, &mut part.first);
    }
    let count = k / (mb.batch.logp.len() / mb.envs);
    if task != Task::Values {
        policy_gradients(l, cfg, mb, (idx, offset), count, part);
    }
    if task == Task::Policy {
        return;
    }

    // V^α, and V^v with the victim's returns (Algorithm 1, line 11).
    let (resets, init) = (std::mem::take(&mut part.resets), std::mem::take(&mut part.init_value));
    let value_seqs = recurrent.then(|| Sequences { count, init: &init, resets: &resets });
    let v = l.value.net();
    let value_loss = value_part(v, value_seqs.as_ref(), mb, idx, &mb.batch.values, mb.returns, offset, p, part, false);
    part.totals.value_loss += value_loss;
    (part.resets, part.init_value) = (resets, init);
    if !mb.victim_adv.is_empty() {
        let (vv, old, returns) = (Net::Mlp(&l.victim_value), &mb.batch.victim_values, mb.victim_returns);
        part.totals.victim_value_loss += value_part(vv, None, mb, idx, old, returns, offset, p, part, true);
    }
}

/// The policy's part of [`part_gradients`]: log-probabilities of the taken
/// actions under the new parameters, the objective, and its gradient.
fn policy_gradients(
    l: &Learner,
    cfg: &TrainConfig,
    mb: &Minibatch,
    (idx, offset): (&[usize], usize),
    count: usize,
    part: &mut Part,
) {
    let p = &cfg.ppo;
    let (k, out_dim, inv) = (idx.len(), l.policy.out_dim(), 1.0 / mb.size as f32);
    let recurrent = l.policy.is_recurrent();
    part.out.clear();
    let policy_seqs = recurrent.then(|| Sequences { count, init: &part.init_policy, resets: &part.resets });
    let inputs = (&part.obs[..], &part.first[..]);
    part.out.extend_from_slice(forward((l.policy.net(), 0), policy_seqs.as_ref(), mb, inputs, &mut part.cache));
    let masks =
        |r: usize| (!mb.batch.masks.is_empty()).then(|| &mb.batch.masks[idx[r] * out_dim..(idx[r] + 1) * out_dim]);
    let logp = policy_logp(&l.policy, &part.act, &mut part.out, &masks, &mut part.totals.entropy);
    let mut ratio = Vec::with_capacity(k);
    for (r, &i) in idx.iter().enumerate() {
        let log_ratio = logp[r] - mb.batch.logp[i];
        let rho = log_ratio.exp();
        part.totals.old_approx_kl += f64::from(-log_ratio);
        part.totals.approx_kl += f64::from((rho - 1.0) - log_ratio);
        part.totals.clipped += usize::from((rho - 1.0).abs() > p.clip_coef);
        ratio.push(rho);
    }
    let adv = &mb.adv[offset..offset + k];
    let (vadv, dadv) = (window(mb.victim_adv, offset, k), window(mb.diff_adv, offset, k));
    part.d_logp.resize(k, 0.0);
    let weights = Weights { victim: cfg.victim_weight, diff: cfg.diff_weight };
    let pl = policy_loss(cfg.objective, &ratio, adv, vadv, dadv, weights, p.clip_coef, &mut part.d_logp);
    part.totals.policy_loss += f64::from(pl.loss) * k as f64;
    part.totals.victim_grad_outside += pl.victim_grad_outside;
    part.totals.victim_push_out += pl.victim_push_out;
    // policy_loss averaged over this slice; rescale its gradient to the minibatch mean.
    let scale = k as f32 * inv;
    part.d_logp.iter_mut().for_each(|g| *g *= scale);
    part.d_out.resize(k * out_dim, 0.0);
    policy_backward(
        &l.policy,
        &part.act,
        &part.out,
        &part.d_logp,
        p.ent_coef * inv,
        &mut part.d_out,
        &mut part.g_logstd,
    );
    l.policy.net().gradient(&part.obs, &mut part.cache, &part.d_out, &mut part.g_policy);
}

/// A recurrent slice's sequences: for each game's segment in `idx` (its
/// steps in order), where an episode starts (after a step that ended one;
/// the segment's first step starts from the recorded state) and the
/// recorded initial states of the policy and V^α.
fn segments(l: &Learner, mb: &Minibatch, idx: &[usize], part: &mut Part) {
    let steps = mb.batch.logp.len() / mb.envs;
    let p_len = l.policy.net().state_len();
    let memory = l.memory_len();
    part.resets.clear();
    part.init_policy.clear();
    part.init_value.clear();
    for segment in idx.chunks_exact(steps) {
        let game = segment[0];
        debug_assert!(segment.iter().enumerate().all(|(t, &i)| i == t * mb.envs + game), "not a whole segment");
        part.resets.extend(segment.iter().map(|&i| i >= mb.envs && mb.batch.dones[i - mb.envs]));
        let start = &mb.batch.start_states[game * memory..(game + 1) * memory];
        part.init_policy.extend_from_slice(&start[..p_len]);
        part.init_value.extend_from_slice(&start[p_len..]);
    }
}

/// Each sample's log-probability of its action `act` under the network's
/// outputs `out` (one row per sample), which a categorical policy turns into
/// log-probabilities in place (masked by `masks(row)`), adding its samples'
/// entropies to `entropy`.
fn policy_logp<'m>(
    policy: &TrainedPolicy,
    act: &[f32],
    out: &mut [f32],
    masks: &dyn Fn(usize) -> Option<&'m [bool]>,
    entropy_sum: &mut f64,
) -> Vec<f32> {
    match policy {
        TrainedPolicy::Gaussian(_) | TrainedPolicy::ZooMlp(_) | TrainedPolicy::ZooLstm(_) => {
            let logstd = policy.logstd();
            let d = logstd.len();
            (0..act.len() / d)
                .map(|r| {
                    let mut lp = 0.0;
                    for j in 0..d {
                        let z = (act[r * d + j] - out[r * d + j]) / logstd[j].exp();
                        lp += -0.5 * z * z - logstd[j] - LOG_SQRT_2PI;
                    }
                    lp
                })
                .collect()
        }
        TrainedPolicy::Categorical(c) => {
            let n = c.actions();
            let mut row = vec![0.0; n];
            (0..act.len())
                .map(|r| {
                    row.copy_from_slice(&out[r * n..(r + 1) * n]);
                    log_softmax(&row, masks(r), &mut out[r * n..(r + 1) * n]);
                    *entropy_sum += f64::from(entropy(&out[r * n..(r + 1) * n]));
                    out[r * n + act[r] as usize]
                })
                .collect()
        }
    }
}

/// The chain rule from d loss / d log π(a) (`d_logp`, per sample) to the
/// network's outputs (`d_out`) and, for the Gaussian, its log-stds
/// (`g_logstd`, accumulated). Gaussian: d logπ/dμ = (a-μ)/σ², d logπ/d logσ
/// = z² - 1. Categorical (`out` holds log-probabilities): d logπ(a)/dz_j =
/// 1[j = a] - p_j, plus the entropy bonus -`ent`·H per sample, dH/dz_j =
/// -p_j (log p_j + H); a masked action's logit gets no gradient.
fn policy_backward(
    policy: &TrainedPolicy,
    act: &[f32],
    out: &[f32],
    d_logp: &[f32],
    ent: f32,
    d_out: &mut [f32],
    g_logstd: &mut [f32],
) {
    match policy {
        TrainedPolicy::Gaussian(_) | TrainedPolicy::ZooMlp(_) | TrainedPolicy::ZooLstm(_) => {
            let logstd = policy.logstd();
            let d = logstd.len();
            for (r, &g) in d_logp.iter().enumerate() {
                for j in 0..d {
                    let std = logstd[j].exp();
                    let diff = act[r * d + j] - out[r * d + j];
                    d_out[r * d + j] = g * diff / (std * std);
                    g_logstd[j] += g * ((diff / std).powi(2) - 1.0);
                }
            }
        }
        TrainedPolicy::Categorical(c) => {
            let n = c.actions();
            for (r, &g) in d_logp.iter().enumerate() {
                let lp = &out[r * n..(r + 1) * n];
                let h = entropy(lp);
                for j in 0..n {
                    d_out[r * n + j] = if lp[j].is_finite() {
                        let pj = lp[j].exp();
                        let hit = if j == act[r] as usize { 1.0 } else { 0.0 };
                        g * (hit - pj) + ent * pj * (lp[j] + h)
                    } else {
                        0.0
                    };
                }
            }
        }
    }
}

/// Clipped value loss of one value network on a slice (summed; mean over the
/// minibatch is taken by the caller), its vf_coef-scaled gradient written
/// into `g_value` or `g_victim`.
#[allow(clippy::too_many_arguments)]
fn value_part(
    net: Net,
    seqs: Option<&Sequences>,
    mb: &Minibatch,
    idx: &[usize],
    old: &[f32],
    returns: &[f32],
    offset: usize,
    p: &crate::config::PpoConfig,
    part: &mut Part,
    victim: bool,
) -> f64 {
    let (k, inv) = (idx.len(), 1.0 / mb.size as f32);
    let inputs = (&part.obs[..], &part.first[..]);
    let v = forward((net, if victim { 2 } else { 1 }), seqs, mb, inputs, &mut part.cache).to_vec();
    let v_old: Vec<f32> = idx.iter().map(|&i| old[i]).collect();
    let mut d_v = vec![0.0; k];
    let loss = value_loss(&v, &v_old, &returns[offset..offset + k], p.clip_coef, p.clip_vloss, &mut d_v);
    let scale = p.vf_coef * k as f32 * inv;
    d_v.iter_mut().for_each(|g| *g *= scale);
    let grad = if victim { &mut part.g_victim } else { &mut part.g_value };
    net.gradient(&part.obs, &mut part.cache, &d_v, grad);
    f64::from(loss) * k as f64
}

/// Runs the PPO update on `batch` (Algorithm 1, lines 9-11): GAE for both
/// value functions, then epochs of shuffled minibatches. Each minibatch is
/// cut into [`GRADIENT_SLICES`] tasks computed on the pool's threads; their
/// gradients are summed in order, clipped by the global norm and applied by
/// Adam (policy + V^α together; V^v on its own).
#[allow(clippy::too_many_arguments)]
pub fn update(
    learner: &mut Learner,
    cfg: &TrainConfig,
    batch: &Batch,
    advantages: &Advantages,
    lr: f32,
    s: &mut UpdateScratch,
    pool: &rayon::ThreadPool,
) -> UpdateStats {
    let p = &cfg.ppo;
    let n = batch.logp.len();
    let envs = p.num_envs;
    let use_victim = cfg.objective.uses_victim_value();
    let Advantages { adv, returns, victim_adv: vadv, victim_returns, diff_adv, diff_returns } = advantages;
    for opt in [&mut learner.opt_policy, &mut learner.opt_logstd, &mut learner.opt_value, &mut learner.opt_victim_value]
    {
        opt.lr = f64::from(lr);
    }

    // What is shuffled and cut into minibatches and slices: samples, or for a
    // recurrent policy whole games (each its segment of `steps` samples).
    let steps = n / envs;
    let (units, unit) = if learner.policy.is_recurrent() { (envs, steps) } else { (n, 1) };
    let mb_units = units / p.num_minibatches.max(1);
    let mb_size = mb_units * unit;
    let tasks = Task::of_slice(learner.policy.is_recurrent());
    // A recurrent slice runs at least two games together (see [`Task`]).
    let least = if tasks.len() > 1 { 2 } else { 1 };
    let slice = mb_units.div_ceil(GRADIENT_SLICES / tasks.len()).max(least).min(mb_units.max(1)) * unit;
    s.parts.resize_with(mb_size.div_ceil(slice) * tasks.len(), Part::default);
    let mut order: Vec<usize> = (0..units).collect();
    let mut stats = UpdateStats::default();
    let mut count = 0.0f64;
    for _ in 0..p.update_epochs {
        order.shuffle(&mut learner.rng);
        for chosen in order.chunks(mb_units).filter(|c| c.len() == mb_units && !c.is_empty()) {
            let idx: Vec<usize> = match unit {
                1 => chosen.to_vec(),
                _ => chosen.iter().flat_map(|&game| (0..steps).map(move |t| t * envs + game)).collect(),
            };
            let idx = &idx[..];
            let mut mb_adv: Vec<f32> = idx.iter().map(|&i| adv[i]).collect();
            normalize(&mut mb_adv);
            let mut mb_vadv: Vec<f32> = Vec::new();
            if use_victim {
                mb_vadv = idx.iter().map(|&i| vadv[i]).collect();
                normalize(&mut mb_vadv);
            }
            let mut mb_dadv: Vec<f32> = Vec::new();
            if !diff_adv.is_empty() {
                mb_dadv = idx.iter().map(|&i| diff_adv[i]).collect();
                normalize(&mut mb_dadv);
            }
            let mb_returns: Vec<f32> = idx.iter().map(|&i| returns[i]).collect();
            let mb_victim_returns: Vec<f32> =
                if use_victim { idx.iter().map(|&i| victim_returns[i]).collect() } else { Vec::new() };
            // The first layers as they are now (the last minibatch's step changed them).
            let joined = join_first_layers(learner, use_victim, &mut s.first_layers);
            let mb = Minibatch {
                batch,
                envs,
                adv: &mb_adv,
                victim_adv: &mb_vadv,
                diff_adv: &mb_dadv,
                returns: &mb_returns,
                victim_returns: &mb_victim_returns,
                size: mb_size,
                first_layers: joined.then_some(&s.first_layers),
            };

            let l = &*learner;
            let started = std::time::Instant::now();
            pool.install(|| {
                s.parts.par_iter_mut().enumerate().for_each(|(t, part)| {
                    let (at, task) = ((t / tasks.len()) * slice, tasks[t % tasks.len()]);
                    part.reset(l, task, !mb.victim_adv.is_empty());
                    part_gradients(l, cfg, &mb, (&idx[at..(at + slice).min(idx.len())], at), task, part);
                })
            });
            stats.gradient_seconds += started.elapsed().as_secs_f64();

            // Sum the slices into the first, in slice order (each value's sum
            // in that order, stretches of values on the pool's threads), then
            // clip and step.
            let (first, rest) = s.parts.split_first_mut().expect("at least one part");
            pool.install(|| {
                sum_into(&mut first.g_policy, rest, |p| &p.g_policy);
                sum_into(&mut first.g_logstd, rest, |p| &p.g_logstd);
                sum_into(&mut first.g_value, rest, |p| &p.g_value);
                sum_into(&mut first.g_victim, rest, |p| &p.g_victim);
            });
            for part in rest.iter() {
                first.totals += &part.totals;
            }
            // The entropy bonus: d(-ent_coef · H)/d logσ = -ent_coef.
            first.g_logstd.iter_mut().for_each(|g| *g -= p.ent_coef);
            let norm =
                clip_grad_norm(&mut [&mut first.g_policy, &mut first.g_logstd, &mut first.g_value], p.max_grad_norm);
            learner.opt_policy.step(learner.policy.params_mut(), &first.g_policy);
            learner.opt_logstd.step(learner.policy.logstd_mut(), &first.g_logstd);
            learner.opt_value.step(learner.value.params_mut(), &first.g_value);
            if use_victim {
                clip_grad_norm(&mut [&mut first.g_victim], p.max_grad_norm);
                learner.opt_victim_value.step(learner.victim_value.params_mut(), &first.g_victim);
            }

            let entropy = match &learner.policy {
                TrainedPolicy::Categorical(_) => first.totals.entropy / mb_size as f64,
                p => f64::from(p.logstd().iter().map(|ls| ls + 0.5 + LOG_SQRT_2PI).sum::<f32>()),
            };
            stats.add_minibatch(&first.totals, mb_size, entropy, norm);
            count += 1.0;
        }
    }
    stats.average(count);
    stats.explained_variance = explained_variance(&batch.values, returns);
    stats.diff_explained_variance =
        if diff_adv.is_empty() { f64::NAN } else { explained_variance(&batch.diff_values, diff_returns) };
    stats.victim_explained_variance =
        if use_victim { explained_variance(&batch.victim_values, victim_returns) } else { f64::NAN };
    stats.adv_victim_corr = if use_victim { correlation(adv, vadv) } else { f64::NAN };
    if !use_victim {
        (stats.victim_grad_outside_frac, stats.victim_push_out_frac) = (f64::NAN, f64::NAN);
    }
    stats
}

/// Samples `offset..offset + k` of a minibatch's advantage column (empty where the run has none).
fn window(column: &[f32], offset: usize, k: usize) -> &[f32] {
    if column.is_empty() { column } else { &column[offset..offset + k] }
}

/// Adds every part's gradient (`of` picks which) into `acc`, part after
/// part: the bits of adding them one whole part at a time, on the threads
/// of the pool it runs in.
fn sum_into(acc: &mut [f32], parts: &[Part], of: fn(&Part) -> &[f32]) {
    const STRETCH: usize = 8192;
    acc.par_chunks_mut(STRETCH).enumerate().for_each(|(c, acc)| {
        let at = c * STRETCH;
        for part in parts {
            let len = acc.len();
            acc.iter_mut().zip(&of(part)[at..at + len]).for_each(|(a, b)| *a += b);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minibatch of `size` samples of `batch` with these advantages and
    /// returns (the adversary's, the victim's, the adversary's, the victim's),
    /// each network on its own.
    fn minibatch<'a>(batch: &'a Batch, envs: usize, columns: [&'a [f32]; 4], size: usize) -> Minibatch<'a> {
        let [adv, victim_adv, returns, victim_returns] = columns;
        Minibatch { batch, envs, adv, victim_adv, diff_adv: &[], returns, victim_returns, size, first_layers: None }
    }

    /// A fresh task's gradients on the samples `idx` (at `offset` of `mb`).
    fn gradients(l: &Learner, cfg: &TrainConfig, mb: &Minibatch, idx: &[usize], offset: usize, task: Task) -> Part {
        let mut part = Part::default();
        part.reset(l, task, !mb.victim_adv.is_empty());
        part_gradients(l, cfg, mb, (idx, offset), task, &mut part);
        part
    }
    use crate::objective::Objective;
    use feint_nn::LstmNet;
    use rand::Rng;

    /// A zoo MLP (obs_dim → act_dim, the zoo's two tanh layers of 64) with
    /// random weights and a filter of varied means and variances.
    fn random_zoo(obs_dim: usize, act_dim: usize, rng: &mut ChaCha8Rng) -> ZooPolicy {
        let layout = feint_agents::Layout { arch: feint_agents::Arch::Mlp, obs_dim, act_dim };
        let mut p: Vec<f32> = (0..layout.param_count()).map(|_| rng.random_range(-0.3..0.3)).collect();
        let (o, count) = (obs_dim, 20.0);
        p[..3].copy_from_slice(&[10.0, 300.0, 5.0]);
        for d in 0..o {
            let (mean, var) = (d as f32 * 0.3 - 0.2, 0.5 + d as f32);
            p[3 + d] = mean * count;
            p[3 + o + d] = (var + mean * mean) * count;
        }
        p[3 + 2 * o] = count;
        ZooPolicy::from_params(&p, obs_dim, act_dim, "random").unwrap()
    }

    /// A zoo LSTM policy in the zoo's shape but `hidden` units wide, with
    /// random weights, and its value branch. The embedding's biases (±1.2 to
    /// 1.5, alternating) outweigh its weights' reach (±0.3 on 3 inputs of at
    /// most ±1.2), so no ReLU input comes near its kink, where central
    /// differences would fail; half the units are dead, half alive.
    fn small_zoo_lstm(obs_dim: usize, act_dim: usize, hidden: usize, rng: &mut ChaCha8Rng) -> (ZooLstmPolicy, LstmNet) {
        let mut net = |out: usize| {
            let sizes = [obs_dim, hidden, out];
            let mut p: Vec<f32> = (0..LstmNet::param_count(&sizes)).map(|_| rng.random_range(-0.6..0.6)).collect();
            p[..obs_dim * hidden].iter_mut().for_each(|w| *w *= 0.5);
            for (u, b) in p[obs_dim * hidden..][..hidden].iter_mut().enumerate() {
                *b = if u % 2 == 0 { 1.2 + b.abs() / 2.0 } else { -1.2 - b.abs() / 2.0 };
            }
            LstmNet::from_params(&sizes, p)
        };
        let (mean, value) = (net(act_dim), net(1));
        let filter = RunningMeanStd { mean: vec![0.1; obs_dim], var: vec![0.8; obs_dim], count: 10.0 };
        (ZooLstmPolicy { mean, logstd: vec![-0.3, 0.2], filter }, value)
    }

    /// A recurrent minibatch cut into slices of one game each, each slice
    /// two tasks (the policy, the value functions) as [`update`] cuts it for
    /// the pool's threads (each slice at its offset in the minibatch), gives
    /// in task order, up to rounding, the gradients and sums of the whole
    /// minibatch in one task of every network, which the finite-difference
    /// check below verifies; the games' episodes end at different steps.
    #[test]
    fn a_recurrent_minibatch_cut_into_games_sums_to_the_whole() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (obs_dim, act_dim, envs, steps) = (3, 2, 3, 5);
        let n = envs * steps;
        let cfg = TrainConfig { objective: Objective::ValueDiff, ..TrainConfig::default() };
        let (policy, value) = small_zoo_lstm(obs_dim, act_dim, 4, &mut rng);
        let victim_value = Mlp::new(&[obs_dim, 4, 1], 1.0, &mut rng);
        let policy = TrainedPolicy::ZooLstm(policy);
        let l = Learner::with(&cfg, policy, Network::Lstm(value), victim_value, ChaCha8Rng::seed_from_u64(0));
        let mut u = |k: usize, s: f32| (0..k).map(|_| rng.random_range(-s..s)).collect::<Vec<f32>>();
        let batch = Batch {
            obs: u(n * obs_dim, 1.0),
            actions: u(n * act_dim, 1.0),
            logp: u(n, 0.3).iter().map(|x| x - 2.0).collect(),
            values: u(n, 1.0),
            victim_values: u(n, 1.0),
            // Step-major: game 0 ends an episode at its step 1, game 2 at its step 3.
            dones: (0..n).map(|i| i == envs || i == 3 * envs + 2).collect(),
            start_states: u(envs * l.memory_len(), 0.8),
            ..Batch::default()
        };
        // The minibatch: games 2, 0, 1, each its segment of `steps` samples.
        let idx: Vec<usize> = [2, 0, 1].iter().flat_map(|&g| (0..steps).map(move |t| t * envs + g)).collect();
        let (adv, vadv, returns, victim_returns) = (u(n, 1.5), u(n, 1.5), u(n, 1.0), u(n, 1.0));
        let mb = minibatch(&batch, envs, [&adv, &vadv, &returns, &victim_returns], n);
        let whole = gradients(&l, &cfg, &mb, &idx, 0, Task::All);
        let tasks = Task::of_slice(true);
        let mut parts: Vec<Part> = idx
            .chunks(steps)
            .enumerate()
            .flat_map(|(t, chunk)| tasks.iter().map(move |&task| (t, chunk, task)))
            .map(|(t, chunk, task)| gradients(&l, &cfg, &mb, chunk, t * steps, task))
            .collect();
        assert_eq!(parts.len(), 2 * envs);
        // Summed as `update` sums them.
        let (sum, rest) = parts.split_first_mut().unwrap();
        sum_into(&mut sum.g_policy, rest, |p| &p.g_policy);
        sum_into(&mut sum.g_logstd, rest, |p| &p.g_logstd);
        sum_into(&mut sum.g_value, rest, |p| &p.g_value);
        sum_into(&mut sum.g_victim, rest, |p| &p.g_victim);
        for part in rest.iter() {
            sum.totals += &part.totals;
        }
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-5 * (1.0 + y.abs()));
        assert!(close(&sum.g_policy, &whole.g_policy), "policy: {:?} vs {:?}", sum.g_policy, whole.g_policy);
        assert!(close(&sum.g_logstd, &whole.g_logstd) && close(&sum.g_value, &whole.g_value));
        assert!(close(&sum.g_victim, &whole.g_victim));
        let (a, b) = (sum.totals, whole.totals);
        for (x, y) in [(a.policy_loss, b.policy_loss), (a.value_loss, b.value_loss), (a.approx_kl, b.approx_kl)] {
            assert!((x - y).abs() < 1e-5 * (1.0 + y.abs()), "{x} vs {y}");
        }
        assert!(whole.g_policy.iter().filter(|g| g.abs() > 1e-4).count() > whole.g_policy.len() / 2);
    }

    /// The whole chain — objective, the policy's log-likelihood (Gaussian;
    /// categorical with an action mask and an entropy bonus; a zoo MLP being
    /// fine-tuned, with the zoo's value branch as V^α; a zoo LSTM, whose
    /// policy and V^α run through time over two games' segments from recorded
    /// states, one game's episode ending in the middle), the networks —
    /// against central finite differences of the minibatch loss, for every
    /// objective. The zoo MLP's 64-wide layers are checked at every 7th parameter.
    #[test]
    fn policy_and_value_gradients_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (obs_dim, envs, n) = (3, 2, 6);
        let zoo = random_zoo(obs_dim, 2, &mut rng);
        let kinds = [
            (PolicyKind::Gaussian, 2),
            (PolicyKind::Categorical, 4),
            (PolicyKind::ZooMlp, 2),
            (PolicyKind::ZooLstm, 2),
        ];
        for (kind, out) in kinds {
            for objective in Objective::ALL {
                let mut cfg = TrainConfig { objective, victim_weight: 0.7, ..TrainConfig::default() };
                cfg.ppo.hidden = vec![5];
                cfg.ppo.victim_value_hidden = vec![4];
                let categorical = kind == PolicyKind::Categorical;
                if categorical {
                    cfg.ppo.ent_coef = 0.05;
                }
                let zoo_kind = matches!(kind, PolicyKind::ZooMlp | PolicyKind::ZooLstm);
                let recurrent = kind == PolicyKind::ZooLstm;
                let mut l = match kind {
                    PolicyKind::ZooMlp => Learner::from_zoo(&cfg, &zoo).unwrap(),
                    PolicyKind::ZooLstm => {
                        let (policy, value) = small_zoo_lstm(obs_dim, out, 4, &mut rng);
                        let victim_value = Mlp::new(&[obs_dim, 4, 1], 1.0, &mut ChaCha8Rng::seed_from_u64(1));
                        let policy = TrainedPolicy::ZooLstm(policy);
                        Learner::with(&cfg, policy, Network::Lstm(value), victim_value, ChaCha8Rng::seed_from_u64(0))
                    }
                    _ => Learner::new(&cfg, obs_dim, kind, out),
                };
                // Larger output weights and log-stds than at init, so every term matters.
                if !zoo_kind {
                    l.policy.params_mut().iter_mut().for_each(|p| *p = rng.random_range(-0.8..0.8));
                }
                if !categorical {
                    l.policy.logstd_mut().copy_from_slice(&[-0.3, 0.2]);
                }
                let mut u = |k: usize, s: f32| (0..k).map(|_| rng.random_range(-s..s)).collect::<Vec<f32>>();
                let obs = u(n * obs_dim, 1.0);
                let (actions, masks) = if categorical {
                    // Action r % 4, with action (r + 1) % 4 masked out in every other sample.
                    let actions = (0..n).map(|r| (r % out) as f32).collect();
                    let masks = (0..n).flat_map(|r| (0..out).map(move |j| r % 2 == 0 || j != (r + 1) % out)).collect();
                    (actions, masks)
                } else {
                    (u(n * out, 1.0), Vec::new())
                };
                let batch = Batch {
                    obs,
                    actions,
                    masks,
                    logp: u(n, 0.3).iter().map(|x| x - if categorical { 1.4 } else { 2.0 }).collect(),
                    values: u(n, 1.0),
                    victim_values: u(n, 1.0),
                    // Step-major: game 0's episode ends at its step 1 (sample 2), so its step 2 starts afresh.
                    dones: (0..n).map(|i| i == 2).collect(),
                    start_states: if recurrent { u(envs * l.memory_len(), 0.8) } else { Vec::new() },
                    ..Batch::default()
                };
                let mut batch = batch;
                // A recurrent minibatch is whole games' segments, one after the other.
                let idx: Vec<usize> = match recurrent {
                    true => (0..envs).flat_map(|g| (0..n / envs).map(move |t| t * envs + g)).collect(),
                    false => (0..n).collect(),
                };
                if zoo_kind {
                    // The zoo's value branch starts far from the random old values, where the clipped
                    // value loss has kinks; old values near its outputs keep the loss smooth.
                    let mb = minibatch(&batch, envs, [&[]; 4], n);
                    let obs = idx.iter().flat_map(|&i| batch.obs[i * obs_dim..(i + 1) * obs_dim].to_vec()).collect();
                    let mut part = Part { obs, ..Part::default() };
                    if recurrent {
                        segments(&l, &mb, &idx, &mut part);
                    }
                    let seqs = Sequences { count: envs, init: &part.init_value, resets: &part.resets };
                    let v = l.value.net().forward(&part.obs, recurrent.then_some(&seqs), &mut part.cache).to_vec();
                    let noise = u(n, 0.15);
                    for (r, &i) in idx.iter().enumerate() {
                        batch.values[i] = v[r] + noise[r];
                    }
                }
                let (adv, vadv, returns, victim_returns) = (u(n, 1.5), u(n, 1.5), u(n, 1.0), u(n, 1.0));
                let mb = minibatch(&batch, envs, [&adv, &vadv, &returns, &victim_returns], n);

                let part = gradients(&l, &cfg, &mb, &idx, 0, Task::All);
                let bits = |p: &Part| {
                    let all = [&p.g_policy, &p.g_logstd, &p.g_value, &p.g_victim];
                    all.into_iter().flatten().map(|g| g.to_bits()).collect::<Vec<_>>()
                };
                // A part reused from another minibatch: what it held does not matter.
                let mut reused = Part::default();
                for g in [&mut reused.g_policy, &mut reused.g_logstd, &mut reused.g_value, &mut reused.g_victim] {
                    *g = vec![f32::NAN; 1 << 16];
                }
                reused.reset(&l, Task::All, !mb.victim_adv.is_empty());
                part_gradients(&l, &cfg, &mb, (&idx, 0), Task::All, &mut reused);
                assert_eq!(bits(&reused), bits(&part), "{kind:?} {objective:?}: a reused part");
                // Feed-forward networks' first layers run together give the same bits.
                let mut joined = FirstLayers::default();
                if join_first_layers(&l, !mb.victim_adv.is_empty(), &mut joined) {
                    let together = Minibatch { first_layers: Some(&joined), ..mb };
                    let same = gradients(&l, &cfg, &together, &idx, 0, Task::All);
                    assert_eq!(bits(&same), bits(&part), "{kind:?} {objective:?}: first layers run together");
                    assert_eq!(format!("{:?}", same.totals), format!("{:?}", part.totals));
                }

                // The categorical's entropy bonus is part of its per-sample loss.
                let ent = if categorical { f64::from(cfg.ppo.ent_coef) } else { 0.0 };
                let losses = |l: &Learner| {
                    let mut p = Part::default();
                    p.reset(l, Task::All, !mb.victim_adv.is_empty());
                    part_gradients(l, &cfg, &mb, (&idx, 0), Task::All, &mut p);
                    let vf = f64::from(cfg.ppo.vf_coef);
                    let nf = n as f64;
                    (
                        (p.totals.policy_loss - ent * p.totals.entropy) / nf,
                        vf * p.totals.value_loss / nf,
                        vf * p.totals.victim_value_loss / nf,
                    )
                };
                let h = if zoo_kind { 2e-3f32 } else { 5e-3 };
                let check = |what: &str, analytic: &[f32], get: &dyn Fn(&mut Learner) -> &mut [f32], pick: usize| {
                    let stride = if kind == PolicyKind::ZooMlp && analytic.len() > 100 { 7 } else { 1 };
                    for (k, &g) in analytic.iter().enumerate().step_by(stride) {
                        let (mut up, mut down) = (l.clone(), l.clone());
                        get(&mut up)[k] += h;
                        get(&mut down)[k] -= h;
                        let f = |x: (f64, f64, f64)| [x.0, x.1, x.2][pick];
                        let fd = (f(losses(&up)) - f(losses(&down))) / (2.0 * f64::from(h));
                        let g = f64::from(g);
                        assert!(
                            (fd - g).abs() < 1e-2 * fd.abs().max(g.abs()) + 1e-4,
                            "{kind:?} {objective:?} {what}[{k}]: fd {fd} vs {g}"
                        );
                    }
                };
                check("policy", &part.g_policy, &|l| l.policy.params_mut(), 0);
                check("logstd", &part.g_logstd, &|l| l.policy.logstd_mut(), 0);
                check("V^a", &part.g_value, &|l| l.value.params_mut(), 1);
                check("V^v", &part.g_victim, &|l| l.victim_value.params_mut(), 2);
                assert!(part.g_policy.iter().any(|g| g.abs() > 1e-4), "{objective:?}: a test with real gradients");
                assert_eq!(part.g_logstd.len(), if categorical { 0 } else { out });
            }
        }
    }

    /// One slice's gradients with the networks' first layers on their own
    /// and run together, timed on one thread (an attack's networks, 256
    /// samples of 380 observations):
    /// `cargo test --release -p feint-ppo --lib -- --ignored --nocapture first_layers_timing`.
    #[test]
    #[ignore = "a timing report, not a check"]
    fn first_layers_timing() {
        let cfg = TrainConfig { objective: Objective::ValueDiff, ..TrainConfig::default() };
        let (obs_dim, act_dim, n) = (380, 17, 256);
        let l = Learner::new(&cfg, obs_dim, PolicyKind::Gaussian, act_dim);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut u = |k: usize| (0..k).map(|_| rng.random_range(-1.0..1.0)).collect::<Vec<f32>>();
        let (obs, actions, logp, values, victim_values) = (u(n * obs_dim), u(n * act_dim), u(n), u(n), u(n));
        let batch = Batch { obs, actions, logp, values, victim_values, dones: vec![false; n], ..Batch::default() };
        let (adv, vadv, returns, victim_returns) = (u(n), u(n), u(n), u(n));
        let mut joined = FirstLayers::default();
        assert!(join_first_layers(&l, true, &mut joined));
        let alone = minibatch(&batch, 1, [&adv, &vadv, &returns, &victim_returns], n);
        let together = Minibatch { first_layers: Some(&joined), ..alone };
        let (idx, mut part) = ((0..n).collect::<Vec<_>>(), Part::default());
        let mut seconds = [0.0; 2];
        for round in 0..204 {
            for (mb, s) in [&alone, &together].into_iter().zip(&mut seconds) {
                let t = std::time::Instant::now();
                part.reset(&l, Task::All, true);
                part_gradients(&l, &cfg, mb, (&idx, 0), Task::All, &mut part);
                // The first rounds warm the caches up.
                if round >= 4 {
                    *s += t.elapsed().as_secs_f64() / 200.0;
                }
            }
        }
        let [a, b] = seconds.map(|s| s * 1e3);
        eprintln!("a slice's gradients: first layers on their own {a:.3} ms, run together {b:.3} ms");
    }
}
