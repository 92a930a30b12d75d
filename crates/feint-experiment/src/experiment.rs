//! Running an experiment: the grid of a [`Spec`] in one folder, each cell a
//! run folder under `runs/` trained (or continued from its checkpoint) and
//! then evaluated (an attack with the suite, a retraining with its
//! robustness checks), several at a time on the machine's cores, stage by
//! stage (attacks, retrainings, attacks on the retrained victims).
//! Re-running continues what is unfinished and skips what is done; the
//! resolved spec is recorded in `experiment.json` and a different spec under
//! the same folder is refused, naming each difference. The folder is locked
//! while a process writes it.

use crate::job::{Job, RunState, run_state};
use crate::robustness::{self, ROBUSTNESS_FILE, Robustness};
use crate::spec::{Cell, Spec, Stage};
use crate::suite::{self, SUITE_FILE};
use anyhow::{Context, Result, bail};
use feint_assets::Assets;
use feint_assets::dirs::{self, ClaimedDir};
use feint_assets::json_diff::{diff, written};
use feint_games::{GameId, GameOptions, Physics};
use feint_ppo::metrics::Row;
use feint_rollout::players::PlayerSpec;
use feint_rollout::{MatchConfig, play_match};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The marker of an experiment folder.
pub const EXPERIMENT_MARKER: &str = ".feint-experiment";
/// The record of the resolved spec.
pub const RECORD: &str = "experiment.json";

#[derive(Debug, Serialize, Deserialize)]
struct Record {
    spec: Spec,
    runs: Vec<String>,
}

/// What happens to a run while the experiment goes (index = cell index).
#[derive(Debug)]
pub enum Event<'a> {
    Training {
        steps_done: u64,
    },
    Update(&'a Row),
    Evaluating,
    Done,
    Failed(&'a anyhow::Error),
    /// The regular agent's baseline of this run's game and victim could not
    /// be played (the run itself is done).
    BaselineFailed(&'a anyhow::Error),
}

/// Receives events from the worker threads.
pub trait Events: Sync {
    fn event(&self, cell: usize, event: Event);
}

/// One run's training command (see [`Experiment::commands`]).
#[derive(Debug, Clone, Serialize)]
pub struct RunCommand {
    /// The run's name (its folder under `runs/`).
    pub run: String,
    /// Its run folder.
    pub out: PathBuf,
    /// Its training state when the command was made (`"state": "new" | "partial" | "complete"`).
    #[serde(flatten)]
    pub state: RunState,
    /// `feint`'s arguments, starting with `attack` or `retrain`.
    pub argv: Vec<String>,
    /// The run that must be trained before this one starts (it plays it), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub after: Option<String>,
}

/// A cell's state on disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellStatus {
    pub training: RunState,
    /// Steps already trained (from the checkpoint).
    pub steps_done: u64,
    pub evaluated: bool,
}

impl CellStatus {
    /// Trained to the end and evaluated.
    pub fn done(&self) -> bool {
        self.training == RunState::Complete && self.evaluated
    }
}

/// An experiment: its folder, spec and grid.
pub struct Experiment {
    pub dir: PathBuf,
    pub spec: Spec,
    pub cells: Vec<Cell>,
}

/// One row of `--plan`.
#[derive(Debug, Clone, Serialize)]
pub struct PlanRow {
    pub run: String,
    pub state: String,
    /// Env steps still to play: training, evaluations during training, suite.
    pub train_steps: u64,
    pub eval_steps: u64,
    pub suite_steps: u64,
    /// Estimated core-hours at the measured throughput.
    pub core_hours: f64,
}

/// Env steps per second on one core, and mean episode length, of a game under a physics profile.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Throughput {
    pub steps_per_second: f64,
    pub mean_episode: f64,
}

impl Experiment {
    /// Reads the spec file; writes nothing.
    pub fn open(spec_file: &Path, dir: &Path) -> Result<Experiment> {
        let text =
            std::fs::read_to_string(spec_file).with_context(|| format!("cannot read {}", spec_file.display()))?;
        let spec = Spec::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", spec_file.display()))?;
        if dir.exists() && !dir.is_dir() {
            bail!("--out {} exists and is not a folder\n  fix: choose a folder path for --out", dir.display());
        }
        let cells = spec.cells(dir)?;
        Ok(Experiment { dir: dir.to_path_buf(), spec, cells })
    }

