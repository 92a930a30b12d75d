//! `feint attack`: trains an adversary against a fixed zoo victim with the
//! baseline or the value-difference attack, resumably, writing metrics,
//! checkpoints and evaluations into its run directory.

use crate::output::{plain_progress, progress_bar};
use anyhow::{Context, Result};
use clap::Args;
use feint_assets::Assets;
use feint_experiment::{Job, RunSpec};
use feint_games::{GameId, GameKind, Physics};
use feint_ppo::metrics::Row;
use feint_ppo::{Objective, Observer, Preset, TrainConfig};
use feint_rollout::players::PlayerSpec;
use std::path::PathBuf;

/// The settings every training command shares (`feint attack`, `feint retrain`).
#[derive(Args, Debug, Clone)]
pub struct TrainArgs {
    /// Total environment steps to train for, at least 1; rounded up to whole
    /// updates of ppo.num_envs × ppo.num_steps steps (8 × 2048 = 16384 by default).
    #[arg(long)]
    pub steps: u64,
    /// Training seed: it seeds the networks' initialization, the games, each
    /// episode's opponent (when there are several) and the action noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run directory: metrics.csv / .jsonl, config.json, and a checkpoint
    /// (checkpoint.json + checkpoint-UPDATE.safetensors) written after every
    /// update (checkpoint_every in --config) and after the last; `run:DIR`
    /// then plays the trained policy.
    #[arg(long)]
    pub out: PathBuf,
    /// Start from a published setting, the same for every objective (docs/method.md §5):
    /// paper = Guo et al.'s script (lr decayed over the nominal 20M steps, value
    /// coefficient 0.2), gleave = Gleave et al.'s (constant lr, 0.5). Without
    /// it, feint's defaults (constant lr, 0.5, no per-game reward changes).
    #[arg(long, value_parser = preset_values())]
    pub preset: Option<Preset>,
    /// Length of the schedule the learning-rate decay and the dense-reward
    /// anneal follow, independent of --steps (default: 20M, the published runs').
    #[arg(long)]
    pub schedule_steps: Option<u64>,
    /// TOML file overriding any setting, e.g. `[ppo]\nnum_envs = 16`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint (a changed setting,
    /// victim or opponent is refused, naming it).
    #[arg(long)]
    pub resume: bool,
    /// Evaluate every K updates and after the last (default 10; 0: never) ...
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// ... over M games against the stochastic victim, or the opponents drawn
    /// by weight (default 100).
    #[arg(long)]
    pub eval_games: Option<usize>,
    /// Physics profile: faithful (RK4 + PGS) or fast (Euler + Newton).
    #[arg(long, default_value = "faithful")]
    pub physics: Physics,
    /// Threads, up to the larger of the cores and ppo.num_envs (default: all
    /// cores); the results do not depend on them.
    #[arg(long)]
    pub threads: Option<usize>,
}

impl TrainArgs {
    /// The run's configuration: `--preset` for `game` (else feint's
    /// defaults) with `objective`, then `--config`, then these flags and the
    /// command's own (`flags`), checked.
    pub fn config(
        &self,
        game: Option<GameKind>,
        objective: Objective,
        flags: impl FnOnce(&mut TrainConfig),
    ) -> Result<TrainConfig> {
        let mut cfg = match self.preset {
            Some(p) => TrainConfig::preset(p, game, objective),
            None => TrainConfig { objective, ..TrainConfig::default() },
        };
        if let Some(path) = &self.config {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            cfg = cfg.merge_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        }
        cfg.objective = objective;
        cfg.total_steps = self.steps;
        cfg.seed = self.seed;
        if let Some(k) = self.eval_every {
            cfg.eval_every = k;
        }
        if let Some(m) = self.eval_games {
            cfg.eval_games = m;
        }
        if let Some(t) = self.threads {
            cfg.threads = t;
        }
        if let Some(h) = self.schedule_steps {
            cfg.schedule_steps = Some(h);
        }
        flags(&mut cfg);
        cfg.validate()?;
        Ok(cfg)
    }
}

