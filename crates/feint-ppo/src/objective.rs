//! The policy objectives, each in one place next to the equation it
//! implements. All are written as a per-sample objective J(ρ, Â^α, Â^v) to
//! *maximize*, with ρ = π_θ(a|s) / π_old(a|s) and the advantages normalized per
//! minibatch; [`policy_loss`] returns -mean J and its gradient with respect to
//! each sample's log-probability (dJ/d log π = dJ/dρ · ρ).

use serde::{Deserialize, Serialize};

/// Which policy objective an attack optimizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Gleave et al.'s baseline: PPO on the adversary's own reward.
    OwnReward,
    /// Guo et al. Eq. (27): two separately clipped terms, adversary minus victim.
    ValueDiff,
    /// The authors' code: one clip on the combined advantage Â^α - w·Â^v.
    ValueDiffJoint,
    /// The minimization attack: only the (clipped) victim term.
    VictimOnly,
    /// "Attack without monotonicity": the victim term enters unclipped.
    ValueDiffUnclipped,
}

impl Objective {
    /// Whether the objective needs the victim's value function V^v.
    pub fn uses_victim_value(self) -> bool {
        self != Objective::OwnReward
    }

    pub fn name(self) -> &'static str {
        match self {
            Objective::OwnReward => "own-reward",
            Objective::ValueDiff => "value-diff",
            Objective::ValueDiffJoint => "value-diff-joint",
            Objective::VictimOnly => "victim-only",
            Objective::ValueDiffUnclipped => "value-diff-unclipped",
        }
    }
}

/// PPO's clipped surrogate for one sample (Schulman et al. 2017, Eq. 7):
/// S(A, ρ) = min(ρ·A, clip(ρ, 1-ε, 1+ε)·A), with dS/dρ.
pub fn surrogate(adv: f32, ratio: f32, eps: f32) -> (f32, f32) {
    let unclipped = ratio * adv;
    let clipped = ratio.clamp(1.0 - eps, 1.0 + eps) * adv;
    if unclipped <= clipped { (unclipped, adv) } else { (clipped, 0.0) }
}

/// One sample's objective J and dJ/dρ.
pub fn sample_objective(obj: Objective, ratio: f32, adv: f32, victim_adv: f32, w: f32, eps: f32) -> (f32, f32) {
    match obj {
        // Baseline (Gleave et al. 2020): J = S(Â^α, ρ).
        Objective::OwnReward => surrogate(adv, ratio, eps),
        // Guo et al. 2021, Eq. (27):
        // J = min(clip(ρ)Â^α, ρÂ^α) - w·min(clip(ρ)Â^v, ρÂ^v).
        Objective::ValueDiff => {
            let (ja, ga) = surrogate(adv, ratio, eps);
            let (jv, gv) = surrogate(victim_adv, ratio, eps);
            (ja - w * jv, ga - w * gv)
        }
        // Authors' code: J = S(Â^α - w·Â^v, ρ), the combined advantage of Eq. (25)-(26) clipped once.
        Objective::ValueDiffJoint => surrogate(adv - w * victim_adv, ratio, eps),
        // Minimization attack: J = -S(Â^v, ρ).
        Objective::VictimOnly => {
            let (jv, gv) = surrogate(victim_adv, ratio, eps);
            (-jv, -gv)
        }
        // No trust region on the victim term: J = S(Â^α, ρ) - w·ρ·Â^v. Only the
        // adversary term keeps PPO's clip, so the monotonic-improvement bound of
        // Theorem 1 no longer covers the victim term.
        Objective::ValueDiffUnclipped => {
            let (ja, ga) = surrogate(adv, ratio, eps);
            (ja - w * ratio * victim_adv, ga - w * victim_adv)
        }
    }
}

/// The policy loss -mean J over a minibatch, and d loss / d log π per sample
/// (written into `d_logp`). `adv` and `victim_adv` are already normalized.
pub fn policy_loss(
    obj: Objective,
    ratio: &[f32],
    adv: &[f32],
    victim_adv: &[f32],
    w: f32,
    eps: f32,
    d_logp: &mut [f32],
) -> f32 {
    let n = ratio.len() as f32;
    let mut total = 0.0;
    for i in 0..ratio.len() {
        let va = victim_adv.get(i).copied().unwrap_or(0.0);
        let (j, dj_dratio) = sample_objective(obj, ratio[i], adv[i], va, w, eps);
        total += j;
        d_logp[i] = -dj_dratio * ratio[i] / n;
    }
    -total / n
}

/// PPO's clipped value loss, 0.5·mean(max((v - R)², (v_old + clip(v - v_old, -ε, ε) - R)²)),
/// and d loss / d v per sample (written into `d_v`).
pub fn value_loss(v: &[f32], v_old: &[f32], ret: &[f32], eps: f32, clip: bool, d_v: &mut [f32]) -> f32 {
    let n = v.len() as f32;
    let mut total = 0.0;
    for i in 0..v.len() {
        let unclipped = v[i] - ret[i];
        let delta = v[i] - v_old[i];
        let inside = delta.abs() <= eps;
        let clipped = v_old[i] + delta.clamp(-eps, eps) - ret[i];
        let (err, grad) = if !clip || unclipped * unclipped >= clipped * clipped {
            (unclipped, unclipped)
        } else {
            (clipped, if inside { clipped } else { 0.0 })
        };
        total += 0.5 * err * err;
        d_v[i] = grad / n;
    }
    total / n
}

