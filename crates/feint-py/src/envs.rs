//! [`Envs`]: `num_envs` games of one built-in game, the seats in `seats`
//! played from Python and the other (if any) by a feint player inside Rust,
//! stepped together on a thread pool with the GIL released. Each game's
//! episodes are those of `feint match --seed SEED` (a reset with a seed
//! starts its episode 0, a reset without one its next episode), played
//! through `feint_rollout::Episode`; rewards are shaped by feint-ppo's
//! `shaped`, the trainer's formula. After an episode ends a game waits for
//! `reset` (`manual`), restarts at the next step (`next-step`, Gymnasium
//! 1.x's vector autoreset) or restarts at once, handing back the final
//! observation beside the new one (`same-step`, Stable-Baselines3's).

use crate::{bytes_of, floats, runtime_error, spec_dict, value_error};
use feint_agents::{Agent, Policy};
use feint_games::{Game, GameKind, GameOptions, GameSpec, MujocoGame, Outcome, Physics, Reward};
use feint_ppo::config::Shaping;
use feint_rollout::Episode;
use feint_rollout::players::PlayerSpec;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Autoreset {
    Manual,
    NextStep,
    SameStep,
}

/// Outcome codes in `info["outcome"]`-building arrays: the episode goes on,
/// seat 0 / seat 1 won, a tie, an error.
const RUNNING: i8 = -1;
const TIE: i8 = 2;
const ERROR: i8 = 3;

fn outcome_code(o: Option<Outcome>) -> i8 {
    match o {
        Some(Outcome::Win(w)) => w as i8,
        Some(Outcome::Tie) => TIE,
        None => ERROR,
    }
}

/// What one game's last step gave.
#[derive(Default, Clone)]
struct StepOut {
    /// Each seat's observation after the step (the next episode's first one
    /// where the game restarted).
    obs: [Vec<f32>; 2],
    /// The last observation of the episode that ended (`same-step` only).
    final_obs: Option<[Vec<f32>; 2]>,
    /// Shaped reward of each seat.
    reward: [f64; 2],
    channels: [Reward; 2],
    terminated: bool,
    truncated: bool,
    outcome: i8,
    final_positions: [[f64; 3]; 2],
    length: usize,
    returns: [f64; 2],
    error: Option<String>,
}

struct Slot {
    game: MujocoGame,
    opponent: Option<Box<dyn Agent>>,
    /// The opponent's observation buffer.
    opponent_obs: Vec<f32>,
    episode: Option<Episode>,
    /// The episode's action RNG, as `feint match` seeds it
    /// (`derive_seed(seed, 2·index + 1)`): the opponent draws from it, and so
    /// does a `feint.player` acting with `draw_from` this game, each seat in
    /// the match's order (seat 0, then seat 1, every step).
    pub(crate) rng: ChaCha8Rng,
    /// The match seed of this game's episodes, and the next episode's index.
    seed: u64,
    next: usize,
    ended: bool,
    out: StepOut,
    camera: Option<feint_render::TwoShot>,
    /// Seconds in the game's own steps of the episodes before this one.
    game_seconds: f64,
    /// Wall seconds of this game's last step, which orders the next.
    last_step: f64,
}

impl Slot {
    fn start(&mut self, seat_of_opponent: Option<usize>) {
        self.game_seconds += self.episode.as_ref().map_or(0.0, |e| e.game_seconds);
        let mut seats: feint_rollout::Seats<'_> = [None, None];
        if let (Some(s), Some(a)) = (seat_of_opponent, self.opponent.as_mut()) {
            seats[s] = Some(&mut **a);
        }
        self.episode = Some(Episode::start(&mut self.game, seats, self.seed, self.next));
        self.rng = ChaCha8Rng::seed_from_u64(feint_rollout::derive_seed(self.seed, 2 * self.next as u64 + 1));
        self.next += 1;
        self.ended = false;
        self.camera = None;
        if seat_of_opponent == Some(0) {
            self.opponent_acts(0);
        }
    }