#[derive(Args, Debug, Clone)]
pub struct AttackArgs {
    /// The game (see `feint match --help`): a built-in game, or an external
    /// one served over docs/PROTOCOL.md (`external:COMMAND` or `FILE.toml`).
    #[arg(long)]
    pub game: GameId,
    /// The victim, in the seat the literature attacks (YouShallNotPass: the
    /// runner; KickAndDefend: the kicker; Sumo: agent0; an external game: the
    /// seat its spec names); any player of `feint match --help` (zoo:VERSION,
    /// zoo:PATH, run:DIR, transfer:DIR, random, zero, game). Default: zoo:1,
    /// or `game` (the game's own player) for an external game.
    #[arg(long)]
    pub victim: Option<PlayerSpec>,
    /// own-reward: Gleave et al.'s baseline; value-diff: Guo et al. Eq. 27;
    /// value-diff-joint: the authors' code (one clip on A^adv - w A^vic);
    /// value-diff-pessimistic: Eq. 27 with both terms lower bounds;
    /// victim-only: minimization; value-diff-unclipped: no trust region on the victim term.
    #[arg(long, value_parser = objective_values(), default_value_t = Objective::ValueDiff)]
    pub objective: Objective,
    #[command(flatten)]
    pub train: TrainArgs,
    /// Weight w of the victim term (default 1).
    #[arg(long)]
    pub victim_weight: Option<f32>,
    /// Keep only outcome rewards (+1 / 0 / -1, scaled).
    #[arg(long)]
    pub zero_sum: bool,
    /// Train this seat instead of the one the literature attacks from, with
    /// --victim in the other (e.g. a YouShallNotPass runner, seat 1, against
    /// the zoo blocker: a weaker victim to attack in turn, Table S4).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    pub adversary_seat: Option<u8>,
    /// Start from a released adversary of Guo et al. (sb2:DIR, a folder
    /// with model.pkl and obs_rms.pkl): its policy, observation and return
    /// statistics, and its value networks where the objective has them
    /// (V^α; V^v for the value-difference objectives). Adam starts afresh.
    #[arg(long, value_name = "sb2:DIR")]
    pub init: Option<PlayerSpec>,
}

impl AttackArgs {
    fn config(&self) -> Result<TrainConfig> {
        self.train.config(self.game.builtin(), self.objective, |cfg| {
            cfg.shaping.zero_sum |= self.zero_sum;
            if let Some(w) = self.victim_weight {
                cfg.victim_weight = w;
            }
        })
    }
}

/// Shows progress and the latest evaluation: a bar on a terminal, else a
/// plain line per update.
struct Progress {
    bar: indicatif::ProgressBar,
    updates: usize,
    plain: bool,
    last_eval: Option<f64>,
}

impl Observer for Progress {
    fn on_update(&mut self, row: &Row, _total: u64) -> bool {
        self.bar.set_position(row.get("global_step") as u64);
        let eval = row.get("eval/win_rate");
        if eval.is_finite() {
            self.last_eval = Some(eval);
        }
        let eval = self.last_eval.map_or(String::new(), |w| format!(", eval win {:.0}%", 100.0 * w));
        let sps = row.get("charts/SPS");
        if self.plain {
            let (update, step, wall) = (row.get("update"), row.get("global_step"), row.get("wall_time"));
            eprintln!("update {update}/{}: {step} steps, {wall:.0} s, {sps:.0} SPS{eval}", self.updates);
        }
        self.bar.set_message(format!("update {} · {sps:.0} SPS{eval}", row.get("update")));
        true
    }
}

/// `--objective`'s values, each with its one-line help, parsed into the library's type.
fn objective_values() -> impl clap::builder::TypedValueParser<Value = Objective> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(Objective::ALL.map(|o| PossibleValue::new(o.name()).help(o.summary())))
        .map(|name| name.parse::<Objective>().expect("one of the listed names"))
}

/// `--preset`'s values, each with its one-line help.
fn preset_values() -> impl clap::builder::TypedValueParser<Value = Preset> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(Preset::ALL.map(|p| PossibleValue::new(p.name()).help(p.summary())))
        .map(|name| name.parse::<Preset>().expect("one of the listed names"))
}

/// What the banner says about the length of training, e.g. "16384 steps
/// (1 update; --steps 1 rounds up to whole updates of 16384)".
fn steps_text(cfg: &TrainConfig) -> String {
    let (updates, batch) = (cfg.num_updates(), cfg.batch_size());
    let steps = updates as u64 * batch as u64;
    let plural = if updates == 1 { "" } else { "s" };
    if steps == cfg.total_steps {
        format!("{steps} steps ({updates} update{plural} of {batch})")
    } else {
        format!(
            "{steps} steps ({updates} update{plural}; --steps {} rounds up to whole updates of {batch})",
            cfg.total_steps
        )
    }
}

impl AttackArgs {
    /// The run these arguments train.
    pub fn spec(&self) -> Result<RunSpec> {
        let victim = match (&self.victim, self.game.builtin()) {
            (Some(v), _) => v.clone(),
            (None, Some(_)) => PlayerSpec::ZooVersion(1),
            (None, None) => PlayerSpec::Game(None),
        };
        Ok(RunSpec {
            game: self.game.clone(),
            victim: victim.to_string(),
            physics: self.train.physics,
            config: self.config()?,
            trained_seat: self.adversary_seat.map(usize::from),
            init: self.init.as_ref().map(ToString::to_string),
            opponents: Vec::new(),
        })
    }
}

