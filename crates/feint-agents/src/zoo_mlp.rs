//! A zoo MLP policy as a trainable policy kind, for adversarial retraining
//! (Guo et al. §4.2): the zoo's own architecture (tanh 64, tanh 64, a linear
//! mean; a state-independent log-std) with its weights as a [`feint_nn::Mlp`]
//! the learner updates, and the zoo's observation filter with the zoo's
//! normalization: `clip((x - mean) / sqrt(max(var, 1e-2)), ±5)`, where
//! `mean = sum / count` and `var = sumsq / count - mean²` of the file's
//! sums. The filter is held as a [`RunningMeanStd`] (mean, population
//! variance, count): folding a batch into it gives what the zoo's own
//! sum / sum-of-squares / count filter would, so a filter that keeps
//! updating continues the zoo's statistics. The value branch is not part of
//! the policy: the learner takes it as its V (see `feint-ppo`). The filter,
//! its normalization and the tensors are shared with [`crate::zoo_lstm`].

use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use crate::zoo::{Arch, ZOO_MIN_VARIANCE, ZOO_OBS_CLIP, ZooParams, ZooPolicy};
use feint_nn::Mlp;

/// A fine-tunable zoo MLP policy: a diagonal Gaussian whose mean is the zoo's
/// policy branch. Whether training updates its observation filter is the
/// run's setting (`update_zoo_filter` in `feint-ppo`'s configuration),
/// frozen at the zoo's values by default: the victim's behaviour against
/// regular opponents is what generalizability measures, and a drifting
/// filter would change that behaviour before any weight has learned.
#[derive(Debug, Clone)]
pub struct ZooMlpPolicy {
    pub mean: Mlp,
    pub logstd: Vec<f32>,
    pub filter: RunningMeanStd,
}

/// The zoo's parameters of `zoo`, checked to be of family `arch` (an error
/// naming the policy otherwise).
pub(crate) fn params_of(zoo: &ZooPolicy, arch: Arch) -> Result<ZooParams, String> {
    let p = zoo.trainable_params();
    if p.arch != arch {
        return Err(format!("{} is a {}, not a zoo {arch}", zoo.name(), zoo.layout()));
    }
    Ok(p)
}

/// The zoo's observation filter as a [`RunningMeanStd`] (mean and
/// population variance of its sums, its count).
pub(crate) fn filter_of(p: &ZooParams) -> RunningMeanStd {
    let count = f64::from(p.obs_count);
    let mean: Vec<f64> = p.obs_sum.iter().map(|&s| f64::from(s) / count).collect();
    let var = p.obs_sumsq.iter().zip(&mean).map(|(&sq, m)| f64::from(sq) / count - m * m).collect();
    RunningMeanStd { mean, var, count }
}

/// The zoo's normalization of each row of `xs` by `filter`, in place.
pub(crate) fn zoo_normalize(filter: &RunningMeanStd, xs: &mut [f32]) {
    for row in xs.chunks_mut(filter.dim()) {
        for ((x, mean), var) in row.iter_mut().zip(&filter.mean).zip(&filter.var) {
            let std = var.max(f64::from(ZOO_MIN_VARIANCE)).sqrt();
            *x = (((f64::from(*x) - mean) / std) as f32).clamp(-ZOO_OBS_CLIP, ZOO_OBS_CLIP);
        }
    }
}

/// Adds a zoo policy's tensors to `t`: its network's weights
/// (`policy.mean`), `policy.logstd` and its filter (`obs_rms.*`).
pub(crate) fn save_zoo(t: &mut Tensors, mean: &[f32], logstd: &[f32], filter: &RunningMeanStd) {
    t.put_f32("policy.mean", mean);
    t.put_f32("policy.logstd", logstd);
    filter.save_into(t, "obs_rms");
}

/// Reads what [`save_zoo`] wrote: `n` weights, `act` log-stds, an `obs`-wide filter.
pub(crate) fn load_zoo(
    t: &Tensors,
    n: usize,
    obs: usize,
    act: usize,
) -> Result<(Vec<f32>, Vec<f32>, RunningMeanStd), TensorError> {
    let mean = t.f32("policy.mean", Some(n))?.to_vec();
    Ok((mean, t.f32("policy.logstd", Some(act))?.to_vec(), RunningMeanStd::load_from(t, "obs_rms", obs)?))
}

impl ZooMlpPolicy {
    /// The policy of a zoo MLP and its value branch (an [`Mlp`] whose output
    /// is the zoo's normalized value); an error naming the policy for an LSTM.
    pub fn from_zoo(zoo: &ZooPolicy) -> Result<(ZooMlpPolicy, Mlp), String> {
        let p = params_of(zoo, Arch::Mlp)?;
        let policy = ZooMlpPolicy {
            mean: Mlp::from_params(&p.policy_layers, p.policy.clone()),
            logstd: p.logstd.clone(),
            filter: filter_of(&p),
        };
        Ok((policy, Mlp::from_params(&p.value_layers, p.value)))
    }

