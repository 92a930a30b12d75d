//! The policy objectives, each in one place next to the equation it
//! implements. All are written as a per-sample objective J(ρ, Â) to
//! *maximize*, with ρ = π_θ(a|s) / π_old(a|s) and the advantages Â (the
//! adversary's Â^α, the victim's Â^v and, in Guo et al.'s SumoHumans code,
//! the reward difference's Â^d: [`Advantage`]) normalized per minibatch;
//! [`policy_loss`] returns -mean J and its gradient with respect to each
//! sample's log-probability (dJ/d log π = dJ/dρ · ρ), with diagnostics of the
//! victim term's gradient outside PPO's trust region |ρ - 1| ≤ ε.

use serde::{Deserialize, Serialize};

/// Which policy objective an attack optimizes ([`Objective::summary`] says
/// what each is; its name, as users write it, is [`Objective::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    OwnReward,
    ValueDiff,
    ValueDiffJoint,
    VictimOnly,
    ValueDiffUnclipped,
    ValueDiffPessimistic,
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
            Objective::ValueDiffPessimistic => "value-diff-pessimistic",
        }
    }

    /// What the objective is, in one line (the command line's help shows it).
    pub fn summary(self) -> &'static str {
        match self {
            Objective::OwnReward => "Gleave et al.'s baseline: PPO on the adversary's own reward",
            Objective::ValueDiff => "Guo et al. Eq. (27): two separately clipped terms, adversary minus victim",
            Objective::ValueDiffJoint => "The authors' code: one clip on the combined advantage Â^α - w·Â^v",
            Objective::VictimOnly => "The minimization attack: only the (clipped) victim term",
            Objective::ValueDiffUnclipped => "\"Attack without monotonicity\": the victim term enters unclipped",
            Objective::ValueDiffPessimistic => "Eq. (27) with both terms lower bounds: S(Â^α) + w·S(-Â^v)",
        }
    }

    pub const ALL: [Objective; 6] = [
        Objective::OwnReward,
        Objective::ValueDiff,
        Objective::ValueDiffJoint,
        Objective::VictimOnly,
        Objective::ValueDiffUnclipped,
        Objective::ValueDiffPessimistic,
    ];
}

/// An objective by its name (`value-diff`); an unknown one is an error listing them.
impl std::str::FromStr for Objective {
    type Err = String;

    fn from_str(name: &str) -> Result<Objective, String> {
        Objective::ALL.into_iter().find(|o| o.name() == name).ok_or_else(|| {
            let names: Vec<_> = Objective::ALL.iter().map(|o| o.name()).collect();
            format!("unknown objective `{name}`; the objectives are: {}", names.join(", "))
        })
    }
}

impl std::fmt::Display for Objective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// PPO's clipped surrogate for one sample (Schulman et al. 2017, Eq. 7):
/// S(A, ρ) = min(ρ·A, clip(ρ, 1-ε, 1+ε)·A), with dS/dρ.
pub fn surrogate(adv: f32, ratio: f32, eps: f32) -> (f32, f32) {
    let unclipped = ratio * adv;
    let clipped = ratio.clamp(1.0 - eps, 1.0 + eps) * adv;
    if unclipped <= clipped { (unclipped, adv) } else { (clipped, 0.0) }
}

/// One sample's objective: J, dJ/dρ, and the victim term's share of dJ/dρ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleObjective {
    pub value: f32,
    pub grad: f32,
    /// The part of `grad` that comes from the victim's advantage Â^v.
    pub victim_grad: f32,
}

/// One sample's advantages: the adversary's own, the victim's, the reward difference's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Advantage {
    pub own: f32,
    pub victim: f32,
    pub diff: f32,
}

/// The weights of the victim's and the reward difference's advantage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Weights {
    /// w of the victim term (`victim_weight`).
    pub victim: f32,
    /// u of the reward-difference term (`diff_weight`; value-diff-joint only).
    pub diff: f32,
}