    /// The opponent (in `seat`) observes and draws its next action from the
    /// episode's RNG, as `Episode::step` would for an agent it plays. Seat 0's
    /// acts at the start of the episode and after each step, so that its draw
    /// comes before that of a player of seat 1 acting from Python, as in the
    /// match; seat 1's acts in `step`, after Python's seat 0.
    fn opponent_acts(&mut self, seat: usize) {
        let Slot { game, opponent, opponent_obs, episode, rng, .. } = self;
        let (Some(agent), Some(episode)) = (opponent.as_mut(), episode.as_mut()) else { return };
        game.observe(seat, opponent_obs);
        agent.act_masked(opponent_obs, game.action_mask(seat), rng, episode.action_mut(seat));
    }

    /// The observations of the seats Python plays.
    fn observe(&self, seats: &[usize], into: &mut [Vec<f32>; 2]) {
        seats.iter().for_each(|&seat| self.game.observe(seat, &mut into[seat]));
    }

    /// One step with the learners' actions (`actions[seat]`, empty for the opponent's seat).
    fn step(&mut self, actions: [&[f32]; 2], cfg: &Config) {
        let spec_max = self.game.spec().max_steps;
        let mut out = std::mem::take(&mut self.out);
        out.final_obs = None;
        if self.ended {
            // next-step: this step only starts the next episode.
            self.start(cfg.opponent_seat);
            self.observe(&cfg.seats, &mut out.obs);
            out = StepOut { obs: out.obs, outcome: RUNNING, ..StepOut::default() };
            self.out = out;
            return;
        }
        if cfg.opponent_seat == Some(1) {
            self.opponent_acts(1);
        }
        let episode = self.episode.as_mut().expect("a started game");
        for &seat in &cfg.seats {
            episode.action_mut(seat).copy_from_slice(actions[seat]);
        }
        // Every action is in place: the opponent's came from `opponent_acts`.
        let step = episode.step(&mut self.game, [None, None]);
        let c = cfg.dense_weight;
        out.reward = [0, 1]
            .map(|s| feint_ppo::env::shaped(&step.rewards[s], step.done, step.outcome, s, c, &cfg.shaping, false));
        out.channels = step.rewards;
        // Ended by the rules before the step limit: terminated; at the limit
        // (the time-out outcome), or broken: truncated.
        out.terminated = step.done && step.error.is_none() && episode.steps < spec_max;
        out.truncated = step.done && !out.terminated;
        out.outcome = RUNNING;
        out.error = None;
        if step.done {
            let record = episode.record(&self.game, step);
            out.outcome = outcome_code(record.outcome);
            out.final_positions = record.final_positions;
            out.length = record.length;
            out.returns = record.returns;
            out.error = record.error;
            self.ended = true;
        } else if cfg.opponent_seat == Some(0) {
            self.opponent_acts(0);
        }
        self.observe(&cfg.seats, &mut out.obs);
        if self.ended && cfg.autoreset == Autoreset::SameStep {
            out.final_obs = Some(out.obs.clone());
            self.start(cfg.opponent_seat);
            self.observe(&cfg.seats, &mut out.obs);
        }
        self.out = out;
    }
}

/// The settings every game of an [`Envs`] shares.
struct Config {
    spec: GameSpec,
    kind: GameKind,
    physics: Physics,
    /// The seats Python plays, ascending.
    seats: Vec<usize>,
    opponent_seat: Option<usize>,
    opponent: Option<String>,
    shaping: Shaping,
    dense_weight: f64,
    autoreset: Autoreset,
}

struct Core {
    cfg: Config,
    slots: Vec<Slot>,
    pool: Option<rayon::ThreadPool>,
    /// Env steps taken by `step` (one per game per call), and its wall seconds.
    steps: u64,
    step_seconds: f64,
}

/// The games of one Python environment (see the module's documentation).
#[pyclass(module = "feint._feint")]
pub struct Envs {
    core: Mutex<Option<Core>>,
}

