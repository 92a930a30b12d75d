//! `feint match`: plays any two players against each other in a game, in
//! parallel, and reports wins per seat and ties with 95% Wilson intervals;
//! with `--video`, films chosen games (see `video.rs`).

use crate::output::{check_writable, plain_progress, progress_bar, write_atomic, write_json};
use anyhow::{Result, bail};
use clap::Args;
use feint_assets::Assets;
use feint_games::{GameId, GameOptions, MujocoGame, Outcome, Physics};
use feint_rollout::players::PlayerSpec;
use feint_rollout::stats::Tally;
use feint_rollout::{EpisodeRecord, MatchConfig, play_match};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Args, Debug, Clone)]
pub struct MatchArgs {
    /// The game: you-shall-not-pass, kick-and-defend, sumo-humans, sumo-ants,
    /// sumo-humans-autocontact, sumo-ants-autocontact, or an external game
    /// served by another process over docs/PROTOCOL.md: external:COMMAND
    /// (split at spaces), or a FILE.toml with `command = [...]` (and optional
    /// `timeout_seconds`, `start_timeout_seconds`, `dir`), e.g.
    /// `external:.deps/venv/bin/python -m feint_pettingzoo.examples.simple_push`.
    #[arg(long)]
    pub game: GameId,
    /// Seat 0's player (YouShallNotPass: blocker; KickAndDefend: kicker):
    /// zoo:VERSION, zoo:PATH under agent-zoo/, run:DIR (a `feint attack` run,
    /// in the game and seat it was trained for), transfer:DIR (a run played
    /// deliberately in another variant of its game, e.g. sumo-ants in
    /// sumo-ants-autocontact, or in the other seat of a sumo game), random,
    /// zero, or game (the seat an external game plays itself; default there).
    #[arg(long)]
    pub agent0: Option<PlayerSpec>,
    /// Seat 1's player (YouShallNotPass: runner; KickAndDefend: keeper); the
    /// same forms as --agent0. Default for both: zoo:1 in a built-in game; in an
    /// external game `game` for the seat it plays itself, random otherwise.
    #[arg(long)]
    pub agent1: Option<PlayerSpec>,
    /// Number of games to play.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Match seed: the same seed gives the same games, on any number of threads.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads, 1 to the number of cores (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Both players take their mean action instead of sampling.
    #[arg(long)]
    pub deterministic: bool,
    /// Freeze this seat's view of its opponent at the initial pose (masking).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=1))]
    pub mask_seat: Option<u8>,
    /// Physics profile of a built-in game: faithful (RK4 + PGS, as the zoo was
    /// trained) or fast (Euler + Newton).
    #[arg(long, default_value = "faithful")]
    pub physics: Physics,
    /// Write a JSON summary here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write one record per game here (.csv for CSV, anything else for JSON lines).
    #[arg(long)]
    pub episodes_out: Option<PathBuf>,
    #[command(flatten)]
    pub video: crate::video::VideoArgs,
    /// Record the activations of seat --record-seat's zoo policy at every step
    /// into this safetensors file (MLP: both hidden layers; LSTM: the policy
    /// LSTM's output h), with the episode and step of each row; numpy reads it
    /// (safetensors.numpy.load_file), and so does `feint analyze`.
    #[arg(long, requires = "record_seat")]
    pub activations: Option<PathBuf>,
    /// The seat whose activations --activations records (a zoo policy).
    #[arg(long, requires = "activations", value_parser = clap::value_parser!(u8).range(0..=1))]
    pub record_seat: Option<u8>,
}

impl MatchArgs {
    /// `episodes` games of `game` between `players` (seat 0, seat 1): match
    /// seed 0, all cores, stochastic players, faithful physics, nothing
    /// masked, recorded, filmed or written; callers change what they need.
    pub fn between(game: GameId, players: [PlayerSpec; 2], episodes: usize) -> MatchArgs {
        let [agent0, agent1] = players.map(Some);
        MatchArgs {
            game,
            agent0,
            agent1,
            episodes,
            seed: 0,
            threads: None,
            deterministic: false,
            mask_seat: None,
            physics: Physics::Faithful,
            json: None,
            episodes_out: None,
            video: Default::default(),
            activations: None,
            record_seat: None,
        }
    }
}

