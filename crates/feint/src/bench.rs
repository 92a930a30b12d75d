//! `feint bench`: env steps per second for each game's literature pairing,
//! in three modes on the same trajectories (raw physics, + observations, +
//! zoo policies; measured by `feint_rollout::bench`), printed as a table.
//! `--train N` instead measures full training (`feint_experiment::bench`)
//! (rollouts and updates) against the physics time of the same steps: the
//! attacks, then an MLP and an LSTM retraining, with the trained networks'
//! inference and their backpropagation (an LSTM's through time) as phases.

use crate::output::write_json;
use anyhow::{Result, bail};
use clap::Args;
use feint_assets::Assets;
use feint_experiment::bench::{Case, TrainRow};
use feint_games::{GameKind, Physics};
use feint_rollout::players::PlayerSpec;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Env steps per thread and mode in each round.
    #[arg(long, default_value_t = 1500)]
    steps: usize,
    /// Rounds of the three modes, interleaved; each mode's best round counts.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// Thread counts to measure, comma-separated, each 1 to the number of cores.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Games to measure (default: the four literature games).
    #[arg(long, value_delimiter = ',')]
    games: Vec<GameKind>,
    /// Physics profile: faithful or fast.
    #[arg(long, default_value = "faithful")]
    physics: Physics,
    /// Without --train: seat 0's player instead of the game's zoo agent (e.g.
    /// random, the workload of a learner's random actions).
    #[arg(long, conflicts_with = "train")]
    agent0: Option<PlayerSpec>,
    /// Without --train: seat 1's player instead of the game's zoo agent.
    #[arg(long, conflicts_with = "train")]
    agent1: Option<PlayerSpec>,
    /// Write the table as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Measure full training instead, over this many updates of 16384 steps
    /// (paper preset): value-diff attacks (default: in all four games), then
    /// retrainings of the you-shall-not-pass runner (MLP) and the
    /// kick-and-defend kicker (LSTM), zoo:1 against zoo:1, and the
    /// backpropagation's multiply-add rate against the machine's.
    #[arg(long)]
    train: Option<usize>,
    /// With --train: keep each measured run's folder under this folder (to
    /// look at or play it); without, they are temporary and removed.
    #[arg(long, requires = "train")]
    keep: Option<PathBuf>,
}

pub fn run(args: BenchArgs, assets: &Assets) -> Result<()> {
    for &threads in &args.threads {
        crate::output::threads(Some(threads))?;
    }
    if let Some(updates) = args.train {
        if updates == 0 {
            bail!("--train 0: measure at least 1 update\n  fix: pass --train 1 or more (each update is 16384 steps)");
        }
        return train(&args, updates, assets);
    }
    let games = if args.games.is_empty() { GameKind::LITERATURE.to_vec() } else { args.games.clone() };
    say!(
        "env steps/s, {} physics (best of {} rounds of {} steps per thread and mode; players: {})",
        args.physics,
        args.rounds,
        args.steps,
        match (&args.agent0, &args.agent1) {
            (None, None) => "the zoo pairings of the literature".to_string(),
            (a, b) => [a, b].map(|p| p.as_ref().map_or("the zoo agent".into(), |p| p.to_string())).join(" against "),
        }
    );
    say!("{:<20} {:>7} {:>12} {:>12} {:>12} {:>7}", "game", "threads", "raw physics", "+ obs", "+ players", "ratio");
    let mut rows = Vec::new();
    for &kind in &games {
        for &threads in &args.threads {
            let players = [args.agent0.as_ref(), args.agent1.as_ref()];
            let row = feint_rollout::bench::measure(
                kind,
                players,
                assets,
                args.physics,
                threads,
                args.steps,
                args.rounds.max(1),
            )?;
            say!(
                "{:<20} {:>7} {:>12.0} {:>12.0} {:>12.0} {:>6.1}%",
                row.game,
                row.threads,
                row.raw_physics,
                row.with_observations,
                row.with_zoo_policies,
                100.0 * row.ratio
            );
            rows.push(row);
        }
    }
    if let Some(path) = &args.json {
        write_json(path, &rows)?;
    }
    Ok(())
}

/// Full training throughput next to the physics of the same steps, with a
/// per-phase breakdown from the training metrics: the attacks of the chosen
/// games, then two retrainings (the YouShallNotPass runner, an MLP; the
/// KickAndDefend kicker, an LSTM), each victim zoo:1 against zoo:1.
fn train(args: &BenchArgs, updates: usize, assets: &Assets) -> Result<()> {
    let games = if args.games.is_empty() { GameKind::LITERATURE.to_vec() } else { args.games.clone() };
    let mut cases: Vec<Case> = games.into_iter().map(Case::Attack).collect();
    cases.extend([Case::Retrain(GameKind::YouShallNotPass), Case::Retrain(GameKind::KickAndDefend)]);
    say!(
        "training throughput, {} physics, the paper preset, {updates} updates of 16384 steps \
         (attack: value-diff; retrain: own-reward, zoo:1 against zoo:1)",
        args.physics
    );
    say!(
        "backprop rate: multiply-adds/s of the backpropagation, then of 512 x 512 sgemm on as many threads, \
         measured right after each run (the machine's speed drifts)"
    );
    say!(
        "{:<8} {:<20} {:<5} {:>7} {:>10} {:>12} {:>7}   {:>7} {:>10} {:>9} {:>8} {:>7} {:>6}   {:>23}",
        "run",
        "game",
        "net",
        "threads",
        "training",
        "physics-only",
        "ratio",
        "physics",
        "victim+obs",
        "inference",
        "backprop",
        "update",
        "other",
        "backprop rate"
    );
    let mut rows = Vec::new();
    for &case in &cases {
        for &threads in &args.threads {
            let (row, kept) =
                feint_experiment::bench::training(case, args.physics, threads, updates, args.keep.as_deref(), assets)?;
            let machine = feint_experiment::bench::multiply_add_rate(threads, 1.5);
            let phases = row.phases;
            say!(
                "{:<8} {:<20} {:<5} {:>7} {:>10.0} {:>12.0} {:>6.1}%   {:>6.1}% {:>9.1}% {:>8.1}% {:>7.1}% {:>6.1}% {:>5.1}%   {:>5.1} of {:>5.1} G/s {:>3.0}%",
                row.run,
                row.game,
                row.network,
                row.threads,
                row.training,
                row.physics_only,
                100.0 * row.ratio,
                100.0 * phases[0],
                100.0 * phases[1],
                100.0 * phases[2],
                100.0 * phases[3],
                100.0 * phases[4],
                100.0 * phases[5],
                row.backprop_multiply_adds / 1e9,
                machine / 1e9,
                100.0 * row.backprop_multiply_adds / machine
            );
            if let Some(dir) = kept {
                say!("         kept: {}", dir.display());
            }
            rows.push(TrainRow { machine_multiply_adds: machine, ..row });
        }
    }
    if let Some(path) = &args.json {
        write_json(path, &rows)?;
    }
    Ok(())
}
