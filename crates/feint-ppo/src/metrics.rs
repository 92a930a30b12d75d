//! Training metrics, one row per update, under the names CleanRL and SB3
//! users know (`charts/SPS`, `losses/approx_kl`, ...), appended to
//! `metrics.csv` and `metrics.jsonl` in the run directory. On resume, rows
//! past the checkpoint are dropped so the files match the restored state; a
//! row up to it that only one file holds (the other lost, or cut by a kill)
//! is rebuilt in the other; and a CSV written by an older feint with other
//! columns is rewritten from the JSON lines under the current header.

use crate::learner::Learner;
use crate::update::UpdateStats;
use feint_games::Outcome;
use feint_rollout::stats::Tally;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One update's metrics as (name, value), `NaN` where a value does not
/// apply, after text tags such as the physics profile.
#[derive(Debug, Clone)]
pub struct Row {
    pub tags: Vec<(&'static str, String)>,
    pub values: Vec<(&'static str, f64)>,
}

impl Row {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        l: &Learner,
        wall: f64,
        sps: f64,
        lr: f32,
        dense_weight: f64,
        outcomes: &[Option<Outcome>],
        seat: usize,
        s: &UpdateStats,
        times: [f64; 7],
        eval: Option<Tally>,
        physics_profile: &str,
    ) -> Row {
        let episodes = outcomes.len() as f64;
        let share = |f: &dyn Fn(&Option<Outcome>) -> bool| {
            if episodes == 0.0 { f64::NAN } else { outcomes.iter().filter(|o| f(o)).count() as f64 / episodes }
        };
        let win = share(&|o| *o == Some(Outcome::Win(seat)));
        let tie = share(&|o| *o == Some(Outcome::Tie));
        let (eval_games, eval_win, eval_tie, eval_loss) = match eval {
            Some(t) => {
                let n = t.episodes as f64;
                (n, t.wins[seat] as f64 / n, t.ties as f64 / n, t.wins[1 - seat] as f64 / n)
            }
            None => (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
        };
        let [rollout, env_wall, physics, observe, victim, inference, update] = times;
        let tags = vec![("physics", physics_profile.to_string())];
        let values = vec![
            ("global_step", l.global_step as f64),
            ("update", l.update as f64),
            ("wall_time", wall),
            ("charts/SPS", sps),
            ("charts/learning_rate", f64::from(lr)),
            ("charts/dense_weight", dense_weight),
            ("charts/episodes", episodes),
            ("charts/win_rate", win),
            ("charts/tie_rate", tie),
            ("losses/policy_loss", s.policy_loss),
            ("losses/value_loss", s.value_loss),
            ("losses/victim_value_loss", s.victim_value_loss),
            ("losses/entropy", s.entropy),
            ("losses/approx_kl", s.approx_kl),
            ("losses/old_approx_kl", s.old_approx_kl),
            ("losses/clipfrac", s.clipfrac),
            ("losses/explained_variance", s.explained_variance),
            ("losses/victim_explained_variance", s.victim_explained_variance),
            ("losses/diff_explained_variance", s.diff_explained_variance),
            ("losses/grad_norm", s.grad_norm),
            ("losses/adv_victim_corr", s.adv_victim_corr),
            ("losses/victim_grad_outside_frac", s.victim_grad_outside_frac),
            ("losses/victim_push_out_frac", s.victim_push_out_frac),
            ("time/rollout", rollout),
            ("time/env_step", env_wall),
            ("time/physics_cpu", physics),
            ("time/observe_cpu", observe),
            ("time/victim_cpu", victim),
            ("time/inference", inference),
            ("time/update", update),
            ("time/gradients", s.gradient_seconds),
            ("eval/games", eval_games),
            ("eval/win_rate", eval_win),
            ("eval/tie_rate", eval_tie),
            ("eval/loss_rate", eval_loss),
        ];
        Row { tags, values }
    }

    pub fn get(&self, name: &str) -> f64 {
        self.values.iter().find(|(n, _)| *n == name).map_or(f64::NAN, |(_, v)| *v)
    }

    fn csv(&self) -> String {
        let tags = self.tags.iter().map(|(_, t)| t.clone());
        let values = self.values.iter().map(|(_, v)| if v.is_nan() { String::new() } else { v.to_string() });
        tags.chain(values).collect::<Vec<_>>().join(",")
    }

    fn json(&self) -> String {
        let tags = self.tags.iter().map(|(k, t)| (k.to_string(), serde_json::Value::from(t.clone())));
        let values = self.values.iter().map(|(k, v)| {
            (k.to_string(), serde_json::Number::from_f64(*v).map_or(serde_json::Value::Null, Into::into))
        });
        let map: serde_json::Map<String, serde_json::Value> = tags.chain(values).collect();
        serde_json::Value::Object(map).to_string()
    }

    fn header(&self) -> String {
        self.tags.iter().map(|(n, _)| *n).chain(self.values.iter().map(|(n, _)| *n)).collect::<Vec<_>>().join(",")
    }
}

/// The metrics files of a run directory.
pub struct Metrics {
    csv: PathBuf,
    jsonl: PathBuf,
    last_wall: f64,
    /// The CSV's header line, if it has one.
    header: Option<String>,
    /// Updates whose rows neither file held when opened.
    lost: Vec<usize>,
}

/// The warning about rows that neither metrics file holds.
fn lost_warning(csv: &Path, jsonl: &Path, lost: &[usize]) -> String {
    let s = if lost.len() == 1 { "" } else { "s" };
    let list = lost.iter().map(|u| u.to_string()).collect::<Vec<_>>().join(", ");
    format!(
        "warning: neither {} nor {} holds the row{s} of update{s} {list} (both were cut short, or the rows removed): \
         the training curve lacks {}; the run itself resumes whole from its checkpoint",
        csv.display(),
        jsonl.display(),
        if lost.len() == 1 { "it" } else { "them" }
    )
}

/// A JSON metrics line as a CSV line with the columns of `header`.
fn csv_of_json(header: &str, line: &str) -> anyhow::Result<String> {
    let v: serde_json::Value = serde_json::from_str(line)?;
    let cells = header.split(',').map(|k| match &v[k] {
        serde_json::Value::String(t) => t.clone(),
        serde_json::Value::Number(x) => x.as_f64().map_or(String::new(), |x| x.to_string()),
        _ => String::new(),
    });
    Ok(cells.collect::<Vec<_>>().join(","))
}

/// A CSV metrics line (with the columns of `header`) as a JSON line: numbers
/// as numbers, empty cells as null, tags (the physics profile) as strings.
fn json_of_csv(header: &str, line: &str) -> String {
    let map: serde_json::Map<String, serde_json::Value> = header
        .split(',')
        .zip(line.split(','))
        .map(|(k, cell)| {
            let v = match cell.parse::<f64>() {
                _ if cell.is_empty() => serde_json::Value::Null,
                Ok(x) => serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, Into::into),
                Err(_) => cell.into(),
            };
            (k.to_string(), v)
        })
        .collect();
    serde_json::Value::Object(map).to_string()
}

/// The complete lines of `text` (a last line without its newline was cut
/// short by a kill, and is not one).
fn complete_lines(text: &str) -> impl Iterator<Item = &str> {
    let complete = text.rfind('\n').map_or("", |i| &text[..i]);
    complete.lines().filter(|l| !l.is_empty())
}

impl Metrics {
    /// Opens the files, keeping only rows of updates `<= keep_updates`.
    /// Every such row either file holds is kept in both: a row missing from
    /// one (a lost or cut file) is rebuilt there from the other, and the
    /// repair is said on stderr; a row the two files hold differently stays
    /// as each file has it, and that is said too.
    pub fn open(dir: &Path, keep_updates: usize) -> anyhow::Result<Metrics> {
        std::fs::create_dir_all(dir)?;
        let (csv, jsonl) = (dir.join("metrics.csv"), dir.join("metrics.jsonl"));
        let json_text = std::fs::read_to_string(&jsonl).unwrap_or_default();
        let csv_text = std::fs::read_to_string(&csv).unwrap_or_default();
        let mut csv_lines = complete_lines(&csv_text);
        let header = csv_lines.next().map(str::to_string);
        // Each file's rows up to the checkpoint's update, by update.
        let mut json_rows: BTreeMap<usize, (String, serde_json::Value)> = BTreeMap::new();
        for line in complete_lines(&json_text) {
            let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else { continue };
            if let Some(u) = v["update"].as_f64().map(|u| u as usize).filter(|&u| u <= keep_updates) {
                json_rows.entry(u).or_insert((line.to_string(), v));
            }
        }
        let mut csv_rows: BTreeMap<usize, String> = BTreeMap::new();
        if let Some(h) = &header {
            let columns = h.split(',').count();
            let update = h.split(',').position(|c| c == "update");
            for line in csv_lines {
                let cells: Vec<&str> = line.split(',').collect();
                let u = update.and_then(|i| cells.get(i)?.parse::<f64>().ok()).map(|u| u as usize);
                if let Some(u) = u.filter(|&u| u <= keep_updates && cells.len() == columns) {
                    csv_rows.entry(u).or_insert_with(|| line.to_string());
                }
            }
        }
        // A lost CSV gets the JSON lines' columns (the next append puts them in the current order).
        let csv_lost = header.is_none() && !json_rows.is_empty();
        let header = header.or_else(|| {
            let (_, first) = json_rows.values().next()?;
            Some(first.as_object()?.keys().cloned().collect::<Vec<_>>().join(","))
        });
        let updates: std::collections::BTreeSet<usize> = json_rows.keys().chain(csv_rows.keys()).copied().collect();
        let (mut kept_json, mut kept_csv) = (String::new(), header.clone().map_or(String::new(), |h| h + "\n"));
        let (mut only_csv, mut only_json, mut differ) = (Vec::new(), Vec::new(), Vec::new());
        let mut last_wall = 0.0;
        for u in updates {
            let json = match (json_rows.get(&u), csv_rows.get(&u), &header) {
                (Some((line, _)), Some(c), Some(h)) => {
                    if csv_of_json(h, line).ok().as_deref() != Some(c.as_str()) {
                        differ.push(u);
                    }
                    line.clone()
                }
                (Some((line, _)), _, _) => line.clone(),
                (None, Some(c), Some(h)) => {
                    only_csv.push(u);
                    json_of_csv(h, c)
                }
                (None, _, _) => unreachable!("update {u} is in one of the files"),
            };
            let csv_line = match (csv_rows.get(&u), &header) {
                (Some(c), _) => Some(c.clone()),
                (None, Some(h)) => {
                    only_json.push(u);
                    Some(csv_of_json(h, &json)?)
                }
                (None, None) => None,
            };
            let v: serde_json::Value = serde_json::from_str(&json)?;
            last_wall = v["wall_time"].as_f64().unwrap_or(last_wall);
            kept_json.push_str(&json);
            kept_json.push('\n');
            if let Some(c) = csv_line {
                kept_csv.push_str(&c);
                kept_csv.push('\n');
            }
        }
        let list = |u: &[usize]| u.iter().map(|u| u.to_string()).collect::<Vec<_>>().join(", ");
        // Every update up to the checkpoint's wrote its row before the checkpoint: one that neither
        // file holds (both cut short, or removed) is lost, and said so.
        let lost: Vec<usize> =
            (1..=keep_updates).filter(|u| !json_rows.contains_key(u) && !csv_rows.contains_key(u)).collect();
        if !lost.is_empty() {
            eprintln!("{}", lost_warning(&csv, &jsonl, &lost));
        }
        if !only_csv.is_empty() {
            eprintln!(
                "warning: {} lacked the rows of updates {} that {} holds; rebuilt them from it",
                jsonl.display(),
                list(&only_csv),
                csv.display()
            );
        }
        if !only_json.is_empty() {
            eprintln!("warning: {} lacked rows that {} holds; rebuilt them from it", csv.display(), jsonl.display());
        }
        if !differ.is_empty() {
            eprintln!(
                "warning: {} and {} hold the rows of updates {} differently; both kept as they are",
                csv.display(),
                jsonl.display(),
                list(&differ)
            );
        }
        if !kept_json.is_empty() || jsonl.exists() {
            crate::output::write_atomic(&jsonl, kept_json.as_bytes())?;
        }
        if csv_lost || csv.exists() {
            crate::output::write_atomic(&csv, kept_csv.as_bytes())?;
        }
        Ok(Metrics { csv, jsonl, last_wall, header, lost })
    }

