//! A victim's activations, one row per step, with the opponent, episode and
//! step of each row: a safetensors file (`activations` f32 `[rows, width]`,
//! `opponent`, `episode`, `step` i32 `[rows]`; the metadata names the game,
//! the victim, its seat, the layers and their widths in column order, and
//! the opponents `opponent` indexes), which numpy (`safetensors.numpy`, or
//! the header read by hand) and [`Recording::read`] both load.

use feint_rollout::EpisodeRecord;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The `format` metadata entry.
pub const FORMAT: &str = "feint-activations-1";

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(
        "cannot read {file}: {source}\n  fix: check the path (feint match --activations or feint analyze wrote it)"
    )]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{file} is not an activation recording ({reason})\n  fix: record it again with feint match --activations")]
    Corrupt { file: PathBuf, reason: String },
}

/// Activations of one victim against one or more opponents.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    pub game: String,
    /// The victim's player spec and seat.
    pub victim: String,
    pub victim_seat: usize,
    /// The recorded layers in column order, as (name, width).
    pub layers: Vec<(String, usize)>,
    /// Opponent labels (what `opponent` indexes) and their player specs.
    pub opponents: Vec<String>,
    pub opponent_specs: Vec<String>,
    /// `rows × width`, row-major.
    pub activations: Vec<f32>,
    pub opponent: Vec<u32>,
    pub episode: Vec<u32>,
    pub step: Vec<u32>,
}

impl Recording {
    /// An empty recording of `victim` in `seat` of `game`, whose policy records `layers`.
    pub fn new(game: &str, victim: &str, victim_seat: usize, layers: Vec<(String, usize)>) -> Recording {
        Recording { game: game.into(), victim: victim.into(), victim_seat, layers, ..Recording::default() }
    }

    /// Values per row: the layers' widths summed.
    pub fn width(&self) -> usize {
        self.layers.iter().map(|l| l.1).sum()
    }

    pub fn rows(&self) -> usize {
        self.opponent.len()
    }

    /// The first step whose activations hold a NaN or an infinity, as
    /// "opponent LABEL, episode E, step S", if any (no density or picture
    /// can be made of them).
    pub fn non_finite(&self) -> Option<String> {
        let w = self.width().max(1);
        let row = self.activations.iter().position(|x| !x.is_finite())? / w;
        let label = &self.opponents[self.opponent[row] as usize];
        Some(format!("opponent {label}, episode {}, step {}", self.episode[row], self.step[row]))
    }

    /// Appends the episodes of a match against opponent `label` (player
    /// `spec`), each holding the victim's activations (see
    /// [`feint_rollout::MatchConfig::record`]).
    ///
    /// # Panics
    /// If a record's activations do not fill `length` rows of [`width`](Self::width).
    pub fn push_match(&mut self, label: &str, spec: &str, records: &[EpisodeRecord]) {
        let index = self.opponents.len() as u32;
        self.opponents.push(label.into());
        self.opponent_specs.push(spec.into());
        let width = self.width();
        for r in records {
            assert_eq!(r.activations.len(), r.length * width, "episode {} was not recorded", r.episode);
            self.activations.extend_from_slice(&r.activations);
            self.opponent.extend(std::iter::repeat_n(index, r.length));
            self.episode.extend(std::iter::repeat_n(r.episode as u32, r.length));
            self.step.extend(0..r.length as u32);
        }
    }

    /// The rows against opponent `index` whose episode passes `keep`, concatenated.
    pub fn rows_where(&self, index: usize, keep: impl Fn(u32) -> bool) -> Vec<f32> {
        let w = self.width();
        (0..self.rows())
            .filter(|&r| self.opponent[r] as usize == index && keep(self.episode[r]))
            .flat_map(|r| self.activations[r * w..(r + 1) * w].iter().copied())
            .collect()
    }