    pub fn obs_dim(&self) -> usize {
        self.mean.layer_sizes()[0]
    }

    pub fn act_dim(&self) -> usize {
        self.logstd.len()
    }

    /// The zoo's normalization of each row of `xs`, in place.
    pub fn normalize(&self, xs: &mut [f32]) {
        zoo_normalize(&self.filter, xs);
    }

    /// Adds this policy's tensors to `t`: the zoo architecture's weights
    /// (`policy.mean`, `policy.logstd`) and its filter (`obs_rms.*`).
    pub fn save_into(&self, t: &mut Tensors) {
        save_zoo(t, self.mean.params(), &self.logstd, &self.filter);
    }

    pub fn load_from(t: &Tensors, layers: &[usize]) -> Result<ZooMlpPolicy, TensorError> {
        let act = *layers.last().expect("at least one layer");
        let (mean, logstd, filter) = load_zoo(t, Mlp::param_count(layers), layers[0], act)?;
        Ok(ZooMlpPolicy { mean: Mlp::from_params(layers, mean), logstd, filter })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::zoo::{Arch, Layout};

    /// A zoo MLP with random weights and a filter of varied means and variances.
    pub(crate) fn random_zoo(obs_dim: usize, act_dim: usize, seed: u64) -> ZooPolicy {
        crate::zoo::tests::random_zoo(Arch::Mlp, obs_dim, act_dim, seed)
    }

    #[test]
    fn acts_and_values_as_the_zoo_policy_does() {
        let zoo = random_zoo(5, 3, 1);
        let (policy, value) = ZooMlpPolicy::from_zoo(&zoo).unwrap();
        let p = zoo.trainable_params();
        let mut state = zoo.new_state();
        for obs in [[0.3, -1.0, 2.0, 40.0, 0.0], [-0.01, 0.5, 1.5, -3.0, 2.0]] {
            let mut expected = [0.0; 3];
            zoo.mean_action(&mut state, &obs, &mut expected);
            let mut x = obs.to_vec();
            policy.normalize(&mut x);
            let mut scratch = vec![0.0; policy.mean.scratch_len(1)];
            let mut out = [0.0; 3];
            policy.mean.forward_into(&x, 1, &mut scratch, &mut out);
            for (a, e) in out.iter().zip(&expected) {
                assert!((a - e).abs() < 1e-5, "{out:?} vs the zoo's {expected:?}");
            }
            let mut v = [0.0];
            value.forward_into(&x, 1, &mut scratch, &mut v);
            let v = v[0] * p.ret_std + p.ret_mean;
            assert!((v - zoo.value(&mut state, &obs)).abs() < 1e-4, "value {v}");
        }
        assert_eq!(policy.logstd, zoo.logstd());
    }

    #[test]
    fn an_updating_filter_continues_the_zoos_sums() {
        let zoo = random_zoo(2, 1, 2);
        let (mut policy, _) = ZooMlpPolicy::from_zoo(&zoo).unwrap();
        let p = zoo.trainable_params();
        let batch = [1.0f32, 2.0, -3.0, 0.5, 4.0, 1.0];
        policy.filter.update(&batch);
        let count = f64::from(p.obs_count) + 3.0;
        for d in 0..2 {
            let col = batch.iter().skip(d).step_by(2).map(|&x| f64::from(x));
            let sum = f64::from(p.obs_sum[d]) + col.clone().sum::<f64>();
            let sumsq = f64::from(p.obs_sumsq[d]) + col.map(|x| x * x).sum::<f64>();
            let mean = sum / count;
            assert!((policy.filter.mean[d] - mean).abs() < 1e-9);
            assert!((policy.filter.var[d] - (sumsq / count - mean * mean)).abs() < 1e-6);
        }
    }

    #[test]
    fn an_lstm_is_not_a_zoo_mlp() {
        let layout = Layout { arch: Arch::Lstm, obs_dim: 3, act_dim: 2 };
        let mut p = vec![0.01; layout.param_count()];
        p[2] = 1.0;
        p[3 + 6] = 1.0;
        let zoo = ZooPolicy::from_params(&p, 3, 2, "sumo/humans/agent_parameters-v1.pkl").unwrap();
        let err = ZooMlpPolicy::from_zoo(&zoo).unwrap_err();
        assert_eq!(err, "sumo/humans/agent_parameters-v1.pkl is a 3->2 LSTM, not a zoo MLP");
    }
}
