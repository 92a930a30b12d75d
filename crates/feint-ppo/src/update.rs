//! One PPO update over a buffer of collected samples whose advantages are already
//! computed (Algorithm 1, lines 9-11; GAE is the training loop's step
//! before, [`crate::buffer::Advantages`]): epochs of shuffled minibatches,
//! each taking one clipped-gradient Adam step on the policy + V^α and one on
//! V^v. It reads as CleanRL's `ppo_continuous_action.py`: minibatch →
//! forward → the loss terms → backward → clip → step, the loss being
//!
//!   loss = pg_loss − ent_coef · entropy + vf_coef · v_loss (+ vf_coef · victim_v_loss for V^v),
//!
//! `pg_loss` the objective's ([`crate::objective::policy_loss`]), the value
//! losses PPO's clipped one ([`value_loss`]). [`slice_gradients`] is that
//! loss's gradient on a set of samples; [`crate::slices`] runs it on the
//! pool's threads and sums. A recurrent policy learns by truncated
//! backpropagation through time: its minibatches are whole games' sequences
//! (a shuffled subset of the games, `num_envs / num_minibatches` per
//! minibatch, as CleanRL's `ppo_atari_lstm.py`), each run again from the
//! state the collection recorded at the sequence's start, reset where an episode
//! started.

use crate::buffer::{Advantages, Buffer};
use crate::config::TrainConfig;
use crate::learner::Learner;
use crate::likelihood;
use crate::objective::{Weights, normalize, policy_loss, value_loss};
use crate::slices::{Cut, Fused, Slice, Slot, Task, Totals, UpdateScratch};
use feint_nn::{Net, Sequences, clip_grad_norm};
use rand::seq::SliceRandom;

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
    /// Pearson correlation of the buffer's Â^α and Â^v (-1: zero-sum).
    pub adv_victim_corr: f64,
    /// Share of samples outside the trust region whose victim term still has
    /// a gradient, and share where it drives ρ further out.
    pub victim_grad_outside_frac: f64,
    pub victim_push_out_frac: f64,
    /// Seconds spent in the minibatches' forward and backward passes (for
    /// a recurrent policy: its backpropagation through time), summed.
    pub gradient_seconds: f64,
}

/// What every slice of a minibatch reads.
pub struct Minibatch<'a> {
    pub buffer: &'a Buffer,
    /// Games in the buffer (it is step-major: sample `t · envs + game`).
    pub envs: usize,
    /// Normalized advantages of the whole minibatch, in its sample order.
    pub adv: &'a [f32],
    pub victim_adv: &'a [f32],
    /// The reward difference's (empty without it).
    pub diff_adv: &'a [f32],
    pub returns: &'a [f32],
    pub victim_returns: &'a [f32],
    /// Size of the whole minibatch (losses are means over it).
    pub size: usize,
}

