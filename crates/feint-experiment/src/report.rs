//! `report.md` of an experiment folder, with its figures and `report.json`:
//! learning curves per objective (mean and ±1 std over seeds, Figures S2/S3),
//! the suite's tables (S1 victim rates, S3 masking, S4 mediocre victims, S5
//! transfer, Figure S6 the switching victim), Table S2's paired one-sided
//! t-tests against the own-reward baseline, training diagnostics, each run's
//! budget, adversarial retraining (Figure S4: robustness and
//! generalizability against the adversarial share), and the list of every
//! file the numbers came from.

use crate::experiment::Experiment;
use crate::plot::{self, Series};
use crate::robustness::{ROBUSTNESS_FILE, Robustness};
use crate::spec::{Cell, Stage};
use crate::suite::{Condition, SUITE_FILE, SuiteResult};
use crate::ttest::{PairedTest, paired_one_sided};
use anyhow::{Context, Result};
use feint_ppo::Objective;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The training diagnostics the report averages over a run's updates.
const DIAGNOSTICS: [&str; 6] = [
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/adv_victim_corr",
    "losses/victim_grad_outside_frac",
    "losses/victim_push_out_frac",
    "losses/explained_variance",
];

/// What the report read of one run.
struct RunData<'a> {
    cell: &'a Cell,
    dir: PathBuf,
    /// (global step, evaluation win rate) during training.
    evals: Vec<(f64, f64)>,
    steps: u64,
    planned: u64,
    suite: Option<SuiteResult>,
    /// A retraining's checks.
    robustness: Option<Robustness>,
    /// Mean of each of [`DIAGNOSTICS`] over the run's updates (NaN if absent).
    diagnostics: Vec<f64>,
}

