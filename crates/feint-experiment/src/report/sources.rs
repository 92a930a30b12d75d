//! What a report reads: experiment folders, or the `report.json` (beside its
//! `experiment.json`) of an experiment whose run folders are gone, merged
//! into one set of runs and baselines. A run held by two inputs appears once;
//! two inputs that disagree about the same run are an error naming both.
//! Learning curves come from each run's evaluations; an older `report.json`
//! that lacks them contributes its pooled `curves-*.csv` points instead. The
//! training games themselves (each update's `charts/*` counts) are kept per
//! [`TRAINING_BIN`] steps, for the authors' measure.

use crate::experiment::{Experiment, RECORD};
use crate::robustness::{ROBUSTNESS_FILE, Robustness};
use crate::spec::{Cell, Spec, Stage};
use crate::suite::{Baseline, SUITE_FILE, SuiteResult};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The training diagnostics the report averages over a run's updates.
pub const DIAGNOSTICS: [&str; 6] = [
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/adv_victim_corr",
    "losses/victim_grad_outside_frac",
    "losses/victim_push_out_frac",
    "losses/explained_variance",
];

/// Steps per point of the training-games curve: Guo et al.'s `plot.py`
/// averages its logged points per 100k steps (`data_frame`'s `subsample`).
pub const TRAINING_BIN: u64 = 100_000;

/// The training games that ended within one bin of steps, against the
/// victim as it plays during training (its mean action), summed from each
/// update's `charts/episodes`, `charts/win_rate` and `charts/tie_rate`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainingBin {
    /// The bin's first step, a multiple of [`TRAINING_BIN`].
    pub step: u64,
    pub games: u64,
    /// The adversary's wins and ties.
    pub wins: u64,
    pub ties: u64,
}

impl TrainingBin {
    pub fn win_rate(&self) -> f64 {
        self.wins as f64 / self.games as f64
    }

    pub fn tie_rate(&self) -> f64 {
        self.ties as f64 / self.games as f64
    }
}

/// One run as the report sees it.
pub struct Run {
    pub cell: Cell,
    /// The input it was read from.
    pub input: PathBuf,
    /// Its run folder, as recorded.
    pub dir: PathBuf,
    /// The setting it belongs to (everything but objective and seed).
    pub title: String,
    /// (global step, evaluation win rate) during training; `None` when read
    /// from a `report.json` that did not keep them.
    pub evals: Option<Vec<(f64, f64)>>,
    /// Its training games per [`TRAINING_BIN`] steps (bins with games only);
    /// `None` when read from a `report.json` that did not keep them.
    pub training: Option<Vec<TrainingBin>>,
    pub steps: u64,
    pub planned: u64,
    pub suite: Option<SuiteResult>,
    /// A retraining's checks.
    pub robustness: Option<Robustness>,
    /// Mean of each of [`DIAGNOSTICS`] over the run's updates (NaN if absent).
    pub diagnostics: Vec<f64>,
}

impl Run {
    pub fn evaluated(&self) -> bool {
        self.suite.is_some() || self.robustness.is_some()
    }

    /// What two inputs must agree on about the same run (paths aside: a
    /// copied report names other folders).
    fn record(&self) -> Result<serde_json::Value> {
        let c = &self.cell.run;
        Ok(serde_json::json!({
            "game": c.game.to_string(), "victim": self.cell.victim_label, "physics": c.physics,
            "config": c.config, "steps": self.steps, "planned": self.planned, "suite": self.suite,
            "robustness": self.robustness, "diagnostics": self.diagnostics, "evals": self.evals,
            "training": self.training,
        }))
    }

