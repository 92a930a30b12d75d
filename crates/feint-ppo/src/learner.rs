//! The learner's state — policy, V^α, V^v, their Adam states, the reward
//! normalizers, the RNG and the counters — and one PPO update over a rollout
//! batch (Algorithm 1, lines 9-11): GAE for both value functions, then
//! epochs of shuffled minibatches, each taking one clipped-gradient Adam step
//! on the policy + V^α and one on V^v.

use crate::config::AttackConfig;
use crate::gae::gae;
use crate::objective::{normalize, policy_loss, value_loss};
use feint_agents::{GaussianPolicy, RunningMeanStd};
use feint_nn::{clip_grad_norm, Adam, Mlp, MlpCache};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const LOG_SQRT_2PI: f32 = 0.918_938_5;

/// A fresh Adam with the run's learning rate and eps.
pub fn adam(n: usize, cfg: &AttackConfig) -> Adam {
    Adam::new(n, f64::from(cfg.ppo.learning_rate), f64::from(cfg.ppo.adam_eps))
}

/// Runs `net` on a batch without keeping activations.
pub fn infer(net: &Mlp, x: &[f32], batch: usize, out: &mut [f32]) {
    let mut scratch = vec![0.0; net.scratch_len(batch)];
    net.forward_into(x, batch, &mut scratch, out);
}

/// Everything that must survive a checkpoint.
#[derive(Debug, Clone)]
pub struct Learner {
    pub policy: GaussianPolicy,
    pub value: Mlp,
    pub victim_value: Mlp,
    pub opt_policy: Adam,
    pub opt_logstd: Adam,
    pub opt_value: Adam,
    pub opt_victim_value: Adam,
    /// Running std of the discounted return, for the adversary's / victim's reward.
    pub ret_rms: RunningMeanStd,
    pub victim_ret_rms: RunningMeanStd,
    pub rng: ChaCha8Rng,
    pub global_step: u64,
    pub update: usize,
}

impl Learner {
    pub fn new(cfg: &AttackConfig, obs_dim: usize, act_dim: usize) -> Learner {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let layers = |hidden: &[usize], out: usize| -> Vec<usize> {
            std::iter::once(obs_dim).chain(hidden.iter().copied()).chain(std::iter::once(out)).collect()
        };
        let p = &cfg.ppo;
        let mean = Mlp::new(&layers(&p.hidden, act_dim), 0.01, &mut rng);
        let value = Mlp::new(&layers(&p.hidden, 1), 1.0, &mut rng);
        let victim_value = Mlp::new(&layers(&p.victim_value_hidden, 1), 1.0, &mut rng);
        Learner {
            opt_policy: adam(mean.num_params(), cfg),
            opt_logstd: adam(act_dim, cfg),
            opt_value: adam(value.num_params(), cfg),
            opt_victim_value: adam(victim_value.num_params(), cfg),
            policy: GaussianPolicy {
                mean,
                logstd: vec![0.0; act_dim],
                obs_rms: RunningMeanStd::new(obs_dim),
                clip_obs: p.clip_obs,
            },
            value,
            victim_value,
            ret_rms: RunningMeanStd::new(1),
            victim_ret_rms: RunningMeanStd::new(1),
            rng,
            global_step: 0,
            update: 0,
        }
    }

    /// Samples actions for a batch of normalized observations; writes the
    /// actions and their log-probabilities.
    pub fn sample(&mut self, obs: &[f32], batch: usize, actions: &mut [f32], logp: &mut [f32]) {
        let act = self.policy.act_dim();
        infer(&self.policy.mean, obs, batch, actions);
        for b in 0..batch {
            let mut lp = 0.0;
            for j in 0..act {
                let n: f32 = StandardNormal.sample(&mut self.rng);
                let ls = self.policy.logstd[j];
                actions[b * act + j] += ls.exp() * n;
                lp += -0.5 * n * n - ls - LOG_SQRT_2PI;
            }
            logp[b] = lp;
        }
    }
}

/// One rollout's data, step-major ([step][env]).
#[derive(Debug, Default)]
pub struct Batch {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logp: Vec<f32>,
    pub values: Vec<f32>,
    pub victim_values: Vec<f32>,
    pub rewards: Vec<f32>,
    pub victim_rewards: Vec<f32>,
    pub dones: Vec<bool>,
}

