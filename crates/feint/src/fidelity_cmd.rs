//! `feint fidelity`: does the fast physics profile change how the zoo
//! agents play? For each game's literature pairing it plays N zoo-vs-zoo
//! games under both profiles (same seeds) and prints the outcome rates side
//! by side with a two-proportion z-test per outcome, and both profiles'
//! env steps/s. Significant differences are called out, not hidden.

use crate::match_cmd::{self, MatchArgs};
use crate::output::write_json;
use anyhow::Result;
use clap::Args;
use feint_assets::Assets;
use feint_games::{GameKind, Physics};
use feint_rollout::stats::{Tally, two_proportion_p};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct FidelityArgs {
    /// Games (default: the four literature games).
    #[arg(long, value_delimiter = ',')]
    games: Vec<GameKind>,
    /// Games per profile and game.
    #[arg(long, default_value_t = 500)]
    episodes: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    threads: Option<usize>,
    /// p-value under which a difference is reported as significant.
    #[arg(long, default_value_t = 0.05)]
    alpha: f64,
    /// Write the table as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(Serialize)]
struct OutcomeRow {
    outcome: String,
    faithful: f64,
    fast: f64,
    p_value: f64,
}

#[derive(Serialize)]
struct GameRow {
    game: &'static str,
    episodes: usize,
    outcomes: Vec<OutcomeRow>,
    faithful_steps_per_s: f64,
    fast_steps_per_s: f64,
    speedup: f64,
    significant: bool,
}

pub fn run(args: FidelityArgs, assets: &Assets) -> Result<()> {
    let games = if args.games.is_empty() {
        vec![GameKind::YouShallNotPass, GameKind::KickAndDefend, GameKind::SumoHumans, GameKind::SumoAnts]
    } else {
        args.games.clone()
    };
    let mut rows = Vec::new();
    for kind in games {
        let [faithful, fast] = [Physics::Faithful, Physics::Fast].map(|physics| MatchArgs {
            seed: args.seed,
            threads: args.threads,
            physics,
            ..MatchArgs::between(
                kind.into(),
                [0, 1].map(|_| feint_rollout::players::literature_pairing(kind)),
                args.episodes,
            )
        });
        let (a, b) = (match_cmd::play(&faithful, assets)?, match_cmd::play(&fast, assets)?);
        let (ta, tb) = (Tally::of(&a.records), Tally::of(&b.records));
        let n = args.episodes;
        let mut outcomes = Vec::new();
        for (name, ka, kb) in [
            (format!("{} wins", a.roles[0]), ta.wins[0], tb.wins[0]),
            (format!("{} wins", a.roles[1]), ta.wins[1], tb.wins[1]),
            ("ties".to_string(), ta.ties, tb.ties),
            ("errors".to_string(), ta.errors, tb.errors),
        ] {
            if name == "errors" && ka + kb == 0 {
                continue;
            }
            outcomes.push(OutcomeRow {
                outcome: name,
                faithful: ka as f64 / n as f64,
                fast: kb as f64 / n as f64,
                p_value: two_proportion_p(ka, n, kb, n),
            });
        }
        let (sa, sb) = (a.steps_per_second(), b.steps_per_second());
        let significant = outcomes.iter().any(|o| o.p_value < args.alpha);
        rows.push(GameRow {
            game: kind.name(),
            episodes: n,
            outcomes,
            faithful_steps_per_s: sa,
            fast_steps_per_s: sb,
            speedup: sb / sa,
            significant,
        });
    }

    say!("zoo vs zoo under both physics profiles ({} games each, seed {}):", args.episodes, args.seed);
    say!("{:<20} {:<14} {:>9} {:>9} {:>9}", "game", "outcome", "faithful", "fast", "p-value");
    for r in &rows {
        for (i, o) in r.outcomes.iter().enumerate() {
            let flag = if o.p_value < args.alpha { "  <- differs" } else { "" };
            say!(
                "{:<20} {:<14} {:>8.1}% {:>8.1}% {:>9.3}{flag}",
                if i == 0 { r.game } else { "" },
                o.outcome,
                100.0 * o.faithful,
                100.0 * o.fast,
                o.p_value
            );
        }
        say!(
            "{:<20} {:<14} {:>9.0} {:>9.0}   x{:.2}",
            "",
            "env steps/s",
            r.faithful_steps_per_s,
            r.fast_steps_per_s,
            r.speedup
        );
    }
    for r in rows.iter().filter(|r| r.significant) {
        say!(
            "WARNING: in {} the fast profile changes the zoo agents' outcomes significantly (p < {}); \
             confirm results there under --physics faithful.",
            r.game,
            args.alpha
        );
    }
    if let Some(path) = &args.json {
        write_json(path, &rows)?;
    }
    Ok(())
}