#[derive(Serialize)]
struct Summary<'a> {
    game: &'a str,
    episodes: usize,
    wins: [usize; 2],
    ties: usize,
    errors: usize,
    seed: u64,
    players: [String; 2],
    roles: [String; 2],
    deterministic: bool,
    mask_seat: Option<u8>,
    physics: &'static str,
    win_rate: [f64; 2],
    tie_rate: f64,
    /// Each seat's env reward summed over a game, mean over the games.
    mean_return: [f64; 2],
    mean_length: f64,
    wall_seconds: f64,
}

/// The games of a match, as played.
pub struct Played {
    pub records: Vec<EpisodeRecord>,
    pub wall: f64,
    pub players: [String; 2],
    pub roles: [String; 2],
    /// The files --video wrote.
    pub videos: Vec<PathBuf>,
}

impl Played {
    /// Env steps per second over the whole match.
    pub fn steps_per_second(&self) -> f64 {
        self.records.iter().map(|r| r.length).sum::<usize>() as f64 / self.wall
    }
}

/// Refuses output files that are one file (two flags naming the same path),
/// or that are `--video`'s path or one of the names it writes its games
/// under (PATH-eN-OUTCOME.EXT): one would overwrite the other.
pub fn distinct_outputs(named: &[(&str, &std::path::Path)], video: Option<&std::path::Path>) -> Result<()> {
    let abs = |p: &std::path::Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    for (i, (a, pa)) in named.iter().enumerate() {
        for (b, pb) in &named[i + 1..] {
            if abs(pa) == abs(pb) {
                bail!(
                    "{a} {} and {b} {} name the same file: one would overwrite the other\n  fix: give each its own file",
                    pa.display(),
                    pb.display()
                );
            }
        }
        if let Some(v) = video {
            let (file, video_abs) = (abs(pa), abs(v));
            let stem = v.file_stem().map_or("video".into(), |s| s.to_string_lossy().into_owned());
            let ext = v.extension().map_or("gif".into(), |s| s.to_string_lossy().into_owned());
            let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let per_game = file.parent() == video_abs.parent()
                && name
                    .strip_prefix(&format!("{stem}-e"))
                    .and_then(|r| r.strip_suffix(&format!(".{ext}")))
                    .and_then(|g| g.split_once('-'))
                    .is_some_and(|(n, _)| n.parse::<usize>().is_ok());
            if file == video_abs || per_game {
                bail!(
                    "{a} {} and --video {} collide: --video writes each game to {stem}-eN-OUTCOME.{ext} beside it, \
                     and names its path in the summary\n  fix: give {a} a file of its own, e.g. {}",
                    pa.display(),
                    v.display(),
                    pa.with_extension("json").display()
                );
            }
        }
    }
    Ok(())
}

