//! The buffer of collected samples (SB3's `Buffer`): one update's samples of the
//! trained seat, step-major (sample `t · envs + game`), which the training
//! loop fills from the collected traces with the rewards already scaled
//! ([`crate::train`]); and their advantages and returns, the GAE
//! ([`crate::gae`]) of each value function the run has, which the update
//! ([`crate::update`]) learns from.

use crate::collect::Estimates;
use crate::gae::gae;

/// One collection's samples, step-major ([step][env]).
#[derive(Debug, Default)]
pub struct Buffer {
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
    pub opponent_rewards: Vec<f32>,
    pub diff_rewards: Vec<f32>,
    pub dones: Vec<bool>,
    /// Each game's recurrent state at the collection's start (policy, then
    /// V^α: [`crate::learner::Learner::memory_len`] per game; empty for
    /// feed-forward networks).
    pub start_states: Vec<f32>,
}

impl Buffer {
    pub fn clear(&mut self) {
        self.obs.clear();
        self.actions.clear();
        self.masks.clear();
        self.logp.clear();
        self.values.clear();
        self.victim_values.clear();
        self.diff_values.clear();
        self.rewards.clear();
        self.opponent_rewards.clear();
        self.diff_rewards.clear();
        self.dones.clear();
        self.start_states.clear();
    }

    /// Samples in the buffer.
    pub fn len(&self) -> usize {
        self.logp.len()
    }

    pub fn is_empty(&self) -> bool {
        self.logp.is_empty()
    }
}

/// The advantages and returns of the value functions over a
/// buffer: the step between reward scaling and the update. The victim's are
/// empty when the objective does not use V^v, the reward difference's
/// without V^d (V^d is never trained: its returns only measure it).
#[derive(Debug, Default)]
pub struct Advantages {
    pub adv: Vec<f32>,
    pub returns: Vec<f32>,
    pub victim_adv: Vec<f32>,
    pub victim_returns: Vec<f32>,
    pub diff_adv: Vec<f32>,
    pub diff_returns: Vec<f32>,
}

impl Advantages {
    /// GAE of `buffer` (`envs` games, step-major), bootstrapped after its
    /// last step from `last` (V^α; V^v if `victim`; V^d where the buffer has
    /// its values).
    pub fn of(
        buffer: &Buffer,
        last: &[Estimates],
        envs: usize,
        (gamma, lambda): (f32, f32),
        victim: bool,
    ) -> Advantages {
        let n = buffer.len();
        let run = |rewards: &[f32], values: &[f32], pick: fn(&Estimates) -> f32| {
            let bootstrap: Vec<f32> = last.iter().map(pick).collect();
            let (mut adv, mut returns) = (vec![0.0; n], vec![0.0; n]);
            gae(rewards, values, &buffer.dones, &bootstrap, envs, gamma, lambda, &mut adv, &mut returns);
            (adv, returns)
        };
        let (adv, returns) = run(&buffer.rewards, &buffer.values, |e| e.own);
        let (victim_adv, victim_returns) = if victim {
            run(&buffer.opponent_rewards, &buffer.victim_values, |e| e.victim)
        } else {
            Default::default()
        };
        let (diff_adv, diff_returns) = if buffer.diff_values.is_empty() {
            Default::default()
        } else {
            run(&buffer.diff_rewards, &buffer.diff_values, |e| e.diff)
        };
        Advantages { adv, returns, victim_adv, victim_returns, diff_adv, diff_returns }
    }
}