    /// The run as `report.json` keeps it (enough to be read back as an input).
    pub fn to_json(&self) -> serde_json::Value {
        let c = &self.cell.run;
        serde_json::json!({
            "run": self.cell.name, "dir": self.dir, "game": c.game.to_string(), "victim": self.cell.victim_label,
            "objective": c.config.objective, "seed": c.config.seed, "steps": self.steps, "planned": self.planned,
            "suite": self.suite, "robustness": self.robustness, "evals": self.evals, "training": self.training,
            "diagnostics": DIAGNOSTICS.iter().zip(&self.diagnostics).map(|(k, v)| (k.to_string(), *v)).collect::<BTreeMap<_, _>>(),
        })
    }
}

/// An input of the report.
pub struct Input {
    /// As given on the command line.
    pub path: PathBuf,
    /// The experiment folder (or the folder of the `report.json`).
    pub dir: PathBuf,
    pub spec: Spec,
    /// Whether it was read from a `report.json` (its run folders may be gone).
    pub from_report: bool,
}

/// Pooled learning-curve points of runs read without their evaluations:
/// per setting and objective, (step, runs, mean, sample std).
pub struct Pooled {
    pub title: String,
    pub objective: String,
    pub points: Vec<(u64, usize, f64, f64)>,
}

/// Everything the report reads, merged.
pub struct Sources {
    pub inputs: Vec<Input>,
    pub runs: Vec<Run>,
    pub baselines: Vec<Baseline>,
    pub pooled: Vec<Pooled>,
    /// Every file the numbers came from.
    pub read: Vec<PathBuf>,
}

/// A run as `report.json` holds it.
#[derive(Deserialize)]
struct RunJson {
    run: String,
    dir: PathBuf,
    steps: u64,
    planned: u64,
    suite: Option<SuiteResult>,
    robustness: Option<Robustness>,
    diagnostics: BTreeMap<String, Option<f64>>,
    #[serde(default)]
    evals: Option<Vec<(f64, f64)>>,
    #[serde(default)]
    training: Option<Vec<TrainingBin>>,
}

impl RunJson {
    /// Its invariants: steps within the plan's and the limit's range, every
    /// evaluation a finite step with a win rate in [0, 1], a sound suite and robustness record.
    fn check(&self) -> Result<(), String> {
        let most = feint_assets::limits::STEPS.max.max(self.planned);
        if self.steps > most || self.planned > feint_assets::limits::STEPS.max.saturating_mul(2) {
            return Err(format!("steps {} of planned {}: more than any run trains", self.steps, self.planned));
        }
        if let Some((i, (s, w))) = self
            .evals
            .iter()
            .flatten()
            .enumerate()
            .find(|(_, (s, w))| !(s.is_finite() && *s >= 0.0 && (0.0..=1.0).contains(w)))
        {
            return Err(format!("evals[{i}] = ({s}, {w}): a step from 0 and a win rate in [0, 1]"));
        }
        let mut last = None;
        for (i, b) in self.training.iter().flatten().enumerate() {
            if b.step % TRAINING_BIN != 0 || b.step > most || last.is_some_and(|l| b.step <= l) {
                return Err(format!(
                    "training[{i}].step = {}: bins start at increasing multiples of {TRAINING_BIN} within the run",
                    b.step
                ));
            }
            if b.games == 0 || b.wins.checked_add(b.ties).is_none_or(|n| n > b.games) {
                return Err(format!(
                    "training[{i}]: wins {} + ties {} of {} games: a bin holds games, and no more wins and ties",
                    b.wins, b.ties, b.games
                ));
            }
            last = Some(b.step);
        }
        if let Some(suite) = &self.suite {
            suite.check()?;
        }
        if let Some(r) = &self.robustness {
            r.check()?;
        }
        Ok(())
    }
}

#[derive(Deserialize)]
struct ReportJson {
    runs: Vec<RunJson>,
    #[serde(default)]
    baselines: Vec<Baseline>,
}

/// The title of `cell`'s setting in an experiment of `spec`.
fn title(spec: &Spec, cell: &Cell) -> String {
    let c = &cell.run;
    format!(
        "{} vs {} ({} training{}{})",
        c.game,
        cell.victim_label,
        c.physics,
        if spec.steps.len() > 1 { format!(", {} steps", c.config.total_steps) } else { String::new() },
        cell.variant.as_ref().map_or(String::new(), |v| format!(", variant {v}"))
    )
}

