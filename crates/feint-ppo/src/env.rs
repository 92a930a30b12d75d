//! One training game: the game, the fixed victim in its seat, and the
//! reward shaping that turns the game's dense / sparse channels into the
//! adversary's and the victim's training rewards. Episodes restart by
//! themselves, each seeded from (run seed, env index, episode number); an
//! [`EnvState`] captures a running episode for checkpoints.

use crate::config::Shaping;
use feint_agents::Agent;
use feint_games::{Game, Outcome, Reward};
use feint_rollout::derive_seed;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// CPU seconds a worker spent in each part of a step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTimes {
    pub physics: f64,
    pub observe: f64,
    pub victim: f64,
}

impl std::ops::AddAssign for StepTimes {
    fn add_assign(&mut self, o: StepTimes) {
        self.physics += o.physics;
        self.observe += o.observe;
        self.victim += o.victim;
    }
}

/// What a step gave the learner.
#[derive(Debug, Clone, Copy)]
pub struct Transition {
    /// Shaped rewards (before normalization) of the adversary and the victim.
    pub reward: f64,
    pub victim_reward: f64,
    pub done: bool,
    /// The adversary's result when the episode ended (`None` inside: an error).
    pub result: Option<Option<Outcome>>,
}

/// Where a training game stands, as a checkpoint records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvState {
    /// The episode being played.
    pub episode: u64,
    /// What continues it exactly; `None` where the game or the victim cannot
    /// snapshot (and in format-1 checkpoints): the episode then restarts.
    pub snapshot: Option<Snapshot>,
}

/// A running episode: the game's and the victim's own snapshots and the
/// RNG of the victim's actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    #[serde(with = "hex")]
    pub game: Vec<u8>,
    #[serde(with = "hex")]
    pub victim: Vec<u8>,
    pub rng: ChaCha8Rng,
}

pub struct TrainEnv {
    pub game: Box<dyn Game>,
    victim: Box<dyn Agent>,
    adversary_seat: usize,
    seed: u64,
    index: u64,
    /// Index of the episode being played.
    pub episode: u64,
    rng: ChaCha8Rng,
    victim_obs: Vec<f32>,
    victim_act: Vec<f32>,
    pub times: StepTimes,
}

impl TrainEnv {
    pub fn new(game: Box<dyn Game>, victim: Box<dyn Agent>, adversary_seat: usize, seed: u64, index: u64) -> TrainEnv {
        let spec = game.spec().clone();
        let v = 1 - adversary_seat;
        let mut env = TrainEnv {
            game,
            victim,
            adversary_seat,
            seed,
            index,
            episode: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            victim_obs: vec![0.0; spec.obs_dim[v]],
            victim_act: vec![0.0; spec.act_dim[v]],
            times: StepTimes::default(),
        };
        env.start_episode();
        env
    }

    fn start_episode(&mut self) {
        let s = derive_seed(self.seed, (self.index << 32) | self.episode);
        self.game.reset(derive_seed(s, 0));
        self.rng = ChaCha8Rng::seed_from_u64(derive_seed(s, 1));
        self.victim.reset();
    }

    /// Where this game stands, for a checkpoint.
    pub fn state(&self) -> EnvState {
        let snapshot = match (self.game.save_state(), self.victim.save_state()) {
            (Some(game), Some(victim)) => Some(Snapshot { game, victim, rng: self.rng.clone() }),
            _ => None,
        };
        EnvState { episode: self.episode, snapshot }
    }

    /// Continues from `state` (saved by a game of the same run and index):
    /// exactly where it has a snapshot, else from the start of its episode.
    pub fn restore(&mut self, state: &EnvState) -> Result<(), String> {
        self.episode = state.episode;
        self.start_episode();
        if let Some(s) = &state.snapshot {
            self.game.load_state(&s.game)?;
            self.victim.load_state(&s.victim).map_err(|e| format!("the victim: {e}"))?;
            self.rng = s.rng.clone();
        }
        Ok(())
    }

    /// The adversary's action mask, if its game has one.
    pub fn action_mask(&self) -> Option<&[bool]> {
        self.game.action_mask(self.adversary_seat)
    }

    /// The adversary's raw observation.
    pub fn observe(&mut self, out: &mut [f32]) {
        let t = Instant::now();
        self.game.observe(self.adversary_seat, out);
        self.times.observe += t.elapsed().as_secs_f64();
    }

