//! A zoo LSTM policy as a trainable policy kind, for adversarial retraining
//! of the recurrent zoo victims (KickAndDefend's kicker, the Sumo agents):
//! the zoo's policy branch (ReLU dense 128 → LSTM 128 → linear mean) as a
//! [`feint_nn::LstmNet`] the learner trains by backpropagation through
//! time, its state-independent log-stds, and the zoo's observation filter
//! held and applied exactly as a zoo MLP's ([`crate::zoo_mlp`]: frozen
//! unless the run updates it). The value branch, recurrent too, is not part
//! of the policy: the learner takes it as its V. Saved as the MLP kind is
//! (`policy.mean` in the zoo's own order, `policy.logstd`, `obs_rms.*`), with
//! kind `zoo_lstm`; a player carries the LSTM's state from step to step and
//! zeroes it at each episode's start, as the zoo agent does.

use crate::normalize::RunningMeanStd;
use crate::tensors::{TensorError, Tensors};
use crate::zoo::{Arch, ZooPolicy};
use crate::zoo_mlp::{filter_of, load_zoo, params_of, save_zoo, zoo_normalize};
use feint_nn::LstmNet;

/// A fine-tunable zoo LSTM policy: a diagonal Gaussian whose mean is the
/// zoo's recurrent policy branch.
#[derive(Debug, Clone)]
pub struct ZooLstmPolicy {
    pub mean: LstmNet,
    pub logstd: Vec<f32>,
    pub filter: RunningMeanStd,
}

impl ZooLstmPolicy {
    /// The policy of a zoo LSTM and its value branch (an [`LstmNet`] whose
    /// output is the zoo's normalized value); an error naming the policy
    /// for an MLP.
    pub fn from_zoo(zoo: &ZooPolicy) -> Result<(ZooLstmPolicy, LstmNet), String> {
        let p = params_of(zoo, Arch::Lstm)?;
        let policy = ZooLstmPolicy {
            mean: LstmNet::from_params(&p.policy_layers, p.policy.clone()),
            logstd: p.logstd.clone(),
            filter: filter_of(&p),
        };
        Ok((policy, LstmNet::from_params(&p.value_layers, p.value)))
    }

    pub fn obs_dim(&self) -> usize {
        self.mean.inputs()
    }

    pub fn act_dim(&self) -> usize {
        self.logstd.len()
    }

    /// The zoo's normalization of each row of `xs`, in place.
    pub fn normalize(&self, xs: &mut [f32]) {
        zoo_normalize(&self.filter, xs);
    }

    /// Adds this policy's tensors to `t` (`policy.mean`, `policy.logstd`, `obs_rms.*`).
    pub fn save_into(&self, t: &mut Tensors) {
        save_zoo(t, self.mean.params(), &self.logstd, &self.filter);
    }

    /// Reads a policy of `layers = [obs, hidden, act]`.
    pub fn load_from(t: &Tensors, layers: &[usize]) -> Result<ZooLstmPolicy, TensorError> {
        let (mean, logstd, filter) = load_zoo(t, LstmNet::param_count(layers), layers[0], layers[2])?;
        Ok(ZooLstmPolicy { mean: LstmNet::from_params(layers, mean), logstd, filter })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stepped with its state carried, the policy and value branches give
    /// the zoo's own mean actions, values and states (to float rounding: the
    /// zoo normalizes in f32, the trainable filter in f64); a reset starts over.
    #[test]
    fn steps_and_values_as_the_zoo_policy_does() {
        let zoo = crate::zoo::tests::random_zoo(Arch::Lstm, 5, 3, 1);
        let (policy, value) = ZooLstmPolicy::from_zoo(&zoo).unwrap();
        let p = zoo.trainable_params();
        let mut zoo_state = zoo.new_state();
        let (mut ps, mut vs) = (vec![0.0; policy.mean.state_len()], vec![0.0; value.state_len()]);
        let mut scratch = vec![0.0; policy.mean.scratch_len()];
        let observations = [[0.3, -1.0, 2.0, 40.0, 0.0], [-0.01, 0.5, 1.5, -3.0, 2.0], [1.0, 1.0, 1.0, 1.0, 1.0]];
        for (t, obs) in observations.iter().enumerate() {
            if t == 2 {
                zoo_state.reset();
                ps.fill(0.0);
                vs.fill(0.0);
            }
            let mut expected = [0.0; 3];
            zoo.mean_action(&mut zoo_state, obs, &mut expected);
            let mut x = obs.to_vec();
            policy.normalize(&mut x);
            let mut out = [0.0; 3];
            policy.mean.step(&x, &mut ps, &mut scratch, &mut out);
            let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(a, b)| (a - b).abs() < 1e-5);
            assert!(close(&out, &expected), "step {t}: {out:?} vs the zoo's {expected:?}");
            let mut v = [0.0];
            value.step(&x, &mut vs, &mut scratch, &mut v);
            let zoo_value = zoo.value(&mut zoo_state, obs);
            assert!((v[0] * p.ret_std + p.ret_mean - zoo_value).abs() < 1e-4, "value at step {t}");
            assert!(close(&[ps.clone(), vs.clone()].concat(), &zoo_state.recurrent()), "the state at step {t}");
        }
        assert_eq!(policy.logstd, zoo.logstd());
    }

    #[test]
    fn an_mlp_is_not_a_zoo_lstm() {
        let zoo = crate::zoo::tests::random_zoo(Arch::Mlp, 3, 2, 1);
        assert_eq!(ZooLstmPolicy::from_zoo(&zoo).unwrap_err(), "random is a 3->2 MLP, not a zoo LSTM");
    }
}
