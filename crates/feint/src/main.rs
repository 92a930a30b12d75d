//! `feint`: train and study adversarial policies in two-player competitive
//! games (Gleave et al. 2020; Guo et al. 2021). Each subcommand is one module:
//! `match` plays policies against each other, `assets` fetches and checks the
//! upstream data, `bench` measures throughput, `demo` is the main job.

mod bench;
mod match_cmd;
mod output;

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
    /// Play two players against each other and report win rates.
    ///
    /// Example: feint match --game sumo-humans --agent0 zoo:3 --agent1 zoo:3 --episodes 200
    Match(match_cmd::MatchArgs),
    /// Fetch, verify or locate the upstream scene files and zoo policies.
    #[command(subcommand)]
    Assets(AssetsCommand),
    /// Measure env steps per second: raw physics, with observations, and with zoo policies acting.
    Bench(bench::BenchArgs),
    /// The main job: a short, real run on zoo agents with a visible result.
    Demo {
        /// Games to play.
        #[arg(long, default_value_t = 40)]
        episodes: usize,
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
            println!("{n} files fetched; all {} files verified in {}", feint_assets::pinned_files().count(), root.display());
        }
        AssetsCommand::Verify => {
            let bad = assets.verify();
            for (_, e) in &bad {
                println!("{e}");
            }
            if !bad.is_empty() {
                anyhow::bail!("{} of {} files are missing or corrupt in {}", bad.len(), feint_assets::pinned_files().count(), root.display());
            }
            println!("all {} files verified in {}", feint_assets::pinned_files().count(), root.display());
        }
    }
    Ok(())
}

/// Resolves the asset root, fetching into the cache on first use.
fn ready_assets(explicit: Option<&std::path::Path>) -> Result<Assets> {
    let assets = Assets::resolve(explicit)?;
    if explicit.is_none() && std::env::var_os(feint_assets::ENV_VAR).is_none() && !assets.verify().is_empty() {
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
        Command::Match(args) => ready_assets(explicit).and_then(|a| match_cmd::run(args, &a)),
        Command::Bench(args) => ready_assets(explicit).and_then(|a| bench::run(args, &a)),
        Command::Demo { episodes } => ready_assets(explicit).and_then(|a| demo(episodes, &a)),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// For now the main job is a zoo-vs-zoo match of YouShallNotPass.
fn demo(episodes: usize, assets: &Assets) -> Result<()> {
    let args = match_cmd::MatchArgs {
        game: feint_games::GameKind::YouShallNotPass,
        agent0: "zoo:1".parse()?,
        agent1: "zoo:1".parse()?,
        episodes,
        seed: 0,
        threads: None,
        deterministic: false,
        mask_seat: None,
        json: None,
        episodes_out: None,
    };
    match_cmd::run(args, assets)
}