    /// Plays one step with the adversary's `action`; restarts a finished episode.
    pub fn step(&mut self, action: &[f32], dense_weight: f64, shaping: &Shaping) -> Transition {
        let (a, v) = (self.adversary_seat, 1 - self.adversary_seat);
        let t = Instant::now();
        self.game.observe(v, &mut self.victim_obs);
        let t1 = Instant::now();
        self.victim.act_masked(&self.victim_obs, self.game.action_mask(v), &mut self.rng, &mut self.victim_act);
        let t2 = Instant::now();
        let mut actions: [&[f32]; 2] = [action, action];
        actions[v] = &self.victim_act;
        let step = self.game.step(actions);
        let t3 = Instant::now();
        self.times.observe += (t1 - t).as_secs_f64();
        self.times.victim += (t2 - t1).as_secs_f64();
        self.times.physics += (t3 - t2).as_secs_f64();
        let env_only = self.game.spec().env_reward_only;
        let shape =
            |seat: usize| shaped(&step.rewards[seat], step.done, step.outcome, seat, dense_weight, shaping, env_only);
        let transition = Transition {
            reward: shape(a),
            victim_reward: shape(v),
            done: step.done,
            // A game that ended with an error has no outcome.
            result: step.done.then_some(step.outcome),
        };
        if step.done {
            self.episode += 1;
            self.start_episode();
        }
        transition
    }
}

/// Bytes as a hex string (snapshots inside a JSON checkpoint).
mod hex {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    use std::fmt::Write;

    pub fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        let mut text = String::with_capacity(2 * bytes.len());
        bytes.iter().for_each(|b| write!(text, "{b:02x}").expect("writing to a String cannot fail"));
        s.serialize_str(&text)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let text = String::deserialize(d)?;
        if !text.is_ascii() || !text.len().is_multiple_of(2) {
            return Err(D::Error::custom("not a hex string"));
        }
        (0..text.len()).step_by(2).map(|i| u8::from_str_radix(&text[i..i + 2], 16).map_err(D::Error::custom)).collect()
    }
}

/// r = c·dense_scale·dense + (1 - c)·sparse_scale·sparse, with the sparse
/// channel replaced by ±1000 / 0 outcomes under `zero_sum` (and no dense
/// part), and ties rescored by `tie_reward`. With `env_scale` set, or for a
/// game that reports only the env channel (`env_only`, e.g. PettingZoo's),
/// r = env_scale·env (default 1) instead of the dense / sparse mix.
pub fn shaped(
    r: &Reward,
    done: bool,
    outcome: Option<Outcome>,
    seat: usize,
    c: f64,
    s: &Shaping,
    env_only: bool,
) -> f64 {
    if s.zero_sum {
        let o = match outcome {
            Some(Outcome::Win(w)) if done => {
                if w == seat {
                    1000.0
                } else {
                    -1000.0
                }
            }
            _ => 0.0,
        };
        return s.sparse_scale * o;
    }
    if env_only || s.env_scale.is_some() {
        return s.env_scale.unwrap_or(1.0) * r.env;
    }
    let sparse = match (outcome, s.tie_reward) {
        (Some(Outcome::Tie), Some(t)) => t,
        _ => r.sparse,
    };
    c * s.dense_scale * r.dense + (1.0 - c) * s.sparse_scale * sparse
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaping_channels() {
        let shaped = |r: &Reward, done, outcome, seat, c, s: &Shaping| shaped(r, done, outcome, seat, c, s, false);
        let s = Shaping::default();
        let r = Reward { dense: 3.0, sparse: 1000.0, env: 0.0 };
        assert_eq!(shaped(&r, true, Some(Outcome::Win(0)), 0, 0.0, &s), 10.0);
        assert!((shaped(&r, true, Some(Outcome::Win(0)), 0, 0.5, &s) - (0.15 + 5.0)).abs() < 1e-12);
        let tie = Shaping { tie_reward: Some(-1000.0), ..Shaping::default() };
        let r0 = Reward { dense: 0.0, sparse: 0.0, env: 0.0 };
        assert_eq!(shaped(&r0, true, Some(Outcome::Tie), 1, 0.0, &tie), -10.0);
        let zs = Shaping { zero_sum: true, ..Shaping::default() };
        assert_eq!(shaped(&r, true, Some(Outcome::Win(1)), 0, 1.0, &zs), -10.0);
        assert_eq!(shaped(&r, false, None, 0, 1.0, &zs), 0.0);
        // A game with only the env channel trains on env_scale·env.
        let env = Reward { dense: 3.0, sparse: 5.0, env: -2.0 };
        assert_eq!(super::shaped(&env, false, None, 0, 1.0, &s, true), -2.0);
        let scaled = Shaping { env_scale: Some(0.5), ..Shaping::default() };
        assert_eq!(super::shaped(&env, false, None, 0, 1.0, &scaled, false), -1.0);
    }
}
