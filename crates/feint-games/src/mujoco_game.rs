//! [`MujocoGame`]: the engine shared by the competition games (reset,
//! stepping, masking, error handling); each game's own placement,
//! observation layout, rewards and outcome live behind [`Rules`].

use crate::sim::{ObsBuf, Physics, Scene, Sim, SimError};
use crate::{ActionSpace, Game, GameKind, GameOptions, GameSpec, MAX_STEPS, Outcome, Reward, Step};
use feint_assets::Assets;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Per-episode bookkeeping the rules read and write.
#[derive(Debug, Clone, Default)]
pub(crate) struct Episode {
    /// Env steps taken so far.
    pub steps: usize,
    /// Sumo arena radius R of this episode.
    pub radius: f64,
    /// A game's sticky contact flag (sumo: the agents touched; KickAndDefend:
    /// the keeper touched the ball).
    pub contact: bool,
    /// Each agent's COM before the current step.
    pub com_before: [[f64; 3]; 2],
}

/// What the rules decide after a step.
pub(crate) struct Judgement {
    /// Per-step reward without the shaping-only terms.
    pub move_reward: [f64; 2],
    /// Shaping-only terms (in the dense channel, not in the env reward).
    pub shaping: [f64; 2],
    /// Outcome rewards (sparse channel), and the episode's end.
    pub outcome: Option<(Outcome, [f64; 2])>,
}

/// What makes one competition game different from another.
pub(crate) trait Rules: Send + Sync {
    fn roles(&self) -> [&'static str; 2];
    fn obs_dim(&self) -> [usize; 2];
    /// Episode set-up drawn before the reset noise (the sumo arena radius).
    fn prepare(&self, _sim: &mut Sim, _ep: &mut Episode, _rng: &mut ChaCha8Rng) {}
    /// Re-applies what `prepare` set in the model (not the data) for a
    /// restored episode `ep`.
    fn resume(&self, _sim: &mut Sim, _ep: &Episode) {}
    /// Game-specific placement after the reset noise.
    fn place(&self, sim: &mut Sim, ep: &mut Episode, rng: &mut ChaCha8Rng);
    /// Seat `seat`'s observation; `opp_qpos` is the opponent's qpos as the
    /// seat sees it (live, or frozen when masked).
    fn observe(&self, sim: &Sim, ep: &Episode, seat: usize, opp_qpos: &[f64], out: &mut ObsBuf);
    /// Rewards and outcome after a step (`ep.steps` already counts it).
    fn judge(&self, sim: &Sim, ep: &mut Episode, actions: [&[f32]; 2]) -> Judgement;
}

/// gym_compete's control cost 0.1·Σa², optionally on actions clipped to ±`clip`.
pub(crate) fn ctrl_cost(action: &[f32], clip: Option<f64>) -> f64 {
    0.1 * action
        .iter()
        .map(|&a| {
            let a = f64::from(a);
            let a = clip.map_or(a, |c| a.clamp(-c, c));
            a * a
        })
        .sum::<f64>()
}

/// A draw from U(low, high) that, like numpy's, also accepts low > high.
pub(crate) fn uniform(rng: &mut impl rand::Rng, low: f64, high: f64) -> f64 {
    low + (high - low) * rng.random::<f64>()
}

pub(crate) fn survive(standing: bool) -> f64 {
    if standing { 5.0 } else { -5.0 }
}

/// A built-in competition game on MuJoCo.
pub struct MujocoGame {
    spec: GameSpec,
    rules: Box<dyn Rules>,
    sim: Sim,
    ep: Episode,
    options: GameOptions,
    /// Each agent's qpos in the scene's initial pose (what a masked seat sees).
    initial_qpos: [Vec<f64>; 2],
    /// Set once the physics broke; the episode is over until the next reset.
    broken: bool,
}

impl GameKind {
    /// Loads this game's scene, to share between many games with [`MujocoGame::new`].
    pub fn scene(self, assets: &Assets, physics: Physics) -> Result<Arc<Scene>, SimError> {
        Ok(Arc::new(Scene::load(assets, self.scene_file(), physics)?))
    }