    /// The updates (up to the checkpoint's) whose rows neither file held when opened.
    pub fn lost_updates(&self) -> &[usize] {
        &self.lost
    }

    pub fn last_wall_time(&self) -> f64 {
        self.last_wall
    }

    pub fn append(&mut self, row: &Row) -> anyhow::Result<()> {
        let header = row.header();
        if self.header.as_ref() != Some(&header) {
            // Columns changed (an older feint wrote this run), or the CSV is new
            // or was lost: write it from the JSON lines.
            let text = std::fs::read_to_string(&self.jsonl).unwrap_or_default();
            let mut body = format!("{header}\n");
            for line in text.lines() {
                body.push_str(&csv_of_json(&header, line)?);
                body.push('\n');
            }
            crate::output::write_atomic(&self.csv, body.as_bytes())?;
            self.header = Some(header.clone());
        }
        let open = |p: &Path| std::fs::OpenOptions::new().create(true).append(true).open(p);
        writeln!(open(&self.csv)?, "{}", row.csv())?;
        writeln!(open(&self.jsonl)?, "{}", row.json())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// issue 33, fault 14: both files cut mid-line at the checkpoint's row,
    /// then a resume: the lost row is said, not silently dropped.
    #[test]
    fn a_row_lost_from_both_files_is_said() {
        let dir = std::env::temp_dir().join(format!("feint-metrics-lost-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let json = |u: usize| format!("{{\"update\":{u},\"global_step\":{},\"wall_time\":{u}.5}}", u * 64);
        let csv = |u: usize| format!("{u},{},{u}.5", u * 64);
        let jsonl: String = (1..=2).map(|u| json(u) + "\n").collect::<String>() + &json(3)[..10];
        let table = "update,global_step,wall_time\n".to_string()
            + &(1..=2).map(|u| csv(u) + "\n").collect::<String>()
            + &csv(3)[..3];
        std::fs::write(dir.join("metrics.jsonl"), jsonl).unwrap();
        std::fs::write(dir.join("metrics.csv"), table).unwrap();
        let m = Metrics::open(&dir, 3).unwrap();
        assert_eq!(m.lost_updates(), [3]);
        let warning = lost_warning(&dir.join("metrics.csv"), &dir.join("metrics.jsonl"), m.lost_updates());
        assert!(warning.contains("holds the row of update 3 (both were cut short"), "{warning}");
        // The rows both hold are kept, whole, in both.
        assert_eq!(std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines().count(), 2);
        // Nothing lost: nothing said.
        assert!(Metrics::open(&dir, 2).unwrap().lost_updates().is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
