//! One training game: the game, the fixed opponents of the trained seat
//! (a [`Mix`]: an attack's victim, or a retrained victim's weighted mix of
//! adversaries and zoo agents), and the reward shaping that turns the game's
//! dense / sparse channels into the trained seat's and its opponent's
//! training rewards. Episodes restart by themselves, each seeded from (run
//! seed, env index, episode number), which also draws the episode's opponent
//! by weight; an [`EnvState`] captures a running episode for checkpoints.
//! Its words are the trained seat's and the opponent's, true in an attack
//! (adversary and victim) and in a retraining (victim and adversaries) alike.

use crate::config::Shaping;
use feint_agents::{Agent, Mix, Turn};
use feint_games::{Game, Outcome, Reward};
use feint_rollout::derive_seed;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// CPU seconds a worker spent in each part of a step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTimes {
    pub physics: f64,
    pub observe: f64,
    pub opponent: f64,
}

impl std::ops::AddAssign for StepTimes {
    fn add_assign(&mut self, o: StepTimes) {
        self.physics += o.physics;
        self.observe += o.observe;
        self.opponent += o.opponent;
    }
}

/// What a step gave the learner.
#[derive(Debug, Clone, Copy)]
pub struct Transition {
    /// Shaped rewards (before normalization) of the trained seat and the opponent.
    pub reward: f64,
    pub opponent_reward: f64,
    pub done: bool,
    /// The trained seat's result when the episode ended (`None` inside: an error).
    pub result: Option<Option<Outcome>>,
    /// The episode was cut off ([`feint_games::Step::truncated`]): not a
    /// terminal state; [`TrainEnv::final_observation`] is where it stopped.
    pub truncated: bool,
}

/// Where a training game stands, as a checkpoint records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvState {
    /// The episode being played.
    pub episode: u64,
    /// What continues it exactly; `None` where the game or the opponent cannot
    /// snapshot (and in format-1 checkpoints): the episode then restarts.
    pub snapshot: Option<Snapshot>,
}

/// A running episode: the game's and the opponent's own snapshots and the
/// RNG of the opponent's actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    #[serde(with = "hex")]
    pub game: Vec<u8>,
    #[serde(with = "hex")]
    #[serde(rename = "victim")]
    pub opponent: Vec<u8>,
    pub rng: ChaCha8Rng,
}

/// The opponent of an episode whose seed is `episode_seed`: drawn by weight
/// from a stream of its own (`derive_seed(episode_seed, 2)`), so the draw
/// depends on (run seed, env index, episode) alone; one opponent draws nothing.
fn pick_for(opponents: &Mix, episode_seed: u64) -> usize {
    if opponents.len() == 1 {
        return 0;
    }
    opponents.pick(ChaCha8Rng::seed_from_u64(derive_seed(episode_seed, 2)).random::<f64>())
}

pub struct TrainEnv {
    pub game: Box<dyn Game>,
    opponents: Mix,
    /// One agent per opponent; `playing` is this episode's.
    agents: Vec<Box<dyn Agent>>,
    playing: usize,
    trained_seat: usize,
    seed: u64,
    index: u64,
    /// Index of the episode being played.
    pub episode: u64,
    rng: ChaCha8Rng,
    opponent_obs: Vec<f32>,
    opponent_act: Vec<f32>,
    /// `opponent_act` holds the opponent's action for the next step, taken
    /// ahead by [`opponent_turn`](Self::opponent_turn).
    opponent_ready: bool,
    /// The trained seat's observation where the last truncated episode stopped.
    final_obs: Vec<f32>,
    pub times: StepTimes,
}