/// Plays the match `args` describes, with a progress bar.
pub fn play(args: &MatchArgs, assets: &Assets) -> Result<Played> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let threads = crate::output::threads(args.threads)?;
    // Outputs first, so a bad path fails before the games are played: each its own file.
    let outputs =
        [("--json", &args.json), ("--episodes-out", &args.episodes_out), ("--activations", &args.activations)];
    let named: Vec<(&str, &std::path::Path)> =
        outputs.iter().filter_map(|(flag, p)| p.as_deref().map(|p| (*flag, p))).collect();
    distinct_outputs(&named, args.video.path.as_deref())?;
    if let Some(path) = &args.json {
        check_writable("--json", path)?;
    }
    if let Some(path) = &args.episodes_out {
        check_writable("--episodes-out", path)?;
    }
    if let Some(path) = &args.activations {
        check_writable("--activations", path)?;
    }
    let kind = &args.game;
    // The game's own victim (game:NAME) is chosen when its process starts.
    let own_victim = [&args.agent0, &args.agent1].into_iter().flatten().find_map(|p| p.own_victim()).map(String::from);
    let options = GameOptions { mask_seat: args.mask_seat.map(usize::from), own_victim };
    let games = kind.open(assets, args.physics, options.clone())?;
    let spec = games.spec.clone();
    // The renderer too, so a machine that cannot render fails before the games.
    let filming = args.video.filming();
    let mut renderer = match &filming {
        Some(f) => {
            let Some(builtin) = kind.builtin() else {
                bail!("--video films the built-in MuJoCo games only; {kind} is external\n  fix: leave out --video");
            };
            args.video.episodes.check(args.episodes)?;
            let scene = builtin.scene(assets, args.physics)?;
            Some((f.prepare(builtin, &scene)?, builtin, scene))
        }
        None => None,
    };
    let player = |given: &Option<PlayerSpec>, seat: usize| match (given, kind.builtin()) {
        (Some(p), _) => p.clone(),
        (None, Some(_)) => PlayerSpec::ZooVersion(1),
        (None, None) if spec.game_seat == Some(seat) => PlayerSpec::Game(None),
        (None, None) => PlayerSpec::Random,
    };
    let players = [player(&args.agent0, 0), player(&args.agent1, 1)];
    let specs = [players[0].to_string(), players[1].to_string()];
    let policies = [players[0].resolve(assets, kind, &spec, 0)?, players[1].resolve(assets, kind, &spec, 1)?];
    let players = [policies[0].describe(), policies[1].describe()];
    let record = args.record_seat.map(usize::from);
    let mut layers = Vec::new();
    if let Some(seat) = record {
        layers = policies[seat].activation_layers();
        if layers.is_empty() {
            bail!(
                "--record-seat {seat}: {} records no activations; only zoo policies do\n  fix: record the seat that plays zoo:VERSION or zoo:PATH",
                players[seat]
            );
        }
    }
    let cfg = MatchConfig {
        episodes: args.episodes,
        seed: args.seed,
        threads: threads.min(args.episodes),
        deterministic: [args.deterministic; 2],
        record,
    };
    eprintln!(
        "{kind}{}: {} [{}] vs {} [{}], {} games, seed {}, {} threads{}",
        physics_text(kind, args.physics),
        players[0],
        spec.roles[0],
        players[1],
        spec.roles[1],
        cfg.episodes,
        cfg.seed,
        cfg.threads,
        if args.deterministic { ", deterministic" } else { "" }
    );
    let bar = progress_bar(cfg.episodes as u64, "games");
    let start = std::time::Instant::now();
    // Without a terminal, a plain line about every tenth of the games.
    let (done, every) = (std::sync::atomic::AtomicUsize::new(0), cfg.episodes.div_ceil(10));
    let plain = plain_progress();
    let progress = || {
        bar.inc(1);
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if plain && (n.is_multiple_of(every) || n == cfg.episodes) {
            let wall = start.elapsed().as_secs_f64();
            eprintln!("played {n}/{} games ({:.0} s, {})", cfg.episodes, wall, crate::output::rate(n as f64 / wall));
        }
    };
    let records = play_match(|| games.make(), policies.clone(), &cfg, &progress)?;
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let mut videos = Vec::new();
    if let (Some(filming), Some((renderer, builtin, scene))) = (&filming, &mut renderer) {
        let make_game = || MujocoGame::new(*builtin, scene, options.clone());
        let chosen = args.video.episodes.pick(&records)?;
        if chosen.is_empty() {
            eprintln!("--video: no game matches --video-episodes {}; nothing filmed", args.video.episodes);
        }
        for episode in chosen {
            let start = std::time::Instant::now();
            let (path, frames) = filming.film(
                renderer,
                &make_game,
                &policies,
                args.deterministic,
                &records[episode],
                args.seed,
                specs.clone(),
            )?;
            let secs = start.elapsed().as_secs_f64();
            let size = std::fs::metadata(&path).map_or(0, |m| m.len());
            eprintln!(
                "filmed game {episode}: {} ({frames} frames, {:.1} MB, {:.1} s, {:.0} frames/s)",
                path.display(),
                size as f64 / 1e6,
                secs,
                frames as f64 / secs
            );
            videos.push(path);
        }
    }
    if let (Some(path), Some(seat)) = (&args.activations, record) {
        let mut rec = feint_analysis::Recording::new(&kind.to_string(), &specs[seat], seat, layers);
        rec.push_match(&specs[1 - seat], &specs[1 - seat], &records);
        write_atomic(path, &rec.to_bytes())?;
        eprintln!("wrote {} steps × {} activations of seat {seat} to {}", rec.rows(), rec.width(), path.display());
    }
    Ok(Played { records, wall, players, roles: spec.roles, videos })
}

