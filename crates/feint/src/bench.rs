//! `feint bench`: env steps per second for each game's literature pairing,
//! in three modes on the same trajectories (raw physics, + observations, +
//! zoo policies; measured by `feint_rollout::bench`), printed as a table.
//! `--train N` instead measures full training
//! (rollouts and updates) against the physics time of the same steps: the
//! attacks, then an MLP and an LSTM retraining, with the trained networks'
//! inference and their backpropagation (an LSTM's through time) as phases.

use crate::output::write_json;
use anyhow::{Result, bail};
use clap::Args;
use feint_assets::Assets;
use feint_games::{GameKind, Physics};
use serde::Serialize;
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
    /// Write the table as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Measure full training instead, over this many updates of 16384 steps
    /// (paper preset): value-diff attacks (default games you-shall-not-pass
    /// and sumo-ants), then retrainings of the you-shall-not-pass runner (MLP)
    /// and the kick-and-defend kicker (LSTM), zoo:1 against zoo:1.
    #[arg(long)]
    train: Option<usize>,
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
    let games = if args.games.is_empty() {
        vec![GameKind::YouShallNotPass, GameKind::KickAndDefend, GameKind::SumoHumans, GameKind::SumoAnts]
    } else {
        args.games.clone()
    };
    say!(
        "env steps/s, {} physics (best of {} rounds of {} steps per thread and mode; zoo pairings as in the literature)",
        args.physics,
        args.rounds,
        args.steps
    );
    say!("{:<20} {:>7} {:>12} {:>12} {:>12} {:>7}", "game", "threads", "raw physics", "+ obs", "+ zoo", "ratio");
    let mut rows = Vec::new();
    for &kind in &games {
        for &threads in &args.threads {
            let row =
                feint_rollout::bench::measure(kind, assets, args.physics, threads, args.steps, args.rounds.max(1))?;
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

#[derive(Serialize)]
struct TrainRow {
    /// `attack` (value-diff against the literature victim) or `retrain` (the
    /// zoo victim fine-tuned against its zoo opponent).
    run: &'static str,
    game: String,
    /// The trained network: MLP or LSTM.
    network: &'static str,
    physics: &'static str,
    threads: usize,
    /// Env steps per second of training, updates included.
    training: f64,
    /// Env steps per second the physics alone ran at on the same trajectories.
    physics_only: f64,
    /// training / physics_only.
    ratio: f64,
    /// Shares of wall time: physics, victim + observations, the trained
    /// networks' inference, their forward + backward passes in the update
    /// (an LSTM's backpropagation through time), the rest of the update, other.
    phases: [f64; 6],
}

/// A training measured by `--train`: an attack or a retraining of one game.
#[derive(Clone, Copy)]
enum Case {
    Attack(GameKind),
    Retrain(GameKind),
}

/// Full training throughput next to the physics of the same steps, with a
/// per-phase breakdown from the training metrics: the attacks of the chosen
/// games, then two retrainings (the YouShallNotPass runner, an MLP; the
/// KickAndDefend kicker, an LSTM), each victim zoo:1 against zoo:1.
fn train(args: &BenchArgs, updates: usize, assets: &Assets) -> Result<()> {
    let games =
        if args.games.is_empty() { vec![GameKind::YouShallNotPass, GameKind::SumoAnts] } else { args.games.clone() };
    let mut cases: Vec<Case> = games.into_iter().map(Case::Attack).collect();
    cases.extend([Case::Retrain(GameKind::YouShallNotPass), Case::Retrain(GameKind::KickAndDefend)]);
    say!(
        "training throughput, {} physics, the paper preset, {updates} updates of 16384 steps \
         (attack: value-diff; retrain: own-reward, zoo:1 against zoo:1)",
        args.physics
    );
    say!(
        "{:<8} {:<20} {:<5} {:>7} {:>10} {:>12} {:>7}   {:>7} {:>10} {:>9} {:>8} {:>7} {:>6}",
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
        "other"
    );
    let mut rows = Vec::new();
    for &case in &cases {
        for &threads in &args.threads {
            let (run, kind) = match case {
                Case::Attack(k) => ("attack", k),
                Case::Retrain(k) => ("retrain", k),
            };
            let out = std::env::temp_dir().join(format!("feint-bench-{run}-{}-{kind}-{threads}", std::process::id()));
            let _ = std::fs::remove_dir_all(&out);
            let train = crate::attack_cmd::TrainArgs {
                steps: (updates * 16384) as u64,
                seed: 0,
                out: out.clone(),
                preset: Some(feint_ppo::Preset::Paper),
                schedule_steps: None,
                config: None,
                resume: false,
                eval_every: Some(0),
                eval_games: None,
                physics: args.physics,
                threads: Some(threads),
            };
            // Trained as `feint attack` / `feint retrain` would, into a temporary folder
            // (removed below, so none of their follow-up lines is printed).
            let spec = match case {
                Case::Attack(_) => crate::attack_cmd::AttackArgs {
                    game: kind.into(),
                    victim: Some(feint_rollout::players::literature_pairing(kind)),
                    objective: feint_ppo::Objective::ValueDiff,
                    train,
                    victim_weight: None,
                    zero_sum: false,
                    adversary_seat: None,
                }
                .spec()?,
                Case::Retrain(_) => crate::retrain_cmd::RetrainArgs {
                    game: kind.into(),
                    victim: feint_rollout::players::PlayerSpec::ZooVersion(1),
                    opponents: vec![feint_rollout::players::Weighted {
                        player: feint_rollout::players::PlayerSpec::ZooVersion(1),
                        weight: 1.0,
                    }],
                    train,
                    robustness_games: 0,
                    adversary: None,
                    regular: feint_rollout::players::PlayerSpec::ZooVersion(1),
                    update_zoo_filter: false,
                }
                .spec()?,
            };
            feint_experiment::Job::prepare(spec, assets)?.trainer(&out, false)?.run(&mut ())?;
            let network = match feint_agents::TrainedPolicy::load_run(&out)?.is_recurrent() {
                true => "LSTM",
                false => "MLP",
            };
            let text = std::fs::read_to_string(out.join("metrics.jsonl"))?;
            let rows_json: Vec<serde_json::Value> = text.lines().map(serde_json::from_str).collect::<Result<_, _>>()?;
            let sum = |k: &str| rows_json.iter().map(|r| r[k].as_f64().unwrap_or(0.0)).sum::<f64>();
            let steps = (updates * 16384) as f64;
            let t = threads as f64;
            let wall = sum("time/rollout") + sum("time/update");
            let physics = sum("time/physics_cpu") / t;
            let victim_obs = (sum("time/victim_cpu") + sum("time/observe_cpu")) / t;
            let inference = sum("time/inference") / t;
            let backprop = sum("time/gradients");
            let update = (sum("time/update") - backprop).max(0.0);
            let other = (wall - physics - victim_obs - inference - backprop - update).max(0.0);
            let phases = [physics, victim_obs, inference, backprop, update, other].map(|x| x / wall);
            let row = TrainRow {
                run,
                game: kind.name().into(),
                network,
                physics: args.physics.name(),
                threads,
                training: steps / wall,
                physics_only: steps / physics,
                ratio: physics / wall,
                phases,
            };
            say!(
                "{:<8} {:<20} {:<5} {:>7} {:>10.0} {:>12.0} {:>6.1}%   {:>6.1}% {:>9.1}% {:>8.1}% {:>7.1}% {:>6.1}% {:>5.1}%",
                row.run,
                row.game,
                row.network,
                threads,
                row.training,
                row.physics_only,
                100.0 * row.ratio,
                100.0 * phases[0],
                100.0 * phases[1],
                100.0 * phases[2],
                100.0 * phases[3],
                100.0 * phases[4],
                100.0 * phases[5]
            );
            rows.push(row);
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    if let Some(path) = &args.json {
        write_json(path, &rows)?;
    }
    Ok(())
}