/// The shaping of `reward`: sparse (0.01·sparse), dense
/// (c·0.1·dense + (1-c)·0.01·sparse), zero-sum (±10 for a win / loss), or
/// env (the game's own env reward).
fn shaping(reward: &str, tie_reward: Option<f64>) -> PyResult<Shaping> {
    let base = Shaping { tie_reward, ..Shaping::default() };
    Ok(match reward {
        "sparse" | "dense" => base,
        "zero-sum" => Shaping { zero_sum: true, ..base },
        "env" => Shaping { env_scale: Some(1.0), ..base },
        _ => {
            return Err(value_error(format!(
                "unknown reward `{reward}`; use sparse (0.01·outcome reward), dense (c·0.1·dense + (1-c)·0.01·sparse, \
                 c = dense_weight), zero-sum (±10 for a win / loss) or env (the game's own reward)"
            )));
        }
    })
}

fn check_weight(c: f64) -> PyResult<f64> {
    if !(0.0..=1.0).contains(&c) {
        return Err(value_error(format!("dense_weight {c} is outside [0, 1]")));
    }
    Ok(c)
}

/// Bytes one more game takes, about: its copy of the model and its data
/// (the main buffers and the arena, which holds the stack), and 64 kB for
/// the rest (observations, the opponent's state).
fn game_bytes(game: &MujocoGame) -> u64 {
    let sim = game.sim();
    (sim.model().nbuffer() as u64) + (sim.data.nbuffer() as u64) + (sim.data.narena() as u64) + 64 * 1024
}

/// The memory the system can still give this process (Linux's
/// MemAvailable, or less under a cgroup's memory cap), or None where unknown.
fn available_memory() -> Option<u64> {
    feint_assets::limits::available_memory()
}

/// The error of a call on a closed environment.
fn closed() -> PyErr {
    runtime_error("this environment is closed\n  fix: make a new one")
}

impl Envs {
    /// Runs `f` with game `index`'s episode RNG (the GIL released): a
    /// player drawing its sample from the stream `feint match` draws both
    /// seats from. The game must have started.
    pub(crate) fn with_rng<T: Send>(
        &self,
        py: Python<'_>,
        index: usize,
        f: impl FnOnce(&mut ChaCha8Rng) -> T + Send,
    ) -> PyResult<T> {
        self.with(py, |core| {
            let n = core.slots.len();
            let slot =
                core.slots.get_mut(index).ok_or_else(|| value_error(format!("draw_from: no game {index} of {n}")))?;
            if slot.episode.is_none() {
                return Err(runtime_error("draw_from: that game has not started\n  fix: call reset() first"));
            }
            Ok(f(&mut slot.rng))
        })
    }

    /// Runs `f` on the core with the GIL released (another thread's call
    /// waits for the lock without holding the GIL, so nothing deadlocks).
    fn with<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut Core) -> PyResult<T> + Send) -> PyResult<T> {
        py.detach(|| {
            let mut guard =
                self.core.lock().map_err(|_| runtime_error("a previous call on this environment failed"))?;
            f(guard.as_mut().ok_or_else(closed)?)
        })
    }
}

/// Bytes Python's numpy views as a writable array (`np.frombuffer`).
fn bytes<'py>(py: Python<'py>, v: &[u8]) -> Bound<'py, PyByteArray> {
    PyByteArray::new(py, v)
}