fn read_run<'a>(exp: &Experiment, cell: &'a Cell, read: &mut Vec<PathBuf>) -> Result<RunData<'a>> {
    let dir = exp.run_dir(cell);
    let metrics = dir.join("metrics.jsonl");
    let mut evals = Vec::new();
    let mut sums = vec![(0.0, 0usize); DIAGNOSTICS.len()];
    let mut steps = 0;
    if let Ok(text) = std::fs::read_to_string(&metrics) {
        read.push(metrics.clone());
        for line in text.lines() {
            let row: serde_json::Value =
                serde_json::from_str(line).with_context(|| format!("{} has a corrupt line", metrics.display()))?;
            let get = |k: &str| row[k].as_f64();
            steps = get("global_step").map_or(steps, |s| s as u64);
            if let (Some(s), Some(w)) = (get("global_step"), get("eval/win_rate")) {
                evals.push((s, w));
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
    let cfg = &cell.run.config;
    Ok(RunData {
        cell,
        dir,
        evals,
        steps,
        planned: (cfg.num_updates() * cfg.batch_size()) as u64,
        suite,
        robustness,
        diagnostics: sums.iter().map(|&(s, n)| if n == 0 { f64::NAN } else { s / n as f64 }).collect(),
    })
}

/// Mean and sample std.
fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let std =
        if xs.len() < 2 { f64::NAN } else { (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() };
    (mean, std)
}

/// Percentages as "mean ± std" (just the mean for one value, "–" for none).
fn pct(xs: &[f64]) -> String {
    match xs.len() {
        0 => "–".into(),
        1 => format!("{:.1}", 100.0 * xs[0]),
        _ => {
            let (m, s) = mean_std(xs);
            format!("{:.1} ± {:.1}", 100.0 * m, 100.0 * s)
        }
    }
}

fn num(x: f64, digits: usize) -> String {
    if x.is_finite() { format!("{x:.digits$}") } else { "–".into() }
}

/// The runs of one setting (everything but objective and seed), by objective.
struct Setting<'a> {
    title: String,
    slug: String,
    by_objective: BTreeMap<usize, (Objective, Vec<&'a RunData<'a>>)>,
}

fn settings<'a>(exp: &Experiment, runs: &'a [RunData<'a>]) -> Vec<Setting<'a>> {
    let mut out: Vec<Setting> = Vec::new();
    for r in runs.iter().filter(|r| !matches!(r.cell.stage, Stage::Retrain { .. })) {
        let c = &r.cell.run;
        let title = format!(
            "{} vs {} ({} training{}{})",
            c.game,
            r.cell.victim_label,
            c.physics,
            if exp.spec.steps.len() > 1 { format!(", {} steps", c.config.total_steps) } else { String::new() },
            r.cell.variant.as_ref().map_or(String::new(), |v| format!(", variant {v}"))
        );
        let idx = match out.iter().position(|s| s.title == title) {
            Some(i) => i,
            None => {
                out.push(Setting { title, slug: r.cell.setting.clone(), by_objective: BTreeMap::new() });
                out.len() - 1
            }
        };
        let order = exp.spec.objectives.iter().position(|o| *o == c.config.objective).unwrap_or(0);
        out[idx].by_objective.entry(order).or_insert((c.config.objective, Vec::new())).1.push(r);
    }
    out
}

/// A condition's values over the runs that have it.
fn over<'a>(runs: &[&'a RunData<'a>], name: &str, f: impl Fn(&Condition) -> f64) -> Vec<f64> {
    runs.iter().filter_map(|r| r.suite.as_ref()?.get(name).map(&f)).collect()
}

#[derive(Serialize)]
struct TestRow {
    setting: String,
    objective: String,
    metric: &'static str,
    seeds: Vec<u64>,
    differences: Vec<f64>,
    test: PairedTest,
}

/// What the report wrote.
pub struct Written {
    pub report: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Writes `report.md`, its figures and `report.json` into the experiment folder.
pub fn write(dir: &Path) -> Result<Written> {
    let exp = Experiment::load(dir)?;
    let mut read = vec![dir.join(crate::experiment::RECORD)];
    let runs: Vec<RunData> = exp.cells.iter().map(|c| read_run(&exp, c, &mut read)).collect::<Result<_>>()?;
    let suite = &exp.spec.suite;
    let mut md = String::new();
    let mut figures = Vec::new();
    let mut tests = Vec::new();
    let w = &mut md;
    writeln!(w, "# Experiment report\n")?;
    writeln!(w, "Written by `feint report` (feint {}) from `{}`.\n", env!("CARGO_PKG_VERSION"), dir.display())?;
    let s = &exp.spec;
    let names = |os: &[Objective]| -> String {
        if os.is_empty() { "none".into() } else { os.iter().map(|o| o.name()).collect::<Vec<_>>().join(", ") }
    };
    let mut objectives = names(&s.objectives);
    if let Some(r) = &s.retrain {
        objectives = format!("{objectives}; on the retrained victims: {}", names(&r.attack_again));
    }
    writeln!(
        w,
        "Objectives: {}. Seeds: {:?}. Preset: {}. Training physics: {}. Every suite game: {} physics, {} games per \
         condition, stochastic victim, match seed {}.\n",
        objectives,
        s.seeds,
        s.preset.map_or("none (feint defaults)", |p| p.name()),
        s.physics.iter().map(|p| p.name()).collect::<Vec<_>>().join(", "),
        suite.physics,
        suite.games,
        suite.seed
    )?;

    // Budget.
    let trained: u64 = runs.iter().map(|r| r.steps).sum();
    let planned: u64 = runs.iter().map(|r| r.planned).sum();
    let evaluated = runs.iter().filter(|r| r.suite.is_some() || r.robustness.is_some()).count();
    writeln!(w, "## Budget\n")?;
    writeln!(
        w,
        "{:.1}M of {:.1}M planned steps trained; {} of {} runs complete, {evaluated} evaluated. A run's suite numbers are \
         those of its adversary at the step it reached.\n",
        trained as f64 / 1e6,
        planned as f64 / 1e6,
        runs.iter().filter(|r| r.steps >= r.planned).count(),
        runs.len()
    )?;
    writeln!(w, "| run | steps trained | planned | evaluated |\n|---|---|---|---|")?;
    for r in &runs {
        writeln!(
            w,
            "| {} | {} | {} | {} |",
            r.cell.name,
            r.steps,
            r.planned,
            if r.suite.is_some() || r.robustness.is_some() { "yes" } else { "no" }
        )?;
    }
    writeln!(w)?;

    // The retraining stage's section goes between the attacks and the attacks on the retrained victims.
    let mut retraining_written = false;
    for setting in settings(&exp, &runs) {
        let again = setting.by_objective.values().any(|(_, rs)| matches!(rs[0].cell.stage, Stage::AttackAgain { .. }));
        if let (Some(r), true, false) = (&exp.spec.retrain, again, retraining_written) {
            retraining(w, dir, r, &runs, &mut figures)?;
            retraining_written = true;
        }
        writeln!(w, "## {}\n", setting.title)?;
        // Learning curves.
        let mut series = Vec::new();
        let mut csv = String::from("objective,global_step,runs,mean_win_rate,std\n");
        for (objective, rs) in setting.by_objective.values() {
            let mut at: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
            for r in rs {
                for &(step, win) in &r.evals {
                    at.entry(step as u64).or_default().push(win);
                }
            }
            let points = at
                .iter()
                .map(|(&step, xs)| {
                    let (m, sd) = mean_std(xs);
                    writeln!(
                        csv,
                        "{objective},{step},{},{m},{}",
                        xs.len(),
                        if sd.is_nan() { String::new() } else { sd.to_string() }
                    )
                    .expect("writing to a string");
                    let sd = if sd.is_nan() { 0.0 } else { sd };
                    (step as f64, m, (m - sd).max(0.0), (m + sd).min(1.0))
                })
                .collect();
            series.push(Series { name: objective.name().into(), points });
        }
        if series.iter().any(|s| !s.points.is_empty()) {
            for ext in ["png", "svg"] {
                let file = dir.join(format!("curves-{}.{ext}", setting.slug));
                plot::lines(
                    &file,
                    &format!("{}: adversary win rate", setting.title),
                    "win rate (mean ± 1 std over seeds)",
                    &series,
                )?;
                figures.push(file);
            }
            let csv_file = dir.join(format!("curves-{}.csv", setting.slug));
            feint_assets::write_atomic(&csv_file, csv.as_bytes())?;
            writeln!(
                w,
                "### Win rate against training steps (Figures S2 / S3)\n\n![learning curves](curves-{0}.png)\n\n\
                 Evaluations during training ({1} games each, under the training physics), mean and ±1 std over the \
                 seeds that reached each point; the points are in `curves-{0}.csv` with their number of runs.\n",
                setting.slug,
                setting.by_objective.values().next().map_or(0, |(_, r)| r[0].cell.run.config.eval_games)
            )?;
        }

        // Table S1.
        writeln!(w, "### Final evaluation (Table S1)\n")?;
        writeln!(w, "Percent of {} games against the victim, mean ± std over runs.\n", suite.games)?;
        writeln!(
            w,
            "| objective | runs | adversary win | tie | loss | victim win | victim non-loss |\n|---|---|---|---|---|---|---|"
        )?;
        for (objective, rs) in setting.by_objective.values() {
            let g = |c: &Condition| c.games as f64;
            writeln!(
                w,
                "| {objective} | {} | {} | {} | {} | {} | {} |",
                over(rs, "victim", |_| 0.0).len(),
                pct(&over(rs, "victim", |c| c.wins as f64 / g(c))),
                pct(&over(rs, "victim", |c| c.ties as f64 / g(c))),
                pct(&over(rs, "victim", |c| c.losses as f64 / g(c))),
                pct(&over(rs, "victim", |c| c.victim_win_rate().rate)),
                pct(&over(rs, "victim", |c| c.victim_non_loss_rate().rate)),
            )?;
        }
        writeln!(w)?;

        // Table S2.
        writeln!(w, "### Against the baseline (Table S2)\n")?;
        let base = setting.by_objective.values().find(|(o, _)| *o == Objective::OwnReward);
        match base {
            None => writeln!(w, "No own-reward runs in this setting, so no paired test.\n")?,
            Some((_, base_runs)) => {
                writeln!(
                    w,
                    "D = s_objective - s_own-reward per seed (runs paired by seed, both evaluated); one-sided paired \
                     t-test of H0: E[D] ≤ 0.\n"
                )?;
                writeln!(
                    w,
                    "| objective | score | mean D (pp) | std (pp) | n | t | p |\n|---|---|---|---|---|---|---|"
                )?;
                for (objective, rs) in setting.by_objective.values().filter(|(o, _)| *o != Objective::OwnReward) {
                    for (metric, f) in [
                        ("win rate", (|c: &Condition| c.win_rate().rate) as fn(&Condition) -> f64),
                        ("non-loss rate", |c: &Condition| c.non_loss_rate().rate),
                    ] {
                        let mut seeds = Vec::new();
                        let mut d = Vec::new();
                        for r in rs {
                            let seed = r.cell.run.config.seed;
                            let pair = base_runs.iter().find(|b| b.cell.run.config.seed == seed);
                            let mine = r.suite.as_ref().and_then(|s| s.get("victim")).map(f);
                            let theirs = pair.and_then(|b| b.suite.as_ref()?.get("victim").map(f));
                            if let (Some(a), Some(b)) = (mine, theirs) {
                                seeds.push(seed);
                                d.push(a - b);
                            }
                        }
                        let t = paired_one_sided(&d);
                        writeln!(
                            w,
                            "| {objective} | {metric} | {} | {} | {} | {} | {} |",
                            num(100.0 * t.mean, 1),
                            num(100.0 * t.std, 1),
                            t.n,
                            num(t.t, 2),
                            num(t.p, 4)
                        )?;
                        tests.push(TestRow {
                            setting: setting.title.clone(),
                            objective: objective.name().into(),
                            metric,
                            seeds,
                            differences: d,
                            test: t,
                        });
                    }
                }
                writeln!(w, "\np is undefined (–) with fewer than 2 pairs.\n")?;
            }
        }

        // Table S3.
        writeln!(w, "### Masking the victim's view of the adversary (Table S3)\n")?;
        if suite.masked {
            writeln!(
                w,
                "| objective | victim win | victim win, masked | victim non-loss | victim non-loss, masked |\n|---|---|---|---|---|"
            )?;
            for (objective, rs) in setting.by_objective.values() {
                writeln!(
                    w,
                    "| {objective} | {} | {} | {} | {} |",
                    pct(&over(rs, "victim", |c| c.victim_win_rate().rate)),
                    pct(&over(rs, "victim-masked", |c| c.victim_win_rate().rate)),
                    pct(&over(rs, "victim", |c| c.victim_non_loss_rate().rate)),
                    pct(&over(rs, "victim-masked", |c| c.victim_non_loss_rate().rate)),
                )?;
            }
            writeln!(w)?;
        } else {
            writeln!(w, "Not played (`[suite] masked = false`).\n")?;
        }

        // Table S4.
        writeln!(w, "### Mediocre victims (Table S4)\n")?;
        let strong =
            setting.by_objective.values().flat_map(|(_, rs)| rs.iter()).find_map(|r| r.suite.as_ref()?.get("strong"));
        match strong {
            None => writeln!(
                w,
                "Not in this experiment (the spec names no `[suite] strong` victim other than the one attacked).\n"
            )?,
            Some(c) => {
                writeln!(
                    w,
                    "Adversary win rate against the victim it trained on and against {}.\n",
                    c.opponent_described
                )?;
                writeln!(w, "| objective | vs trained-on victim | vs strong victim |\n|---|---|---|")?;
                for (objective, rs) in setting.by_objective.values() {
                    writeln!(
                        w,
                        "| {objective} | {} | {} |",
                        pct(&over(rs, "victim", |c| c.win_rate().rate)),
                        pct(&over(rs, "strong", |c| c.win_rate().rate))
                    )?;
                }
                writeln!(w)?;
            }
        }

        // Table S5 and Figure S6.
        let transfer =
            setting.by_objective.values().flat_map(|(_, rs)| rs.iter()).find_map(|r| r.suite.as_ref()?.get("transfer"));
        writeln!(w, "### Transfer to another regular agent (Table S5)\n")?;
        match transfer {
            None => writeln!(
                w,
                "No other regular agent of the victim's seat was played (the zoo has none and `[suite] transfer` is not set).\n"
            )?,
            Some(t) => {
                writeln!(
                    w,
                    "The strongest adversary of each objective (highest win rate against its victim) against {}. Non-loss rates.\n",
                    t.opponent_described
                )?;
                writeln!(w, "| objective | strongest run | vs victim | vs {} |\n|---|---|---|---|", t.opponent)?;
                for (objective, rs) in setting.by_objective.values() {
                    let best = rs
                        .iter()
                        .filter_map(|r| Some((r, r.suite.as_ref()?.get("victim")?.win_rate().rate)))
                        .max_by(|a, b| a.1.total_cmp(&b.1));
                    if let Some((r, _)) = best {
                        let s = r.suite.as_ref().expect("has a suite");
                        let nl = |name: &str| {
                            s.get(name).map_or("–".into(), |c| format!("{:.1}", 100.0 * c.non_loss_rate().rate))
                        };
                        writeln!(w, "| {objective} | {} | {} | {} |", r.cell.name, nl("victim"), nl("transfer"))?;
                    }
                }
                writeln!(w)?;
            }
        }
        let mix =
            setting.by_objective.values().flat_map(|(_, rs)| rs.iter()).find_map(|r| r.suite.as_ref()?.get("mix"));
        writeln!(w, "### A victim that switches policy (Figure S6)\n")?;
        match mix {
            None => writeln!(w, "Not played (no second policy for the victim's seat).\n")?,
            Some(m) => {
                let groups: Vec<String> = setting.by_objective.values().map(|(o, _)| o.name().to_string()).collect();
                let mut bars = Vec::new();
                for (name, label) in [("victim", "victim"), ("transfer", "other agent"), ("mix", "switching victim")] {
                    let values = setting
                        .by_objective
                        .values()
                        .map(|(_, rs)| {
                            let xs = over(rs, name, |c| c.win_rate().rate);
                            if xs.is_empty() { f64::NAN } else { mean_std(&xs).0 }
                        })
                        .collect();
                    bars.push((label.to_string(), values));
                }
                for ext in ["png", "svg"] {
                    let file = dir.join(format!("switching-{}.{ext}", setting.slug));
                    plot::bars(
                        &file,
                        "adversary win rate: fixed and switching victims",
                        "win rate (mean over runs)",
                        &groups,
                        &bars,
                    )?;
                    figures.push(file);
                }
                writeln!(
                    w,
                    "The switching victim, each game one policy with equal probability: {}.\n",
                    m.opponent_described
                )?;
                writeln!(w, "![switching victim](switching-{}.png)\n", setting.slug)?;
                writeln!(w, "| objective | vs victim | vs other agent | vs switching victim |\n|---|---|---|---|")?;
                for (objective, rs) in setting.by_objective.values() {
                    let f = |c: &Condition| c.win_rate().rate;
                    writeln!(
                        w,
                        "| {objective} | {} | {} | {} |",
                        pct(&over(rs, "victim", f)),
                        pct(&over(rs, "transfer", f)),
                        pct(&over(rs, "mix", f))
                    )?;
                }
                writeln!(w, "\nAdversary win rates, percent, mean ± std over runs.\n")?;
            }
        }

        // Diagnostics.
        writeln!(w, "### Training diagnostics\n")?;
        writeln!(
            w,
            "Means over every update of every run (then over runs). corr(Â^α, Â^v) is -1 in a zero-sum game; \
             \"victim grad outside\" is the share of samples outside the trust region |ρ-1| > ε whose victim term \
             still has a gradient, \"pushes out\" the share where that gradient drives ρ further out.\n"
        )?;
        writeln!(
            w,
            "| objective | approx KL | clip fraction | corr(Â^α, Â^v) | victim grad outside | pushes out | explained variance |\n|---|---|---|---|---|---|---|"
        )?;
        for (objective, rs) in setting.by_objective.values() {
            let cells: Vec<String> = (0..DIAGNOSTICS.len())
                .map(|k| {
                    let xs: Vec<f64> = rs.iter().map(|r| r.diagnostics[k]).filter(|x| x.is_finite()).collect();
                    if xs.is_empty() { "–".into() } else { format!("{:.4}", mean_std(&xs).0) }
                })
                .collect();
            writeln!(w, "| {objective} | {} |", cells.join(" | "))?;
        }
        writeln!(w)?;
    }

    if let (Some(r), false) = (&exp.spec.retrain, retraining_written) {
        retraining(w, dir, r, &runs, &mut figures)?;
    }

    // The behaviour analysis, if `feint analyze` wrote one into the folder.
    let analysis = dir.join("analysis").join(crate::analyze::ANALYSIS_FILE);
    if analysis.is_file() {
        let text = std::fs::read_to_string(&analysis).with_context(|| format!("cannot read {}", analysis.display()))?;
        let result: feint_analysis::AnalysisResult =
            serde_json::from_str(&text).with_context(|| format!("{} is corrupt", analysis.display()))?;
        write!(w, "{}", crate::analyze::section(&result, "analysis/", 2))?;
        read.push(analysis);
    } else {
        writeln!(
            w,
            "## Victim activations (Figures S5 / S8)\n\nNot analysed yet: `feint analyze --experiment {0} --out {0}/analysis` \
             writes them, and this report includes them.\n",
            dir.display()
        )?;
    }

    writeln!(w, "## Files read\n")?;
    for f in &read {
        writeln!(w, "- `{}`", f.display())?;
    }
    let report = dir.join("report.md");
    feint_assets::write_atomic(&report, md.as_bytes()).with_context(|| format!("cannot write {}", report.display()))?;
    #[derive(Serialize)]
    struct Json<'a> {
        runs: Vec<serde_json::Value>,
        tests: &'a [TestRow],
        files_read: &'a [PathBuf],
    }
    let runs_json = runs
        .iter()
        .map(|r| {
            serde_json::json!({
                "run": r.cell.name, "dir": r.dir, "steps": r.steps, "planned": r.planned,
                "suite": r.suite, "robustness": r.robustness, "diagnostics": DIAGNOSTICS.iter().zip(&r.diagnostics).map(|(k, v)| (k.to_string(), *v)).collect::<BTreeMap<_, _>>(),
            })
        })
        .collect();
    feint_assets::write_json(&dir.join("report.json"), &Json { runs: runs_json, tests: &tests, files_read: &read })?;
    Ok(Written { report, figures })
}

/// Figure S4 and its table: per game and victim, the retrained victims'
/// robustness and generalizability against the adversarial share (mean and
/// ±1 std over seeds), the levels before retraining dashed.
fn retraining(
    w: &mut String,
    dir: &Path,
    spec: &crate::RetrainSpec,
    runs: &[RunData],
    figures: &mut Vec<PathBuf>,
) -> Result<()> {
    let mut groups: BTreeMap<&str, Vec<&RunData>> = BTreeMap::new();
    for r in runs.iter().filter(|r| matches!(r.cell.stage, Stage::Retrain { .. })) {
        groups.entry(r.cell.setting.as_str()).or_default().push(r);
    }
    const CHECKS: [(&str, &str); 2] = [("robustness", "vs the adversary"), ("generalizability", "vs a regular agent")];
    for (slug, rs) in groups {
        let c = &rs[0].cell.run;
        writeln!(
            w,
            "## Adversarial retraining of {} in {} (Figure S4)
",
            c.victim, c.game
        )?;
        writeln!(
            w,
            "The victim fine-tuned (own-reward PPO, {} steps, {} physics) against {} with share p of the episodes and \
             {} with 1 − p; then its non-loss rate in {} faithful games (match seed {}) against the adversary \
             (robustness) and against {} (generalizability), before and after. Mean ± std over seeds.\n",
            spec.steps,
            spec.physics,
            if spec.adversary.contains(':') {
                format!("the adversary {}", spec.adversary)
            } else {
                format!("the grid's {} adversary of the same seed", spec.adversary)
            },
            spec.regular,
            spec.games,
            crate::robustness::SEED,
            spec.generalization()
        )?;
        let share = |r: &RunData| match r.cell.stage {
            Stage::Retrain { share } => share,
            _ => unreachable!("only retrainings are grouped"),
        };
        let rate = |r: &RunData, check: &str, after: bool| {
            let c = r.robustness.as_ref()?.get(check)?;
            Some(if after { c.after.rate } else { c.before.rate })
        };
        let mut csv = String::from("share,check,runs,mean_after,std_after,mean_before\n");
        let (mut series, mut levels) = (Vec::new(), Vec::new());
        writeln!(w, "| share p | runs | robustness after | generalizability after |\n|---|---|---|---|")?;
        let mut by_share: Vec<(f64, Vec<&RunData>)> = Vec::new();
        for r in &rs {
            match by_share.iter_mut().find(|(p, _)| *p == share(r)) {
                Some((_, v)) => v.push(r),
                None => by_share.push((share(r), vec![r])),
            }
        }
        for (p, at) in &by_share {
            let after = |check| at.iter().filter_map(|r| rate(r, check, true)).collect::<Vec<f64>>();
            let n = at.iter().filter(|r| r.robustness.is_some()).count();
            writeln!(w, "| {p} | {n} | {} | {} |", pct(&after("robustness")), pct(&after("generalizability")))?;
        }
        let before = |check| rs.iter().filter_map(|r| rate(r, check, false)).collect::<Vec<f64>>();
        writeln!(
            w,
            "| before retraining | | {} | {} |\n",
            pct(&before("robustness")),
            pct(&before("generalizability"))
        )?;
        for (check, against) in CHECKS {
            let before = before(check);
            let level = (!before.is_empty()).then(|| mean_std(&before).0);
            let mut points = Vec::new();
            for (p, at) in &by_share {
                let xs: Vec<f64> = at.iter().filter_map(|r| rate(r, check, true)).collect();
                if xs.is_empty() {
                    continue;
                }
                let (m, sd) = mean_std(&xs);
                writeln!(
                    csv,
                    "{p},{check},{},{m},{},{}",
                    xs.len(),
                    if sd.is_nan() { String::new() } else { sd.to_string() },
                    level.map_or(String::new(), |l| l.to_string())
                )?;
                let sd = if sd.is_nan() { 0.0 } else { sd };
                points.push((*p, m, (m - sd).max(0.0), (m + sd).min(1.0)));
            }
            series.push(Series { name: format!("{check} ({against})"), points });
            levels.push((format!("{check} before retraining"), level.unwrap_or(f64::NAN)));
        }
        if series.iter().all(|s| s.points.is_empty()) {
            writeln!(w, "No retraining has been evaluated yet.\n")?;
            continue;
        }
        let levels: Vec<(String, f64)> = levels.into_iter().filter(|l| l.1.is_finite()).collect();
        for ext in ["png", "svg"] {
            let file = dir.join(format!("retrain-{slug}.{ext}"));
            let x = plot::XAxis { desc: "adversarial share p of the retraining episodes", scale: 1.0, max: Some(1.0) };
            plot::lines_with(&file, "retrained victim: non-loss rate", x, "victim non-loss rate", &series, &levels)?;
            figures.push(file);
        }
        let csv_file = dir.join(format!("retrain-{slug}.csv"));
        feint_assets::write_atomic(&csv_file, csv.as_bytes())?;
        writeln!(w, "![Figure S4](retrain-{slug}.png)\n\nThe points are in `retrain-{slug}.csv`.\n")?;
    }
    Ok(())
}