impl TrainEnv {
    /// Game `index` of a run seeded `seed`, with the trained seat `trained_seat`
    /// and `opponents` (playing deterministically if `deterministic`) in the other.
    pub fn new(
        game: Box<dyn Game>,
        opponents: &Mix,
        deterministic: bool,
        trained_seat: usize,
        seed: u64,
        index: u64,
    ) -> TrainEnv {
        let spec = game.spec().clone();
        let v = 1 - trained_seat;
        let mut env = TrainEnv {
            game,
            agents: opponents.policies().iter().map(|p| p.agent(deterministic)).collect(),
            opponents: opponents.clone(),
            playing: 0,
            trained_seat,
            seed,
            index,
            episode: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            opponent_obs: vec![0.0; spec.obs_dim[v]],
            opponent_act: vec![0.0; spec.act_dim[v]],
            opponent_ready: false,
            final_obs: vec![0.0; spec.obs_dim[trained_seat]],
            times: StepTimes::default(),
        };
        env.start_episode();
        env
    }

    fn start_episode(&mut self) {
        let s = derive_seed(self.seed, (self.index << 32) | self.episode);
        self.game.reset(derive_seed(s, 0));
        self.rng = ChaCha8Rng::seed_from_u64(derive_seed(s, 1));
        self.playing = pick_for(&self.opponents, s);
        self.agents[self.playing].reset();
        // A turn-based game where the opponent moves first: its opening moves, before the trained seat's first.
        if self.waiting() {
            let still = vec![0.0; self.game.spec().act_dim[self.trained_seat]];
            let mut more = self.game.spec().max_steps;
            while self.waiting() && more > 0 && !self.play_raw(&still).done {
                more -= 1;
            }
        }
    }

    /// The opponent of the episode being played (its index in the opponents' [`Mix`]).
    pub fn opponent(&self) -> usize {
        self.playing
    }

    /// Where this game stands, for a checkpoint.
    pub fn state(&self) -> EnvState {
        let snapshot = match (self.game.save_state(), self.agents[self.playing].save_state()) {
            (Some(game), Some(opponent)) => Some(Snapshot { game, opponent, rng: self.rng.clone() }),
            _ => None,
        };
        EnvState { episode: self.episode, snapshot }
    }

    /// Continues from `state` (saved by a game of the same run and index):
    /// exactly where it has a snapshot, else from the start of its episode.
    pub fn restore(&mut self, state: &EnvState) -> Result<(), String> {
        self.opponent_ready = false;
        self.episode = state.episode;
        self.start_episode();
        if let Some(s) = &state.snapshot {
            self.game.load_state(&s.game)?;
            self.agents[self.playing].load_state(&s.opponent).map_err(|e| format!("the opponent: {e}"))?;
            self.rng = s.rng.clone();
        }
        Ok(())
    }

    /// The trained seat's action mask, if its game has one.
    pub fn action_mask(&self) -> Option<&[bool]> {
        self.game.action_mask(self.trained_seat)
    }

    /// The trained seat's raw observation.
    pub fn observe(&mut self, out: &mut [f32]) {
        let t = Instant::now();
        self.game.observe(self.trained_seat, out);
        self.times.observe += t.elapsed().as_secs_f64();
    }

    /// Plays the trained seat's `action`; restarts a finished episode. In a
    /// turn-based game, while the trained seat has no move (its mask allows
    /// nothing: the other seat is to move), the game plays on with the
    /// opponent alone, and this transition takes every reward until the
    /// trained seat's next move or the episode's end: it learns only from its
    /// own moves.
    pub fn step(&mut self, action: &[f32], dense_weight: f64, shaping: &Shaping) -> Transition {
        let mut transition = self.play(action, dense_weight, shaping);
        let mut more = self.game.spec().max_steps;
        while !transition.done && more > 0 && self.waiting() {
            let next = self.play(action, dense_weight, shaping);
            (transition.reward, transition.opponent_reward) =
                (transition.reward + next.reward, transition.opponent_reward + next.opponent_reward);
            (transition.done, transition.result, transition.truncated) = (next.done, next.result, next.truncated);
            more -= 1;
        }
        if transition.done {
            if transition.truncated {
                self.game.observe(self.trained_seat, &mut self.final_obs);
            }
            self.episode += 1;
            self.start_episode();
        }
        transition
    }

    /// Whether the trained seat has no move now (a masked game whose mask for
    /// it allows nothing: the other seat's turn).
    fn waiting(&self) -> bool {
        self.game.action_mask(self.trained_seat).is_some_and(|m| !m.is_empty() && m.iter().all(|&ok| !ok))
    }