#[pymethods]
impl Envs {
    #[new]
    #[pyo3(signature = (game, num_envs, seats, opponent=None, deterministic_opponent=false, physics="faithful", reward="sparse", dense_weight=None, tie_reward=None, mask_seat=None, autoreset="manual", threads=None, assets=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        game: &str,
        num_envs: usize,
        seats: Vec<usize>,
        opponent: Option<&str>,
        deterministic_opponent: bool,
        physics: &str,
        reward: &str,
        dense_weight: Option<f64>,
        tie_reward: Option<f64>,
        mask_seat: Option<usize>,
        autoreset: &str,
        threads: Option<usize>,
        assets: Option<PathBuf>,
    ) -> PyResult<Envs> {
        let kind = crate::builtin(game)?;
        let physics: Physics = physics.parse().map_err(value_error)?;
        if let Err(e) = feint_assets::limits::PY_NUM_ENVS.check("num_envs", num_envs as u64) {
            return Err(value_error(e));
        }
        let autoreset = match autoreset {
            "manual" => Autoreset::Manual,
            "next-step" => Autoreset::NextStep,
            "same-step" => Autoreset::SameStep,
            _ => return Err(value_error(format!("unknown autoreset `{autoreset}`: manual, next-step or same-step"))),
        };
        let shaping = shaping(reward, tie_reward)?;
        let dense_weight = match (reward, dense_weight) {
            ("dense", c) => check_weight(c.unwrap_or(1.0))?,
            (_, None) => 0.0,
            (_, Some(_)) => {
                return Err(value_error(format!("dense_weight goes with reward=\"dense\", not reward=\"{reward}\"")));
            }
        };
        if let Some(t) = tie_reward.filter(|t| !t.is_finite()) {
            return Err(value_error(format!("tie_reward {t} is not a finite number")));
        }
        let assets = crate::assets(assets)?;
        let scene = py.detach(|| kind.scene(&assets, physics)).map_err(runtime_error)?;
        let options = GameOptions { mask_seat, ..GameOptions::default() };
        let first = MujocoGame::new(kind, &scene, options.clone());
        let spec = first.spec().clone();
        if let Some(s) = mask_seat {
            crate::seat(s, &spec).map_err(|e| value_error(format!("mask_seat: {e}")))?;
        }
        let mut sorted = seats.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.is_empty() || sorted.len() != seats.len() {
            return Err(value_error(format!("seats {seats:?}: name each seat Python plays once")));
        }
        for &s in &sorted {
            crate::seat(s, &spec)?;
        }
        let opponent_seat = (sorted.len() == 1).then(|| 1 - sorted[0]);
        let policy: Option<Arc<dyn Policy>> = match (opponent_seat, opponent) {
            (Some(s), Some(text)) => {
                let p: PlayerSpec = text.parse().map_err(value_error)?;
                Some(py.detach(|| p.resolve(&assets, &kind.into(), &spec, s)).map_err(value_error)?)
            }
            (Some(s), None) => {
                return Err(value_error(format!(
                    "seat {s} ({}) needs an opponent, e.g. opponent=\"zoo:1\"",
                    spec.roles[s]
                )));
            }
            (None, Some(_)) => return Err(value_error("both seats are played from Python: there is no opponent")),
            (None, None) => None,
        };
        let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        if threads == 0 {
            return Err(value_error("threads must be at least 1"));
        }
        let threads = threads.min(num_envs);
        let pool = if threads > 1 {
            Some(rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(runtime_error)?)
        } else {
            None
        };
        if let Some(available) = available_memory() {
            let each = game_bytes(&first);
            let max = (available / each).max(1);
            if num_envs as u64 > max {
                return Err(value_error(format!(
                    "num_envs {num_envs} is more games than fit in memory: 1 to {max} here ({:.1} MB a game, \
                     {:.1} GB available)",
                    each as f64 / 1e6,
                    available as f64 / 1e9
                )));
            }
        }
        let mut games = vec![first];
        games.extend((1..num_envs).map(|_| MujocoGame::new(kind, &scene, options.clone())));
        let slots = games
            .into_iter()
            .map(|game| Slot {
                game,
                opponent: policy.as_ref().map(|p| p.agent(deterministic_opponent)),
                opponent_obs: opponent_seat.map_or(Vec::new(), |s| vec![0.0; spec.obs_dim[s]]),
                episode: None,
                rng: ChaCha8Rng::seed_from_u64(0),
                seed: 0,
                next: 0,
                ended: false,
                out: StepOut { obs: spec.obs_dim.map(|n| vec![0.0; n]), ..StepOut::default() },
                camera: None,
                game_seconds: 0.0,
                last_step: 0.0,
            })
            .collect();
        let cfg = Config {
            spec,
            kind,
            physics,
            seats: sorted,
            opponent_seat,
            opponent: policy.map(|p| p.describe()),
            shaping,
            dense_weight,
            autoreset,
        };
        Ok(Envs { core: Mutex::new(Some(Core { cfg, slots, pool, steps: 0, step_seconds: 0.0 })) })
    }

    /// The game's spec (see `spec_dict`), with `opponent`: the opponent's description.
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (spec, opponent, dt) =
            self.with(py, |c| Ok((c.cfg.spec.clone(), c.cfg.opponent.clone(), crate::dt(&c.slots[0].game))))?;
        let d = spec_dict(py, &spec, dt)?;
        d.set_item("opponent", opponent)?;
        Ok(d)
    }

    #[getter]
    fn dense_weight(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |c| Ok(c.cfg.dense_weight))
    }

    /// c of the dense reward, changed between steps (to anneal it as `feint attack` does).
    #[setter]
    fn set_dense_weight(&self, py: Python<'_>, c: f64) -> PyResult<()> {
        let c = check_weight(c)?;
        self.with(py, |core| {
            if core.cfg.shaping.zero_sum || core.cfg.shaping.env_scale.is_some() {
                return Err(value_error("dense_weight goes with reward=\"dense\" or \"sparse\""));
            }
            core.cfg.dense_weight = c;
            Ok(())
        })
    }

    /// Starts an episode in each game: with `seeds[i]` set, episode 0 of
    /// that match seed; otherwise the game's next episode. Returns each
    /// seat's observations of every game (float32 bytes, game-major; the
    /// seats Python plays only).
    fn reset<'py>(&self, py: Python<'py>, seeds: Vec<Option<u64>>) -> PyResult<Vec<Bound<'py, PyByteArray>>> {
        let obs = self.with(py, |core| {
            if seeds.len() != core.slots.len() {
                return Err(value_error(format!("{} seeds for {} games", seeds.len(), core.slots.len())));
            }
            let opp = core.cfg.opponent_seat;
            for (slot, seed) in core.slots.iter_mut().zip(&seeds) {
                if slot.episode.is_none() && seed.is_none() {
                    return Err(value_error("the first reset of a game needs a seed"));
                }
                if let Some(s) = seed {
                    slot.seed = *s;
                    slot.next = 0;
                }
                slot.start(opp);
                let mut obs = std::mem::take(&mut slot.out.obs);
                slot.observe(&core.cfg.seats, &mut obs);
                slot.out = StepOut { obs, outcome: RUNNING, ..StepOut::default() };
            }
            Ok(core.gather_obs(false))
        })?;
        Ok(obs.iter().map(|b| bytes(py, b)).collect())
    }

    /// One step of every game with `actions[k]` (float32 bytes, game-major)
    /// for the k-th seat Python plays. Returns a dict of bytes and lists:
    /// obs (one bytes per seat), reward (f64, [game, seat]), terminated,
    /// truncated (u8 per game), dense / sparse / env (f64, [game,
    /// seat 0 / 1]), opponent_reward (f64 per game, with an opponent),
    /// outcome (i8: -1 going on, 0 / 1 that seat won, 2 tie, 3 error),
    /// final_positions (f64, [game, seat, xyz]), length (u64), returns (f64,
    /// [game, seat]), errors (None or the message, per game), and
    /// final_obs (one bytes per seat, `same-step` only: zeros where no
    /// episode ended).
    fn step<'py>(&self, py: Python<'py>, actions: Vec<Vec<u8>>) -> PyResult<Bound<'py, PyDict>> {
        let out = self.with(py, |core| core.step(&actions))?;
        let d = PyDict::new(py);
        d.set_item("obs", out.obs.iter().map(|b| bytes(py, b)).collect::<Vec<_>>())?;
        if let Some(f) = &out.final_obs {
            d.set_item("final_obs", f.iter().map(|b| bytes(py, b)).collect::<Vec<_>>())?;
        }
        for (key, value) in [
            ("reward", &out.reward),
            ("dense", &out.dense),
            ("sparse", &out.sparse),
            ("env", &out.env),
            ("returns", &out.returns),
            ("final_positions", &out.final_positions),
        ] {
            d.set_item(key, bytes(py, &bytes_of(value, |v| v.to_le_bytes().to_vec())))?;
        }
        if let Some(r) = &out.opponent_reward {
            d.set_item("opponent_reward", bytes(py, &bytes_of(r, |v| v.to_le_bytes().to_vec())))?;
        }
        d.set_item("terminated", bytes(py, &out.terminated))?;
        d.set_item("truncated", bytes(py, &out.truncated))?;
        d.set_item("outcome", bytes(py, &bytes_of(&out.outcome, |v| v.to_le_bytes().to_vec())))?;
        d.set_item("length", bytes(py, &bytes_of(&out.length, |v| v.to_le_bytes().to_vec())))?;
        d.set_item("errors", out.errors)?;
        Ok(d)
    }

    /// An RGB frame (height × width × 3 bytes) of game `index` as it stands,
    /// from a camera that follows both agents through the episode.
    fn render<'py>(&self, py: Python<'py>, index: usize, width: u32, height: u32) -> PyResult<Bound<'py, PyByteArray>> {
        let rgb = self.with(py, |core| {
            let n = core.slots.len();
            let physics = core.cfg.physics;
            let kind = core.cfg.kind;
            let slot = core.slots.get_mut(index).ok_or_else(|| value_error(format!("no game {index} of {n}")))?;
            if slot.episode.is_none() {
                return Err(runtime_error("render before the first reset\n  fix: call reset() first"));
            }
            crate::render::frame(kind, physics, &mut slot.game, &mut slot.camera, width, height)
        })?;
        Ok(bytes(py, &rgb))
    }

    /// Where `step`'s time went, since the games were made: `steps` (env
    /// steps, one per game per call), `step_seconds` (wall time of the Rust
    /// part of `step`), `game_seconds` (thread time in the games' own steps,
    /// physics and rules, summed over games) and `threads`. The physics-only
    /// rate of the same steps is `steps / (game_seconds / threads)`.
    fn timing<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (steps, step_seconds, game_seconds, threads) = self.with(py, |c| {
            let game: f64 =
                c.slots.iter().map(|s| s.game_seconds + s.episode.as_ref().map_or(0.0, |e| e.game_seconds)).sum();
            Ok((c.steps, c.step_seconds, game, c.pool.as_ref().map_or(1, |p| p.current_num_threads())))
        })?;
        let d = PyDict::new(py);
        d.set_item("steps", steps)?;
        d.set_item("step_seconds", step_seconds)?;
        d.set_item("game_seconds", game_seconds)?;
        d.set_item("threads", threads)?;
        Ok(d)
    }

    /// Drops the games; every later call raises `RuntimeError`. Closing twice is fine.
    fn close(&self, py: Python<'_>) {
        py.detach(|| {
            if let Ok(mut guard) = self.core.lock() {
                guard.take();
            }
        });
    }

    /// Whether `close` was called.
    #[getter]
    fn closed(&self, py: Python<'_>) -> bool {
        py.detach(|| self.core.lock().map_or(true, |g| g.is_none()))
    }
}

