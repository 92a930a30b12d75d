//! One training run, as `feint attack` takes it and as an experiment's grid
//! cell is: the game, the victim, the training physics and the whole attack
//! configuration. [`Job::prepare`] loads the scene and the victim once;
//! [`Job::trainer`] starts or resumes the run in its folder.

use anyhow::Result;
use feint_assets::Assets;
use feint_games::{Game, GameId, GameOptions, GameSpec, Physics};
use feint_ppo::checkpoint::RunInfo;
use feint_ppo::{AttackConfig, Target, Trainer};
use feint_rollout::players::PlayerSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// What one attack run trains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// A built-in game, or an external one (`external:COMMAND`, `FILE.toml`).
    pub game: GameId,
    /// The victim's player spec (`zoo:1`, `run:DIR`, `mix:zoo:1,zoo:2`, ...).
    pub victim: String,
    /// The physics profile the adversary trains under (built-in games).
    pub physics: Physics,
    pub config: AttackConfig,
    /// The seat trained, if not the one the literature attacks from (e.g. a
    /// YouShallNotPass runner trained against the zoo blocker, to be attacked
    /// in turn as a mediocre victim).
    #[serde(default)]
    pub adversary_seat: Option<usize>,
}

/// A run ready to train: its games and its victim loaded.
pub struct Job {
    pub spec: RunSpec,
    pub game_spec: GameSpec,
    pub run: RunInfo,
    make: Box<dyn Fn() -> Box<dyn Game> + Sync>,
    victim: Arc<dyn feint_agents::Policy>,
}

impl Job {
    /// Loads the scene (or starts the external game) and the victim (in the
    /// seat the literature, or the game's spec, attacks).
    pub fn prepare(spec: RunSpec, assets: &Assets) -> Result<Job> {
        let factory = spec.game.open(assets, spec.physics, GameOptions::default())?;
        let game_spec = factory.spec.clone();
        let make = Box::new(move || -> Box<dyn Game> { factory.make() });
        let victim_seat = match spec.adversary_seat {
            Some(s) if s > 1 => anyhow::bail!("adversary seat {s}: a game has seats 0 and 1"),
            Some(s) => 1 - s,
            None => game_spec.victim_seat,
        };
        if game_spec.game_seat == Some(1 - victim_seat) {
            anyhow::bail!(
                "{} plays seat {} itself, so feint cannot train it\n  fix: leave out --adversary-seat",
                spec.game,
                1 - victim_seat
            );
        }
        let player: PlayerSpec = spec.victim.parse()?;
        let victim = player.resolve(assets, &spec.game, &game_spec, victim_seat)?;
        let run = RunInfo {
            game: spec.game.to_string(),
            victim: victim.describe(),
            adversary_seat: 1 - victim_seat,
            physics: spec.physics.name().into(),
        };
        Ok(Job { spec, game_spec, run, make, victim })
    }

    /// The adversary's seat.
    pub fn seat(&self) -> usize {
        self.run.adversary_seat
    }

    /// Starts the run in `out`, or continues its checkpoint (`resume`).
    pub fn trainer(&self, out: &Path, resume: bool) -> Result<Trainer<'_>> {
        let target = Target {
            make_game: &*self.make,
            victim: self.victim.clone(),
            adversary_seat: self.seat(),
            run: self.run.clone(),
        };
        Trainer::new(self.spec.config.clone(), target, out, resume)
    }
}

/// Where a run folder stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "state")]
pub enum RunState {
    /// No checkpoint yet.
    New,
    /// A checkpoint at this many updates of the run's total.
    Partial {
        update: usize,
        of: usize,
    },
    Complete,
}

/// Reads the state of the run in `dir` from its checkpoint (without its weights).
pub fn run_state(dir: &Path) -> Result<RunState> {
    let Some(meta) = feint_ppo::checkpoint::peek(dir)? else { return Ok(RunState::New) };
    let of = meta.config.num_updates();
    Ok(if meta.update >= of { RunState::Complete } else { RunState::Partial { update: meta.update, of } })
}