    /// The experiment recorded in `dir` (by an earlier run of it).
    pub fn load(dir: &Path) -> Result<Experiment> {
        let file = dir.join(RECORD);
        let text = std::fs::read_to_string(&file).with_context(|| {
            format!("cannot read {}\n  fix: point at the --out folder of a `feint experiment` run", file.display())
        })?;
        let record: Record = serde_json::from_str(&text).with_context(|| format!("{} is corrupt", file.display()))?;
        // The record is evidence: its counts within their limits (a run's settings are validated when it trains).
        record.spec.check_limits().map_err(|e| crate::suite::evidence(&file, &e))?;
        let cells = record.spec.cells(dir)?;
        Ok(Experiment { dir: dir.to_path_buf(), spec: record.spec, cells })
    }

    pub fn run_dir(&self, cell: &Cell) -> PathBuf {
        self.dir.join("runs").join(&cell.name)
    }

    /// Refuses a folder that holds an experiment of another spec.
    fn check_record(&self) -> Result<()> {
        let file = self.dir.join(RECORD);
        let text = match std::fs::read_to_string(&file) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => bail!(
                "cannot read {} ({e}), so feint cannot tell whether it records this spec\n  fix: restore it from a \
                 copy, or choose another --out",
                file.display()
            ),
        };
        let old: Record = serde_json::from_str(&text).with_context(|| format!("{} is corrupt", file.display()))?;
        // Both through the current types, so a setting added since (with its default) is no difference.
        let changes = diff("", &written(&old.spec)?, &written(&self.spec)?);
        if !changes.is_empty() {
            let lines: Vec<String> = changes.iter().map(|c| c.describe("was", "now")).collect();
            bail!(
                "{} holds an experiment of another spec:\n  {}\n  fix: run it with its original spec, or choose \
                 another --out",
                self.dir.display(),
                lines.join("\n  ")
            );
        }
        Ok(())
    }

    /// Claims the folder for writing and records the spec.
    pub fn claim(&self) -> Result<ClaimedDir> {
        let held = dirs::claim(&self.dir, EXPERIMENT_MARKER)?;
        self.check_record()?;
        let record = Record { spec: self.spec.clone(), runs: self.cells.iter().map(|c| c.name.clone()).collect() };
        feint_assets::write_json(&self.dir.join(RECORD), &record)
            .with_context(|| format!("cannot write {}", self.dir.join(RECORD).display()))?;
        Ok(held)
    }

    /// Where each cell stands; checks the recorded spec first.
    pub fn status(&self) -> Result<Vec<CellStatus>> {
        self.check_record()?;
        self.cells
            .iter()
            .map(|c| {
                let dir = self.run_dir(c);
                let meta = feint_ppo::checkpoint::peek(&dir)?;
                Ok(CellStatus {
                    training: run_state(&dir)?,
                    steps_done: meta.map_or(0, |m| m.global_step),
                    evaluated: evaluated(&dir, c),
                })
            })
            .collect()
    }

    /// The (game, victim) pairs whose baseline the experiment plays: those
    /// of the attacks on built-in games.
    pub fn baselines(&self) -> Vec<(GameId, String)> {
        let mut out: Vec<(GameId, String)> = Vec::new();
        for c in self.cells.iter().filter(|c| c.stage == Stage::Attack && c.run.game.builtin().is_some()) {
            let key = (c.run.game.clone(), c.run.victim.clone());
            if !out.contains(&key) {
                out.push(key);
            }
        }
        out
    }

    /// Plays the baseline of `victim` in `game` into `baselines/`, unless it is there.
    fn play_baseline(&self, assets: &Assets, game: &GameId, victim: &str, threads: usize) -> Result<()> {
        let file = suite::Baseline::file(&self.dir, game, victim);
        let Some(regular) = suite::regular(&self.spec.suite, game, victim) else { return Ok(()) };
        if file.is_file() {
            return Ok(());
        }
        let player = regular.parse::<PlayerSpec>()?;
        let result = suite::evaluate(&self.spec.suite, assets, game, victim, &player, threads)?;
        let baseline = suite::Baseline { game: game.to_string(), victim: victim.into(), regular, result };
        feint_assets::write_json(&file, &baseline).with_context(|| format!("cannot write {}", file.display()))
    }

    /// Checks every run as training it would start it, writing nothing: its
    /// configuration, and its game and players (a run that plays an earlier
    /// stage's run, not trained yet: its configuration and game). `--plan`
    /// and `--print-commands` price or print only a spec that can run.
    pub fn check(&self, assets: &Assets) -> Result<()> {
        let mut games = HashMap::new();
        for cell in &self.cells {
            let r = &cell.run;
            let named = |e: anyhow::Error| e.context(format!("run {}", cell.name));
            r.config.validate().map_err(|e| named(e.into()))?;
            match &cell.after {
                None => drop(Job::prepare(r.clone(), assets).map_err(named)?),
                Some(_) => {
                    if let std::collections::hash_map::Entry::Vacant(e) = games.entry((r.game.clone(), r.physics)) {
                        e.insert(r.game.open(assets, r.physics, GameOptions::default()).map_err(|e| named(e.into()))?);
                    }
                }
            }
        }
        Ok(())
    }

    /// Measures, for every (game, physics) the experiment plays, one core's env
    /// steps per second with the victim against a still adversary.
    pub fn measure(&self, assets: &Assets) -> Result<HashMap<(GameId, Physics), Throughput>> {
        let mut out = HashMap::new();
        for cell in &self.cells {
            for key in [(cell.run.game.clone(), cell.run.physics), (cell.run.game.clone(), self.spec.suite.physics)] {
                if let std::collections::hash_map::Entry::Vacant(e) = out.entry(key) {
                    let (game, physics) = e.key().clone();
                    e.insert(measure_one(assets, &game, physics, &cell.run.victim)?);
                }
            }
        }
        Ok(out)
    }

    /// Every run's remaining cost. Training is taken at 0.9 of the measured
    /// rate (the rest of an update is learning; docs/results/measurements.md).
    pub fn plan(&self, rates: &HashMap<(GameId, Physics), Throughput>) -> Result<Vec<PlanRow>> {
        let status = self.status()?;
        let mut rows = Vec::new();
        for (cell, st) in self.cells.iter().zip(status) {
            let cfg = &cell.run.config;
            let total = (cfg.num_updates() * cfg.batch_size()) as u64;
            let train = total.saturating_sub(st.steps_done);
            let train_rate = rates[&(cell.run.game.clone(), cell.run.physics)];
            let suite_rate = rates[&(cell.run.game.clone(), self.spec.suite.physics)];
            let updates_left = train / cfg.batch_size() as u64;
            // Every eval_every-th update, and the last.
            let evals = if cfg.eval_every == 0 || train == 0 { 0 } else { updates_left / cfg.eval_every as u64 + 1 };
            let eval = (evals as f64 * cfg.eval_games as f64 * train_rate.mean_episode) as u64;
            // The suite's conditions, or a retraining's checks: two opponents, before and after.
            let games = match (&cell.stage, &self.spec.retrain) {
                (Stage::Retrain { .. }, Some(r)) => 4 * r.games,
                _ => {
                    suite::conditions(&self.spec.suite, &cell.run.game, &cell.run.victim).len() * self.spec.suite.games
                }
            };
            let suite_steps = if st.evaluated { 0 } else { (games as f64 * suite_rate.mean_episode) as u64 };
            let seconds = train as f64 / (0.9 * train_rate.steps_per_second)
                + eval as f64 / train_rate.steps_per_second
                + suite_steps as f64 / suite_rate.steps_per_second;
            let state = match (st.training, st.evaluated) {
                (RunState::Complete, true) => "done".to_string(),
                (RunState::Complete, false) => "trained, not evaluated".to_string(),
                (RunState::Partial { update, of }, _) => format!("at update {update} of {of}"),
                (RunState::New, _) => "not started".to_string(),
            };
            rows.push(PlanRow {
                run: cell.name.clone(),
                state,
                train_steps: train,
                eval_steps: eval,
                suite_steps,
                core_hours: seconds / 3600.0,
            });
        }
        for (game, victim) in self.baselines() {
            let played = suite::Baseline::file(&self.dir, &game, &victim).is_file();
            let games = suite::conditions(&self.spec.suite, &game, &victim).len() * self.spec.suite.games;
            let rate = rates[&(game.clone(), self.spec.suite.physics)];
            let suite_steps = if played { 0 } else { (games as f64 * rate.mean_episode) as u64 };
            rows.push(PlanRow {
                run: format!("baseline {game} vs {victim}"),
                state: if played { "done" } else { "not started" }.into(),
                train_steps: 0,
                eval_steps: 0,
                suite_steps,
                core_hours: suite_steps as f64 / rate.steps_per_second / 3600.0,
            });
        }
        Ok(rows)
    }

    /// Writes each run's complete configuration to `configs/NAME.toml` and
    /// returns, per run, its state and the arguments of the `feint attack`
    /// (or `feint retrain`) that trains it (with `--resume` where a
    /// checkpoint exists), in stage order, for any scheduler; evaluating is
    /// left to `feint experiment` (a retraining's checks too).
    pub fn commands(&self) -> Result<Vec<RunCommand>> {
        let _held = self.claim()?;
        let mut out = Vec::new();
        for cell in &self.cells {
            let file = self.dir.join("configs").join(format!("{}.toml", cell.name));
            let text = toml::to_string(&cell.run.config)?;
            feint_assets::write_atomic(&file, text.as_bytes())
                .with_context(|| format!("cannot write {}", file.display()))?;
            let r = &cell.run;
            let dir = self.run_dir(cell);
            let state = run_state(&dir)?;
            let retrain = matches!(cell.stage, Stage::Retrain { .. });
            let mut args = vec![("--game", r.game.to_string()), ("--victim", r.victim.clone())];
            if !retrain {
                args.push(("--objective", r.config.objective.to_string()));
            }
            args.extend(r.opponents.iter().map(|o| ("--opponent", o.to_string())));
            args.extend([
                ("--steps", r.config.total_steps.to_string()),
                ("--seed", r.config.seed.to_string()),
                ("--physics", r.physics.to_string()),
                ("--config", file.display().to_string()),
                ("--out", dir.display().to_string()),
            ]);
            if let Some(seat) = r.trained_seat {
                args.push(("--adversary-seat", seat.to_string()));
            }
            if retrain {
                // The checks are the evaluation, as an attack's suite: `feint experiment` plays them.
                args.push(("--robustness-games", "0".into()));
            }
            let command = if retrain { "retrain" } else { "attack" };
            let mut argv: Vec<String> =
                std::iter::once(command.to_string()).chain(args.into_iter().flat_map(|(k, v)| [k.into(), v])).collect();
            if matches!(state, RunState::Partial { .. }) {
                argv.push("--resume".into());
            }
            out.push(RunCommand { run: cell.name.clone(), out: dir, state, argv, after: cell.after.clone() });
        }
        Ok(out)
    }

    /// Trains and evaluates every cell not yet done (of those named in
    /// `only`, if it names any), `jobs` at a time, the cores split between
    /// them, and plays the baselines of the victims they attack. Returns the
    /// names of runs that failed, then of baselines not played (`baseline
    /// GAME vs VICTIM`; their errors went to `events`); the others are complete.
    pub fn run(
        &self,
        assets: &Assets,
        jobs: usize,
        cores: usize,
        events: &dyn Events,
        only: &[String],
    ) -> Result<Vec<String>> {
        if let Some(unknown) = only.iter().find(|n| !self.cells.iter().any(|c| &c.name == *n)) {
            let names: Vec<&str> = self.cells.iter().map(|c| c.name.as_str()).collect();
            bail!("--only {unknown}: the experiment has no such run\n  fix: name one of {}", names.join(", "));
        }
        let chosen = |c: &Cell| only.is_empty() || only.contains(&c.name);
        let _held = self.claim()?;
        let failed = std::sync::Mutex::new(Vec::<String>::new());
        // Stage by stage: a later stage plays the runs of the one before.
        let stage = |c: &Cell| match c.stage {
            Stage::Attack => 0,
            Stage::Retrain { .. } => 1,
            Stage::AttackAgain { .. } => 2,
        };
        for s in 0..3 {
            let cells: Vec<usize> =
                (0..self.cells.len()).filter(|&i| stage(&self.cells[i]) == s && chosen(&self.cells[i])).collect();
            let jobs = jobs.clamp(1, cells.len().max(1));
            let threads = (cores / jobs).max(1);
            let next = AtomicUsize::new(0);
            std::thread::scope(|scope| {
                for _ in 0..jobs {
                    scope.spawn(|| {
                        while let Some(&i) = cells.get(next.fetch_add(1, Ordering::Relaxed)) {
                            let cell = &self.cells[i];
                            let before = cell.after.as_ref().filter(|a| failed.lock().expect("no panics").contains(a));
                            let result = match before {
                                Some(a) => Err(anyhow::anyhow!("{}: the run it plays, {a}, failed", cell.name)),
                                None => self.run_cell(i, cell, assets, threads, events),
                            };
                            match result {
                                Ok(()) => events.event(i, Event::Done),
                                Err(e) => {
                                    events.event(i, Event::Failed(&e));
                                    failed.lock().expect("no panics while held").push(cell.name.clone());
                                }
                            }
                        }
                    });
                }
            });
            if s == 0 {
                // The regular agent's baseline of each attacked victim, once;
                // not of a victim whose every attack failed (they said why).
                let failed_runs = failed.lock().expect("no panics while held").clone();
                for (game, victim) in self.baselines() {
                    let of = |c: &&Cell| {
                        c.stage == Stage::Attack && c.run.game == game && c.run.victim == victim && chosen(c)
                    };
                    let Some(first) = self.cells.iter().position(|c| of(&c)) else { continue };
                    if self.cells.iter().filter(of).all(|c| failed_runs.contains(&c.name)) {
                        continue;
                    }
                    if let Err(e) = self.play_baseline(assets, &game, &victim, cores) {
                        let name = format!("baseline {game} vs {victim}");
                        events.event(first, Event::BaselineFailed(&e.context(name.clone())));
                        failed.lock().expect("no panics while held").push(name);
                    }
                }
            }
        }
        Ok(failed.into_inner().expect("workers finished"))
    }

    fn run_cell(&self, i: usize, cell: &Cell, assets: &Assets, threads: usize, events: &dyn Events) -> Result<()> {
        let dir = self.run_dir(cell);
        let state = run_state(&dir)?;
        if state != RunState::Complete {
            let mut spec = cell.run.clone();
            spec.config.threads = threads;
            let job = Job::prepare(spec, assets)?;
            let mut trainer = job.trainer(&dir, matches!(state, RunState::Partial { .. }))?;
            events.event(i, Event::Training { steps_done: trainer.learner.global_step });
            struct Forward<'a>(usize, &'a dyn Events);
            impl feint_ppo::Observer for Forward<'_> {
                fn on_update(&mut self, row: &Row, _: u64) -> bool {
                    self.1.event(self.0, Event::Update(row));
                    true
                }
            }
            trainer.run(&mut Forward(i, events))?;
        }
        if !evaluated(&dir, cell) {
            events.event(i, Event::Evaluating);
            let r = &cell.run;
            let json = match (&cell.stage, &self.spec.retrain) {
                (Stage::Retrain { .. }, Some(rt)) => {
                    let adversary = r.opponents[0].player.to_string();
                    let result: Robustness = robustness::evaluate(
                        assets,
                        &r.game,
                        &r.victim,
                        &dir,
                        Some(&adversary),
                        rt.generalization(),
                        rt.games,
                        threads,
                    )?;
                    serde_json::to_value(result)?
                }
                _ => {
                    let adversary = PlayerSpec::Run { dir: dir.clone(), transfer: false };
                    serde_json::to_value(suite::evaluate(
                        &self.spec.suite,
                        assets,
                        &r.game,
                        &r.victim,
                        &adversary,
                        threads,
                    )?)?
                }
            };
            let held = dirs::claim(&dir, feint_ppo::train::RUN_MARKER)?;
            let file = held.path().join(evaluation_file(cell));
            feint_assets::write_json(&file, &json).with_context(|| format!("cannot write {}", file.display()))?;
        }
        Ok(())
    }
}

