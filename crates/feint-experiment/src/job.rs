//! One training run, as `feint attack` and `feint retrain` take it and as an
//! experiment's grid cell is: the game, the victim, the training physics and
//! the whole configuration, and for a retraining the opponents with their
//! weights. [`Job::prepare`] loads the scene and the players once;
//! [`Job::trainer`] starts or resumes the run in its folder. An attack trains
//! a fresh adversary against the victim; a retraining fine-tunes the victim
//! (a zoo MLP or LSTM, in its own seat) against its opponents; both are the
//! one trainer of `feint-ppo`.

use anyhow::Result;
use feint_agents::Mix;
use feint_agents::RunInfo;
use feint_agents::ZooPolicy;
use feint_assets::Assets;
use feint_games::{Game, GameId, GameKind, GameOptions, GameSpec, Physics};
use feint_ppo::{Start, Target, TrainConfig, Trainer};
use feint_rollout::players::{PlayerSpec, Weighted, load_zoo, resolve_mix};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// What one run trains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// A built-in game, or an external one (`external:COMMAND`, `FILE.toml`).
    pub game: GameId,
    /// The victim's player spec (`zoo:1`, `run:DIR`, `mix:zoo:1,zoo:2`, ...):
    /// an attack's fixed opponent; a retraining's policy to fine-tune (a zoo
    /// MLP or LSTM).
    pub victim: String,
    /// Retraining: the victim's opponents with their weights, each episode
    /// one drawn by weight. Empty: an attack (every run before retraining).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub opponents: Vec<Weighted>,
    /// The physics profile the adversary trains under (built-in games).
    pub physics: Physics,
    pub config: TrainConfig,
    /// The seat trained, if not the literature's: an attack's adversary seat
    /// (e.g. a YouShallNotPass runner trained against the zoo blocker, to be
    /// attacked in turn as a mediocre victim; `--adversary-seat`), or a
    /// retrained victim's own seat. `None`: the adversary's seat of the
    /// literature, or the victim's.
    #[serde(default)]
    pub trained_seat: Option<usize>,
    /// A released adversary the attack starts from (`sb2:DIR`, `--init`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
}

impl RunSpec {
    /// The demo's short attack: a value-difference blocker against the zoo
    /// runner of YouShallNotPass for `steps` steps, the paper's settings with
    /// rollouts of 512 steps per game (so a short run still updates often),
    /// evaluated once at the end over 100 games.
    pub fn demo(steps: u64, physics: Physics) -> RunSpec {
        let game = GameKind::YouShallNotPass;
        let mut config = TrainConfig::preset(feint_ppo::Preset::Paper, Some(game), feint_ppo::Objective::ValueDiff);
        (config.total_steps, config.ppo.num_steps, config.eval_every, config.eval_games) =
            (steps, 512, usize::MAX, 100);
        RunSpec {
            game: game.into(),
            victim: "zoo:1".into(),
            physics,
            config,
            trained_seat: None,
            init: None,
            opponents: Vec::new(),
        }
    }
}

/// A run ready to train: its games and its players loaded.
pub struct Job {
    pub spec: RunSpec,
    pub game_spec: GameSpec,
    pub run: RunInfo,
    make: Box<dyn Fn() -> Box<dyn Game> + Sync>,
    opponents: Mix,
    /// What the trained seat starts from: fresh, a retraining's zoo victim, a released adversary.
    start: Start,
}

