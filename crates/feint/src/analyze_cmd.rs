//! `feint analyze`: the victim's activations against a regular opponent and
//! adversaries, Gaussian-mixture likelihoods (Figure S5) and a t-SNE picture
//! (Figure S8), from an experiment folder's finished runs or an explicit
//! list of opponents.

use crate::output::{plain_progress, progress_bar};
use anyhow::{Result, bail};
use clap::Args;
use feint_analysis::gmm::{Covariance, GmmConfig};
use feint_analysis::tsne::TsneConfig;
use feint_analysis::{AnalysisConfig, Opponent};
use feint_assets::Assets;
use feint_experiment::analyze;
use feint_games::{GameKind, Physics};
use feint_rollout::players::PlayerSpec;
use std::path::PathBuf;

/// The options of `feint analyze` (its help text is on the subcommand in main.rs).
#[derive(Args, Debug, Clone)]
pub struct AnalyzeArgs {
    /// An experiment folder (`feint experiment --out`): its game and victim, the
    /// regular opponent (--regular), and every run that finished training and
    /// its evaluation (runs still training are skipped and named).
    #[arg(long, conflicts_with_all = ["game", "victim", "victim_seat", "opponent"])]
    pub experiment: Option<PathBuf>,
    /// An earlier analysis folder: reuse its recorded activations and match
    /// results, and only refit and redraw (e.g. with --covariance diagonal).
    #[arg(long, conflicts_with_all = ["experiment", "game", "victim", "opponent", "episodes", "physics", "seeds"])]
    pub refit: Option<PathBuf>,
    /// With --experiment: only the runs of these seeds (comma-separated; default all).
    #[arg(long, value_delimiter = ',', requires = "experiment")]
    pub seeds: Vec<u64>,
    /// With --experiment: the regular opponent's player spec.
    #[arg(long, default_value = "zoo:1")]
    pub regular: PlayerSpec,
    /// The game (without --experiment).
    #[arg(long)]
    pub game: Option<GameKind>,
    /// The victim (a zoo policy) in the seat the literature attacks (without --experiment).
    #[arg(long, default_value = "zoo:1")]
    pub victim: PlayerSpec,
    /// The victim's seat (default: the seat the literature attacks, e.g. the
    /// runner, seat 1, of you-shall-not-pass).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    pub victim_seat: Option<u8>,
    /// An opponent as LABEL=SPEC (repeat; the first is the regular one, e.g.
    /// zoo=zoo:1 own-reward=run:DIR value-diff=run:DIR).
    #[arg(long, value_parser = parse_opponent)]
    pub opponent: Vec<Opponent>,
    /// Fit a mixture on these opponents' labels (repeat; default: the regular
    /// opponent and the baseline, i.e. with --experiment the first own-reward
    /// run, otherwise the second opponent listed).
    #[arg(long)]
    pub fit_on: Vec<String>,
    /// Games per opponent.
    #[arg(long, default_value_t = 40)]
    pub episodes: usize,
    /// Seed of the games, the splits, the mixtures and the t-SNE.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads, 1 to the number of cores (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Physics profile of the games.
    #[arg(long, default_value = "faithful")]
    pub physics: Physics,
    /// Mixture components (Gleave et al.: 10).
    #[arg(long, default_value_t = 10)]
    pub components: usize,
    /// Covariance of each component: full (Gleave et al.) or diagonal.
    #[arg(long, default_value = "full")]
    pub covariance: Covariance,
    /// Share of each opponent's episodes the mixture trains on (Gleave et al.: 0.5).
    #[arg(long, default_value_t = 0.5)]
    pub train_fraction: f64,
    /// At most this many steps in the t-SNE picture (a seeded subsample).
    #[arg(long, default_value_t = 4000)]
    pub tsne_points: usize,
    /// t-SNE perplexity.
    #[arg(long, default_value_t = 30.0)]
    pub perplexity: f32,
    /// Only these steps of each game in the t-SNE picture, as FIRST-LAST (e.g. 25-99,
    /// the phase where the opponent acts; default: every step). The analysis prints how
    /// much of the picture the game's phase explains, the reason to narrow it.
    #[arg(long, value_parser = parse_steps)]
    pub tsne_steps: Option<(u32, u32)>,
    /// Only these opponents (labels, comma-separated) in the t-SNE picture (default: all).
    #[arg(long, value_delimiter = ',')]
    pub tsne_opponents: Vec<String>,
    /// Skip the t-SNE picture.
    #[arg(long)]
    pub no_tsne: bool,
    /// The analysis folder (new, empty, or an earlier `feint analyze` output, which is replaced).
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_steps(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{s}`: give the steps as FIRST-LAST, e.g. 25-99");
    let (a, b) = s.split_once('-').ok_or_else(bad)?;
    let (a, b): (u32, u32) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if a > b {
        return Err(format!("`{s}`: the first step is after the last"));
    }
    Ok((a, b))
}

fn parse_opponent(s: &str) -> Result<Opponent, String> {
    let (label, spec) = s
        .split_once('=')
        .filter(|(l, _)| !l.is_empty())
        .ok_or_else(|| format!("`{s}` is not LABEL=SPEC; write e.g. zoo=zoo:1 or value-diff=run:runs/ysnp-vd"))?;
    Ok(Opponent { label: label.into(), spec: spec.parse().map_err(|e| format!("{e}"))? })
}

pub fn run(args: AnalyzeArgs, assets: &Assets) -> Result<()> {
    let threads = crate::output::threads(args.threads)?;
    if let Some(dir) = &args.refit {
        let mut cfg = analyze::earlier_config(dir)?;
        if !args.fit_on.is_empty() {
            cfg.fit_on = args.fit_on.clone();
        }
        cfg.seed = args.seed;
        cfg.train_fraction = args.train_fraction;
        cfg.gmm = GmmConfig { components: args.components, covariance: args.covariance, ..GmmConfig::default() };
        cfg.tsne = tsne_config(&args);
        cfg.tsne_opponents = args.tsne_opponents.clone();
        eprintln!("refitting the recording in {} (mixtures fitted on {})", dir.display(), cfg.fit_on.join(" and "));
        let written =
            analyze::run(&args.out, &cfg, analyze::Source::Earlier(dir), &|| {}, &|what| eprintln!("{what}"))?;
        print_result(&written.result, &args);
        return Ok(());
    }
    let (game, victim, seat, opponents, fit_on) = match &args.experiment {
        Some(dir) => {
            let found = analyze::from_experiment(dir, &args.seeds)?;
            for (label, why) in &found.skipped {
                eprintln!("skipping {label}: {why}");
            }
            if found.runs.is_empty() {
                bail!(
                    "{} has no finished, evaluated run{}\n  fix: wait for `feint experiment` to finish one",
                    dir.display(),
                    if args.seeds.is_empty() { String::new() } else { format!(" of seeds {:?}", args.seeds) }
                );
            }
            let mut opponents = vec![Opponent { label: "regular".into(), spec: args.regular.clone() }];
            opponents.extend(found.runs);
            let fit_on = if args.fit_on.is_empty() {
                std::iter::once("regular".to_string()).chain(found.baseline).collect()
            } else {
                args.fit_on.clone()
            };
            (found.game, found.victim, found.victim_seat, opponents, fit_on)
        }
        None => {
            let Some(game) = args.game else {
                bail!(
                    "name the game (--game) and opponents (--opponent LABEL=SPEC), or an experiment folder (--experiment DIR)"
                );
            };
            if args.opponent.is_empty() {
                bail!(
                    "no opponents\n  fix: --opponent zoo=zoo:1 --opponent adversary=run:DIR (the first is the regular one)"
                );
            }
            let fit_on = if args.fit_on.is_empty() {
                args.opponent.iter().take(2).map(|o| o.label.clone()).collect()
            } else {
                args.fit_on.clone()
            };
            let seat = args.victim_seat.map_or(game.victim_seat(), usize::from);
            (game, args.victim.clone(), seat, args.opponent.clone(), fit_on)
        }
    };
    let cfg = AnalysisConfig {
        game,
        physics: args.physics,
        victim,
        victim_seat: seat,
        opponents,
        fit_on,
        episodes: args.episodes,
        seed: args.seed,
        threads,
        train_fraction: args.train_fraction,
        gmm: GmmConfig { components: args.components, covariance: args.covariance, ..GmmConfig::default() },
        tsne: tsne_config(&args),
        tsne_opponents: args.tsne_opponents.clone(),
    };
    cfg.validate()?;
    let labels: Vec<String> = cfg.opponents.iter().map(|o| format!("{} ({})", o.label, o.spec)).collect();
    eprintln!(
        "{game} ({} physics): victim {} in seat {}; {} games against each of {}; mixtures fitted on {}",
        cfg.physics,
        cfg.victim,
        cfg.victim_seat,
        cfg.episodes,
        labels.join(", "),
        cfg.fit_on.join(" and ")
    );
    let total = (cfg.episodes * cfg.opponents.len()) as u64;
    let bar = progress_bar(total, "games");
    let start = std::time::Instant::now();
    let (done, every) = (std::sync::atomic::AtomicUsize::new(0), (total as usize).div_ceil(10));
    let plain = plain_progress();
    let on_game = || {
        bar.inc(1);
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if plain && (n.is_multiple_of(every) || n == total as usize) {
            eprintln!("played {n}/{total} games ({:.0} s)", start.elapsed().as_secs_f64());
        }
    };
    let on_stage = |what: &str| {
        if what != "recording" {
            bar.finish_and_clear();
        }
        eprintln!("{what} ({:.0} s so far)", start.elapsed().as_secs_f64());
    };
    let written = analyze::run(&args.out, &cfg, analyze::Source::Play(assets), &on_game, &on_stage)?;
    print_result(&written.result, &args);
    Ok(())
}

fn tsne_config(args: &AnalyzeArgs) -> Option<TsneConfig> {
    (!args.no_tsne).then_some(TsneConfig {
        max_points: args.tsne_points,
        perplexity: args.perplexity,
        steps: args.tsne_steps,
        ..TsneConfig::default()
    })
}

fn print_result(r: &feint_analysis::AnalysisResult, args: &AnalyzeArgs) {
    say!("{} victim {} ({} games per opponent):", r.game, r.victim, r.episodes_per_opponent);
    for m in &r.matches {
        say!(
            "  vs {:<28} victim wins {:>5.1}%, {} steps",
            m.opponent,
            100.0 * m.victim_wins as f64 / m.episodes as f64,
            m.steps
        );
    }
    for f in &r.fits {
        say!(
            "mean log-likelihood per step, mixture fitted on {} (train {:.2}):",
            f.fit_on,
            f.train_mean_log_likelihood
        );
        for s in &f.validation {
            say!("  {:<30} {:>10.2}{}", s.opponent, s.mean_log_likelihood, analyze::plus_minus(s.standard_error));
        }
    }
    say!(
        "{:.0} s recording, {:.1} s fitting{}; wrote {}",
        r.record_seconds,
        r.fit_seconds,
        r.tsne_seconds.map_or(String::new(), |t| format!(", {t:.1} s t-SNE")),
        args.out.join("analysis.md").display()
    );
}
