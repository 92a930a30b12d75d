//! Filming one game of a match: the game is replayed from its seeds on this
//! thread through `feint_rollout::play_episode_watched` (the same game, step
//! for step, as the match played it, which is checked against the match's
//! record), and drawn by a [`Renderer`] after every Nth step, with the
//! players, the time and the outcome on the frame, into one video file
//! ([`crate::video`]). `feint match --video` chooses the games and the files.

use crate::video::VideoWriter;
use crate::{Caption, Renderer, TwoShot};
use anyhow::{Result, bail};
use feint_agents::Policy;
use feint_games::{Game, MujocoGame, Outcome, sim::FRAME_SKIP};
use feint_rollout::{EpisodeRecord, play_episode_watched};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One game of a match, as the match played it.
pub struct Episode<'a> {
    pub policies: &'a [Arc<dyn Policy>; 2],
    pub deterministic: bool,
    /// The match's record of the game (its episode index, outcome, length).
    pub record: &'a EpisodeRecord,
    /// The match's seed.
    pub seed: u64,
    /// Each seat's player, as the frames name it.
    pub labels: [String; 2],
}

/// How an outcome reads on a frame and in a file name.
pub fn outcome_words(outcome: Option<Outcome>, roles: &[String; 2]) -> String {
    match outcome {
        Some(Outcome::Win(s)) => format!("{} wins", roles[s]),
        Some(Outcome::Tie) => "tie".into(),
        None => "error".into(),
    }
}

/// Replays `episode` in `game` (a fresh game of the match's kind), drawing
/// every `every`-th step and the last into `path` (the last frame held two
/// seconds); returns the file written and the frames drawn. A replay that
/// ends otherwise than the record says is an error: the file would not show
/// the match's game.
pub fn film_episode(
    renderer: &mut Renderer,
    game: &mut MujocoGame,
    episode: &Episode,
    path: &Path,
    every: usize,
) -> Result<(PathBuf, usize)> {
    let spec = game.spec().clone();
    let roles = spec.roles;
    let mut agents = [0, 1].map(|s| episode.policies[s].agent(episode.deterministic));
    let dt = game.sim().model().opt().timestep * FRAME_SKIP as f64;
    let fps = 1.0 / (dt * every as f64);
    let words = outcome_words(episode.record.outcome, &roles);
    let (w, h) = (renderer.settings().width, renderer.settings().height);
    let mut video = VideoWriter::create(path, w, h, fps)?;
    let mut top_left = String::new();
    let small = w < 560;
    let mut shot: Option<TwoShot> = None;
    let mut frames = 0;
    let mut failure = None;
    let replayed =
        play_episode_watched(game, &mut agents, episode.record.episode, episode.seed, None, &mut |game, t| {
            let last = t == episode.record.length;
            if failure.is_some() || !(t.is_multiple_of(every) || last) {
                return;
            }
            let sim = game.sim_mut();
            match &mut shot {
                None => {
                    let first = TwoShot::new(sim, w as f64 / h as f64);
                    let colours = renderer.agent_colours(sim, &first).map(crate::colour_name);
                    let players = format!(
                        "{} ({}): {}\n{} ({}): {}",
                        roles[0], colours[0], episode.labels[0], roles[1], colours[1], episode.labels[1]
                    );
                    // Small frames get the players only: MuJoCo's font does not shrink.
                    top_left = if small {
                        players
                    } else {
                        format!("{}  episode {}\n{players}", spec.name, episode.record.episode)
                    };
                    shot = Some(first);
                }
                Some(s) => s.follow(sim),
            }
            let caption = Caption {
                top_left: top_left.clone(),
                top_right: if small {
                    format!("{:.1} s", t as f64 * dt)
                } else {
                    format!("step {t}  ({:.1} s)", t as f64 * dt)
                },
                banner: last.then(|| words.clone()),
            };
            let frame = renderer.render(sim, shot.as_ref().expect("set above"), &caption);
            // The last frame stays up for two seconds.
            let hold = if last { (2.0 * fps).round() as usize } else { 1 };
            if let Err(e) = video.push(&frame, hold) {
                failure = Some(e);
            }
            frames += 1;
        });
    if let Some(e) = failure {
        return Err(e.into());
    }
    if replayed.outcome != episode.record.outcome || replayed.length != episode.record.length {
        bail!(
            "replaying game {} for --video gave another game ({} after {} steps, not {} after {}); \
                 the file would not show the match's game",
            episode.record.episode,
            outcome_words(replayed.outcome, &roles),
            replayed.length,
            words,
            episode.record.length
        );
    }
    Ok((video.finish()?, frames))
}