impl Batch {
    pub fn clear(&mut self) {
        self.obs.clear();
        self.actions.clear();
        self.logp.clear();
        self.values.clear();
        self.victim_values.clear();
        self.rewards.clear();
        self.victim_rewards.clear();
        self.dones.clear();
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
    pub grad_norm: f64,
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

/// Copies rows `idx` of a row-major `[_, dim]` matrix into `out`.
fn gather(src: &[f32], dim: usize, idx: &[usize], out: &mut Vec<f32>) {
    out.clear();
    idx.iter().for_each(|&i| out.extend_from_slice(&src[i * dim..(i + 1) * dim]));
}

/// Scratch buffers reused across updates.
#[derive(Debug, Default)]
pub struct UpdateScratch {
    cache: MlpCache,
    obs: Vec<f32>,
    act: Vec<f32>,
    d_out: Vec<f32>,
    g_policy: Vec<f32>,
    g_logstd: Vec<f32>,
    g_value: Vec<f32>,
    g_victim: Vec<f32>,
}

/// Runs the PPO update on `batch` (Algorithm 1, lines 9-11). `last_*` are
/// the value estimates of the observation after the rollout's last step.
pub fn update(
    learner: &mut Learner,
    cfg: &AttackConfig,
    batch: &Batch,
    last_values: &[f32],
    last_victim_values: &[f32],
    lr: f32,
    s: &mut UpdateScratch,
) -> UpdateStats {
    let p = &cfg.ppo;
    let n = batch.logp.len();
    let envs = p.num_envs;
    let (obs_dim, act_dim) = (learner.policy.obs_dim(), learner.policy.act_dim());
    let use_victim = cfg.objective.uses_victim_value();

    let (mut adv, mut ret) = (vec![0.0; n], vec![0.0; n]);
    gae(&batch.rewards, &batch.values, &batch.dones, last_values, envs, p.gamma, p.gae_lambda, &mut adv, &mut ret);
    let (mut vadv, mut vret) = (vec![0.0; n], vec![0.0; n]);
    if use_victim {
        let (r, v) = (&batch.victim_rewards, &batch.victim_values);
        gae(r, v, &batch.dones, last_victim_values, envs, p.gamma, p.gae_lambda, &mut vadv, &mut vret);
    }

    let mb = n / p.num_minibatches.max(1);
    let mut order: Vec<usize> = (0..n).collect();
    let mut stats = UpdateStats::default();
    let mut count = 0.0f64;
    let (mut mb_adv, mut mb_vadv) = (Vec::new(), Vec::new());
    let (mut ratio, mut d_logp, mut d_v, mut v_old, mut r_mb) = (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..p.update_epochs {
        order.shuffle(&mut learner.rng);
        for idx in order.chunks(mb).filter(|c| c.len() == mb) {
            gather(&batch.obs, obs_dim, idx, &mut s.obs);
            gather(&batch.actions, act_dim, idx, &mut s.act);

            // Policy: log-probabilities of the taken actions under the new parameters.
            let mu = learner.policy.mean.forward(&s.obs, mb, &mut s.cache).to_vec();
            let logstd = learner.policy.logstd.clone();
            ratio.clear();
            let (mut kl, mut old_kl, mut clipped) = (0.0f64, 0.0f64, 0usize);
            for (k, &i) in idx.iter().enumerate() {
                let mut lp = 0.0;
                for j in 0..act_dim {
                    let z = (s.act[k * act_dim + j] - mu[k * act_dim + j]) / logstd[j].exp();
                    lp += -0.5 * z * z - logstd[j] - LOG_SQRT_2PI;
                }
                let log_ratio = lp - batch.logp[i];
                let r = log_ratio.exp();
                old_kl += f64::from(-log_ratio);
                kl += f64::from((r - 1.0) - log_ratio);
                clipped += usize::from((r - 1.0).abs() > p.clip_coef);
                ratio.push(r);
            }
            mb_adv.clear();
            mb_adv.extend(idx.iter().map(|&i| adv[i]));
            normalize(&mut mb_adv);
            mb_vadv.clear();
            if use_victim {
                mb_vadv.extend(idx.iter().map(|&i| vadv[i]));
                normalize(&mut mb_vadv);
            }
            d_logp.resize(mb, 0.0);
            let pg_loss = policy_loss(
                cfg.objective, &ratio, &mb_adv, &mb_vadv, cfg.victim_weight, p.clip_coef, &mut d_logp,
            );

            // Chain rule through the Gaussian: d logπ/dμ = (a-μ)/σ², d logπ/d logσ = z² - 1;
            // the entropy bonus adds -ent_coef to every d loss / d logσ.
            s.d_out.resize(mb * act_dim, 0.0);
            s.g_logstd.clear();
            s.g_logstd.resize(act_dim, -p.ent_coef);
            for k in 0..mb {
                for j in 0..act_dim {
                    let std = logstd[j].exp();
                    let diff = s.act[k * act_dim + j] - mu[k * act_dim + j];
                    s.d_out[k * act_dim + j] = d_logp[k] * diff / (std * std);
                    s.g_logstd[j] += d_logp[k] * ((diff / std).powi(2) - 1.0);
                }
            }
            s.g_policy.clear();
            s.g_policy.resize(learner.policy.mean.num_params(), 0.0);
            learner.policy.mean.backward(&mut s.cache, &s.d_out, &mut s.g_policy);

            // V^α: clipped value loss, scaled by vf_coef, in the same optimizer step.
            let v_loss = value_step(&learner.value, idx, &batch.values, &ret, p, &mut *s, &mut v_old, &mut r_mb, &mut d_v);
            let mut g_value = std::mem::take(&mut s.g_value);
            let norm = clip_grad_norm(&mut [&mut s.g_policy, &mut s.g_logstd, &mut g_value], p.max_grad_norm);
            for opt in [&mut learner.opt_policy, &mut learner.opt_logstd, &mut learner.opt_value, &mut learner.opt_victim_value] {
                opt.lr = f64::from(lr);
            }
            learner.opt_policy.step(learner.policy.mean.params_mut(), &s.g_policy);
            learner.opt_logstd.step(&mut learner.policy.logstd, &s.g_logstd);
            learner.opt_value.step(learner.value.params_mut(), &g_value);
            s.g_value = g_value;

            // V^v (Algorithm 1, line 11): its own loss and Adam.
            if use_victim {
                let vv_loss = value_step(
                    &learner.victim_value, idx, &batch.victim_values, &vret, p, &mut *s, &mut v_old, &mut r_mb, &mut d_v,
                );
                let mut g = std::mem::take(&mut s.g_value);
                clip_grad_norm(&mut [&mut g], p.max_grad_norm);
                learner.opt_victim_value.step(learner.victim_value.params_mut(), &g);
                s.g_victim = g;
                stats.victim_value_loss += f64::from(vv_loss);
            }

            let entropy: f32 = logstd.iter().map(|ls| ls + 0.5 + LOG_SQRT_2PI).sum();
            stats.policy_loss += f64::from(pg_loss);
            stats.value_loss += f64::from(v_loss);
            stats.entropy += f64::from(entropy);
            stats.approx_kl += kl / mb as f64;
            stats.old_approx_kl += old_kl / mb as f64;
            stats.clipfrac += clipped as f64 / mb as f64;
            stats.grad_norm += f64::from(norm);
            count += 1.0;
        }
    }
    for x in [
        &mut stats.policy_loss,
        &mut stats.value_loss,
        &mut stats.victim_value_loss,
        &mut stats.entropy,
        &mut stats.approx_kl,
        &mut stats.old_approx_kl,
        &mut stats.clipfrac,
        &mut stats.grad_norm,
    ] {
        *x /= count.max(1.0);
    }
    stats.explained_variance = explained_variance(&batch.values, &ret);
    stats.victim_explained_variance =
        if use_victim { explained_variance(&batch.victim_values, &vret) } else { f64::NAN };
    stats
}

/// Forward + clipped value loss + backward of one value network on a
/// minibatch; leaves the (vf_coef-scaled) gradient in `s.g_value`.
#[allow(clippy::too_many_arguments)]
fn value_step(
    net: &Mlp,
    idx: &[usize],
    old: &[f32],
    ret: &[f32],
    p: &crate::config::PpoConfig,
    s: &mut UpdateScratch,
    v_old: &mut Vec<f32>,
    r_mb: &mut Vec<f32>,
    d_v: &mut Vec<f32>,
) -> f32 {
    let mb = idx.len();
    let v = net.forward(&s.obs, mb, &mut s.cache).to_vec();
    v_old.clear();
    v_old.extend(idx.iter().map(|&i| old[i]));
    r_mb.clear();
    r_mb.extend(idx.iter().map(|&i| ret[i]));
    d_v.resize(mb, 0.0);
    let loss = value_loss(&v, v_old, r_mb, p.clip_coef, p.clip_vloss, d_v);
    d_v.iter_mut().for_each(|g| *g *= p.vf_coef);
    s.g_value.clear();
    s.g_value.resize(net.num_params(), 0.0);
    net.backward(&mut s.cache, d_v, &mut s.g_value);
    loss
}