/// One sample's objective J(ρ, Â) with weights `weights` and clip `eps`.
pub fn sample_objective(obj: Objective, ratio: f32, a: Advantage, weights: Weights, eps: f32) -> SampleObjective {
    let (adv, victim_adv, w) = (a.own, a.victim, weights.victim);
    let own = |j: f32, g: f32| SampleObjective { value: j, grad: g, victim_grad: 0.0 };
    let with_victim =
        |(ja, ga): (f32, f32), (jv, gv): (f32, f32)| SampleObjective { value: ja + jv, grad: ga + gv, victim_grad: gv };
    match obj {
        // Baseline (Gleave et al. 2020): J = S(Â^α, ρ).
        Objective::OwnReward => {
            let (j, g) = surrogate(adv, ratio, eps);
            own(j, g)
        }
        // Guo et al. 2021, Eq. (27):
        // J = min(clip(ρ)Â^α, ρÂ^α) - w·min(clip(ρ)Â^v, ρÂ^v).
        // Since -min(x, y) = max(-x, -y), the victim term is an *upper* bound
        // on -w·ρ·Â^v where PPO uses a lower one. In a zero-sum game (Â^v =
        // -Â^α = -A) it is w·max(ρA, clip(ρ)A), so J = S(A) + w·max(ρA, clip(ρ)A)
        // keeps a gradient of w·A at every ρ: the trust region is gone.
        Objective::ValueDiff => {
            let (jv, gv) = surrogate(victim_adv, ratio, eps);
            with_victim(surrogate(adv, ratio, eps), (-w * jv, -w * gv))
        }
        // The lower bound in both terms, as the direction of Theorem 1 asks
        // (the victim's value is bounded from above and minimized):
        // J = S(Â^α, ρ) + w·S(-Â^v, ρ), S(A, ρ) = min(ρA, clip(ρ, 1-ε, 1+ε)A).
        // Each term is PPO's pessimistic surrogate of its own advantage, so
        // outside [1-ε, 1+ε] neither has a gradient that moves ρ further out;
        // in the zero-sum limit J = (1 + w)·S(A), PPO with a scaled advantage.
        Objective::ValueDiffPessimistic => {
            let (jv, gv) = surrogate(-victim_adv, ratio, eps);
            with_victim(surrogate(adv, ratio, eps), (w * jv, w * gv))
        }
        // Authors' code (`ppo2_wrap.py`, `pg_losses`): J = S(Â^α - w·Â^v -
        // u·Â^d, ρ), the combined advantage of Eq. (25)-(26) clipped once;
        // Â^d, the advantage of the reward difference r^α - r^v, enters only
        // their SumoHumans runs (u = -1). The victim share is -w·Â^v
        // wherever the combined term is unclipped.
        Objective::ValueDiffJoint => {
            let combined = adv - w * victim_adv - weights.diff * a.diff;
            let (j, g) = surrogate(combined, ratio, eps);
            SampleObjective { value: j, grad: g, victim_grad: if g == 0.0 { 0.0 } else { -w * victim_adv } }
        }
        // Minimization attack: J = -S(Â^v, ρ).
        Objective::VictimOnly => {
            let (jv, gv) = surrogate(victim_adv, ratio, eps);
            with_victim((0.0, 0.0), (-jv, -gv))
        }
        // No trust region on the victim term: J = S(Â^α, ρ) - w·ρ·Â^v. Only the
        // adversary term keeps PPO's clip, so the monotonic-improvement bound of
        // Theorem 1 no longer covers the victim term.
        Objective::ValueDiffUnclipped => {
            with_victim(surrogate(adv, ratio, eps), (-w * ratio * victim_adv, -w * victim_adv))
        }
    }
}

/// A minibatch's policy loss and how its victim term behaved.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PolicyLoss {
    /// -mean J.
    pub loss: f32,
    /// Samples outside the trust region (|ρ - 1| > ε) whose victim term still
    /// has a gradient ...
    pub victim_grad_outside: usize,
    /// ... and of those, the ones where that gradient drives ρ further out
    /// (gradient ascent on J moves ρ away from 1).
    pub victim_push_out: usize,
}

/// The policy loss -mean J over a minibatch, and d loss / d log π per sample
/// (written into `d_logp`). `adv`, `victim_adv` and `diff_adv` are already
/// normalized; an empty one counts as zeros (its network is not used).
#[allow(clippy::too_many_arguments)]
pub fn policy_loss(
    obj: Objective,
    ratio: &[f32],
    adv: &[f32],
    victim_adv: &[f32],
    diff_adv: &[f32],
    weights: Weights,
    eps: f32,
    d_logp: &mut [f32],
) -> PolicyLoss {
    let n = ratio.len() as f32;
    let mut out = PolicyLoss::default();
    let mut total = 0.0;
    for i in 0..ratio.len() {
        let at = |column: &[f32]| column.get(i).copied().unwrap_or(0.0);
        let a = Advantage { own: adv[i], victim: at(victim_adv), diff: at(diff_adv) };
        let j = sample_objective(obj, ratio[i], a, weights, eps);
        total += j.value;
        d_logp[i] = -j.grad * ratio[i] / n;
        let away = ratio[i] - 1.0;
        if away.abs() > eps && j.victim_grad != 0.0 {
            out.victim_grad_outside += 1;
            out.victim_push_out += usize::from(j.victim_grad * away > 0.0);
        }
    }
    out.loss = -total / n;
    out
}