/// Whether the run in `dir` has its evaluation: a whole JSON file (one cut
/// short, or otherwise unreadable, is played again).
fn evaluated(dir: &Path, cell: &Cell) -> bool {
    std::fs::read(dir.join(evaluation_file(cell)))
        .is_ok_and(|b| serde_json::from_slice::<serde_json::Value>(&b).is_ok())
}

/// The file a cell's evaluation writes into its run folder.
fn evaluation_file(cell: &Cell) -> &'static str {
    match cell.stage {
        Stage::Retrain { .. } => ROBUSTNESS_FILE,
        _ => SUITE_FILE,
    }
}

/// One core's env steps per second of `game` under `physics`, the victim
/// against a still adversary (a still victim too if it cannot load yet, e.g.
/// a `run:DIR` still training).
fn measure_one(assets: &Assets, game: &GameId, physics: Physics, victim: &str) -> Result<Throughput> {
    let player = victim.parse::<PlayerSpec>()?;
    let options = GameOptions { own_victim: player.own_victim().map(String::from), ..GameOptions::default() };
    let games = game.open(assets, physics, options)?;
    let spec = &games.spec;
    let v = spec.victim_seat;
    let still: Arc<dyn feint_agents::Policy> = Arc::new(feint_agents::Zero);
    let mut policies = [still.clone(), still.clone()];
    policies[v] = player.resolve(assets, game, spec, v).unwrap_or(still);
    let cfg = MatchConfig { episodes: 8, seed: 1, threads: 1, deterministic: [false; 2], record: None };
    let start = std::time::Instant::now();
    let records = play_match(|| games.make(), policies, &cfg, &|| {})?;
    let steps: usize = records.iter().map(|r| r.length).sum();
    Ok(Throughput {
        steps_per_second: steps as f64 / start.elapsed().as_secs_f64(),
        mean_episode: steps as f64 / records.len() as f64,
    })
}
