//! The learner's state: the policy, V^α, V^v (and V^d where the run has
//! the reward-difference term), their Adam states, the reward normalizers,
//! the RNG and the counters, everything a checkpoint keeps. The policy is of
//! the kind the game's action space asks for (a Gaussian for a box, a
//! categorical with its action mask for discrete actions), a zoo MLP or LSTM
//! being fine-tuned (a Gaussian too, with the zoo's value branch as V^α:
//! [`Learner::from_zoo`]), or a released adversary continued
//! ([`Learner::from_released`]). V^α is a [`Network`]: recurrent exactly
//! when the policy is (a zoo LSTM's value branch). [`crate::update`] changes
//! it.

use crate::config::TrainConfig;
use feint_agents::{
    Arch, CategoricalPolicy, GaussianPolicy, PolicyKind, RunningMeanStd, Sb2Adversary, TrainedPolicy, ZooLstmPolicy,
    ZooMlpPolicy, ZooPolicy,
};
use feint_nn::{Adam, Mlp, Network};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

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
    /// Running std of the discounted return, for the trained seat's / the
    /// opponent's / the reward difference's reward (the last two: one, or one
    /// per game). The opponent's scales V^v's rewards.
    pub ret_rms: RunningMeanStd,
    pub opponent_ret_rms: RunningMeanStd,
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

    pub(crate) fn with(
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
            opponent_ret_rms: RunningMeanStd::new(opponent_return_dims(cfg)),
            diff_ret_rms: RunningMeanStd::new(opponent_return_dims(cfg)),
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

/// Dimensions of the opponent's (and the reward difference's) return statistics: one, or one per game
/// ([`crate::config::RewardNorm::PerGame`]).
pub fn opponent_return_dims(cfg: &TrainConfig) -> usize {
    match cfg.ppo.victim_reward_norm {
        crate::config::RewardNorm::Shared => 1,
        crate::config::RewardNorm::PerGame => cfg.ppo.num_envs,
    }
}