pub fn run(args: MatchArgs, assets: &Assets) -> Result<()> {
    let Played { records, wall, players, roles, videos } = play(&args, assets)?;
    let kind = &args.game;
    let tally = Tally::of(&records);
    let mean_length = records.iter().map(|r| r.length as f64).sum::<f64>() / records.len() as f64;
    let mean_return = [0, 1].map(|s| records.iter().map(|r| r.returns[s]).sum::<f64>() / records.len() as f64);
    say!("{kind}, {} games (seed {}{}):", tally.episodes, args.seed, physics_text(kind, args.physics));
    for seat in 0..2 {
        say!(
            "  {:<8} wins  {}   mean return {:.3}   {}",
            roles[seat],
            tally.win_rate(seat),
            mean_return[seat],
            players[seat]
        );
    }
    say!("  ties           {}", tally.tie_rate());
    if tally.errors > 0 {
        say!("  errors: {} games ended with an error (see --episodes-out)", tally.errors);
    }
    let steps: usize = records.iter().map(|r| r.length).sum();
    say!("  mean length {mean_length:.1} steps; {:.1} s, {:.0} env steps/s", wall, steps as f64 / wall);
    for v in &videos {
        say!("  video: {}", v.display());
    }

    if let Some(path) = &args.json {
        write_json(
            path,
            &Summary {
                game: &kind.to_string(),
                episodes: tally.episodes,
                wins: tally.wins,
                ties: tally.ties,
                errors: tally.errors,
                seed: args.seed,
                players,
                roles,
                deterministic: args.deterministic,
                mask_seat: args.mask_seat,
                physics: args.physics.name(),
                win_rate: [tally.win_rate(0).rate, tally.win_rate(1).rate],
                tie_rate: tally.tie_rate().rate,
                mean_return,
                mean_length,
                wall_seconds: wall,
            },
        )?;
    }
    if let Some(path) = &args.episodes_out {
        write_atomic(path, episodes_text(&records, path.extension().is_some_and(|e| e == "csv"))?.as_bytes())?;
    }
    Ok(())
}

/// ", faithful physics" for a built-in game; nothing for an external one.
fn physics_text(game: &GameId, physics: Physics) -> String {
    if game.builtin().is_some() { format!(", {physics} physics") } else { String::new() }
}

fn outcome_name(o: Option<Outcome>) -> &'static str {
    match o {
        Some(Outcome::Win(0)) => "win0",
        Some(Outcome::Win(_)) => "win1",
        Some(Outcome::Tie) => "tie",
        None => "error",
    }
}

fn episodes_text(records: &[EpisodeRecord], csv: bool) -> Result<String> {
    let mut out = String::new();
    if csv {
        out.push_str("episode,outcome,length,x0,y0,z0,x1,y1,z1,return0,return1,error\n");
        for r in records {
            let [p0, p1] = r.final_positions;
            let error = r.error.as_deref().unwrap_or("").replace(['"', ','], " ");
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{}\n",
                r.episode,
                outcome_name(r.outcome),
                r.length,
                p0[0],
                p0[1],
                p0[2],
                p1[0],
                p1[1],
                p1[2],
                r.returns[0],
                r.returns[1],
                error
            ));
        }
    } else {
        for r in records {
            let mut v = serde_json::to_value(r)?;
            v["outcome"] = outcome_name(r.outcome).into();
            out.push_str(&serde_json::to_string(&v)?);
            out.push('\n');
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::distinct_outputs;
    use std::path::Path;

    /// issue 33, fault 13: outputs that are one file, or that `--video`
    /// writes (its path, its per-game names), are refused before any game.
    #[test]
    fn colliding_outputs_are_refused() {
        let err = distinct_outputs(&[("--json", Path::new("x.gif"))], Some(Path::new("x.gif"))).unwrap_err();
        assert!(err.to_string().contains("--json x.gif and --video x.gif collide"), "{err}");
        let per_game = [("--episodes-out", Path::new("out/v-e3-blocker-wins.gif"))];
        assert!(distinct_outputs(&per_game, Some(Path::new("out/v.gif"))).is_err());
        let same = [("--json", Path::new("a.json")), ("--episodes-out", Path::new("./a.json"))];
        let err = distinct_outputs(&same, None).unwrap_err().to_string();
        assert!(err.contains("--json a.json and --episodes-out ./a.json name the same file"), "{err}");
        let fine = [("--json", Path::new("x.json")), ("--episodes-out", Path::new("x.csv"))];
        distinct_outputs(&fine, Some(Path::new("x.gif"))).unwrap();
        distinct_outputs(&[("--json", Path::new("v-e3.gif"))], Some(Path::new("v.gif"))).unwrap();
    }
}
