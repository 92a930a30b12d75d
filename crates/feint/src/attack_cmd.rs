//! `feint attack`: trains an adversary against a fixed zoo victim with the
//! baseline or the value-difference attack, resumably, writing metrics,
//! checkpoints and evaluations into its run directory.

use crate::output::progress_bar;
use anyhow::{Context, Result};
use clap::Args;
use feint_assets::Assets;
use feint_experiment::{Job, RunSpec};
use feint_games::{GameKind, Physics};
use feint_ppo::metrics::Row;
use feint_ppo::{AttackConfig, Objective, Observer, Preset};
use feint_rollout::players::PlayerSpec;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct AttackArgs {
    /// The game (see `feint match --help`).
    #[arg(long)]
    pub game: GameKind,
    /// The victim, in the seat the literature attacks (YouShallNotPass: the
    /// runner; KickAndDefend: the kicker; Sumo: agent0).
    #[arg(long, default_value = "zoo:1")]
    pub victim: PlayerSpec,
    /// own-reward: Gleave et al.'s baseline; value-diff: Guo et al. Eq. 27;
    /// value-diff-joint: the authors' code (one clip on A^adv - w A^vic);
    /// value-diff-pessimistic: Eq. 27 with both terms lower bounds;
    /// victim-only: minimization; value-diff-unclipped: no trust region on the victim term.
    #[arg(long, value_enum, default_value_t = Objective::ValueDiff)]
    pub objective: Objective,
    /// Total environment steps to train for.
    #[arg(long)]
    pub steps: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run directory: metrics.csv / .jsonl, checkpoint.json + checkpoint-UPDATE.safetensors, config.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Start from a published setting, the same for every objective (METHOD.md):
    /// paper = Guo et al.'s script (lr decayed over the nominal 20M steps, value
    /// coefficient 0.2), gleave = Gleave et al.'s (constant lr, 0.5). Without
    /// it, feint's defaults (constant lr, 0.5, no per-game reward changes).
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Length of the schedule the learning-rate decay and the dense-reward
    /// anneal follow, independent of --steps (default: 20M, the published runs').
    #[arg(long)]
    pub schedule_steps: Option<u64>,
    /// TOML file overriding any setting, e.g. `[ppo]\nnum_envs = 16`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Weight w of the victim term.
    #[arg(long)]
    pub victim_weight: Option<f32>,
    /// Keep only outcome rewards (+1 / 0 / -1, scaled).
    #[arg(long)]
    pub zero_sum: bool,
    /// Evaluate every K updates ...
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// ... over M games against the stochastic victim.
    #[arg(long)]
    pub eval_games: Option<usize>,
    /// Physics profile: faithful (RK4 + PGS) or fast (Euler + Newton).
    #[arg(long, default_value = "faithful")]
    pub physics: Physics,
    /// Threads (default: all cores); the results do not depend on them.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Train this seat instead of the one the literature attacks from, with
    /// --victim in the other (e.g. a YouShallNotPass runner, seat 1, against
    /// the zoo blocker: a weaker victim to attack in turn, Table S4).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    pub adversary_seat: Option<u8>,
}

impl AttackArgs {
    fn config(&self) -> Result<AttackConfig> {
        let mut cfg = match self.preset {
            Some(p) => AttackConfig::preset(p, self.game, self.objective),
            None => AttackConfig { objective: self.objective, ..AttackConfig::default() },
        };
        if let Some(path) = &self.config {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            cfg = cfg.merge_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        }
        cfg.objective = self.objective;
        cfg.total_steps = self.steps;
        cfg.seed = self.seed;
        cfg.shaping.zero_sum |= self.zero_sum;
        if let Some(w) = self.victim_weight {
            cfg.victim_weight = w;
        }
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
        Ok(cfg)
    }
}

/// Shows progress and the latest evaluation.
struct Progress {
    bar: indicatif::ProgressBar,
    last_eval: Option<f64>,
}

impl Observer for Progress {
    fn on_update(&mut self, row: &Row, total: u64) -> bool {
        self.bar.set_length(total);
        self.bar.set_position(row.get("global_step") as u64);
        let eval = row.get("eval/win_rate");
        if eval.is_finite() {
            self.last_eval = Some(eval);
        }
        let eval = self.last_eval.map_or(String::new(), |w| format!(", eval win {:.0}%", 100.0 * w));
        self.bar.set_message(format!("update {} · {:.0} SPS{eval}", row.get("update"), row.get("charts/SPS")));
        true
    }
}

/// Trains; returns the trainer's final evaluation win rate of the adversary (if evaluated).
pub fn run(args: &AttackArgs, assets: &Assets) -> Result<Option<f64>> {
    let spec = RunSpec {
        game: args.game,
        victim: args.victim.to_string(),
        physics: args.physics,
        config: args.config()?,
        adversary_seat: args.adversary_seat.map(usize::from),
    };
    let job = Job::prepare(spec, assets)?;
    let (cfg, kind, seat) = (&job.spec.config, args.game, job.seat());
    eprintln!(
        "{kind} ({} physics): training a {} adversary [{}] against {} [{}] for {} steps ({} updates of {}), run directory {}",
        args.physics,
        cfg.objective.name(),
        job.game_spec.roles[seat],
        job.run.victim,
        job.game_spec.roles[1 - seat],
        cfg.total_steps,
        cfg.num_updates(),
        cfg.batch_size(),
        args.out.display()
    );
    let mut trainer = job.trainer(&args.out, args.resume)?;
    let mut progress = Progress { bar: progress_bar(trainer.cfg.total_steps, "steps"), last_eval: None };
    let last = trainer.run(&mut progress)?;
    progress.bar.finish_and_clear();
    if let Some(row) = &last {
        println!(
            "done: {} steps in {:.0} s ({:.0} steps/s in the last update)",
            row.get("global_step"),
            row.get("wall_time"),
            row.get("charts/SPS")
        );
    }
    println!("metrics: {}/metrics.csv; play it with --agent{seat} run:{}", args.out.display(), args.out.display());
    Ok(progress.last_eval)
}