    /// The episodes recorded against opponent `index`, in order.
    pub fn episodes_of(&self, index: usize) -> Vec<u32> {
        let mut eps: Vec<u32> =
            (0..self.rows()).filter(|&r| self.opponent[r] as usize == index).map(|r| self.episode[r]).collect();
        eps.dedup();
        eps
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let ints = |v: &[u32]| v.iter().flat_map(|&x| (x as i32).to_le_bytes()).collect::<Vec<u8>>();
        let tensors: [(&str, safetensors::Dtype, Vec<usize>, Vec<u8>); 4] = [
            (
                "activations",
                safetensors::Dtype::F32,
                vec![self.rows(), self.width()],
                self.activations.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ),
            ("episode", safetensors::Dtype::I32, vec![self.rows()], ints(&self.episode)),
            ("opponent", safetensors::Dtype::I32, vec![self.rows()], ints(&self.opponent)),
            ("step", safetensors::Dtype::I32, vec![self.rows()], ints(&self.step)),
        ];
        let views = tensors.iter().map(|(name, dtype, shape, raw)| {
            (*name, safetensors::tensor::TensorView::new(*dtype, shape.clone(), raw).expect("sizes agree"))
        });
        fn json(v: &impl serde::Serialize) -> String {
            serde_json::to_string(v).expect("plain data serializes")
        }
        let meta = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("game".to_string(), self.game.clone()),
            ("victim".to_string(), self.victim.clone()),
            ("victim_seat".to_string(), self.victim_seat.to_string()),
            ("layers".to_string(), json(&self.layers)),
            ("opponents".to_string(), json(&self.opponents)),
            ("opponent_specs".to_string(), json(&self.opponent_specs)),
        ]);
        safetensors::serialize(views, Some(meta)).expect("in-memory serialization cannot fail")
    }

    /// Parses what [`to_bytes`](Self::to_bytes) wrote (`file` names errors only).
    pub fn from_bytes(bytes: &[u8], file: &Path) -> Result<Recording, RecordingError> {
        let corrupt = |reason: String| RecordingError::Corrupt { file: file.to_path_buf(), reason };
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| corrupt(e.to_string()))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| corrupt(e.to_string()))?;
        let meta = header.metadata().clone().unwrap_or_default();
        let get = |k: &str| meta.get(k).cloned().ok_or_else(|| corrupt(format!("no `{k}` in its metadata")));
        if get("format")? != FORMAT {
            return Err(corrupt(format!("its format is {}, not {FORMAT}", get("format")?)));
        }
        let parse = |k: &str| -> Result<serde_json::Value, RecordingError> {
            serde_json::from_str(&get(k)?).map_err(|e| corrupt(format!("`{k}`: {e}")))
        };
        let layers: Vec<(String, usize)> =
            serde_json::from_value(parse("layers")?).map_err(|e| corrupt(e.to_string()))?;
        let opponents: Vec<String> = serde_json::from_value(parse("opponents")?).map_err(|e| corrupt(e.to_string()))?;
        let opponent_specs: Vec<String> =
            serde_json::from_value(parse("opponent_specs")?).map_err(|e| corrupt(e.to_string()))?;
        let tensor = |name: &str, dtype: safetensors::Dtype| {
            let view = st.tensor(name).map_err(|_| corrupt(format!("no tensor `{name}`")))?;
            if view.dtype() != dtype {
                return Err(corrupt(format!("`{name}` is {:?}, not {dtype:?}", view.dtype())));
            }
            Ok(view)
        };
        let ints = |name: &str| -> Result<Vec<u32>, RecordingError> {
            let raw = tensor(name, safetensors::Dtype::I32)?.data();
            Ok(raw.chunks_exact(4).map(|c| i32::from_le_bytes(c.try_into().expect("4 bytes")) as u32).collect())
        };
        let acts = tensor("activations", safetensors::Dtype::F32)?;
        let width: usize = layers.iter().map(|l| l.1).sum();
        let (opponent, episode, step) = (ints("opponent")?, ints("episode")?, ints("step")?);
        if acts.shape() != [opponent.len(), width] || episode.len() != opponent.len() || step.len() != opponent.len() {
            return Err(corrupt(format!(
                "activations are {:?}, for {} rows of the layers' {width} values",
                acts.shape(),
                opponent.len()
            )));
        }
        if let Some(&bad) = opponent.iter().find(|&&o| o as usize >= opponents.len()) {
            return Err(corrupt(format!("opponent index {bad} of {} opponents", opponents.len())));
        }
        let activations: Vec<f32> =
            acts.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
        let rec = Recording {
            game: get("game")?,
            victim: get("victim")?,
            victim_seat: get("victim_seat")?.parse().map_err(|_| corrupt("`victim_seat` is not a number".into()))?,
            layers,
            opponents,
            opponent_specs,
            activations,
            opponent,
            episode,
            step,
        };
        if let Some(at) = rec.non_finite() {
            return Err(corrupt(format!("its activations hold a NaN or infinite value ({at})")));
        }
        Ok(rec)
    }

    /// Writes the file atomically (temporary sibling, then rename).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        feint_assets::write_atomic(path, &self.to_bytes())
    }

    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let bytes = std::fs::read(path).map_err(|source| RecordingError::Io { file: path.to_path_buf(), source })?;
        Recording::from_bytes(&bytes, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(episode: usize, length: usize, width: usize, base: f32) -> EpisodeRecord {
        EpisodeRecord {
            episode,
            outcome: None,
            length,
            final_positions: [[0.0; 3]; 2],
            returns: [0.0; 2],
            error: None,
            activations: (0..length * width).map(|i| base + i as f32).collect(),
        }
    }

    #[test]
    fn round_trips_and_keeps_rows_with_their_opponent_episode_and_step() {
        let mut rec = Recording::new("you-shall-not-pass", "zoo:1", 1, vec![("a".into(), 2), ("b".into(), 1)]);
        rec.push_match("zoo", "zoo:1", &[record(0, 2, 3, 0.0), record(1, 1, 3, 100.0)]);
        rec.push_match("adv", "run:x", &[record(0, 3, 3, 200.0)]);
        assert_eq!((rec.rows(), rec.width()), (6, 3));
        assert_eq!(rec.opponent, [0, 0, 0, 1, 1, 1]);
        assert_eq!(rec.episode, [0, 0, 1, 0, 0, 0]);
        assert_eq!(rec.step, [0, 1, 0, 0, 1, 2]);
        assert_eq!(rec.rows_where(0, |e| e == 1), [100.0, 101.0, 102.0]);
        assert_eq!(rec.episodes_of(0), [0, 1]);
        let path = Path::new("acts.safetensors");
        assert_eq!(Recording::from_bytes(&rec.to_bytes(), path).unwrap(), rec);
        let err = Recording::from_bytes(&rec.to_bytes()[..50], path).unwrap_err().to_string();
        assert!(err.contains("acts.safetensors") && err.contains("not an activation recording"), "{err}");
        // A checkpoint is a safetensors file but not a recording.
        let mut t = feint_agents::Tensors::new();
        t.put_f32("policy.mean", &[0.0]);
        let err = Recording::from_bytes(&t.to_bytes(), path).unwrap_err().to_string();
        assert!(err.contains("format"), "{err}");
        // NaN activations are no recording to fit on.
        let mut bad = rec.clone();
        bad.activations[3 * 4 + 1] = f32::NAN;
        assert_eq!(bad.non_finite().as_deref(), Some("opponent adv, episode 0, step 1"));
        let err = Recording::from_bytes(&bad.to_bytes(), path).unwrap_err().to_string();
        assert!(err.contains("NaN or infinite value (opponent adv, episode 0, step 1)"), "{err}");
    }
}