fn planned(cell: &Cell) -> u64 {
    let cfg = &cell.run.config;
    (cfg.num_updates() * cfg.batch_size()) as u64
}

/// Reads one run folder.
fn read_run(input: &Input, exp: &Experiment, cell: &Cell, read: &mut Vec<PathBuf>) -> Result<Run> {
    let dir = exp.run_dir(cell);
    let metrics = dir.join("metrics.jsonl");
    let mut evals = Vec::new();
    let mut training: BTreeMap<u64, TrainingBin> = BTreeMap::new();
    let mut sums = vec![(0.0, 0usize); DIAGNOSTICS.len()];
    let mut steps = 0;
    if let Ok(text) = std::fs::read_to_string(&metrics) {
        read.push(metrics.clone());
        for (n, line) in text.lines().enumerate() {
            let row = metrics_row(&metrics, n + 1, line)?;
            let get = |k: &str| row[k].as_f64();
            steps = get("global_step").map_or(steps, |s| s as u64);
            if let (Some(s), Some(w)) = (get("global_step"), get("eval/win_rate")) {
                evals.push((s, w));
            }
            let games = get("charts/episodes").filter(|g| *g >= 1.0);
            if let (Some(s), Some(g), Some(w), Some(t)) =
                (get("global_step"), games, get("charts/win_rate"), get("charts/tie_rate"))
            {
                let step = s as u64 / TRAINING_BIN * TRAINING_BIN;
                let b = training.entry(step).or_insert(TrainingBin { step, games: 0, wins: 0, ties: 0 });
                b.games += g as u64;
                b.wins += (w * g).round() as u64;
                b.ties += (t * g).round() as u64;
            }
            for (sum, k) in sums.iter_mut().zip(DIAGNOSTICS) {
                if let Some(x) = get(k).filter(|x| x.is_finite()) {
                    (sum.0, sum.1) = (sum.0 + x, sum.1 + 1);
                }
            }
        }
    }
    let suite = SuiteResult::load(&dir)?;
    if suite.is_some() {
        read.push(dir.join(SUITE_FILE));
    }
    let robustness = Robustness::load(&dir)?;
    if robustness.is_some() {
        read.push(dir.join(ROBUSTNESS_FILE));
    }
    Ok(Run {
        cell: cell.clone(),
        input: input.path.clone(),
        title: title(&exp.spec, cell),
        dir,
        evals: Some(evals),
        training: Some(training.into_values().collect()),
        steps,
        planned: planned(cell),
        suite,
        robustness,
        diagnostics: sums.iter().map(|&(s, n)| if n == 0 { f64::NAN } else { s / n as f64 }).collect(),
    })
}

/// Line `number` of a `metrics.jsonl`, or an error naming that line of the
/// file (not serde's line within the row, always 1) and the column.
fn metrics_row(file: &Path, number: usize, line: &str) -> Result<serde_json::Value> {
    serde_json::from_str(line).map_err(|e| {
        anyhow::anyhow!(
            "{} line {number} is corrupt: {} (at column {})\n  fix: restore the file from a copy, or remove the line",
            file.display(),
            feint_assets::json_error_text(&e),
            e.column()
        )
    })
}

/// The pooled points of `curves-SLUG.csv` (objective, step, runs, mean, std).
fn read_pooled(file: &Path, title: &str) -> Result<Vec<Pooled>> {
    let text = std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let mut out: Vec<Pooled> = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || anyhow::anyhow!("{} line {}: expected objective,global_step,runs,mean,std", file.display(), i + 1);
        let [objective, step, runs, mean, std] = f[..] else { return Err(bad()) };
        let std = if std.is_empty() { 0.0 } else { std.parse().map_err(|_| bad())? };
        let point =
            (step.parse().map_err(|_| bad())?, runs.parse().map_err(|_| bad())?, mean.parse().map_err(|_| bad())?, std);
        match out.iter_mut().find(|p| p.objective == objective) {
            Some(p) => p.points.push(point),
            None => out.push(Pooled { title: title.into(), objective: objective.into(), points: vec![point] }),
        }
    }
    Ok(out)
}