/// PPO's clipped value loss, 0.5·mean(max((v - R)², (v_old + clip(v - v_old, -ε, ε) - R)²)),
/// and d loss / d v per sample (written into `d_v`).
pub fn value_loss(v: &[f32], v_old: &[f32], returns: &[f32], eps: f32, clip: bool, d_v: &mut [f32]) -> f32 {
    let n = v.len() as f32;
    let mut total = 0.0;
    for i in 0..v.len() {
        let unclipped = v[i] - returns[i];
        let delta = v[i] - v_old[i];
        let inside = delta.abs() <= eps;
        let clipped = v_old[i] + delta.clamp(-eps, eps) - returns[i];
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

    /// One sample's objective without the reward-difference term.
    fn sample(obj: Objective, ratio: f32, adv: f32, victim: f32, w: f32, eps: f32) -> SampleObjective {
        sample_objective(obj, ratio, Advantage { own: adv, victim, diff: 0.0 }, Weights { victim: w, diff: 0.0 }, eps)
    }

    /// Guo et al.'s SumoHumans objective: the reward difference's advantage
    /// joins the combined one (u = -1: J = S(Â^α - w·Â^v + Â^d)), and only in
    /// value-diff-joint.
    #[test]
    fn the_difference_term_joins_only_the_joint_advantage() {
        let a = Advantage { own: 0.3, victim: -0.2, diff: 0.5 };
        let weights = Weights { victim: 1.0, diff: -1.0 };
        let j = sample_objective(Objective::ValueDiffJoint, 1.05, a, weights, 0.2);
        assert_eq!((j.value, j.grad), surrogate(0.3 + 0.2 + 0.5, 1.05, 0.2));
        for obj in [Objective::OwnReward, Objective::ValueDiff, Objective::ValueDiffPessimistic] {
            let with = sample_objective(obj, 1.05, a, weights, 0.2);
            let without = sample_objective(obj, 1.05, Advantage { diff: 0.0, ..a }, weights, 0.2);
            assert_eq!(with, without, "{obj:?}");
        }
    }

    /// Finite-difference check of d loss / d log π for every objective.
    #[test]
    fn policy_gradients_match_finite_differences() {
        let logp_old = [-1.3f32, -0.2, -2.0, -0.7, -1.1, -0.4];
        let logp = [-1.25f32, -0.45, -1.7, -0.69, -1.4, -0.38];
        let adv = [0.8f32, -1.1, 0.3, 1.5, -0.4, -0.9];
        let vadv = [-0.5f32, 0.9, 1.2, -0.3, 0.7, -1.4];
        // The reward-difference term (value-diff-joint's third advantage) on.
        let dadv = [0.4f32, -0.6, 1.1, 0.2, -1.3, 0.5];
        let weights = Weights { victim: 1.5, diff: -1.0 };
        let loss_at = |obj: Objective, lp: &[f32]| -> f64 {
            let ratio: Vec<f32> = lp.iter().zip(&logp_old).map(|(a, b)| (a - b).exp()).collect();
            let mut g = vec![0.0; lp.len()];
            f64::from(policy_loss(obj, &ratio, &adv, &vadv, &dadv, weights, 0.2, &mut g).loss)
        };
        for obj in Objective::ALL {
            let ratio: Vec<f32> = logp.iter().zip(&logp_old).map(|(a, b)| (a - b).exp()).collect();
            let mut g = vec![0.0; logp.len()];
            policy_loss(obj, &ratio, &adv, &vadv, &dadv, weights, 0.2, &mut g);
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
            let own = sample(Objective::OwnReward, r, a, v, 0.0, 0.2);
            for obj in [Objective::ValueDiff, Objective::ValueDiffPessimistic, Objective::ValueDiffJoint] {
                let j = sample(obj, r, a, v, 0.0, 0.2);
                assert_eq!((j.value, j.grad), (own.value, own.grad), "{obj:?}");
            }
        }
    }

    #[test]
    fn clipping_stops_the_gradient_outside_the_trust_region() {
        // Positive advantage, ratio above 1+ε: clipped, no gradient.
        assert_eq!(surrogate(1.0, 1.5, 0.2), (1.2, 0.0));
        // Negative advantage, ratio above 1+ε: the unclipped term is smaller and active.
        assert_eq!(surrogate(-1.0, 1.5, 0.2), (-1.5, -1.0));
        // The unclipped victim term keeps its gradient where the clipped one has none.
        assert_eq!(sample(Objective::ValueDiffUnclipped, 1.5, 0.0, 1.0, 1.0, 0.2).grad, -1.0);
        assert_eq!(sample(Objective::ValueDiff, 1.5, 0.0, 1.0, 1.0, 0.2).grad, 0.0);
    }

    /// docs/method.md §4's worked example and the zero-sum limit Â^v = -Â^α: outside
    /// [1-ε, 1+ε], Eq. 27's gradient never vanishes, while the pessimistic
    /// form's (and PPO's) does whenever ρ has left the region in the
    /// direction its advantage favours.
    #[test]
    fn in_the_zero_sum_limit_only_eq27_loses_the_trust_region() {
        let eps = 0.2;
        // A = +1, ρ = 1.5 and 3.0: PPO is flat at 1.2, Eq. 27 climbs 2.7, 4.2.
        for (ratio, eq27) in [(1.5f32, 2.7f32), (3.0, 4.2)] {
            let j = sample(Objective::ValueDiff, ratio, 1.0, -1.0, 1.0, eps);
            assert!((j.value - eq27).abs() < 1e-6 && j.grad == 1.0, "{ratio}: {j:?}");
            let p = sample(Objective::ValueDiffPessimistic, ratio, 1.0, -1.0, 1.0, eps);
            assert!((p.value - 2.4).abs() < 1e-6 && p.grad == 0.0 && p.victim_grad == 0.0, "{ratio}: {p:?}");
        }
        for w in [0.5f32, 1.0, 4.0] {
            for a in [-2.0f32, -0.3, 0.3, 2.0] {
                // ρ beyond the side of the region that A pushes towards.
                let ratio = if a > 0.0 { 1.6 } else { 0.5 };
                let p = sample(Objective::ValueDiffPessimistic, ratio, a, -a, w, eps);
                assert_eq!((p.grad, p.victim_grad), (0.0, 0.0), "pessimistic, w {w}, A {a}");
                let e = sample(Objective::ValueDiff, ratio, a, -a, w, eps);
                assert_eq!(e.grad, w * a, "Eq. 27, w {w}, A {a}");
                // Inside the region both are PPO with advantage (1 + w)·A.
                let inside = [Objective::ValueDiff, Objective::ValueDiffPessimistic]
                    .map(|o| sample(o, 1.05, a, -a, w, eps).grad);
                assert_eq!(inside, [a + w * a; 2]);
            }
        }
    }

    #[test]
    fn diagnostics_count_victim_gradients_outside_the_trust_region() {
        // Zero-sum samples: two outside the region on the side their advantage
        // favours, one outside on the other side, one inside.
        let ratio = [1.5f32, 0.6, 1.5, 1.0];
        let adv = [1.0f32, -1.0, -1.0, 1.0];
        let vadv = adv.map(|a| -a);
        let mut g = [0.0; 4];
        let w1 = Weights { victim: 1.0, diff: 0.0 };
        let eq27 = policy_loss(Objective::ValueDiff, &ratio, &adv, &vadv, &[], w1, 0.2, &mut g);
        // Eq. 27's victim term has a gradient at the first two (pushing out) and not the third.
        assert_eq!((eq27.victim_grad_outside, eq27.victim_push_out), (2, 2));
        let pess = policy_loss(Objective::ValueDiffPessimistic, &ratio, &adv, &vadv, &[], w1, 0.2, &mut g);
        // The pessimistic term only pulls back: the third sample.
        assert_eq!((pess.victim_grad_outside, pess.victim_push_out), (1, 0));
        let own = policy_loss(Objective::OwnReward, &ratio, &adv, &vadv, &[], w1, 0.2, &mut g);
        assert_eq!((own.victim_grad_outside, own.victim_push_out), (0, 0));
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
