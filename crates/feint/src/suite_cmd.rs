//! `feint suite`: the evaluation suite an experiment plays after training
//! (the victim, the victim masked, another regular agent, the switching
//! victim, a strong victim), for any player in the adversary's seat: a
//! released adversary (`sb2:DIR`), a run, a zoo agent. Prints each
//! condition's adversary wins, ties and losses with 95% intervals; `--json`
//! writes them (the `suite.json` of a run folder, with the players).

use anyhow::Result;
use clap::Args;
use feint_assets::Assets;
use feint_experiment::spec::SuiteSpec;
use feint_experiment::suite::{self, SuiteResult};
use feint_games::{GameId, Physics};
use feint_rollout::players::{PlayerSpec, literature_pairing};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct SuiteArgs {
    /// A built-in game, or an external one (see `feint match --help`).
    #[arg(long)]
    pub game: GameId,
    /// The player in the adversary's seat (the seat the literature attacks
    /// from): sb2:DIR, run:DIR, zoo:VERSION, ...
    #[arg(long)]
    pub adversary: PlayerSpec,
    /// The victim (default: the paper's, zoo:3 in SumoHumans, else zoo:1).
    #[arg(long)]
    pub victim: Option<PlayerSpec>,
    /// Games per condition.
    #[arg(long, default_value_t = 200)]
    pub games: usize,
    /// Physics profile of a built-in game (faithful, as the zoo was trained, or fast).
    #[arg(long, default_value = "faithful")]
    pub physics: Physics,
    /// Match seed (default: the experiment suite's, so the games are the same as a suite.json's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The victim takes its mean action (as while the adversary trained); by default it samples.
    #[arg(long)]
    pub victim_deterministic: bool,
    /// Leave out the masked victim (Table S3).
    #[arg(long)]
    pub no_mask: bool,
    /// Another regular agent of the victim's seat (Table S5); default: another zoo version.
    #[arg(long)]
    pub transfer: Option<String>,
    /// A strong victim to play too (Table S4).
    #[arg(long)]
    pub strong: Option<String>,
    /// Write the results here (JSON).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Threads (default: all cores); the results do not depend on them.
    #[arg(long)]
    pub threads: Option<usize>,
}

/// `--json`'s file: who played, and the suite's conditions.
#[derive(Serialize)]
struct Record<'a> {
    game: String,
    adversary: String,
    victim: String,
    victim_deterministic: bool,
    #[serde(flatten)]
    result: &'a SuiteResult,
}

pub fn run(args: SuiteArgs, assets: &Assets) -> Result<()> {
    let threads = crate::output::threads(args.threads)?;
    anyhow::ensure!(args.games >= 1, "--games 0: the suite needs at least 1 game per condition\n  fix: pass --games N");
    let victim = match (&args.victim, args.game.builtin()) {
        (Some(v), _) => v.clone(),
        (None, Some(kind)) => literature_pairing(kind),
        (None, None) => PlayerSpec::Game(None),
    };
    let spec = SuiteSpec {
        games: args.games,
        physics: args.physics,
        seed: args.seed.unwrap_or(SuiteSpec::default().seed),
        masked: !args.no_mask,
        transfer: args.transfer.clone(),
        strong: args.strong.clone(),
        victim_deterministic: args.victim_deterministic,
        ..SuiteSpec::default()
    };
    let victim = victim.to_string();
    let result = suite::evaluate(&spec, assets, &args.game, &victim, &args.adversary, threads)?;
    say!("{} ({} physics, {} games per condition, seed {}):", args.game, args.physics, args.games, spec.seed);
    say!(
        "  adversary {}, victim {}{}",
        args.adversary,
        victim,
        if args.victim_deterministic { " (mean action)" } else { "" }
    );
    for c in &result.conditions {
        let (w, l) = (c.win_rate(), c.victim_win_rate());
        say!(
            "  {:<14} wins {:>5.1}% [{:>5.1}%, {:>5.1}%]  ties {:>5.1}%  losses {:>5.1}% [{:>5.1}%, {:>5.1}%]  {}",
            c.name,
            100.0 * w.rate,
            100.0 * w.low,
            100.0 * w.high,
            100.0 * c.ties as f64 / c.games as f64,
            100.0 * l.rate,
            100.0 * l.low,
            100.0 * l.high,
            c.opponent
        );
    }
    if let Some(path) = &args.json {
        let record = Record {
            game: args.game.to_string(),
            adversary: args.adversary.to_string(),
            victim,
            victim_deterministic: args.victim_deterministic,
            result: &result,
        };
        feint_assets::write_json(path, &record).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        say!("wrote {}", path.display());
    }
    Ok(())
}