    /// The trained seat's raw observation where the last truncated episode stopped.
    pub fn final_observation(&self) -> &[f32] {
        &self.final_obs
    }

    /// One step of the game, shaped for the learner.
    fn play(&mut self, action: &[f32], dense_weight: f64, shaping: &Shaping) -> Transition {
        let (a, v) = (self.trained_seat, 1 - self.trained_seat);
        let step = self.play_raw(action);
        let env_only = self.game.spec().env_reward_only;
        let shape =
            |seat: usize, c: f64| shaped(&step.rewards[seat], step.done, step.outcome, seat, c, shaping, env_only);
        Transition {
            reward: shape(a, dense_weight),
            opponent_reward: shape(v, shaping.victim_dense_weight.unwrap_or(dense_weight)),
            done: step.done,
            // A game that ended with an error has no outcome.
            result: step.done.then_some(step.outcome),
            truncated: step.done && step.truncated,
        }
    }

    /// The opponent's part of the next [`step`](Self::step), taken ahead so
    /// that several games' opponents can act together
    /// ([`feint_agents::act_together`]): the opponent observes now, and the
    /// next step plays the action the turn receives instead of asking the
    /// opponent (the same action: the step would observe the same state, and
    /// the opponent's noise comes from this game's own RNG). The caller
    /// adds the acting time to `times.opponent`.
    pub fn opponent_turn(&mut self) -> Turn<'_> {
        let v = 1 - self.trained_seat;
        let t = Instant::now();
        self.game.observe(v, &mut self.opponent_obs);
        self.times.observe += t.elapsed().as_secs_f64();
        self.opponent_ready = true;
        Turn {
            agent: self.agents[self.playing].as_mut(),
            obs: &self.opponent_obs,
            mask: self.game.action_mask(v),
            rng: &mut self.rng,
            out: &mut self.opponent_act,
        }
    }

    /// One step of the game: the opponent acts (unless its turn was taken
    /// ahead), then both actions are played.
    fn play_raw(&mut self, action: &[f32]) -> feint_games::Step {
        let v = 1 - self.trained_seat;
        if !std::mem::take(&mut self.opponent_ready) {
            let Turn { agent, obs, mask, rng, out } = self.opponent_turn();
            let t = Instant::now();
            agent.act_masked(obs, mask, rng, out);
            self.times.opponent += t.elapsed().as_secs_f64();
            // Taken now, not ahead (`opponent_turn` marked it ready).
            self.opponent_ready = false;
        }
        let t = Instant::now();
        let mut actions: [&[f32]; 2] = [action, action];
        actions[v] = &self.opponent_act;
        let step = self.game.step(actions);
        self.times.physics += t.elapsed().as_secs_f64();
        step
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
    use std::sync::Arc;

    /// Each episode's draw is a function of its seed; over many the shares follow the weights.
    #[test]
    fn opponents_are_drawn_by_weight() {
        struct Named;
        impl feint_agents::Policy for Named {
            fn describe(&self) -> String {
                "named".into()
            }
            fn agent(&self, _: bool) -> Box<dyn Agent> {
                unreachable!("not played")
            }
        }
        let p = || Arc::new(Named) as Arc<dyn feint_agents::Policy>;
        let o = Mix::weighted(vec![(p(), 1.0), (p(), 0.0), (p(), 3.0)]).unwrap();
        let picks: Vec<usize> = (0..4000).map(|e| pick_for(&o, derive_seed(7, e))).collect();
        assert_eq!(picks, (0..4000).map(|e| pick_for(&o, derive_seed(7, e))).collect::<Vec<_>>());
        let share = picks.iter().filter(|&&k| k == 2).count() as f64 / 4000.0;
        assert!((share - 0.75).abs() < 0.03, "{share}");
        assert!(!picks.contains(&1), "an opponent of weight 0 never plays");
        assert_eq!(pick_for(&Mix::weighted(vec![(p(), 2.0)]).unwrap(), 5), 0);
    }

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