/// Runs the PPO update on `buffer` with its `advantages`, at learning rate
/// `lr`: epochs of shuffled minibatches, each one clipped Adam step of the
/// policy + V^α together and one of V^v on its own.
#[allow(clippy::too_many_arguments)]
pub fn update(
    learner: &mut Learner,
    cfg: &TrainConfig,
    buffer: &Buffer,
    advantages: &Advantages,
    lr: f32,
    scratch: &mut UpdateScratch,
    pool: &rayon::ThreadPool,
) -> UpdateStats {
    let p = &cfg.ppo;
    let (n, envs) = (buffer.len(), p.num_envs);
    let use_victim = cfg.objective.uses_victim_value();
    let Advantages { adv, returns, victim_adv, victim_returns, diff_adv, diff_returns } = advantages;
    for opt in [&mut learner.opt_policy, &mut learner.opt_logstd, &mut learner.opt_value, &mut learner.opt_victim_value]
    {
        opt.lr = f64::from(lr);
    }

    // What is shuffled and cut into minibatches: samples, or for a recurrent
    // policy whole games (each its sequence of `steps` samples).
    let steps = n / envs;
    let recurrent = learner.policy.is_recurrent();
    let (units, unit) = if recurrent { (envs, steps) } else { (n, 1) };
    let mb_units = units / p.num_minibatches.max(1);
    let mb_size = mb_units * unit;
    let cut = Cut::new(mb_units, unit, recurrent);
    let mut order: Vec<usize> = (0..units).collect();
    let mut stats = UpdateStats::default();
    let mut minibatches = 0.0f64;
    for _ in 0..p.update_epochs {
        order.shuffle(&mut learner.rng);
        for chosen in order.chunks(mb_units).filter(|c| c.len() == mb_units && !c.is_empty()) {
            // The minibatch's samples, and its advantages normalized over it.
            let idx: Vec<usize> = match unit {
                1 => chosen.to_vec(),
                _ => chosen.iter().flat_map(|&game| (0..steps).map(move |t| t * envs + game)).collect(),
            };
            // An empty column (a network the run does not have) stays empty.
            let column = |all: &[f32]| -> Vec<f32> {
                if all.is_empty() { Vec::new() } else { idx.iter().map(|&i| all[i]).collect() }
            };
            let normalized = |all: &[f32]| {
                let mut x = column(all);
                normalize(&mut x);
                x
            };
            let (mb_adv, mb_victim_adv, mb_diff_adv) = (normalized(adv), normalized(victim_adv), normalized(diff_adv));
            let (mb_returns, mb_victim_returns) = (column(returns), column(victim_returns));
            let mb = Minibatch {
                buffer,
                envs,
                adv: &mb_adv,
                victim_adv: &mb_victim_adv,
                diff_adv: &mb_diff_adv,
                returns: &mb_returns,
                victim_returns: &mb_victim_returns,
                size: mb_size,
            };

            // Forward, the loss terms and backward, in slices on the pool.
            let l = &*learner;
            let (grads, totals, seconds) =
                scratch.gradients(l, buffer, (&idx, cut), use_victim, pool, |slice, samples, offset, task, fused| {
                    slice_gradients(l, cfg, &mb, (samples, offset), task, fused, slice)
                });
            stats.gradient_seconds += seconds;
            let entropy = likelihood::mean_entropy(&learner.policy, totals.entropy, mb_size);

            // Clip by the global norm, then step.
            likelihood::entropy_bonus_gradient(&learner.policy, p.ent_coef, &mut grads.logstd);
            let norm = clip_grad_norm(&mut [&mut grads.policy, &mut grads.logstd, &mut grads.value], p.max_grad_norm);
            learner.opt_policy.step(learner.policy.params_mut(), &grads.policy);
            learner.opt_logstd.step(learner.policy.logstd_mut(), &grads.logstd);
            learner.opt_value.step(learner.value.params_mut(), &grads.value);
            if use_victim {
                clip_grad_norm(&mut [&mut grads.victim_value], p.max_grad_norm);
                learner.opt_victim_value.step(learner.victim_value.params_mut(), &grads.victim_value);
            }
            stats.add_minibatch(&totals, mb_size, entropy, norm);
            minibatches += 1.0;
        }
    }
    stats.average(minibatches);
    stats.explained_variance = explained_variance(&buffer.values, returns);
    stats.diff_explained_variance =
        if diff_adv.is_empty() { f64::NAN } else { explained_variance(&buffer.diff_values, diff_returns) };
    if use_victim {
        stats.victim_explained_variance = explained_variance(&buffer.victim_values, victim_returns);
        stats.adv_victim_corr = correlation(adv, victim_adv);
    } else {
        stats.victim_explained_variance = f64::NAN;
        stats.adv_victim_corr = f64::NAN;
        (stats.victim_grad_outside_frac, stats.victim_push_out_frac) = (f64::NAN, f64::NAN);
    }
    stats
}

