//! `feint match --video`: which games to film and how (parsed here, as
//! every argument is), the checks before the match (the file, its format,
//! no earlier video overwritten, a renderer), and the file of each game;
//! replaying and drawing a game is `feint_render::film`.

use anyhow::{Context, Result, bail};
use feint_agents::Policy;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Outcome, Scene};
use feint_render::film::{Episode, film_episode, outcome_words};
use feint_render::video::Format;
use feint_render::{RenderSettings, Renderer};
use feint_rollout::EpisodeRecord;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The options of `feint match` that film games.
#[derive(clap::Args, Debug, Clone)]
pub struct VideoArgs {
    /// Film games to PATH: .gif (always works), .mp4 or .webm (need ffmpeg). Each
    /// game gets its own file, PATH with `-eN-OUTCOME` before the extension
    /// (e.g. ysnp-e4-blocker-wins.gif); its players, step and outcome are on the
    /// frames. Rendered headless (EGL, software rendering is fine), after the match.
    #[arg(id = "video", long = "video", value_name = "PATH")]
    pub path: Option<PathBuf>,
    /// Which games to film: first:N, indices (0,3,7 or 0-4), or win0, win1 or tie
    /// for the first game the match ended that way (win0:3 for the first three).
    #[arg(id = "video_episodes", long = "video-episodes", default_value = "first:3", value_name = "GAMES")]
    pub episodes: Selection,
    /// Frame size of --video, WIDTHxHEIGHT.
    #[arg(id = "video_size", long = "video-size", default_value = "640x480", value_name = "WxH")]
    pub size: Size,
    /// Draw every Nth env step (2: 33 frames per game second, played in real time).
    #[arg(id = "video_every", long = "video-every", default_value_t = 2, value_name = "N")]
    pub every: usize,
    /// Shadows, floor reflections and 4x anti-aliasing: nicer, and about 10 times
    /// slower without a GPU.
    #[arg(id = "video_quality", long = "video-quality")]
    pub quality: bool,
}

impl Default for VideoArgs {
    fn default() -> Self {
        VideoArgs { path: None, episodes: Selection::First(3), size: Size(640, 480), every: 2, quality: false }
    }
}

impl VideoArgs {
    /// The filming --video asks for. The EGL library can be replaced through
    /// $FEINT_EGL_LIBRARY (the tests point it at a missing one).
    pub fn filming(&self) -> Option<Filming> {
        let path = self.path.clone()?;
        let Size(width, height) = self.size;
        let q = self.quality;
        let egl_library =
            std::env::var("FEINT_EGL_LIBRARY").unwrap_or_else(|_| feint_render::DEFAULT_EGL_LIBRARY.into());
        let settings = feint_render::RenderSettings {
            width,
            height,
            shadows: q,
            reflections: q,
            samples: if q { 4 } else { 0 },
            egl_library,
        };
        Some(Filming { path, settings, every: self.every })
    }
}

/// Which games of a match to film.
#[derive(Debug, Clone, PartialEq)]
pub enum Selection {
    /// The first N games (fewer if the match has fewer).
    First(usize),
    /// These episode indices, as inclusive ranges (`3` is 3-3), sorted and
    /// not overlapping; expanded only once checked against the match's games.
    Episodes(Vec<(usize, usize)>),
    /// The first `count` games that ended with `outcome` (`None`: errors never count).
    FirstWith { outcome: Outcome, count: usize },
}

impl std::str::FromStr for Selection {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "cannot read `{s}` as games to film: give episode indices (`0,3,7`, `0-4`), `first:N`, or `win0`, `win1` or \
                 `tie` for the first game with that outcome (`win0:3` for the first three)"
            )
        };
        let (head, count) = match s.split_once(':') {
            Some((h, n)) => (h, n.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(bad)?),
            None => (s, 1),
        };
        if head == "first" && s.contains(':') {
            return Ok(Selection::First(count));
        }
        let outcome = match head {
            "win0" => Some(Outcome::Win(0)),
            "win1" => Some(Outcome::Win(1)),
            "tie" => Some(Outcome::Tie),
            _ => None,
        };
        if let Some(outcome) = outcome {
            return Ok(Selection::FirstWith { outcome, count });
        }
        if s.contains(':') {
            return Err(bad());
        }
        let mut ranges = Vec::new();
        for part in s.split(',') {
            let (a, b) = part.split_once('-').unwrap_or((part, part));
            let (a, b) = (a.trim().parse::<usize>().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
            if b < a {
                return Err(bad());
            }
            ranges.push((a, b));
        }
        ranges.sort_unstable();
        if let Some(w) = ranges.windows(2).find(|w| w[1].0 <= w[0].1) {
            return Err(format!(
                "`{s}` names game {} more than once; each game is filmed once\n  fix: list each game once",
                w[1].0
            ));
        }
        Ok(Selection::Episodes(ranges))
    }
}

impl std::fmt::Display for Selection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let outcome = |o: &Outcome| match o {
            Outcome::Win(s) => format!("win{s}"),
            Outcome::Tie => "tie".into(),
        };
        match self {
            Selection::First(n) => write!(f, "first:{n}"),
            Selection::FirstWith { outcome: o, count: 1 } => write!(f, "{}", outcome(o)),
            Selection::FirstWith { outcome: o, count } => write!(f, "{}:{count}", outcome(o)),
            Selection::Episodes(ranges) => {
                let parts: Vec<String> =
                    ranges.iter().map(|&(a, b)| if a == b { a.to_string() } else { format!("{a}-{b}") }).collect();
                write!(f, "{}", parts.join(","))
            }
        }
    }
}