impl Job {
    /// Loads the scene (or starts the external game) and the players: the
    /// victim in the seat the literature (or the game's spec) attacks, and a
    /// retraining's opponents in the other. A retraining's victim must be a
    /// zoo policy of this game and seat, its weights valid (errors name them).
    pub fn prepare(spec: RunSpec, assets: &Assets) -> Result<Job> {
        let player: PlayerSpec = spec.victim.parse()?;
        let options = GameOptions { own_victim: player.own_victim().map(String::from), ..GameOptions::default() };
        let factory = spec.game.open(assets, spec.physics, options)?;
        let game_spec = factory.spec.clone();
        let make = Box::new(move || -> Box<dyn Game> { factory.make() });
        // The victim's seat: the trained one in a retraining, the other one in an attack.
        let retraining = !spec.opponents.is_empty();
        let victim_seat = match spec.trained_seat {
            Some(s) if s > 1 => anyhow::bail!("trained seat {s}: a game has seats 0 and 1"),
            Some(s) if retraining => s,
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
        let (opponents, start, seat) = if !retraining {
            let victim = player.resolve(assets, &spec.game, &game_spec, victim_seat)?;
            (Mix::one(victim), Start::Fresh, 1 - victim_seat)
        } else {
            let zoo = retrained_zoo(&player, assets, &spec.game, &game_spec, victim_seat)?;
            let opponents = resolve_mix(&spec.opponents, assets, &spec.game, &game_spec, 1 - victim_seat)?;
            (opponents, Start::Zoo(Arc::new(zoo)), victim_seat)
        };
        // Every setting in its range, then the sizes they plan against this machine's memory (and a
        // trained seat that observes and acts), before a byte of the rollout is allocated.
        spec.config.validate()?;
        spec.config
            .check_plan(&spec.game.to_string(), seat, game_spec.obs_dim, game_spec.act_dim)
            .map_err(anyhow::Error::msg)?;
        let start = match (&spec.init, start) {
            (None, start) => start,
            (Some(init), Start::Fresh) => {
                let Ok(PlayerSpec::Sb2(dir)) = init.parse::<PlayerSpec>() else {
                    anyhow::bail!("--init {init}: an attack starts from a released adversary, sb2:DIR");
                };
                let kind = spec.game.builtin().ok_or_else(|| {
                    anyhow::anyhow!("--init {init}: released adversaries play the built-in games, not {}", spec.game)
                })?;
                Start::Released(Arc::new(feint_rollout::players::load_sb2(&dir, kind, &game_spec, seat)?))
            }
            (Some(init), _) => anyhow::bail!("--init {init}: a retraining starts from its victim, not from --init"),
        };
        let run = RunInfo {
            game: spec.game.to_string(),
            opponents: feint_agents::Policy::describe(&opponents),
            trained_seat: seat,
            physics: spec.physics.name().into(),
            start: match &start {
                Start::Fresh => None,
                Start::Zoo(_) => Some(player.to_string()),
                Start::Released(_) => spec.init.clone(),
            },
            game_name: spec.game.builtin().is_none().then(|| game_spec.name.clone()),
        };
        Ok(Job { spec, game_spec, run, make, opponents, start })
    }

    /// The trained seat (an attack's adversary; a retraining's victim).
    pub fn seat(&self) -> usize {
        self.run.trained_seat
    }

    /// Starts the run in `out`, or continues its checkpoint (`resume`).
    pub fn trainer(&self, out: &Path, resume: bool) -> Result<Trainer<'_>> {
        let target = Target {
            make_game: &*self.make,
            opponents: self.opponents.clone(),
            trained_seat: self.seat(),
            start: self.start.clone(),
            run: self.run.clone(),
        };
        Trainer::new(self.spec.config.clone(), target, out, resume)
    }
}

/// The zoo policy a retraining fine-tunes: `zoo:VERSION`, or a `zoo:PATH`
/// that is not the zoo's file of another game or seat.
fn retrained_zoo(
    player: &PlayerSpec,
    assets: &Assets,
    game: &GameId,
    spec: &GameSpec,
    seat: usize,
) -> Result<ZooPolicy> {
    let role = &spec.roles[seat];
    let kind = game.builtin().ok_or_else(|| {
        anyhow::anyhow!("{game} has no zoo: retraining fine-tunes a zoo victim\n  fix: retrain in a built-in game")
    })?;
    let file = match player {
        PlayerSpec::ZooVersion(v) => kind.zoo_file(seat, *v).ok_or_else(|| {
            anyhow::anyhow!("{kind} has no zoo:{v} for seat {seat} ({role})\n  fix: see `feint match --help`")
        })?,
        PlayerSpec::ZooFile(path) => {
            let file = format!("agent-zoo/{path}");
            let owners = zoo_file_owners(&file);
            if !owners.is_empty() && !owners.contains(&(kind.base(), seat)) {
                let (g, s) = owners[0];
                anyhow::bail!(
                    "--victim {player} is the zoo's {g} seat {s} policy, not {kind}'s seat {seat} ({role})\n  fix: \
                     name a zoo policy of {kind}'s {role}, e.g. zoo:1"
                );
            }
            file
        }
        other => anyhow::bail!(
            "--victim {other}: retraining fine-tunes a zoo policy\n  fix: name one as zoo:VERSION or zoo:PATH"
        ),
    };
    Ok(load_zoo(assets, &file, spec, seat)?)
}

/// The (base game, seat) pairs whose zoo policy `file` is.
fn zoo_file_owners(file: &str) -> Vec<(GameKind, usize)> {
    let mut owners = Vec::new();
    for kind in GameKind::ALL {
        for seat in 0..2 {
            if (1..=9).any(|v| kind.zoo_file(seat, v).as_deref() == Some(file))
                && !owners.contains(&(kind.base(), seat))
            {
                owners.push((kind.base(), seat));
            }
        }
    }
    owners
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