/// The gradient of the minibatch's mean loss, restricted to the samples
/// `idx` (at `offset` of the minibatch), for the networks `task` trains,
/// into `slice` (whose rows [`Slice::gather`] took); the loss terms' sums go
/// to its totals. For a recurrent policy `idx` is whole games' sequences, one
/// after another.
pub fn slice_gradients(
    l: &Learner,
    cfg: &TrainConfig,
    mb: &Minibatch,
    (idx, offset): (&[usize], usize),
    task: Task,
    fused: Fused,
    slice: &mut Slice,
) {
    let recurrent = l.policy.is_recurrent();
    if recurrent {
        sequences(l, mb, idx, slice);
    }
    // Sequences in the slice (a recurrent one's games).
    let count = idx.len() / (mb.buffer.len() / mb.envs);
    if task.trains_policy() {
        policy_terms(l, cfg, mb, (idx, offset), count, fused, slice);
    }
    if task.trains_values() {
        // V^α, and V^v with the victim's returns (Algorithm 1, line 11).
        let (resets, init) = (std::mem::take(&mut slice.resets), std::mem::take(&mut slice.init_value));
        let seqs = recurrent.then(|| Sequences { count, init: &init, resets: &resets });
        let (value, old, returns) = (l.value.net(), &mb.buffer.values, mb.returns);
        slice.totals.value_loss +=
            value_term(value, Slot::Value, seqs.as_ref(), mb, (idx, offset), old, returns, cfg, fused, slice);
        (slice.resets, slice.init_value) = (resets, init);
        if !mb.victim_adv.is_empty() {
            let (victim, old, returns) = (Net::Mlp(&l.victim_value), &mb.buffer.victim_values, mb.victim_returns);
            slice.totals.victim_value_loss +=
                value_term(victim, Slot::VictimValue, None, mb, (idx, offset), old, returns, cfg, fused, slice);
        }
    }
}

/// The policy's terms of the loss on a slice: log-probabilities of the
/// taken actions under the new parameters, the ratio ρ, the objective's
/// `pg_loss` and the entropy bonus, and their gradient.
fn policy_terms(
    l: &Learner,
    cfg: &TrainConfig,
    mb: &Minibatch,
    (idx, offset): (&[usize], usize),
    count: usize,
    fused: Fused,
    slice: &mut Slice,
) {
    let p = &cfg.ppo;
    let (k, out_dim, inv) = (idx.len(), l.policy.out_dim(), 1.0 / mb.size as f32);
    // Forward.
    let (resets, init) = (std::mem::take(&mut slice.resets), std::mem::take(&mut slice.init_policy));
    let seqs = l.policy.is_recurrent().then(|| Sequences { count, init: &init, resets: &resets });
    let out = slice.forward(l.policy.net(), Slot::Policy, seqs.as_ref(), fused).to_vec();
    (slice.resets, slice.init_policy) = (resets, init);
    slice.out.clear();
    slice.out.extend_from_slice(&out);
    let masks =
        |r: usize| (!mb.buffer.masks.is_empty()).then(|| &mb.buffer.masks[idx[r] * out_dim..(idx[r] + 1) * out_dim]);
    let logp = likelihood::log_prob(&l.policy, &slice.act, &mut slice.out, &masks, &mut slice.totals.entropy);

    // ρ and the approximate KL (CleanRL's old_approx_kl, approx_kl, clipfracs).
    let mut ratio = Vec::with_capacity(k);
    for (r, &i) in idx.iter().enumerate() {
        let log_ratio = logp[r] - mb.buffer.logp[i];
        let rho = log_ratio.exp();
        slice.totals.old_approx_kl += f64::from(-log_ratio);
        slice.totals.approx_kl += f64::from((rho - 1.0) - log_ratio);
        slice.totals.clipped += usize::from((rho - 1.0).abs() > p.clip_coef);
        ratio.push(rho);
    }

    // pg_loss: the objective's, averaged over this slice.
    let adv = &mb.adv[offset..offset + k];
    let (victim_adv, diff_adv) = (window(mb.victim_adv, offset, k), window(mb.diff_adv, offset, k));
    slice.d_logp.resize(k, 0.0);
    let weights = Weights { victim: cfg.victim_weight, diff: cfg.diff_weight };
    let pg = policy_loss(cfg.objective, &ratio, adv, victim_adv, diff_adv, weights, p.clip_coef, &mut slice.d_logp);
    slice.totals.policy_loss += f64::from(pg.loss) * k as f64;
    slice.totals.victim_grad_outside += pg.victim_grad_outside;
    slice.totals.victim_push_out += pg.victim_push_out;

    // Backward: pg_loss's gradient rescaled from this slice's mean to the
    // minibatch's, and the entropy bonus where it flows through the outputs.
    let scale = k as f32 * inv;
    slice.d_logp.iter_mut().for_each(|g| *g *= scale);
    slice.d_out.resize(k * out_dim, 0.0);
    let (act, out, d_logp) = (&slice.act, &slice.out, &slice.d_logp);
    likelihood::backward(&l.policy, act, out, d_logp, p.ent_coef * inv, &mut slice.d_out, &mut slice.grads.logstd);
    l.policy.net().gradient(&slice.obs, &mut slice.cache, &slice.d_out, &mut slice.grads.policy);
}

