//! Training metrics, one row per update, under the names CleanRL and SB3
//! users know (`charts/SPS`, `losses/approx_kl`, ...), appended to
//! `metrics.csv` and `metrics.jsonl` in the run directory. On resume, rows
//! past the checkpoint are dropped so the files match the restored state, and
//! a CSV written by an older feint with other columns is rewritten from the
//! JSON lines under the current header.

use crate::learner::{Learner, UpdateStats};
use feint_games::Outcome;
use feint_rollout::stats::Tally;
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

impl Metrics {
    /// Opens the files, keeping only rows of updates `<= keep_updates`.
    pub fn open(dir: &Path, keep_updates: usize) -> anyhow::Result<Metrics> {
        std::fs::create_dir_all(dir)?;
        let (csv, jsonl) = (dir.join("metrics.csv"), dir.join("metrics.jsonl"));
        let mut last_wall = 0.0;
        if let Ok(text) = std::fs::read_to_string(&jsonl) {
            let mut kept_json = String::new();
            let mut kept_csv: Vec<String> = Vec::new();
            let csv_text = std::fs::read_to_string(&csv).unwrap_or_default();
            let mut csv_lines = csv_text.lines();
            let header = csv_lines.next().map(str::to_string);
            for (line, csv_line) in text.lines().zip(csv_lines) {
                let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else { break };
                if v["update"].as_f64().is_none_or(|u| u as usize > keep_updates) {
                    break;
                }
                last_wall = v["wall_time"].as_f64().unwrap_or(last_wall);
                kept_json.push_str(line);
                kept_json.push('\n');
                kept_csv.push(csv_line.to_string());
            }
            crate::output::write_atomic(&jsonl, kept_json.as_bytes())?;
            let mut csv_out = header.clone().map(|h| vec![h]).unwrap_or_default();
            csv_out.extend(kept_csv);
            let mut body = csv_out.join("\n");
            if !body.is_empty() {
                body.push('\n');
            }
            crate::output::write_atomic(&csv, body.as_bytes())?;
            return Ok(Metrics { csv, jsonl, last_wall, header });
        }
        // Without the JSON lines a CSV has nothing to match: start it afresh.
        if csv.exists() {
            crate::output::write_atomic(&csv, b"")?;
        }
        Ok(Metrics { csv, jsonl, last_wall, header: None })
    }

    pub fn last_wall_time(&self) -> f64 {
        self.last_wall
    }

    pub fn append(&mut self, row: &Row) -> anyhow::Result<()> {
        let header = row.header();
        if self.header.as_ref().is_some_and(|h| *h != header) {
            // Columns changed (an older feint wrote this run): rewrite the CSV from the JSON lines.
            let text = std::fs::read_to_string(&self.jsonl)?;
            let mut body = format!("{header}\n");
            for line in text.lines() {
                body.push_str(&csv_of_json(&header, line)?);
                body.push('\n');
            }
            crate::output::write_atomic(&self.csv, body.as_bytes())?;
            self.header = Some(header.clone());
        }
        let open = |p: &Path| std::fs::OpenOptions::new().create(true).append(true).open(p);
        let mut csv = open(&self.csv)?;
        if self.header.is_none() {
            writeln!(csv, "{header}")?;
            self.header = Some(header);
        }
        writeln!(csv, "{}", row.csv())?;
        writeln!(open(&self.jsonl)?, "{}", row.json())?;
        Ok(())
    }
}