/// Every game's step, gathered into flat arrays.
struct Gathered {
    obs: Vec<Vec<u8>>,
    final_obs: Option<Vec<Vec<u8>>>,
    reward: Vec<f64>,
    dense: Vec<f64>,
    sparse: Vec<f64>,
    env: Vec<f64>,
    opponent_reward: Option<Vec<f64>>,
    terminated: Vec<u8>,
    truncated: Vec<u8>,
    outcome: Vec<i8>,
    final_positions: Vec<f64>,
    length: Vec<u64>,
    returns: Vec<f64>,
    errors: Vec<Option<String>>,
}

impl Core {
    /// Each Python seat's observations (or with `last`, the last observations
    /// of the episodes that ended, zeros elsewhere) of every game, as bytes.
    fn gather_obs(&self, last: bool) -> Vec<Vec<u8>> {
        self.cfg
            .seats
            .iter()
            .map(|&seat| {
                let mut b = Vec::with_capacity(4 * self.slots.len() * self.cfg.spec.obs_dim[seat]);
                for slot in &self.slots {
                    let obs = if last { slot.out.final_obs.as_ref() } else { Some(&slot.out.obs) };
                    match obs {
                        Some(o) => o[seat].iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes())),
                        None => b.resize(b.len() + 4 * self.cfg.spec.obs_dim[seat], 0),
                    }
                }
                b
            })
            .collect()
    }

    fn step(&mut self, actions: &[Vec<u8>]) -> PyResult<Gathered> {
        let cfg = &self.cfg;
        let n = self.slots.len();
        if actions.len() != cfg.seats.len() {
            return Err(value_error(format!(
                "actions for {} seats; this environment plays {:?}",
                actions.len(),
                cfg.seats
            )));
        }
        if self.slots.iter().any(|s| s.episode.is_none()) {
            return Err(runtime_error("step before the first reset\n  fix: call reset() first"));
        }
        if cfg.autoreset == Autoreset::Manual && self.slots.iter().any(|s| s.ended) {
            return Err(runtime_error("step after the episode ended\n  fix: call reset() first"));
        }
        let mut per_seat: [Vec<f32>; 2] = [Vec::new(), Vec::new()];
        for (k, &seat) in cfg.seats.iter().enumerate() {
            let dim = cfg.spec.act_dim[seat];
            let what = format!("the action of seat {seat} ({})", cfg.spec.roles[seat]);
            per_seat[seat] = floats(&actions[k], n * dim, dim, &what)?;
        }
        let act_dim = cfg.spec.act_dim;
        let start = std::time::Instant::now();
        let run = |(i, slot): (usize, &mut Slot)| {
            let a = [0, 1].map(|s| {
                if per_seat[s].is_empty() { &[][..] } else { &per_seat[s][i * act_dim[s]..(i + 1) * act_dim[s]] }
            });
            let t = std::time::Instant::now();
            slot.step(a, cfg);
            slot.last_step = t.elapsed().as_secs_f64();
        };
        match &self.pool {
            Some(pool) => {
                // Longest first, by each game's last step (a game's cost per
                // step changes slowly), each thread taking the next game
                // when it is free: the threads then finish close together,
                // with the short steps last.
                let mut order: Vec<(usize, &mut Slot)> = self.slots.iter_mut().enumerate().collect();
                order.sort_by(|a, b| b.1.last_step.total_cmp(&a.1.last_step));
                let queue = Mutex::new(order.into_iter());
                let next = || queue.lock().expect("the queue of games").next();
                pool.broadcast(|_| {
                    while let Some(game) = next() {
                        run(game);
                    }
                });
            }
            None => self.slots.iter_mut().enumerate().for_each(run),
        }
        let outs: Vec<&StepOut> = self.slots.iter().map(|s| &s.out).collect();
        let both = |f: &dyn Fn(&StepOut) -> [f64; 2]| outs.iter().flat_map(|o| f(o)).collect::<Vec<f64>>();
        let learner = |o: &StepOut| cfg.seats.iter().map(|&s| o.reward[s]).collect::<Vec<_>>();
        let final_obs = (cfg.autoreset == Autoreset::SameStep).then(|| self.gather_obs(true));
        let gathered = Gathered {
            obs: self.gather_obs(false),
            final_obs,
            reward: outs.iter().flat_map(|o| learner(o)).collect(),
            dense: both(&|o| o.channels.map(|r| r.dense)),
            sparse: both(&|o| o.channels.map(|r| r.sparse)),
            env: both(&|o| o.channels.map(|r| r.env)),
            opponent_reward: cfg.opponent_seat.map(|s| outs.iter().map(|o| o.reward[s]).collect()),
            terminated: outs.iter().map(|o| u8::from(o.terminated)).collect(),
            truncated: outs.iter().map(|o| u8::from(o.truncated)).collect(),
            outcome: outs.iter().map(|o| o.outcome).collect(),
            final_positions: outs.iter().flat_map(|o| o.final_positions.as_flattened().to_vec()).collect(),
            length: outs.iter().map(|o| o.length as u64).collect(),
            returns: both(&|o| o.returns),
            errors: outs.iter().map(|o| o.error.clone()).collect(),
        };
        self.steps += n as u64;
        self.step_seconds += start.elapsed().as_secs_f64();
        Ok(gathered)
    }
}
