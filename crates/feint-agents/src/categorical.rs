//! The trained policy for discrete actions: a categorical distribution whose
//! logits are an MLP of the normalized observation, with an optional action
//! mask (a masked action has probability 0: its logit is left out of the
//! softmax). The action is the chosen index, written as one f32. The
//! distribution's pieces the learner differentiates — log-probabilities,
//! entropy — are here as plain functions of the logits.

use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use feint_nn::Mlp;
use rand::{Rng, RngCore};

/// Categorical MLP policy with its (frozen at play time) observation normalizer.
#[derive(Debug, Clone)]
pub struct CategoricalPolicy {
    pub logits: Mlp,
    pub obs_rms: RunningMeanStd,
    pub clip_obs: f32,
}

impl CategoricalPolicy {
    pub fn obs_dim(&self) -> usize {
        self.logits.layer_sizes()[0]
    }

    /// The number of actions.
    pub fn actions(&self) -> usize {
        *self.logits.layer_sizes().last().expect("at least one layer")
    }

    /// Adds this policy's tensors to `t` (`policy.logits`, `obs_rms.*`).
    pub fn save_into(&self, t: &mut Tensors) {
        t.put_f32("policy.logits", self.logits.params());
        self.obs_rms.save_into(t, "obs_rms");
    }

    pub fn load_from(t: &Tensors, layers: &[usize], clip_obs: f32) -> Result<CategoricalPolicy, TensorError> {
        let n = Mlp::param_count(layers);
        Ok(CategoricalPolicy {
            logits: Mlp::from_params(layers, t.f32("policy.logits", Some(n))?.to_vec()),
            obs_rms: RunningMeanStd::load_checked(t, "obs_rms", layers[0])?,
            clip_obs,
        })
    }
}

/// Log-probabilities of a masked softmax of `logits` into `out` (masked
/// actions: -inf). A mask allowing nothing is treated as allowing everything.
pub fn log_softmax(logits: &[f32], mask: Option<&[bool]>, out: &mut [f32]) {
    let allowed = |j: usize| mask.is_none_or(|m| m[j]) || mask.is_some_and(|m| !m.iter().any(|&a| a));
    let max = (0..logits.len()).filter(|&j| allowed(j)).map(|j| logits[j]).fold(f32::NEG_INFINITY, f32::max);
    let sum: f32 = (0..logits.len()).filter(|&j| allowed(j)).map(|j| (logits[j] - max).exp()).sum();
    let log_sum = sum.ln();
    for (j, o) in out.iter_mut().enumerate() {
        *o = if allowed(j) { logits[j] - max - log_sum } else { f32::NEG_INFINITY };
    }
}

/// Entropy −Σ p log p of log-probabilities from [`log_softmax`].
pub fn entropy(logp: &[f32]) -> f32 {
    logp.iter().filter(|l| l.is_finite()).map(|&l| -l.exp() * l).sum()
}

/// Draws an action from log-probabilities (one uniform draw, inverse CDF);
/// `deterministic` takes the most likely allowed action.
pub fn sample(logp: &[f32], deterministic: bool, rng: &mut dyn RngCore) -> usize {
    let last = logp.iter().rposition(|l| l.is_finite()).unwrap_or(0);
    if deterministic {
        return (0..logp.len())
            .filter(|&j| logp[j].is_finite())
            .fold(last, |b, j| if logp[j] > logp[b] { j } else { b });
    }
    let u: f32 = rng.random();
    let mut acc = 0.0;
    for (j, l) in logp.iter().enumerate() {
        if l.is_finite() {
            acc += l.exp();
            if u < acc {
                return j;
            }
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn masked_actions_are_never_drawn_and_draws_follow_the_probabilities() {
        let logits = [0.5f32, 2.0, -1.0, 0.0];
        let mask = [true, false, true, true];
        let mut lp = [0.0f32; 4];
        log_softmax(&logits, Some(&mask), &mut lp);
        assert_eq!(lp[1], f32::NEG_INFINITY);
        let total: f32 = lp.iter().map(|l| l.exp()).sum();
        assert!((total - 1.0).abs() < 1e-6);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut counts = [0usize; 4];
        for _ in 0..20000 {
            counts[sample(&lp, false, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        for j in [0, 2, 3] {
            let f = counts[j] as f32 / 20000.0;
            assert!((f - lp[j].exp()).abs() < 0.015, "action {j}: {f} vs {}", lp[j].exp());
        }
        assert_eq!(sample(&lp, true, &mut rng), 0);
        // Unmasked, the argmax is the masked-out action 1; a mask of nothing allows all.
        log_softmax(&logits, Some(&[false; 4]), &mut lp);
        assert_eq!(sample(&lp, true, &mut rng), 1);
        let uniform = [0.0f32; 4];
        log_softmax(&uniform, None, &mut lp);
        assert!((entropy(&lp) - 4f32.ln()).abs() < 1e-6);
    }
}