/// One value network's term of the loss on a slice, `vf_coef` · its
/// clipped value loss (Algorithm 1, line 11): the loss summed over the
/// slice's samples (the caller's totals), its gradient of the minibatch mean
/// written into the network's gradient.
#[allow(clippy::too_many_arguments)]
fn value_term(
    net: Net,
    slot: Slot,
    seqs: Option<&Sequences>,
    mb: &Minibatch,
    (idx, offset): (&[usize], usize),
    old: &[f32],
    returns: &[f32],
    cfg: &TrainConfig,
    fused: Fused,
    slice: &mut Slice,
) -> f64 {
    let p = &cfg.ppo;
    let (k, inv) = (idx.len(), 1.0 / mb.size as f32);
    let v = slice.forward(net, slot, seqs, fused).to_vec();
    let v_old: Vec<f32> = idx.iter().map(|&i| old[i]).collect();
    let mut d_v = vec![0.0; k];
    let loss = value_loss(&v, &v_old, &returns[offset..offset + k], p.clip_coef, p.clip_vloss, &mut d_v);
    let scale = p.vf_coef * k as f32 * inv;
    d_v.iter_mut().for_each(|g| *g *= scale);
    let grad = match slot {
        Slot::VictimValue => &mut slice.grads.victim_value,
        _ => &mut slice.grads.value,
    };
    net.gradient(&slice.obs, &mut slice.cache, &d_v, grad);
    f64::from(loss) * k as f64
}

/// A recurrent slice's sequences: for each game's sequence in `idx` (its
/// steps in order), where an episode starts (after a step that ended one;
/// the sequence's first step starts from the recorded state) and the
/// recorded initial states of the policy and V^α.
fn sequences(l: &Learner, mb: &Minibatch, idx: &[usize], slice: &mut Slice) {
    let steps = mb.buffer.len() / mb.envs;
    let p_len = l.policy.net().state_len();
    let memory = l.memory_len();
    slice.resets.clear();
    slice.init_policy.clear();
    slice.init_value.clear();
    for sequence in idx.chunks_exact(steps) {
        let game = sequence[0];
        debug_assert!(sequence.iter().enumerate().all(|(t, &i)| i == t * mb.envs + game), "not a whole sequence");
        slice.resets.extend(sequence.iter().map(|&i| i >= mb.envs && mb.buffer.dones[i - mb.envs]));
        let start = &mb.buffer.start_states[game * memory..(game + 1) * memory];
        slice.init_policy.extend_from_slice(&start[..p_len]);
        slice.init_value.extend_from_slice(&start[p_len..]);
    }
}

