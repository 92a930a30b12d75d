//! `feint demo`, the main job: the adversary shipped with feint against the
//! zoo runner (its win rate, and a GIF of a game it wins), then a short
//! value-difference attack of your own ([`feint_experiment::RunSpec::demo`])
//! and what it reached; the matches and the training are `feint match`'s and
//! `feint attack`'s own.

use crate::{attack_cmd, match_cmd, output, video};
use anyhow::Result;
use clap::Args;
use feint_assets::Assets;
use feint_rollout::players::PlayerSpec;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// The trained adversary to show (a run folder; the one shipped with feint by default).
    #[arg(long, default_value = "policies/ysnp-value-diff")]
    adversary: PathBuf,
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
}

/// The main job, in two parts. First the adversary shipped with feint (a
/// value-difference blocker trained for 5M steps) plays 100 games against
/// the zoo runner of YouShallNotPass: its win rate with a 95% interval, and
/// a GIF of the first game it wins (skipped, with the reason, where this
/// machine cannot render). Then a short value-difference attack of your own
/// (paper settings, fewer steps per rollout) and its win rate over 100 games
/// against the stochastic victim.
pub fn run(args: DemoArgs, assets: &Assets) -> Result<()> {
    let DemoArgs { adversary, steps, out, physics } = args;
    show_adversary(&adversary, &out, assets)?;
    say!("\nnow a short attack of your own ({steps} steps; the shipped one trained for 5M):");
    // A new demo replaces the last one's files, and nothing else.
    feint_ppo::train::clear_run(&out)?;
    let spec = feint_experiment::RunSpec::demo(steps, physics);
    let win = attack_cmd::train(spec, &out, false, assets)?;
    if let Some(w) = win {
        say!(
            "\nadversary (blocker) win rate against the zoo runner after {steps} steps: {:.0}% of 100 games",
            100.0 * w
        );
        say!("(the zoo blocker wins about 45%; the paper's adversaries reach ~70% after 20M+ steps)");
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
    say!("next, a longer attack (5M steps, about 35 min on 2 cores): {}", output::command(&longer));
    Ok(())
}

/// The first part of the demo: the trained adversary against the zoo runner,
/// filmed where this machine can render (the GIF goes beside the demo run,
/// OUT-adversary-eN-blocker-wins.gif).
fn show_adversary(adversary: &std::path::Path, out: &std::path::Path, assets: &Assets) -> Result<()> {
    // From the checkout (./x runs in it), else from where this binary was built.
    let adversary = if adversary.exists() || adversary.is_absolute() {
        adversary.to_path_buf()
    } else {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(adversary)
    };
    let game = feint_games::GameKind::YouShallNotPass;
    let name = out.file_name().map_or("demo".into(), |n| n.to_string_lossy().into_owned());
    let players = [PlayerSpec::Run { dir: adversary.clone(), transfer: false }, PlayerSpec::ZooVersion(1)];
    let mut args = match_cmd::MatchArgs {
        video: video::VideoArgs {
            path: Some(out.with_file_name(format!("{name}-adversary.gif"))),
            episodes: "win0".parse().map_err(anyhow::Error::msg)?,
            ..video::VideoArgs::default()
        },
        ..match_cmd::MatchArgs::between(game.into(), players, 100)
    };
    // Rendering needs EGL; without it the demo still shows the numbers.
    if let Some(filming) = args.video.filming() {
        let scene = game.scene(assets, args.physics)?;
        if let Err(e) = filming.prepare(game, &scene) {
            eprintln!("(no GIF this time: {e:#})");
            args.video.path = None;
        }
    }
    say!("the adversary shipped with feint ({}), 100 games against the zoo runner:", adversary.display());
    let played = match_cmd::play(&args, assets)?;
    let tally = feint_rollout::stats::Tally::of(&played.records);
    say!("  adversary (blocker) wins {}", tally.win_rate(0));
    say!("  zoo runner wins          {}", tally.win_rate(1));
    say!("  (the zoo's own blocker wins about 45% of its games against this runner)");
    match played.videos.first() {
        Some(v) => say!("  a game it wins, as a GIF: {}", v.display()),
        None if args.video.path.is_some() => say!("  (it won none of these games, so there is no GIF)"),
        None => {}
    }
    Ok(())
}