impl Selection {
    /// Refuses, before the match, indices it will not have.
    pub fn check(&self, episodes: usize) -> Result<()> {
        if let Selection::Episodes(ranges) = self
            && let Some(&(_, e)) = ranges.iter().find(|&&(_, b)| b >= episodes)
        {
            bail!(
                "--video-episodes names game {e}, but the match has {episodes} games (0 to {})\n  fix: name games \
                 below {episodes}, or play more with --episodes",
                episodes - 1
            );
        }
        Ok(())
    }

    /// The chosen episodes among the match's `records`.
    pub fn pick(&self, records: &[EpisodeRecord]) -> Result<Vec<usize>> {
        Ok(match self {
            Selection::Episodes(ranges) => {
                self.check(records.len())?;
                ranges.iter().flat_map(|&(a, b)| a..=b).collect()
            }
            Selection::First(n) => (0..*n.min(&records.len())).collect(),
            Selection::FirstWith { outcome, count } => {
                records.iter().filter(|r| r.outcome == Some(*outcome)).take(*count).map(|r| r.episode).collect()
            }
        })
    }
}

/// A frame size, `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Size(pub u32, pub u32);

impl std::str::FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("cannot read `{s}` as a frame size: write WIDTHxHEIGHT, e.g. 640x480");
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        Ok(Size(w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?))
    }
}

/// What to film and how.
pub struct Filming {
    pub path: PathBuf,
    pub settings: RenderSettings,
    /// Draw after every `every`-th env step.
    pub every: usize,
}

/// The file of one game: `PATH` with `-eN-OUTCOME` before the extension.
pub fn episode_path(path: &Path, episode: usize, outcome: &str) -> PathBuf {
    let stem = path.file_stem().map_or("video".into(), |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or("gif".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-e{episode}-{outcome}.{ext}"))
}

impl Filming {
    /// Checks, before the match is played, that the file can be written in
    /// its format (ffmpeg for MP4 / WebM) and that this machine can render;
    /// the renderer is kept for filming.
    pub fn prepare(&self, kind: GameKind, scene: &Scene) -> Result<Renderer> {
        let format = Format::of(&self.path)?;
        format.check(&self.path)?;
        crate::output::check_writable("--video", &self.path)?;
        if let Some(old) = self.existing_video()? {
            bail!(
                "--video {}: {} is already there, a video of an earlier match (feint never overwrites one)\n  fix: \
                 move the earlier videos away, or choose another --video name",
                self.path.display(),
                old.display()
            );
        }
        if self.every == 0 {
            bail!("--video-every must be at least 1");
        }
        let game = MujocoGame::new(kind, scene, GameOptions::default());
        Renderer::new(game.sim(), &self.settings).context("--video")
    }

    /// A file this filming could write over: one of [`episode_path`]'s
    /// names for `--video` (any game, any outcome).
    fn existing_video(&self) -> Result<Option<PathBuf>> {
        let dir = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let stem = self.path.file_stem().map_or("video".into(), |s| s.to_string_lossy().into_owned());
        let ext = self.path.extension().map_or("gif".into(), |s| s.to_string_lossy().into_owned());
        let Ok(entries) = std::fs::read_dir(dir) else { return Ok(None) };
        for entry in entries {
            let name = entry?.file_name().to_string_lossy().into_owned();
            let game = name.strip_prefix(&format!("{stem}-e")).and_then(|r| r.strip_suffix(&format!(".{ext}")));
            if game.and_then(|g| g.split_once('-')).is_some_and(|(n, _)| n.parse::<usize>().is_ok()) {
                return Ok(Some(dir.join(name)));
            }
        }
        Ok(None)
    }

    /// Films `episode` of the match (seed `seed`) into its file
    /// ([`episode_path`]) and returns the file written and its frames.
    #[allow(clippy::too_many_arguments)]
    pub fn film(
        &self,
        renderer: &mut Renderer,
        make_game: &dyn Fn() -> MujocoGame,
        policies: &[Arc<dyn Policy>; 2],
        deterministic: bool,
        record: &EpisodeRecord,
        seed: u64,
        labels: [String; 2],
    ) -> Result<(PathBuf, usize)> {
        let mut game = make_game();
        let words = outcome_words(record.outcome, &game.spec().roles);
        let path = episode_path(&self.path, record.episode, &words.replace(' ', "-"));
        let episode = Episode { policies, deterministic, record, seed, labels };
        film_episode(renderer, &mut game, &episode, &path, self.every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selections_print_back_as_written() {
        for text in ["first:3", "tie", "win0:2", "win1", "0,3,7", "0-4", "2-3,9"] {
            assert_eq!(text.parse::<Selection>().unwrap().to_string(), text);
        }
    }

    #[test]
    fn huge_ranges_are_checked_before_anything_is_allocated() {
        let huge: Selection = "0-100000000000".parse().unwrap();
        assert_eq!(huge, Selection::Episodes(vec![(0, 100_000_000_000)]));
        let err = huge.check(10).unwrap_err().to_string();
        assert!(err.contains("names game 100000000000, but the match has 10 games"), "{err}");
        let all: Selection = format!("0-{}", usize::MAX).parse().unwrap();
        assert!(all.check(usize::MAX).is_err());
    }

    #[test]
    fn a_game_named_twice_is_refused() {
        for text in ["0,0,0", "0-4,3", "5,1-5"] {
            let err = text.parse::<Selection>().unwrap_err();
            assert!(err.contains("more than once"), "{text}: {err}");
        }
        assert_eq!("3,0-1".parse::<Selection>().unwrap(), Selection::Episodes(vec![(0, 1), (3, 3)]));
    }
}