/// Samples `offset..offset + k` of a minibatch's advantage column (empty where the run has none).
fn window(column: &[f32], offset: usize, k: usize) -> &[f32] {
    if column.is_empty() { column } else { &column[offset..offset + k] }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slices::{Gradients, join_first_layers, sum_gradients};
    use feint_agents::{PolicyKind, RunningMeanStd, TrainedPolicy, ZooLstmPolicy, ZooPolicy};
    use feint_nn::{FirstLayers, Mlp, Network};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A minibatch of `size` samples of `buffer` with these advantages and
    /// returns (the adversary's, the victim's, the adversary's, the victim's).
    fn minibatch<'a>(buffer: &'a Buffer, envs: usize, columns: [&'a [f32]; 4], size: usize) -> Minibatch<'a> {
        let [adv, victim_adv, returns, victim_returns] = columns;
        Minibatch { buffer, envs, adv, victim_adv, diff_adv: &[], returns, victim_returns, size }
    }

    /// A task's gradients on the samples `idx` (at `offset` of `mb`) into
    /// `slice`, as [`UpdateScratch::gradients`] runs each.
    #[allow(clippy::too_many_arguments)]
    fn run(
        l: &Learner,
        cfg: &TrainConfig,
        mb: &Minibatch,
        (idx, offset): (&[usize], usize),
        task: Task,
        fused: Fused,
        slice: &mut Slice,
    ) {
        slice.prepare(l, mb.buffer, idx, (task, !mb.victim_adv.is_empty()), fused);
        slice_gradients(l, cfg, mb, (idx, offset), task, fused, slice);
    }

    /// A fresh task's gradients on the samples `idx` (at `offset` of `mb`),
    /// each network on its own.
    fn gradients(l: &Learner, cfg: &TrainConfig, mb: &Minibatch, idx: &[usize], offset: usize, task: Task) -> Slice {
        let mut slice = Slice::default();
        run(l, cfg, mb, (idx, offset), task, Fused(None), &mut slice);
        slice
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
        let buffer = Buffer {
            obs: u(n * obs_dim, 1.0),
            actions: u(n * act_dim, 1.0),
            logp: u(n, 0.3).iter().map(|x| x - 2.0).collect(),
            values: u(n, 1.0),
            victim_values: u(n, 1.0),
            // Step-major: game 0 ends an episode at its step 1, game 2 at its step 3.
            dones: (0..n).map(|i| i == envs || i == 3 * envs + 2).collect(),
            start_states: u(envs * l.memory_len(), 0.8),
            ..Buffer::default()
        };
        // The minibatch: games 2, 0, 1, each its sequence of `steps` samples.
        let idx: Vec<usize> = [2, 0, 1].iter().flat_map(|&g| (0..steps).map(move |t| t * envs + g)).collect();
        let (adv, vadv, returns, victim_returns) = (u(n, 1.5), u(n, 1.5), u(n, 1.0), u(n, 1.0));
        let mb = minibatch(&buffer, envs, [&adv, &vadv, &returns, &victim_returns], n);
        let whole = gradients(&l, &cfg, &mb, &idx, 0, Task::All);
        let tasks = Task::of_slice(true);
        let mut parts: Vec<Slice> = idx
            .chunks(steps)
            .enumerate()
            .flat_map(|(t, chunk)| tasks.iter().map(move |&task| (t, chunk, task)))
            .map(|(t, chunk, task)| gradients(&l, &cfg, &mb, chunk, t * steps, task))
            .collect();
        assert_eq!(parts.len(), 2 * envs);
        // Summed as `update` sums them.
        let (sum, rest) = parts.split_first_mut().unwrap();
        sum_gradients(sum, rest);
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-5 * (1.0 + y.abs()));
        assert!(
            close(&sum.grads.policy, &whole.grads.policy),
            "policy: {:?} vs {:?}",
            sum.grads.policy,
            whole.grads.policy
        );
        assert!(close(&sum.grads.logstd, &whole.grads.logstd) && close(&sum.grads.value, &whole.grads.value));
        assert!(close(&sum.grads.victim_value, &whole.grads.victim_value));
        let (a, b) = (sum.totals, whole.totals);
        for (x, y) in [(a.policy_loss, b.policy_loss), (a.value_loss, b.value_loss), (a.approx_kl, b.approx_kl)] {
            assert!((x - y).abs() < 1e-5 * (1.0 + y.abs()), "{x} vs {y}");
        }
        assert!(whole.grads.policy.iter().filter(|g| g.abs() > 1e-4).count() > whole.grads.policy.len() / 2);
    }

    /// The whole chain — objective, the policy's log-likelihood (Gaussian;
    /// categorical with an action mask and an entropy bonus; a zoo MLP being
    /// fine-tuned, with the zoo's value branch as V^α; a zoo LSTM, whose
    /// policy and V^α run through time over two games' sequences from recorded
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
                let buffer = Buffer {
                    obs,
                    actions,
                    masks,
                    logp: u(n, 0.3).iter().map(|x| x - if categorical { 1.4 } else { 2.0 }).collect(),
                    values: u(n, 1.0),
                    victim_values: u(n, 1.0),
                    // Step-major: game 0's episode ends at its step 1 (sample 2), so its step 2 starts afresh.
                    dones: (0..n).map(|i| i == 2).collect(),
                    start_states: if recurrent { u(envs * l.memory_len(), 0.8) } else { Vec::new() },
                    ..Buffer::default()
                };
                let mut buffer = buffer;
                // A recurrent minibatch is whole games' sequences, one after the other.
                let idx: Vec<usize> = match recurrent {
                    true => (0..envs).flat_map(|g| (0..n / envs).map(move |t| t * envs + g)).collect(),
                    false => (0..n).collect(),
                };
                if zoo_kind {
                    // The zoo's value branch starts far from the random old values, where the clipped
                    // value loss has kinks; old values near its outputs keep the loss smooth.
                    let mb = minibatch(&buffer, envs, [&[]; 4], n);
                    let obs = idx.iter().flat_map(|&i| buffer.obs[i * obs_dim..(i + 1) * obs_dim].to_vec()).collect();
                    let mut part = Slice::default();
                    part.obs = obs;
                    if recurrent {
                        sequences(&l, &mb, &idx, &mut part);
                    }
                    let seqs = Sequences { count: envs, init: &part.init_value, resets: &part.resets };
                    let v = l.value.net().forward(&part.obs, recurrent.then_some(&seqs), &mut part.cache).to_vec();
                    let noise = u(n, 0.15);
                    for (r, &i) in idx.iter().enumerate() {
                        buffer.values[i] = v[r] + noise[r];
                    }
                }
                let (adv, vadv, returns, victim_returns) = (u(n, 1.5), u(n, 1.5), u(n, 1.0), u(n, 1.0));
                let mb = minibatch(&buffer, envs, [&adv, &vadv, &returns, &victim_returns], n);

                let part = gradients(&l, &cfg, &mb, &idx, 0, Task::All);
                let bits = |p: &Slice| {
                    let Gradients { policy, logstd, value, victim_value } = &p.grads;
                    let all = [policy, logstd, value, victim_value];
                    all.into_iter().flatten().map(|g| g.to_bits()).collect::<Vec<_>>()
                };
                // A part reused from another minibatch: what it held does not matter.
                let mut reused = Slice::default();
                let g = &mut reused.grads;
                for g in [&mut g.policy, &mut g.logstd, &mut g.value, &mut g.victim_value] {
                    *g = vec![f32::NAN; 1 << 16];
                }
                run(&l, &cfg, &mb, (&idx, 0), Task::All, Fused(None), &mut reused);
                assert_eq!(bits(&reused), bits(&part), "{kind:?} {objective:?}: a reused part");
                // Feed-forward networks' first layers run together give the same bits.
                let mut joined = FirstLayers::default();
                if join_first_layers(&l, !mb.victim_adv.is_empty(), &mut joined) {
                    let mut same = Slice::default();
                    run(&l, &cfg, &mb, (&idx, 0), Task::All, Fused(Some(&joined)), &mut same);
                    assert_eq!(bits(&same), bits(&part), "{kind:?} {objective:?}: first layers run together");
                    assert_eq!(format!("{:?}", same.totals), format!("{:?}", part.totals));
                }

                // The categorical's entropy bonus is part of its per-sample loss.
                let ent = if categorical { f64::from(cfg.ppo.ent_coef) } else { 0.0 };
                let losses = |l: &Learner| {
                    let mut p = Slice::default();
                    run(l, &cfg, &mb, (&idx, 0), Task::All, Fused(None), &mut p);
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
                check("policy", &part.grads.policy, &|l| l.policy.params_mut(), 0);
                check("logstd", &part.grads.logstd, &|l| l.policy.logstd_mut(), 0);
                check("V^a", &part.grads.value, &|l| l.value.params_mut(), 1);
                check("V^v", &part.grads.victim_value, &|l| l.victim_value.params_mut(), 2);
                assert!(part.grads.policy.iter().any(|g| g.abs() > 1e-4), "{objective:?}: a test with real gradients");
                assert_eq!(part.grads.logstd.len(), if categorical { 0 } else { out });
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
        let buffer = Buffer { obs, actions, logp, values, victim_values, dones: vec![false; n], ..Buffer::default() };
        let (adv, vadv, returns, victim_returns) = (u(n), u(n), u(n), u(n));
        let mut joined = FirstLayers::default();
        assert!(join_first_layers(&l, true, &mut joined));
        let mb = minibatch(&buffer, 1, [&adv, &vadv, &returns, &victim_returns], n);
        let (idx, mut part) = ((0..n).collect::<Vec<_>>(), Slice::default());
        let mut seconds = [0.0; 2];
        for round in 0..204 {
            for (fused, s) in [Fused(None), Fused(Some(&joined))].into_iter().zip(&mut seconds) {
                let t = std::time::Instant::now();
                run(&l, &cfg, &mb, (&idx, 0), Task::All, fused, &mut part);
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