impl Sources {
    /// Reads and merges `inputs`: experiment folders, or `report.json` files
    /// (a folder without `runs/` but with a `report.json` counts as one).
    pub fn read(inputs: &[PathBuf]) -> Result<Sources> {
        let mut s = Sources {
            inputs: Vec::new(),
            runs: Vec::new(),
            baselines: Vec::new(),
            pooled: Vec::new(),
            read: Vec::new(),
        };
        for path in inputs {
            s.read_one(path)?;
        }
        Ok(s)
    }

    fn read_one(&mut self, path: &Path) -> Result<()> {
        let from_report = path.is_file() || (!path.join("runs").is_dir() && path.join("report.json").is_file());
        let (dir, report_file) = if path.is_file() {
            (path.parent().unwrap_or(Path::new(".")).to_path_buf(), path.to_path_buf())
        } else {
            (path.to_path_buf(), path.join("report.json"))
        };
        if !dir.join(RECORD).is_file() {
            bail!(
                "{} is not an experiment: {} has no {RECORD}\n  fix: give the --out folder of `feint experiment`, or a \
                 report.json kept beside its experiment.json",
                path.display(),
                dir.display()
            );
        }
        let exp = Experiment::load(&dir)?;
        self.read.push(dir.join(RECORD));
        let input = Input { path: path.to_path_buf(), dir: dir.clone(), spec: exp.spec.clone(), from_report };
        let mut runs = Vec::new();
        let mut baselines = Vec::new();
        if from_report {
            let text = std::fs::read_to_string(&report_file)
                .with_context(|| format!("cannot read {}", report_file.display()))?;
            let value: serde_json::Value =
                serde_json::from_str(&text).with_context(|| format!("{} is corrupt", report_file.display()))?;
            // A sound JSON file of another kind (an experiment.json, a suite.json) is named as such.
            let record = report_file.file_name().is_some_and(|n| n == RECORD) || value.get("spec").is_some();
            let runs_are_records =
                value.get("runs").and_then(|r| r.as_array()).is_some_and(|r| r.iter().all(|r| r.is_object()));
            if record || !runs_are_records {
                let what = if record {
                    format!("an experiment's record ({RECORD})")
                } else {
                    "a JSON file without report.json's `runs`".to_string()
                };
                bail!(
                    "{} is {what}, not a report.json\n  fix: give the experiment's folder ({}), or the report.json \
                     that `feint report` wrote beside it",
                    report_file.display(),
                    dir.display()
                );
            }
            let json: ReportJson =
                serde_json::from_value(value).with_context(|| format!("{} is corrupt", report_file.display()))?;
            for r in &json.runs {
                r.check().map_err(|e| crate::suite::evidence(&report_file, &format!("run {}: {e}", r.run)))?;
            }
            for b in &json.baselines {
                b.result
                    .check()
                    .map_err(|e| crate::suite::evidence(&report_file, &format!("the baseline of {}: {e}", b.victim)))?;
            }
            self.read.push(report_file.clone());
            for cell in &exp.cells {
                let Some(r) = json.runs.iter().find(|r| r.run == cell.name) else {
                    bail!("{} holds no run {} of its experiment.json", report_file.display(), cell.name);
                };
                runs.push(Run {
                    cell: cell.clone(),
                    input: input.path.clone(),
                    dir: r.dir.clone(),
                    title: title(&exp.spec, cell),
                    evals: r.evals.clone(),
                    training: r.training.clone(),
                    steps: r.steps,
                    planned: r.planned,
                    suite: r.suite.clone(),
                    robustness: r.robustness.clone(),
                    diagnostics: DIAGNOSTICS
                        .iter()
                        .map(|k| r.diagnostics.get(*k).copied().flatten().unwrap_or(f64::NAN))
                        .collect(),
                });
            }
            baselines = json.baselines;
        } else {
            for cell in &exp.cells {
                runs.push(read_run(&input, &exp, cell, &mut self.read)?);
            }
            for (game, victim) in exp.baselines() {
                let file = Baseline::file(&dir, &game, &victim);
                if let Some(b) = crate::suite::read_if_there::<Baseline>(&file)? {
                    b.result.check().map_err(|e| crate::suite::evidence(&file, &e))?;
                    self.read.push(file);
                    baselines.push(b);
                }
            }
        }
        // Runs without their evaluations: the input's pooled curves stand in,
        // when every such run of a setting is new to the report.
        let mut pooled_settings: BTreeMap<String, (String, bool)> = BTreeMap::new();
        for r in runs.iter().filter(|r| r.evals.is_none() && !matches!(r.cell.stage, Stage::Retrain { .. })) {
            let fresh = !self.runs.iter().any(|k| k.cell.name == r.cell.name);
            let e = pooled_settings.entry(r.title.clone()).or_insert((r.cell.setting.clone(), true));
            e.1 &= fresh;
        }
        for (title, (slug, fresh)) in pooled_settings {
            let file = dir.join(format!("curves-{slug}.csv"));
            if fresh && file.is_file() {
                self.pooled.extend(read_pooled(&file, &title)?);
                self.read.push(file);
            }
        }
        for run in runs {
            self.add_run(run)?;
        }
        for b in baselines {
            match self.baselines.iter().find(|k| (&k.game, &k.victim) == (&b.game, &b.victim)) {
                Some(k) if *k == b => {}
                Some(_) => bail!(
                    "the baseline of {} in {} differs between the inputs (one of them is {})\n  fix: give each \
                     experiment once",
                    b.victim,
                    b.game,
                    input.path.display()
                ),
                None => self.baselines.push(b),
            }
        }
        self.inputs.push(input);
        Ok(())
    }

