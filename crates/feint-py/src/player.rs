//! [`Player`]: one feint player (any player spec: `zoo:1`, `zoo:PATH`,
//! `run:DIR`, `transfer:DIR`, `random`, `zero`, `mix:A,B`) in one seat of a
//! built-in game, acting on observations Python gives it: the same
//! `feint_agents::Agent` that `feint match` plays, its memory (a zoo
//! LSTM's, a trained LSTM's) carried from step to step and cleared by
//! `reset`, its samples drawn from its own seeded RNG or from a game's
//! episode RNG (`draw_from`), as `feint match` draws them.

use crate::envs::Envs;
use crate::{floats, runtime_error, value_error};
use feint_agents::Agent;
use feint_games::{Game, GameSpec, MujocoGame, Physics};
use feint_rollout::players::PlayerSpec;
use pyo3::prelude::*;
use pyo3::types::PyByteArray;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::Mutex;

struct Inner {
    agent: Box<dyn Agent>,
    rng: ChaCha8Rng,
    act: Vec<f32>,
}

#[pyclass(module = "feint._feint")]
pub struct Player {
    inner: Mutex<Inner>,
    spec: GameSpec,
    seat: usize,
    description: String,
}

#[pymethods]
impl Player {
    #[new]
    #[pyo3(signature = (spec, game, seat, seed, physics="faithful", assets=None))]
    fn new(
        py: Python<'_>,
        spec: &str,
        game: &str,
        seat: usize,
        seed: u64,
        physics: &str,
        assets: Option<PathBuf>,
    ) -> PyResult<Player> {
        let kind = crate::builtin(game)?;
        let physics: Physics = physics.parse().map_err(value_error)?;
        let player: PlayerSpec = spec.parse().map_err(value_error)?;
        let assets = crate::assets(assets)?;
        let scene = py.detach(|| kind.scene(&assets, physics)).map_err(runtime_error)?;
        let game_spec = MujocoGame::new(kind, &scene, Default::default()).spec().clone();
        let seat = crate::seat(seat, &game_spec)?;
        let policy = py.detach(|| player.resolve(&assets, &kind.into(), &game_spec, seat)).map_err(value_error)?;
        let act = vec![0.0; game_spec.act_dim[seat]];
        Ok(Player {
            inner: Mutex::new(Inner { agent: policy.agent(false), rng: ChaCha8Rng::seed_from_u64(seed), act }),
            spec: game_spec,
            seat,
            description: policy.describe(),
        })
    }

    /// What plays, e.g. `zoo:1 (you-shall-not-pass/agent2_parameters-v1.pkl)`.
    #[getter]
    fn description(&self) -> &str {
        &self.description
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.spec.obs_dim[self.seat]
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.spec.act_dim[self.seat]
    }

    /// Clears the episode's state (call it before each episode); with
    /// `seed`, also reseeds the RNG its samples are drawn from.
    #[pyo3(signature = (seed=None))]
    fn reset(&self, seed: Option<u64>) -> PyResult<()> {
        let mut inner = self.lock()?;
        inner.agent.reset();
        if let Some(s) = seed {
            inner.rng = ChaCha8Rng::seed_from_u64(s);
        }
        Ok(())
    }

    /// The action (float32 bytes) for one observation (float32 bytes):
    /// the mean action with `deterministic`, else a sample, drawn from the
    /// player's own RNG or, with `draw_from` (an `Envs` and a game index),
    /// from that game's episode RNG, the stream `feint match` draws both
    /// seats from.
    #[pyo3(signature = (obs, deterministic, draw_from=None))]
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: &[u8],
        deterministic: bool,
        draw_from: Option<(PyRef<'py, Envs>, usize)>,
    ) -> PyResult<Bound<'py, PyByteArray>> {
        let n = self.obs_dim();
        let what = format!("the observation of seat {} ({})", self.seat, self.spec.roles[self.seat]);
        let obs = floats(obs, n, n, &what)?;
        let bytes = |act: &[f32]| act.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>();
        let out = match draw_from {
            None => py.detach(|| -> PyResult<Vec<u8>> {
                let mut guard = self.lock()?;
                let Inner { agent, rng, act } = &mut *guard;
                agent.set_deterministic(deterministic);
                agent.act(&obs, rng, act);
                Ok(bytes(act))
            })?,
            Some((envs, index)) => {
                // Locked with the GIL held: only `act` and `reset` take this lock,
                // and neither waits for the GIL while holding it.
                let mut guard = self.lock()?;
                let Inner { agent, act, .. } = &mut *guard;
                agent.set_deterministic(deterministic);
                envs.with_rng(py, index, |episode_rng| agent.act(&obs, episode_rng, act))?;
                bytes(act)
            }
        };
        Ok(PyByteArray::new(py, &out))
    }
}

impl Player {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Inner>> {
        self.inner.lock().map_err(|_| runtime_error("a previous call on this player failed"))
    }
}
