//! The policy's log-likelihood of its actions, its entropy and their chain
//! rule back to the network's outputs, for each kind of trained policy: a
//! Gaussian (a fresh one, or a zoo MLP or LSTM being fine-tuned) and a
//! categorical with an action mask. The update ([`crate::update`]) is the
//! same for every kind; only these differ.

use feint_agents::TrainedPolicy;
use feint_agents::categorical::{entropy, log_softmax};
use feint_agents::trained::LOG_SQRT_2PI;

/// Each sample's log-probability of its action `act` under the network's
/// outputs `out` (one row per sample), which a categorical policy turns into
/// log-probabilities in place (masked by `masks(row)`), adding its samples'
/// entropies to `entropy_sum`.
pub fn log_prob<'m>(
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
pub fn backward(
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

/// The entropy bonus's gradient on the Gaussian's log-stds, for the whole
/// minibatch: its entropy H = Σ_j (log σ_j + ½ + log √(2π)) is the same for
/// every sample, so d(-`ent_coef`·mean H)/d log σ_j = -`ent_coef`. (A
/// categorical's entropy depends on its logits: [`backward`] takes it in.)
pub fn entropy_bonus_gradient(policy: &TrainedPolicy, ent_coef: f32, g_logstd: &mut [f32]) {
    if !matches!(policy, TrainedPolicy::Categorical(_)) {
        g_logstd.iter_mut().for_each(|g| *g -= ent_coef);
    }
}

/// The policy's mean entropy over a minibatch of `samples`: the Gaussian's
/// from its log-stds, a categorical's the mean of its samples' entropies
/// (`sum`, which [`log_prob`] adds up).
pub fn mean_entropy(policy: &TrainedPolicy, sum: f64, samples: usize) -> f64 {
    match policy {
        TrainedPolicy::Categorical(_) => sum / samples as f64,
        p => f64::from(p.logstd().iter().map(|ls| ls + 0.5 + LOG_SQRT_2PI).sum::<f32>()),
    }
}