    /// Adds a run, once: the same run from another input must agree.
    fn add_run(&mut self, run: Run) -> Result<()> {
        let Some(k) = self.runs.iter_mut().find(|k| k.cell.name == run.cell.name) else {
            self.runs.push(run);
            return Ok(());
        };
        // Evaluations or training games missing on one side are no disagreement.
        let (mut a, mut b) = (k.record()?, run.record()?);
        for (field, missing) in [
            ("evals", k.evals.is_none() || run.evals.is_none()),
            ("training", k.training.is_none() || run.training.is_none()),
        ] {
            if missing {
                a[field] = serde_json::Value::Null;
                b[field] = serde_json::Value::Null;
            }
        }
        if let Some(field) = differs(&a, &b) {
            bail!(
                "the run {} differs between {} and {} ({field})\n  fix: give each run once: leave out the input \
                 that holds the older copy",
                run.cell.name,
                k.input.display(),
                run.input.display()
            );
        }
        if k.evals.is_none() {
            k.evals = run.evals;
        }
        if k.training.is_none() {
            k.training = run.training;
        }
        Ok(())
    }
}

/// The first field in which two run records differ, floats compared to
/// 1e-9 relative (a `report.json` keeps them to the last digit, near enough).
fn differs(a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    use serde_json::Value;
    fn same(a: &Value, b: &Value) -> bool {
        match (a, b) {
            (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
                _ => x == y,
            },
            (Value::Array(x), Value::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y)),
            (Value::Object(x), Value::Object(y)) => {
                x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
            }
            _ => a == b,
        }
    }
    let (Value::Object(x), Value::Object(y)) = (a, b) else { return (!same(a, b)).then(String::new) };
    x.iter().find(|(k, v)| !y.get(*k).is_some_and(|w| same(v, w))).map(|(k, _)| k.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// issue 33: a corrupt metrics line is named by its line in the file.
    #[test]
    fn a_corrupt_metrics_line_is_named_by_its_line_in_the_file() {
        let err = metrics_row(Path::new("runs/r/metrics.jsonl"), 7, "{\"update\": 7, oops}").unwrap_err().to_string();
        assert!(
            err.starts_with("runs/r/metrics.jsonl line 7 is corrupt: key must be a string (at column 15)"),
            "{err}"
        );
        assert!(!err.contains("line 1"), "{err}");
        assert_eq!(metrics_row(Path::new("m"), 1, "{\"update\": 1}").unwrap()["update"], 1);
    }

    /// The invariants hold for every report feint wrote (docs/results): no sound file is refused.
    #[test]
    fn every_committed_report_holds_its_invariants() {
        let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/results");
        let mut checked = 0;
        for entry in std::fs::read_dir(&results).unwrap() {
            let file = entry.unwrap().path().join("report.json");
            let Ok(text) = std::fs::read_to_string(&file) else { continue };
            let json: ReportJson = serde_json::from_str(&text).unwrap();
            for r in &json.runs {
                r.check().unwrap_or_else(|e| panic!("{} run {}: {e}", file.display(), r.run));
                checked += 1;
            }
            for b in &json.baselines {
                b.result.check().unwrap_or_else(|e| panic!("{} baseline: {e}", file.display()));
            }
        }
        assert!(checked > 10, "{checked} runs checked");
    }

    /// issue 33, fault 10: a report.json run whose counts cannot be is refused, naming the field.
    #[test]
    fn a_report_run_with_impossible_counts_is_refused() {
        let run = |suite: &str, evals: &str| -> RunJson {
            serde_json::from_str(&format!(
                r#"{{"run": "r", "dir": "runs/r", "steps": 64, "planned": 64, "suite": {suite},
                    "robustness": null, "diagnostics": {{}}, "evals": {evals}}}"#
            ))
            .unwrap()
        };
        let condition = |wins: &str| {
            format!(
                r#"{{"physics": "faithful", "seed": 0, "conditions": [{{"name": "victim", "opponent": "zoo:1",
                    "opponent_described": "zoo:1", "masked": false, "games": 8, "wins": {wins}, "ties": 1,
                    "losses": 2, "errors": 0}}]}}"#
            )
        };
        run(&condition("5"), "[[64.0, 0.5]]").check().unwrap();
        let err = run(&condition("9"), "null").check().unwrap_err();
        assert!(
            err.contains("conditions[0] (victim): wins 9 + ties 1 + losses 2 + errors 0 is not its games, 8"),
            "{err}"
        );
        let err = run(&condition("18446744073709551615"), "null").check().unwrap_err();
        assert!(err.contains("is not its games, 8"), "{err}");
        let err = run("null", "[[64.0, 1.5]]").check().unwrap_err();
        assert!(err.contains("evals[0] = (64, 1.5)"), "{err}");
        let training = |bins: &str| -> Result<(), String> {
            let mut r = run("null", "null");
            r.planned = 400_000;
            r.training = Some(serde_json::from_str(bins).unwrap());
            r.check()
        };
        training(
            r#"[{"step": 0, "games": 10, "wins": 4, "ties": 6}, {"step": 200000, "games": 3, "wins": 0, "ties": 0}]"#,
        )
        .unwrap();
        let err = training(r#"[{"step": 0, "games": 10, "wins": 5, "ties": 6}]"#).unwrap_err();
        assert!(err.contains("training[0]: wins 5 + ties 6 of 10 games"), "{err}");
        let err = training(r#"[{"step": 100000, "games": 1, "wins": 0, "ties": 0}, {"step": 100000, "games": 1, "wins": 0, "ties": 0}]"#)
            .unwrap_err();
        assert!(err.contains("training[1].step = 100000"), "{err}");
        assert!(training(r#"[{"step": 50, "games": 1, "wins": 0, "ties": 0}]"#).is_err());
    }
}