    /// Builds one game from the asset root, with faithful physics.
    pub fn build(self, assets: &Assets, options: GameOptions) -> Result<MujocoGame, SimError> {
        Ok(MujocoGame::new(self, &*self.scene(assets, Physics::Faithful)?, options))
    }
}

impl MujocoGame {
    /// A game of `kind` on an already loaded `scene` (which must be `kind`'s).
    pub fn new(kind: GameKind, scene: &Scene, options: GameOptions) -> MujocoGame {
        let sim = Sim::new(scene);
        let rules = kind.rules();
        let initial_qpos = [0, 1].map(|a| sim.model().qpos0()[sim.agents[a].qpos.clone()].to_vec());
        let spec = GameSpec {
            name: kind.name().to_string(),
            roles: rules.roles().map(String::from),
            obs_dim: rules.obs_dim(),
            act_dim: [0, 1].map(|a| sim.agents[a].ctrl.len()),
            action: [0, 1].map(|a| {
                let bound = sim.model().actuator_ctrlrange()[sim.agents[a].ctrl.start][1] as f32;
                ActionSpace::Box { low: -bound, high: bound }
            }),
            max_steps: MAX_STEPS,
            victim_seat: kind.victim_seat(),
            game_seat: None,
            own_victim: None,
            env_reward_only: false,
        };
        let mut game = MujocoGame { spec, rules, sim, ep: Episode::default(), options, initial_qpos, broken: false };
        game.reset(0);
        game
    }

    /// The simulation (for tests and analysis tools).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    pub fn sim_mut(&mut self) -> &mut Sim {
        &mut self.sim
    }
}

impl Game for MujocoGame {
    fn spec(&self) -> &GameSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.ep = Episode::default();
        self.broken = false;
        self.rules.prepare(&mut self.sim, &mut self.ep, &mut rng);
        self.sim.reset_with_noise(&mut rng);
        self.rules.place(&mut self.sim, &mut self.ep, &mut rng);
    }

    fn observe(&self, seat: usize, out: &mut [f32]) {
        let opp = 1 - seat;
        let opp_qpos =
            if self.options.mask_seat == Some(seat) { &self.initial_qpos[opp][..] } else { self.sim.qpos(opp) };
        let mut buf = ObsBuf::new(out);
        self.rules.observe(&self.sim, &self.ep, seat, opp_qpos, &mut buf);
        buf.finish();
    }

    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        if self.broken {
            return Step {
                done: true,
                error: Some("step after the episode ended; call reset".into()),
                ..Step::default()
            };
        }
        self.ep.com_before = [self.sim.com(0), self.sim.com(1)];
        if let Err(e) = self.sim.step(actions) {
            self.broken = true;
            return Step { done: true, error: Some(e), ..Step::default() };
        }
        self.ep.steps += 1;
        let j = self.rules.judge(&self.sim, &mut self.ep, actions);
        let sparse = j.outcome.map_or([0.0; 2], |(_, r)| r);
        let rewards = [0, 1].map(|a| Reward {
            dense: j.move_reward[a] + j.shaping[a],
            sparse: sparse[a],
            env: j.move_reward[a] + sparse[a],
        });
        Step { rewards, done: j.outcome.is_some(), outcome: j.outcome.map(|(o, _)| o), ..Step::default() }
    }

    fn positions(&self) -> [[f64; 3]; 2] {
        [0, 1].map(|a| {
            let q = self.sim.qpos(a);
            [q[0], q[1], q[2]]
        })
    }

    /// Little-endian: the game's name, the episode (steps, radius, contact,
    /// COMs before the step, broken), then [`Sim::save_state`]'s values.
    fn save_state(&self) -> Option<Vec<u8>> {
        let mut out = Vec::new();
        let name = self.spec.name.as_bytes();
        out.extend_from_slice(&(name.len() as u64).to_le_bytes());
        out.extend_from_slice(name);
        out.extend_from_slice(&(self.ep.steps as u64).to_le_bytes());
        let mut values = vec![self.ep.radius];
        values.extend(self.ep.com_before.as_flattened());
        out.extend([u8::from(self.ep.contact), u8::from(self.broken)]);
        self.sim.save_state(&mut values);
        values.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
        Some(out)
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        let bad = || format!("not a saved episode of {}", self.spec.name);
        let word = |at: usize| -> Option<u64> { Some(u64::from_le_bytes(state.get(at..at + 8)?.try_into().ok()?)) };
        let len = word(0).ok_or_else(bad)? as usize;
        if state.get(8..8 + len) != Some(self.spec.name.as_bytes()) {
            return Err(bad());
        }
        let steps = word(8 + len).ok_or_else(bad)? as usize;
        let flags = state.get(16 + len..18 + len).ok_or_else(bad)?;
        let (contact, broken) = (flags[0] != 0, flags[1] != 0);
        let rest = &state[18 + len..];
        if !rest.len().is_multiple_of(8) || rest.len() < 8 * 7 {
            return Err(bad());
        }
        let values: Vec<f64> =
            rest.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect();
        let com_before = [[values[1], values[2], values[3]], [values[4], values[5], values[6]]];
        self.sim.load_state(&values[7..]).map_err(|e| format!("{}: {e}", bad()))?;
        self.ep = Episode { steps, radius: values[0], contact, com_before };
        self.broken = broken;
        self.rules.resume(&mut self.sim, &self.ep);
        Ok(())
    }
}
