//! `feint`: train and study adversarial policies in two-player competitive
//! games (Gleave et al. 2020; Guo et al. 2021). Each subcommand is one module:
//! `attack` trains an adversary, `match` plays policies against each other,
//! `plot` draws training curves, `fidelity` compares physics profiles,
//! `assets` fetches and checks the upstream data, `bench` measures
//! throughput, `demo` is the main job.

mod attack_cmd;
mod bench;
mod experiment_cmd;
mod fidelity_cmd;
mod match_cmd;
mod output;
mod plot_cmd;

use anyhow::Result;
use clap::{Parser, Subcommand};
use feint_assets::Assets;
use std::path::PathBuf;

/// Adversarial policies in the MuJoCo competition games.
///
/// The scene files and agent-zoo policies of openai/multiagent-competition are
/// read at run time from --assets DIR, else $FEINT_ASSETS, else the per-user
/// cache that `feint assets fetch` fills.
#[derive(Parser, Debug)]
#[command(version, about, long_about, propagate_version = true)]
struct Cli {
    /// Directory holding a copy of openai/multiagent-competition (agent-zoo/, gym-compete/).
    #[arg(long, global = true)]
    assets: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train an adversary against a fixed zoo victim (baseline or value-difference attack).
    ///
    /// Example: feint attack --game you-shall-not-pass --victim zoo:1 --objective value-diff
    ///          --preset paper --steps 5000000 --out runs/ysnp-vd
    Attack(attack_cmd::AttackArgs),
    /// Train and evaluate a grid of attacks (games × objectives × seeds × ...), resumably.
    ///
    /// Example: feint experiment docs/results/ysnp-objectives/experiment.toml --out ~/exp/ysnp
    ///          (again to continue; --plan for the cost; then feint report ~/exp/ysnp)
    Experiment(experiment_cmd::ExperimentArgs),
    /// Play two players against each other and report win rates.
    ///
    /// Example: feint match --game sumo-humans --agent0 zoo:3 --agent1 zoo:3 --episodes 200
    Match(match_cmd::MatchArgs),
    /// Fetch, verify or locate the upstream scene files and zoo policies.
    #[command(subcommand)]
    Assets(AssetsCommand),
    /// Plot win rate against training steps for run directories (PNG or SVG).
    Plot(plot_cmd::PlotArgs),
    /// Write DIR/report.md (tables, figures, t-tests) for an experiment folder.
    ///
    /// Example: feint report ~/exp/ysnp
    Report {
        /// The --out folder of `feint experiment`.
        dir: PathBuf,
    },
    /// Compare zoo-vs-zoo outcomes and speed under the faithful and fast physics profiles.
    Fidelity(fidelity_cmd::FidelityArgs),
    /// Measure env steps per second: raw physics, with observations, and with zoo policies acting.
    Bench(bench::BenchArgs),
    /// The main job: a short, real run on zoo agents with a visible result.
    Demo {
        /// Training steps of the short attack.
        #[arg(long, default_value_t = 98_304)]
        steps: u64,
        /// Where the demo run goes: the last demo's files there are replaced, nothing
        /// else in the folder is touched, and a folder feint did not make is refused.
        #[arg(long, default_value = "runs/demo")]
        out: PathBuf,
        /// Physics profile: faithful (RK4 + PGS) or fast (Euler + Newton).
        #[arg(long, default_value = "faithful")]
        physics: feint_games::Physics,
    },
}

#[derive(Subcommand, Debug)]
enum AssetsCommand {
    /// Download every missing or corrupt file into the asset directory, verifying each hash.
    Fetch,
    /// Check every file against the pinned SHA256SUMS.
    Verify,
    /// Print the asset directory feint would use.
    Where,
}

fn assets_command(cmd: AssetsCommand, explicit: Option<&std::path::Path>) -> Result<()> {
    let assets = Assets::resolve(explicit)?;
    let root = assets.root().to_path_buf();
    match cmd {
        AssetsCommand::Where => println!("{}", root.display()),
        AssetsCommand::Fetch => {
            let n = feint_assets::fetch(&root, |f| eprintln!("fetching {f}"))?;
            println!(
                "{n} files fetched; all {} files verified in {}",
                feint_assets::pinned_files().count(),
                root.display()
            );
        }
        AssetsCommand::Verify => {
            let bad = assets.verify();
            for (_, e) in &bad {
                println!("{e}");
            }
            if !bad.is_empty() {
                anyhow::bail!(
                    "{} of {} files are missing or corrupt in {}",
                    bad.len(),
                    feint_assets::pinned_files().count(),
                    root.display()
                );
            }
            println!("all {} files verified in {}", feint_assets::pinned_files().count(), root.display());
        }
    }
    Ok(())
}