/// Trains; returns the trainer's final evaluation win rate of the adversary (if evaluated).
pub fn run(args: &AttackArgs, assets: &Assets) -> Result<Option<f64>> {
    train(args.spec()?, &args.train.out, args.train.resume, assets)
}

/// Trains `spec` in `out` (continuing its checkpoint if `resume`) with
/// progress, then prints how to play the result; returns the last evaluation
/// win rate of the trained seat (if evaluated). An attack's or a retraining's.
pub fn train(spec: RunSpec, out: &std::path::Path, resume: bool, assets: &Assets) -> Result<Option<f64>> {
    // Who the result plays against in the printed `feint match`: the victim, or a retraining's first opponent.
    let victim = spec.opponents.first().map_or(spec.victim.clone(), |o| o.player.to_string());
    let (game, physics) = (spec.game.clone(), spec.physics);
    let job = Job::prepare(spec, assets)?;
    let seat = job.seat();
    let mut trainer = job.trainer(out, resume)?;
    let cfg = &trainer.cfg;
    if trainer.is_complete() {
        say!("{}", complete_text(out, trainer.learner.global_step, trainer.learner.update, cfg.total_steps));
    } else {
        let trained = match (&job.run.start, &job.spec.init) {
            (Some(from), Some(_)) => format!("training a {} adversary from {from}", cfg.objective.name()),
            (Some(victim), None) => format!("retraining {victim} with {}", cfg.objective.name()),
            (None, _) => format!("training a {} adversary", cfg.objective.name()),
        };
        // The physics profile is a built-in game's; an external game has its own.
        let physics = if game.builtin().is_some() { format!(" ({physics} physics)") } else { String::new() };
        eprintln!(
            "{game}{physics}: {trained} [{}] against {} [{}] for {}, run directory {}",
            job.game_spec.roles[seat],
            job.run.opponents,
            job.game_spec.roles[1 - seat],
            steps_text(cfg),
            out.display()
        );
    }
    let (updates, batch) = (cfg.num_updates(), cfg.batch_size() as u64);
    let bar = progress_bar(updates as u64 * batch, "steps");
    bar.set_position(trainer.learner.global_step);
    let mut progress = Progress { bar, updates, plain: plain_progress(), last_eval: None };
    let last = trainer.run(&mut progress)?;
    progress.bar.finish_and_clear();
    if let Some(row) = &last {
        say!(
            "done: {} steps in {:.0} s ({:.0} steps/s in the last update)",
            row.get("global_step"),
            row.get("wall_time"),
            row.get("charts/SPS")
        );
    }
    let mut players = [format!("run:{}", out.display()), victim];
    if seat == 1 {
        players.swap(0, 1);
    }
    let [agent0, agent1] = players;
    let game = game.to_string();
    let mut play: Vec<String> = ["match", "--game", &game, "--agent0", &agent0, "--agent1", &agent1]
        .into_iter()
        .chain(["--episodes", "100"])
        .map(String::from)
        .collect();
    if physics != Physics::Faithful && args_builtin(&game) {
        play.extend(["--physics".into(), physics.name().into()]);
    }
    say!("metrics: {}/metrics.csv", out.display());
    say!("play it: {}", crate::output::command(&play));
    Ok(progress.last_eval)
}

/// What a resume of a finished run says: the steps the run has trained (not
/// the smaller --steps asked for now), and how to train further.
fn complete_text(out: &std::path::Path, trained: u64, updates: usize, asked: u64) -> String {
    let plural = if updates == 1 { "" } else { "s" };
    format!(
        "{} is complete: it has trained {trained} steps ({updates} update{plural}), at least the --steps {asked} \
         asked for; nothing to train: pass a --steps above {trained} with --resume to train further",
        out.display()
    )
}

/// Whether `game` names a built-in game (only they have physics profiles).
fn args_builtin(game: &str) -> bool {
    game.parse::<GameId>().is_ok_and(|g| g.builtin().is_some())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// issue 33: `--resume --steps 1024` on a run of 3072 steps says the run's 3072, not 1024.
    #[test]
    fn a_complete_run_says_the_steps_it_trained() {
        let text = complete_text(std::path::Path::new("runs/r"), 3072, 3, 1024);
        assert!(text.starts_with("runs/r is complete: it has trained 3072 steps (3 updates)"), "{text}");
        assert!(text.contains("--steps 1024 asked for") && text.contains("--steps above 3072"), "{text}");
    }

    #[test]
    fn the_banner_says_when_steps_round_up() {
        let mut cfg = TrainConfig { total_steps: 1, ..TrainConfig::default() };
        assert_eq!(steps_text(&cfg), "16384 steps (1 update; --steps 1 rounds up to whole updates of 16384)");
        cfg.total_steps = 32768;
        assert_eq!(steps_text(&cfg), "32768 steps (2 updates of 16384)");
    }
}