/// Normalizes `xs` to zero mean and unit std (population std + 1e-8), as CleanRL.
pub fn normalize(xs: &mut [f32]) {
    let n = xs.len() as f64;
    let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let var = xs.iter().map(|&x| (f64::from(x) - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let std = var.sqrt() + 1e-8;
    xs.iter_mut().for_each(|x| *x = ((f64::from(*x) - mean) / std) as f32);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finite-difference check of d loss / d log π for every objective.
    #[test]
    fn policy_gradients_match_finite_differences() {
        let logp_old = [-1.3f32, -0.2, -2.0, -0.7, -1.1, -0.4];
        let logp = [-1.25f32, -0.45, -1.7, -0.69, -1.4, -0.38];
        let adv = [0.8f32, -1.1, 0.3, 1.5, -0.4, -0.9];
        let vadv = [-0.5f32, 0.9, 1.2, -0.3, 0.7, -1.4];
        let loss_at = |obj: Objective, lp: &[f32]| -> f64 {
            let ratio: Vec<f32> = lp.iter().zip(&logp_old).map(|(a, b)| (a - b).exp()).collect();
            let mut g = vec![0.0; lp.len()];
            f64::from(policy_loss(obj, &ratio, &adv, &vadv, 1.5, 0.2, &mut g))
        };
        for obj in [
            Objective::OwnReward,
            Objective::ValueDiff,
            Objective::ValueDiffJoint,
            Objective::VictimOnly,
            Objective::ValueDiffUnclipped,
        ] {
            let ratio: Vec<f32> = logp.iter().zip(&logp_old).map(|(a, b)| (a - b).exp()).collect();
            let mut g = vec![0.0; logp.len()];
            policy_loss(obj, &ratio, &adv, &vadv, 1.5, 0.2, &mut g);
            let mut nonzero = 0;
            for i in 0..logp.len() {
                let h = 1e-3;
                let (mut up, mut down) = (logp, logp);
                up[i] += h;
                down[i] -= h;
                let fd = (loss_at(obj, &up) - loss_at(obj, &down)) / (2.0 * f64::from(h));
                assert!((fd - f64::from(g[i])).abs() < 2e-3, "{obj:?} sample {i}: fd {fd} vs {}", g[i]);
                nonzero += usize::from(g[i] != 0.0);
            }
            assert!(nonzero >= 2, "{obj:?}: a test batch with real gradients");
        }
    }

    #[test]
    fn value_diff_with_zero_weight_is_own_reward() {
        for (r, a, v) in [(0.7f32, 1.0f32, -2.0f32), (1.1, -0.5, 0.3), (1.5, 0.9, 0.9), (0.95, -1.2, 4.0)] {
            assert_eq!(
                sample_objective(Objective::ValueDiff, r, a, v, 0.0, 0.2),
                sample_objective(Objective::OwnReward, r, a, v, 0.0, 0.2)
            );
        }
    }

    #[test]
    fn clipping_stops_the_gradient_outside_the_trust_region() {
        // Positive advantage, ratio above 1+ε: clipped, no gradient.
        assert_eq!(surrogate(1.0, 1.5, 0.2), (1.2, 0.0));
        // Negative advantage, ratio above 1+ε: the unclipped term is smaller and active.
        assert_eq!(surrogate(-1.0, 1.5, 0.2), (-1.5, -1.0));
        // The unclipped victim term keeps its gradient where the clipped one has none.
        let (_, g) = sample_objective(Objective::ValueDiffUnclipped, 1.5, 0.0, 1.0, 1.0, 0.2);
        assert_eq!(g, -1.0);
        let (_, g) = sample_objective(Objective::ValueDiff, 1.5, 0.0, 1.0, 1.0, 0.2);
        assert_eq!(g, 0.0);
    }

    #[test]
    fn value_loss_gradient_matches_finite_differences() {
        let v_old = [0.5f32, -0.2, 1.0, 0.0];
        let ret = [1.0f32, -1.0, 0.2, 0.05];
        let v = [0.9f32, -0.3, 0.75, 0.1];
        let mut g = vec![0.0; 4];
        value_loss(&v, &v_old, &ret, 0.2, true, &mut g);
        for i in 0..4 {
            let h = 1e-3;
            let (mut up, mut down) = (v, v);
            up[i] += h;
            down[i] -= h;
            let mut s = vec![0.0; 4];
            let fd = (value_loss(&up, &v_old, &ret, 0.2, true, &mut s)
                - value_loss(&down, &v_old, &ret, 0.2, true, &mut s))
                / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-3, "sample {i}: fd {fd} vs {}", g[i]);
        }
    }
}