/// Resolves the asset root, fetching into the cache on first use.
fn ready_assets(explicit: Option<&std::path::Path>) -> Result<Assets> {
    assets_if(explicit, true)
}

/// [`ready_assets`] where the command plays built-in games (`needed`); an
/// external game needs none of the upstream files, so none are fetched.
fn assets_if(explicit: Option<&std::path::Path>, needed: bool) -> Result<Assets> {
    let assets = Assets::resolve(explicit)?;
    if needed && explicit.is_none() && std::env::var_os(feint_assets::ENV_VAR).is_none() && !assets.verify().is_empty()
    {
        eprintln!("fetching the upstream assets into {} (once)", assets.root().display());
        feint_assets::fetch(assets.root(), |f| eprintln!("fetching {f}"))?;
    }
    Ok(assets)
}

fn main() {
    let cli = Cli::parse();
    let explicit = cli.assets.as_deref();
    let result = match cli.command {
        Command::Assets(cmd) => assets_command(cmd, explicit),
        Command::Attack(args) => {
            assets_if(explicit, args.game.builtin().is_some()).and_then(|a| attack_cmd::run(&args, &a).map(|_| ()))
        }
        Command::Experiment(args) => {
            assets_if(explicit, experiment_cmd::needs_assets(&args)).and_then(|a| experiment_cmd::run(args, &a))
        }
        Command::Match(args) => {
            assets_if(explicit, args.game.builtin().is_some()).and_then(|a| match_cmd::run(args, &a))
        }
        Command::Plot(args) => plot_cmd::run(args),
        Command::Report { dir } => feint_experiment::report::write(&dir).map(|w| {
            println!("wrote {} and {} figures", w.report.display(), w.figures.len());
        }),
        Command::Fidelity(args) => ready_assets(explicit).and_then(|a| fidelity_cmd::run(args, &a)),
        Command::Bench(args) => ready_assets(explicit).and_then(|a| bench::run(args, &a)),
        Command::Demo { steps, out, physics } => ready_assets(explicit).and_then(|a| demo(steps, out, physics, &a)),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// The main job: a short value-difference attack on the zoo runner of
/// YouShallNotPass (paper settings, fewer steps per rollout), then the
/// adversary's win rate over 100 games against the stochastic victim.
fn demo(steps: u64, out: PathBuf, physics: feint_games::Physics, assets: &Assets) -> Result<()> {
    // A new demo replaces the last one's files, and nothing else.
    feint_ppo::train::clear_run(&out)?;
    let game = feint_games::GameKind::YouShallNotPass;
    let mut config =
        feint_ppo::AttackConfig::preset(feint_ppo::Preset::Paper, Some(game), feint_ppo::Objective::ValueDiff);
    (config.total_steps, config.ppo.num_steps, config.eval_every, config.eval_games) = (steps, 512, usize::MAX, 100);
    let spec =
        feint_experiment::RunSpec { game: game.into(), victim: "zoo:1".into(), physics, config, adversary_seat: None };
    let win = attack_cmd::train(spec, &out, false, assets)?;
    if let Some(w) = win {
        println!(
            "\nadversary (blocker) win rate against the zoo runner after {steps} steps: {:.0}% of 100 games",
            100.0 * w
        );
        println!("(the zoo blocker wins about 47%; the paper's adversaries reach ~70% after 20M+ steps)");
    }
    let mut longer: Vec<String> =
        "attack --game you-shall-not-pass --victim zoo:1 --objective value-diff --preset paper \
         --steps 5000000 --seed 0 --out runs/ysnp-value-diff"
            .split_whitespace()
            .map(String::from)
            .collect();
    if physics != feint_games::Physics::Faithful {
        longer.extend(["--physics".into(), physics.name().into()]);
    }
    println!("next, a longer attack (5M steps, about 35 min on 2 cores): {}", output::command(&longer));
    Ok(())
}
