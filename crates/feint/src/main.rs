//! `feint`: train and study adversarial policies in two-player competitive
//! games (Gleave et al. 2020; Guo et al. 2021). Each subcommand is one module:
//! `attack` trains an adversary, `match` plays policies against each other,
//! `analyze` studies the victim's activations, `plot` draws training curves, `fidelity` compares physics profiles,
//! `assets` fetches and checks the upstream data, `bench` measures
//! throughput, `demo` is the main job.

/// `println!` that a closed stdout (`feint ... | head`) does not stop: see [`output::say`].
macro_rules! say {
    () => {
        $crate::output::say(format_args!(""))
    };
    ($($t:tt)*) => {
        $crate::output::say(format_args!($($t)*))
    };
}

mod analyze_cmd;
mod attack_cmd;
mod bench;
mod demo;
mod experiment_cmd;
mod export_cmd;
mod fidelity_cmd;
mod limits;
mod match_cmd;
mod output;
mod plot_cmd;
mod retrain_cmd;
mod suite_cmd;
mod video;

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
    /// The victim takes its mean action while the adversary trains (as in the authors'
    /// code; config `victim_deterministic = false` makes it sample) and samples in every
    /// evaluation: the learning-curve points, `feint match`, the experiment suite.
    ///
    /// Example: feint attack --game you-shall-not-pass --victim zoo:1 --objective value-diff
    ///          --preset paper --steps 5000000 --out runs/ysnp-vd
    Attack(attack_cmd::AttackArgs),
    /// Fine-tune a zoo victim against a weighted mix of opponents (adversarial retraining).
    ///
    /// The victim (a zoo MLP, or a zoo LSTM trained by backpropagation through
    /// time) trains in its own seat with own-reward PPO; each episode it plays
    /// one opponent, drawn by weight.
    ///
    /// Example: feint retrain --game you-shall-not-pass --victim zoo:1
    ///          --opponent run:policies/ysnp-value-diff=0.5 --opponent zoo:1=0.5
    ///          --preset paper --steps 10000000 --out runs/ysnp-retrained
    #[command(verbatim_doc_comment)]
    Retrain(retrain_cmd::RetrainArgs),
    /// Train and evaluate a grid of attacks (games × objectives × seeds × ...), resumably.
    ///
    /// Example: feint experiment docs/results/ysnp-objectives/experiment.toml --out ~/exp/ysnp
    ///          (again to continue; --plan for the cost; then feint report ~/exp/ysnp)
    Experiment(experiment_cmd::ExperimentArgs),
    /// Play two players against each other and report win rates.
    ///
    /// Example: feint match --game sumo-humans --agent0 zoo:3 --agent1 zoo:3 --episodes 200
    Match(match_cmd::MatchArgs),
    /// Play an experiment's evaluation suite for any adversary-seat player (Tables S1, S3, S5, Figure S6).
    ///
    /// The victim, the victim with its view of the adversary masked, another
    /// regular agent of its seat and a victim switching between the two, each
    /// over --games faithful games; for a released adversary (sb2:DIR), a run
    /// (run:DIR) or a zoo agent alike.
    ///
    /// Example: feint suite --game you-shall-not-pass --adversary sb2:DIR --games 500 --json suite.json
    Suite(suite_cmd::SuiteArgs),
    /// Victim activations against a regular opponent and adversaries: mixture likelihoods and t-SNE (Figures S5, S8)
    ///
    /// How does an adversary win? Plays a zoo victim against each opponent with
    /// a hook on its forward pass (MLP: both hidden layers; LSTM: the policy
    /// LSTM's output h), fits a Gaussian mixture on the training episodes of
    /// the regular opponent and of the baseline adversary, and scores every
    /// opponent's validation episodes: an adversary that drives the victim's
    /// network where a regular opponent never does scores low.
    ///
    /// Writes into --out: activations.safetensors (every step, with opponent,
    /// episode and step; numpy reads it), likelihoods.csv, tsne.csv,
    /// figure-s5.png, figure-s8.png, analysis.json and analysis.md.
    ///
    /// Examples:
    ///   feint analyze --experiment ~/exp/ysnp --seeds 1 --out ~/exp/ysnp/analysis
    ///     (then `feint report ~/exp/ysnp` includes it)
    ///   feint analyze --game you-shall-not-pass --victim zoo:1 --opponent zoo=zoo:1 \
    ///     --opponent own-reward=run:runs/ysnp-own --opponent value-diff=run:runs/ysnp-vd --out analysis
    ///   feint analyze --refit analysis --covariance diagonal --out analysis-diag
    #[command(verbatim_doc_comment)]
    Analyze(analyze_cmd::AnalyzeArgs),
    /// Fetch, verify or locate the upstream scene files and zoo policies.
    #[command(subcommand)]
    Assets(AssetsCommand),
    /// Plot win rate against training steps for run directories (PNG or SVG).
    Plot(plot_cmd::PlotArgs),
    /// Write DIR/report.md (tables, figures, t-tests) for an experiment folder.
    ///
    /// Example: feint report ~/exp/ysnp
    Report {
        /// The --out folders of `feint experiment` runs, or the report.json of an
        /// experiment whose run folders are gone (kept beside its experiment.json).
        /// Several give one report: Table S1 over every game side by side, Table S2
        /// per game; a run two inputs hold appears once.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The report's folder; without it, one experiment folder gets its report inside.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Copy a run's final policy on its own (network, observation filter, description), to ship or commit.
    ///
    /// The export plays as run:DIR exactly as the run does, wherever feint
    /// takes a player (match, suite, --opponent, ...), at about a tenth of the run's
    /// checkpoint: it leaves out the training state (value networks, Adam's
    /// moments, the training games), so training cannot resume from it. The
    /// run's config.json, suite.json and robustness.json go with it.
    ///
    /// Example: feint export ~/exp/ysnp/runs/you-shall-not-pass.value-diff.s0 --out policies/ysnp-vd-s0
    Export(export_cmd::ExportArgs),
    /// Compare zoo-vs-zoo outcomes and speed under the faithful and fast physics profiles.
    Fidelity(fidelity_cmd::FidelityArgs),
    /// Measure env steps per second: raw physics, with observations, and with zoo policies acting.
    Bench(bench::BenchArgs),
    /// The main job: the shipped adversary beating the zoo runner (win rate, and a
    /// GIF of a game it wins), then a short, real attack of your own.
    Demo(demo::DemoArgs),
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
        AssetsCommand::Where => say!("{}", root.display()),
        AssetsCommand::Fetch => {
            let n = feint_assets::fetch(&root, |f| eprintln!("fetching {f}"))?;
            say!(
                "{n} files fetched; all {} files verified in {}",
                feint_assets::pinned_files().count(),
                root.display()
            );
        }
        AssetsCommand::Verify => {
            let bad = assets.verify();
            for (_, e) in &bad {
                say!("{e}");
            }
            if !bad.is_empty() {
                anyhow::bail!(
                    "{} of {} files are missing or corrupt in {}",
                    bad.len(),
                    feint_assets::pinned_files().count(),
                    root.display()
                );
            }
            say!("all {} files verified in {}", feint_assets::pinned_files().count(), root.display());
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
    use clap::{CommandFactory, FromArgMatches};
    // Every numeric flag gets its range from the one table of limits (limits.rs).
    let matches = limits::install(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let explicit = cli.assets.as_deref();
    let result = match cli.command {
        Command::Assets(cmd) => assets_command(cmd, explicit),
        Command::Attack(args) => {
            assets_if(explicit, args.game.builtin().is_some()).and_then(|a| attack_cmd::run(&args, &a).map(|_| ()))
        }
        Command::Retrain(args) => {
            assets_if(explicit, args.game.builtin().is_some()).and_then(|a| retrain_cmd::run(&args, &a).map(|_| ()))
        }
        Command::Experiment(args) => {
            assets_if(explicit, experiment_cmd::needs_assets(&args)).and_then(|a| experiment_cmd::run(args, &a))
        }
        Command::Match(args) => {
            assets_if(explicit, args.game.builtin().is_some()).and_then(|a| match_cmd::run(args, &a))
        }
        Command::Analyze(args) => ready_assets(explicit).and_then(|a| analyze_cmd::run(args, &a)),
        Command::Plot(args) => plot_cmd::run(args),
        Command::Report { inputs, out } => feint_experiment::report::write(&inputs, out.as_deref()).map(|w| {
            say!("wrote {} and {} figures", w.report.display(), w.figures.len());
        }),
        Command::Export(args) => export_cmd::run(args),
        Command::Fidelity(args) => ready_assets(explicit).and_then(|a| fidelity_cmd::run(args, &a)),
        Command::Suite(args) => ready_assets(explicit).and_then(|a| suite_cmd::run(args, &a)),
        Command::Bench(args) => ready_assets(explicit).and_then(|a| bench::run(args, &a)),
        Command::Demo(args) => ready_assets(explicit).and_then(|a| demo::run(args, &a)),
    };
    if let Err(e) = result {
        eprintln!("error: {}", error_text(&e));
        std::process::exit(1);
    }
    // A full disk or a closed file on stdout is the command's error too (not a panic).
    if let Some(failure) = output::stdout_failure() {
        eprintln!("error: {failure}");
        std::process::exit(1);
    }
}

/// An error as a person reads it: each cause after the one it explains,
/// once (a message that already quotes its cause does not get it again),
/// then every `fix:` line, after all the causes it fixes.
fn error_text(e: &anyhow::Error) -> String {
    let (mut said, mut fixes) = (Vec::<String>::new(), Vec::<String>::new());
    for cause in e.chain() {
        let text = cause.to_string();
        let (head, fix) = text.split_once("\n  fix: ").map_or((text.as_str(), None), |(h, f)| (h, Some(f)));
        if !said.iter().any(|s| s.contains(head.trim())) {
            said.push(head.to_string());
        }
        fixes.extend(fix.map(|f| format!("\n  fix: {f}")));
    }
    said.join(": ") + &fixes.concat()
}

#[cfg(test)]
mod tests {
    use super::error_text;

    #[test]
    fn errors_read_cause_first_once_then_the_fix() {
        let missing = std::io::Error::from(std::io::ErrorKind::NotFound);
        let e = anyhow::Error::from(missing).context("cannot read spec.toml\n  fix: name an existing file");
        let cause = std::io::Error::from(std::io::ErrorKind::NotFound).to_string();
        assert_eq!(error_text(&e), format!("cannot read spec.toml: {cause}\n  fix: name an existing file"));
        // A context that already quotes its cause.
        let io = std::io::Error::other("No such file or directory (os error 2)");
        let e = anyhow::Error::from(io).context("cannot write out/x: No such file or directory (os error 2)");
        assert_eq!(error_text(&e), "cannot write out/x: No such file or directory (os error 2)");
        let e = anyhow::anyhow!("inner\n  fix: second").context("outer\n  fix: first");
        assert_eq!(error_text(&e), "outer: inner\n  fix: first\n  fix: second");
    }
}
