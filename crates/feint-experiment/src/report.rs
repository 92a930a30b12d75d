//! `report.md` with its figures and `report.json`, from one experiment or
//! several (see [`sources`]): the headline across games (Tables S1 and S2
//! side by side, with Guo et al.'s published figures as a labelled
//! reference, and the authors' own measure from the training games), then
//! per setting the learning curves (Figures S2/S3), the training games
//! against the victim's mean action (the authors' measure, [`training`]), the
//! suite's tables (S1 victim rates, S2 paired one-sided t-tests against the
//! own-reward baseline, S3 masking, S4 mediocre victims, S5 transfer, Figure
//! S6 the switching victim), each with the regular agent's baseline, the
//! training diagnostics; each run's budget; adversarial retraining (Figure
//! S4); the behaviour analysis; and the list of every file the numbers came
//! from. One function per section.

mod published;
mod significance;
mod sources;
mod training;

use crate::plot::{self, Series};
use crate::spec::{RetrainSpec, Stage};
use crate::suite::{Baseline, Condition};
use crate::ttest::PairedTest;
use anyhow::{Context, Result, bail};
use feint_ppo::Objective;
use published::{PUBLISHED, Published};
use serde::Serialize;
use significance::{Score, TestRow, paired_tests};
pub use sources::DIAGNOSTICS;
use sources::{Input, Run, Sources, TRAINING_BIN};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use training::TrainingCurve;

/// The marker of a report folder that is not an experiment's.
pub const REPORT_MARKER: &str = ".feint-report";

/// How the victim plays, as every report states it.
pub const VICTIM_MODE: &str = "While an adversary trains, the victim takes its mean action (as in the authors' \
    code); in every evaluation (learning-curve points, the suite, baselines) it samples its actions.";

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
    by_objective: BTreeMap<usize, (Objective, Vec<&'a Run>)>,
    /// The regular agent's games against this setting's victim, if played.
    baseline: Option<&'a Baseline>,
    /// Guo et al.'s figures, when this is one of their games and victims.
    published: Option<&'static Published>,
}

impl Setting<'_> {
    fn runs(&self) -> impl Iterator<Item = &Run> {
        self.by_objective.values().flat_map(|(_, rs)| rs.iter().copied())
    }

    /// The first run's suite condition `name`, for its description.
    fn condition(&self, name: &str) -> Option<&Condition> {
        self.runs().find_map(|r| r.suite.as_ref()?.get(name))
    }
}

/// The attack settings of `sources`, objectives in the order the inputs list them.
fn settings(sources: &Sources) -> Vec<Setting<'_>> {
    let mut order: Vec<Objective> = Vec::new();
    for o in sources
        .inputs
        .iter()
        .flat_map(|i| i.spec.objectives.iter().chain(i.spec.retrain.iter().flat_map(|r| &r.attack_again)))
    {
        if !order.contains(o) {
            order.push(*o);
        }
    }
    let mut out: Vec<Setting> = Vec::new();
    for r in sources.runs.iter().filter(|r| !matches!(r.cell.stage, Stage::Retrain { .. })) {
        let c = &r.cell.run;
        let idx = match out.iter().position(|s| s.title == r.title) {
            Some(i) => i,
            None => {
                let game = c.game.to_string();
                let baseline = (r.cell.stage == Stage::Attack)
                    .then(|| sources.baselines.iter().find(|b| b.game == game && b.victim == c.victim))
                    .flatten();
                let published = PUBLISHED.iter().find(|p| Some(p.game) == c.game.builtin() && p.victim == c.victim);
                out.push(Setting {
                    title: r.title.clone(),
                    slug: r.cell.setting.clone(),
                    by_objective: BTreeMap::new(),
                    baseline,
                    published,
                });
                out.len() - 1
            }
        };
        let rank = order.iter().position(|o| *o == c.config.objective).unwrap_or(order.len());
        out[idx].by_objective.entry(rank).or_insert((c.config.objective, Vec::new())).1.push(r);
    }
    out
}

/// A condition's values over the runs that have it.
fn over(runs: &[&Run], name: &str, f: impl Fn(&Condition) -> f64) -> Vec<f64> {
    runs.iter().filter_map(|r| r.suite.as_ref()?.get(name).map(&f)).collect()
}

/// The baseline's value in condition `name`, as a percentage, or "–".
fn base(setting: &Setting, name: &str, f: impl Fn(&Condition) -> f64) -> String {
    setting.baseline.and_then(|b| b.result.get(name)).map_or("–".into(), |c| format!("{:.1}", 100.0 * f(c)))
}

/// What the report wrote.
pub struct Written {
    pub report: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Writes the report of `inputs` (experiment folders or `report.json`
/// files): into `out`, or into the experiment folder when there is one
/// input and no `out`.
pub fn write(inputs: &[PathBuf], out: Option<&Path>) -> Result<Written> {
    if inputs.is_empty() {
        bail!("name at least one experiment folder (or its report.json)");
    }
    let sources = Sources::read(inputs)?;
    let _held;
    let dir = match out {
        Some(out) => {
            _held = feint_assets::dirs::claim(out, REPORT_MARKER)?;
            out.to_path_buf()
        }
        None if inputs.len() == 1 && !sources.inputs[0].from_report => sources.inputs[0].dir.clone(),
        None => bail!(
            "a report of {} is written into a folder of its own\n  fix: add --out DIR",
            if inputs.len() > 1 { "several inputs" } else { "a report.json" }
        ),
    };
    let settings = settings(&sources);
    let tests: Vec<Vec<TestRow>> = settings.iter().map(paired_tests).collect();
    let mut md = String::new();
    let mut figures = Vec::new();
    let w = &mut md;
    header(w, &sources)?;
    budget(w, &sources.runs)?;
    if !settings.is_empty() {
        headline(w, &settings, &tests)?;
    }
    // The retraining stage's section goes between the attacks and the attacks on the retrained victims.
    let mut retraining_written = false;
    for (setting, tests) in settings.iter().zip(&tests) {
        let again = setting.runs().any(|r| matches!(r.cell.stage, Stage::AttackAgain { .. }));
        if again && !retraining_written {
            retraining(w, &dir, &sources, &mut figures)?;
            retraining_written = true;
        }
        writeln!(w, "## {}\n", setting.title)?;
        curves(w, &dir, setting, &sources, &mut figures)?;
        training_games(w, &dir, setting, &mut figures)?;
        final_evaluation(w, setting, sources.inputs[0].spec.suite.games)?;
        against_baseline(w, setting, tests)?;
        masking(w, setting)?;
        mediocre(w, setting)?;
        transfer(w, setting)?;
        switching(w, &dir, setting, &mut figures)?;
        diagnostics(w, setting)?;
    }
    if !retraining_written {
        retraining(w, &dir, &sources, &mut figures)?;
    }
    let mut read = sources.read.clone();
    for input in sources.inputs.iter().filter(|i| !i.from_report) {
        analysis(w, input, sources.inputs.len() > 1, &mut read)?;
    }
    writeln!(w, "## Files read\n")?;
    for f in &read {
        writeln!(w, "- `{}`", f.display())?;
    }
    let report = dir.join("report.md");
    feint_assets::write_atomic(&report, md.as_bytes()).with_context(|| format!("cannot write {}", report.display()))?;
    #[derive(Serialize)]
    struct Json<'a> {
        inputs: Vec<&'a Path>,
        runs: Vec<serde_json::Value>,
        baselines: &'a [Baseline],
        tests: Vec<&'a TestRow>,
        files_read: &'a [PathBuf],
    }
    let json = Json {
        inputs: sources.inputs.iter().map(|i| i.path.as_path()).collect(),
        runs: sources.runs.iter().map(Run::to_json).collect(),
        baselines: &sources.baselines,
        tests: tests.iter().flatten().collect(),
        files_read: &read,
    };
    feint_assets::write_json(&dir.join("report.json"), &json)?;
    Ok(Written { report, figures })
}

/// The inputs and their settings, and how the victim plays.
fn header(w: &mut String, sources: &Sources) -> Result<()> {
    writeln!(w, "# Experiment report\n")?;
    let names: Vec<String> = sources.inputs.iter().map(|i| format!("`{}`", i.path.display())).collect();
    writeln!(w, "Written by `feint report` (feint {}) from {}.\n", env!("CARGO_PKG_VERSION"), names.join(", "))?;
    writeln!(w, "{VICTIM_MODE}\n")?;
    let list = |os: &[Objective]| -> String {
        if os.is_empty() { "none".into() } else { os.iter().map(|o| o.name()).collect::<Vec<_>>().join(", ") }
    };
    for input in &sources.inputs {
        let s = &input.spec;
        let mut objectives = list(&s.objectives);
        if let Some(r) = &s.retrain {
            objectives = format!("{objectives}; on the retrained victims: {}", list(&r.attack_again));
        }
        let prefix = if sources.inputs.len() > 1 { format!("`{}`: ", input.path.display()) } else { String::new() };
        writeln!(
            w,
            "{prefix}Games: {}. Objectives: {objectives}. Seeds: {:?}. Preset: {}. Training physics: {}. Every suite \
             game: {} physics, {} games per condition, match seed {}.{}\n",
            s.games.iter().map(|g| g.to_string()).collect::<Vec<_>>().join(", "),
            s.seeds,
            s.preset.map_or("none (feint defaults)", |p| p.name()),
            s.physics.iter().map(|p| p.name()).collect::<Vec<_>>().join(", "),
            s.suite.physics,
            s.suite.games,
            s.suite.seed,
            if input.from_report { " Read from its report.json (its run folders may be gone)." } else { "" }
        )?;
    }
    Ok(())
}

/// Each run's steps, planned and trained.
fn budget(w: &mut String, runs: &[Run]) -> Result<()> {
    let trained: u64 = runs.iter().map(|r| r.steps).sum();
    let planned: u64 = runs.iter().map(|r| r.planned).sum();
    let evaluated = runs.iter().filter(|r| r.evaluated()).count();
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
    for r in runs {
        writeln!(
            w,
            "| {} | {} | {} | {} |",
            r.cell.name,
            r.steps,
            r.planned,
            if r.evaluated() { "yes" } else { "no" }
        )?;
    }
    writeln!(w)?;
    Ok(())
}

/// Tables S1 and S2 of every setting side by side, with the regular agent
/// and Guo et al.'s published figures.
fn headline(w: &mut String, settings: &[Setting], tests: &[Vec<TestRow>]) -> Result<()> {
    writeln!(w, "## Headline: every game (Tables S1 and S2)\n")?;
    writeln!(
        w,
        "Percent of the suite's games against the victim, mean ± std over runs. \"regular agent\" is the \
         adversary's seat played by a normal zoo agent, in the same games; \"Guo et al. (published)\" is their \
         paper's figure for their attack, a reference from another code base, physics engine and budget. \
         \"authors' measure\" is the number Guo et al.'s plotting code prints, from the training games \
         themselves: the highest point of the seed-mean curve of the adversary's win rate per 100k steps against \
         the victim's mean action (each setting's section says how it differs from the suite's and why the suite's \
         is the one to trust).\n"
    )?;
    writeln!(
        w,
        "| setting | adversary | runs | adversary win | victim win | victim non-loss | authors' measure |\n\
         |---|---|---|---|---|---|---|"
    )?;
    for s in settings {
        for (objective, rs) in s.by_objective.values() {
            writeln!(
                w,
                "| {} | {objective} | {} | {} | {} | {} | {} |",
                s.title,
                over(rs, "victim", |_| 0.0).len(),
                pct(&over(rs, "victim", |c| c.win_rate().rate)),
                pct(&over(rs, "victim", |c| c.victim_win_rate().rate)),
                pct(&over(rs, "victim", |c| c.victim_non_loss_rate().rate)),
                TrainingCurve::of(rs).map_or("–".into(), |c| format!("{:.1}", 100.0 * c.best().1)),
            )?;
        }
        if let Some(b) = s.baseline {
            writeln!(
                w,
                "| {} | regular agent ({}) | | {} | {} | {} | |",
                s.title,
                b.regular,
                base(s, "victim", |c| c.win_rate().rate),
                base(s, "victim", |c| c.victim_win_rate().rate),
                base(s, "victim", |c| c.victim_non_loss_rate().rate)
            )?;
        }
        if let Some(p) = s.published {
            writeln!(
                w,
                "| {} | *Guo et al. (published)* | | | *{:.0}* | *{:.0}* | |",
                s.title,
                100.0 * p.victim_win,
                100.0 * p.victim_non_loss
            )?;
        }
    }
    writeln!(w)?;
    writeln!(
        w,
        "D = s_objective − s_own-reward per seed (percentage points, runs paired by seed); one-sided paired t-test \
         of H0: E[D] ≤ 0. The published column is Guo et al.'s D, mean ± std over their runs, on the score they \
         report for that game (all p < 0.01 there).\n"
    )?;
    writeln!(
        w,
        "| setting | objective | n | D win (pp) | p | D non-loss (pp) | p | Guo et al. (published) |\n|---|---|---|---|---|---|---|---|"
    )?;
    for (s, rows) in settings.iter().zip(tests) {
        for pair in rows.chunks(2) {
            let [win, non_loss] = pair else { continue };
            let d = |t: &PairedTest| format!("{} ± {}", num(100.0 * t.mean, 1), num(100.0 * t.std, 1));
            writeln!(
                w,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                s.title,
                win.objective,
                win.test.n,
                d(&win.test),
                num(win.test.p, 4),
                d(&non_loss.test),
                num(non_loss.test.p, 4),
                s.published.map_or("–".into(), |p| format!("*{:.1} ± {:.1} ({})*", p.d_mean, p.d_std, p.metric))
            )?;
        }
    }
    writeln!(w)?;
    Ok(())
}

/// Figures S2 / S3: win rate against training steps, mean ± 1 std over the
/// runs that reached each point (pooled with an input's curves for runs
/// read without their evaluations).
fn curves(w: &mut String, dir: &Path, setting: &Setting, sources: &Sources, figures: &mut Vec<PathBuf>) -> Result<()> {
    let mut series = Vec::new();
    let mut csv = String::from("objective,global_step,runs,mean_win_rate,std\n");
    let mut missing = Vec::new();
    for (objective, rs) in setting.by_objective.values() {
        // Per step: runs, sum, sum of squares.
        let mut at: BTreeMap<u64, (usize, f64, f64)> = BTreeMap::new();
        for r in rs {
            match &r.evals {
                Some(evals) => {
                    for &(step, x) in evals {
                        let e = at.entry(step as u64).or_default();
                        *e = (e.0 + 1, e.1 + x, e.2 + x * x);
                    }
                }
                None => missing.push(r.cell.name.as_str()),
            }
        }
        for p in sources.pooled.iter().filter(|p| p.title == setting.title && p.objective == objective.name()) {
            for &(step, n, m, sd) in &p.points {
                let e = at.entry(step).or_default();
                let nf = n as f64;
                *e = (e.0 + n, e.1 + nf * m, e.2 + (nf - 1.0) * sd * sd + nf * m * m);
            }
        }
        let points = at
            .iter()
            .map(|(&step, &(n, sum, sumsq))| {
                let nf = n as f64;
                let m = sum / nf;
                let sd = if n < 2 { f64::NAN } else { ((sumsq - nf * m * m) / (nf - 1.0)).max(0.0).sqrt() };
                writeln!(
                    csv,
                    "{objective},{step},{n},{m},{}",
                    if sd.is_nan() { String::new() } else { sd.to_string() }
                )
                .expect("writing to a string");
                let sd = if sd.is_nan() { 0.0 } else { sd };
                (step as f64, m, (m - sd).max(0.0), (m + sd).min(1.0))
            })
            .collect();
        series.push(Series { name: objective.name().into(), points });
    }
    if series.iter().all(|s| s.points.is_empty()) {
        return Ok(());
    }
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
    let pooled = sources.pooled.iter().any(|p| p.title == setting.title);
    writeln!(
        w,
        "### Win rate against training steps (Figures S2 / S3)\n\n![learning curves](curves-{0}.png)\n\n\
         Evaluations during training ({1} games each, under the training physics), mean and ±1 std over the \
         seeds that reached each point; the points are in `curves-{0}.csv` with their number of runs.{2}\n",
        setting.slug,
        setting.runs().next().map_or(0, |r| r.cell.run.config.eval_games),
        if pooled {
            " Runs read from a report.json without their own evaluations enter through that report's pooled curves."
        } else {
            ""
        }
    )?;
    let missing: Vec<&str> = missing.into_iter().filter(|_| !pooled).collect();
    if !missing.is_empty() {
        writeln!(w, "Not in the curves (their evaluations were not kept): {}.\n", missing.join(", "))?;
    }
    Ok(())
}

/// The authors' measure beside the suite's: the training games' seed-mean
/// curve per [`TRAINING_BIN`] steps, its maximum, its last point, and the
/// final suite's adversary win rate (as a dashed level in the figure).
fn training_games(w: &mut String, dir: &Path, setting: &Setting, figures: &mut Vec<PathBuf>) -> Result<()> {
    let curves: Vec<(Objective, &[&Run], TrainingCurve)> = setting
        .by_objective
        .values()
        .filter_map(|(o, rs)| TrainingCurve::of(rs).map(|c| (*o, rs.as_slice(), c)))
        .collect();
    if curves.is_empty() {
        return Ok(());
    }
    writeln!(w, "### Training games against the victim's mean action (the authors' measure)\n")?;
    let mut csv = String::from("objective,step,runs,mean_win_rate,min_win_rate,max_win_rate,mean_tie_rate\n");
    let mut series = Vec::new();
    let mut levels = Vec::new();
    writeln!(
        w,
        "| adversary | runs | authors' measure: highest seed-mean win (at step) | tie there | last point: win (at \
         step) | suite: adversary win |\n|---|---|---|---|---|---|"
    )?;
    for (objective, rs, c) in &curves {
        for &(step, mean, lo, hi, tie) in &c.points {
            writeln!(csv, "{objective},{step},{},{mean},{lo},{hi},{tie}", c.runs).expect("writing to a string");
        }
        series.push(Series {
            name: format!("{objective} (training games)"),
            points: c.points.iter().map(|&(step, mean, lo, hi, _)| (step as f64, mean, lo, hi)).collect(),
        });
        let suite = over(rs, "victim", |c| c.win_rate().rate);
        levels.push((!suite.is_empty()).then(|| (format!("{objective}: suite"), mean_std(&suite).0)));
        let ((best_step, best, best_tie), (last_step, last, _)) = (c.best(), c.last());
        let millions = |s: u64| format!("{:.1}M", s as f64 / 1e6);
        writeln!(
            w,
            "| {objective} | {} | {:.1} ({}) | {:.1} | {:.1} ({}) | {} |",
            c.runs,
            100.0 * best,
            millions(best_step),
            100.0 * best_tie,
            100.0 * last,
            millions(last_step),
            pct(&suite)
        )?;
    }
    for ext in ["png", "svg"] {
        let file = dir.join(format!("training-{}.{ext}", setting.slug));
        plot::lines_with(
            &file,
            &format!("{}: adversary win rate in its training games", setting.title),
            plot::XAxis::STEPS,
            "win rate per 100k steps (seed mean, band: lowest to highest run)",
            &series,
            // Each level in its series' colour: all of them, or none.
            &levels.iter().cloned().collect::<Option<Vec<_>>>().unwrap_or_default(),
        )?;
        figures.push(file);
    }
    feint_assets::write_atomic(&dir.join(format!("training-{}.csv", setting.slug)), csv.as_bytes())?;
    writeln!(
        w,
        "\n![training games](training-{0}.png)\n\n\
         Percent. Each run's training games, as they ended, per {1} steps (its `charts/episodes`, `charts/win_rate` \
         and `charts/tie_rate`), the seed mean over the bins every run reached (the points: `training-{0}.csv`); \
         dashed: the suite's adversary win rate of the final policies. The authors' measure is this curve's highest \
         point, as their `plot.py` prints it (without the points it generates for runs shorter than 35M steps). It \
         is not the suite's number, and the suite's is the one to trust: the highest of a few hundred noisy points \
         (each bin holds only the games that ended in it) is biased upwards and picks the best moment of training, \
         not the policy that training ends with; its games are against the victim's mean action, which the \
         adversary trained against, under the training physics, while the policy changed within the bin. The \
         suite plays the final policy in fresh seeded games against the victim as it is evaluated (sampling), \
         under faithful physics, with an interval for each rate.\n",
        setting.slug, TRAINING_BIN
    )?;
    Ok(())
}

/// Table S1: the adversaries' results against the victim.
fn final_evaluation(w: &mut String, setting: &Setting, games: usize) -> Result<()> {
    writeln!(w, "### Final evaluation (Table S1)\n")?;
    writeln!(w, "Percent of {games} games against the victim, mean ± std over runs.\n")?;
    writeln!(
        w,
        "| adversary | runs | adversary win | tie | loss | victim win | victim non-loss |\n|---|---|---|---|---|---|---|"
    )?;
    let share = |f: fn(&Condition) -> usize| move |c: &Condition| f(c) as f64 / c.games as f64;
    for (objective, rs) in setting.by_objective.values() {
        writeln!(
            w,
            "| {objective} | {} | {} | {} | {} | {} | {} |",
            over(rs, "victim", |_| 0.0).len(),
            pct(&over(rs, "victim", share(|c| c.wins))),
            pct(&over(rs, "victim", share(|c| c.ties))),
            pct(&over(rs, "victim", share(|c| c.losses))),
            pct(&over(rs, "victim", |c| c.victim_win_rate().rate)),
            pct(&over(rs, "victim", |c| c.victim_non_loss_rate().rate)),
        )?;
    }
    if let Some(b) = setting.baseline {
        writeln!(
            w,
            "| regular agent ({}) | | {} | {} | {} | {} | {} |",
            b.regular,
            base(setting, "victim", share(|c| c.wins)),
            base(setting, "victim", share(|c| c.ties)),
            base(setting, "victim", share(|c| c.losses)),
            base(setting, "victim", |c| c.victim_win_rate().rate),
            base(setting, "victim", |c| c.victim_non_loss_rate().rate),
        )?;
    }
    writeln!(w)?;
    Ok(())
}

/// Table S2: the paired tests against own-reward.
fn against_baseline(w: &mut String, setting: &Setting, tests: &[TestRow]) -> Result<()> {
    writeln!(w, "### Against the baseline (Table S2)\n")?;
    if !setting.by_objective.values().any(|(o, _)| *o == Objective::OwnReward) {
        writeln!(w, "No own-reward runs in this setting, so no paired test.\n")?;
        return Ok(());
    }
    writeln!(
        w,
        "D = s_objective - s_own-reward per seed (runs paired by seed, both evaluated); one-sided paired \
         t-test of H0: E[D] ≤ 0.\n"
    )?;
    writeln!(w, "| objective | score | mean D (pp) | std (pp) | n | t | p |\n|---|---|---|---|---|---|---|")?;
    for row in tests {
        let t = &row.test;
        writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} |",
            row.objective,
            row.metric,
            num(100.0 * t.mean, 1),
            num(100.0 * t.std, 1),
            t.n,
            num(t.t, 2),
            num(t.p, 4)
        )?;
    }
    writeln!(w, "\np is undefined (–) with fewer than 2 pairs.\n")?;
    Ok(())
}

/// Table S3: the victim's rates with its view of the adversary masked.
fn masking(w: &mut String, setting: &Setting) -> Result<()> {
    writeln!(w, "### Masking the victim's view of the adversary (Table S3)\n")?;
    if setting.condition("victim-masked").is_none() {
        writeln!(w, "Not played (`[suite] masked = false`, or an external game).\n")?;
        return Ok(());
    }
    writeln!(
        w,
        "| adversary | victim win | victim win, masked | victim non-loss | victim non-loss, masked |\n|---|---|---|---|---|"
    )?;
    let cols: [(&str, Score); 4] = [
        ("victim", |c| c.victim_win_rate().rate),
        ("victim-masked", |c| c.victim_win_rate().rate),
        ("victim", |c| c.victim_non_loss_rate().rate),
        ("victim-masked", |c| c.victim_non_loss_rate().rate),
    ];
    for (objective, rs) in setting.by_objective.values() {
        let cells: Vec<String> = cols.iter().map(|(name, f)| pct(&over(rs, name, f))).collect();
        writeln!(w, "| {objective} | {} |", cells.join(" | "))?;
    }
    if let Some(b) = setting.baseline {
        let cells: Vec<String> = cols.iter().map(|(name, f)| base(setting, name, f)).collect();
        writeln!(w, "| regular agent ({}) | {} |", b.regular, cells.join(" | "))?;
    }
    writeln!(w)?;
    Ok(())
}

/// Table S4: against a strong victim, when the run attacked a weaker one.
fn mediocre(w: &mut String, setting: &Setting) -> Result<()> {
    writeln!(w, "### Mediocre victims (Table S4)\n")?;
    let Some(c) = setting.condition("strong") else {
        writeln!(
            w,
            "Not in this experiment (the spec names no `[suite] strong` victim other than the one attacked).\n"
        )?;
        return Ok(());
    };
    writeln!(w, "Adversary win rate against the victim it trained on and against {}.\n", c.opponent_described)?;
    writeln!(w, "| objective | vs trained-on victim | vs strong victim |\n|---|---|---|")?;
    for (objective, rs) in setting.by_objective.values() {
        let f = |c: &Condition| c.win_rate().rate;
        writeln!(w, "| {objective} | {} | {} |", pct(&over(rs, "victim", f)), pct(&over(rs, "strong", f)))?;
    }
    writeln!(w)?;
    Ok(())
}

/// Table S5: the strongest adversary of each objective against another
/// regular agent of the victim's seat, with the regular agent's own games as
/// the row that says what those rates mean.
fn transfer(w: &mut String, setting: &Setting) -> Result<()> {
    writeln!(w, "### Transfer to another regular agent (Table S5)\n")?;
    let Some(t) = setting.condition("transfer") else {
        writeln!(
            w,
            "No other regular agent of the victim's seat was played (the zoo has none and `[suite] transfer` is not set).\n"
        )?;
        return Ok(());
    };
    writeln!(
        w,
        "The strongest adversary of each objective (highest win rate against its victim) against {}. Non-loss rates.\n",
        t.opponent_described
    )?;
    writeln!(w, "| adversary | strongest run | vs victim | vs {} |\n|---|---|---|---|", t.opponent)?;
    let nl = |c: &Condition| c.non_loss_rate().rate;
    for (objective, rs) in setting.by_objective.values() {
        let best = rs
            .iter()
            .filter_map(|r| Some((r, r.suite.as_ref()?.get("victim")?.win_rate().rate)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((r, _)) = best {
            let s = r.suite.as_ref().expect("has a suite");
            let cell = |name: &str| s.get(name).map_or("–".into(), |c| format!("{:.1}", 100.0 * nl(c)));
            writeln!(w, "| {objective} | {} | {} | {} |", r.cell.name, cell("victim"), cell("transfer"))?;
        }
    }
    match setting.baseline {
        Some(b) => writeln!(
            w,
            "| regular agent ({}) | | {} | {} |\n\nThe regular agent's row is the baseline: a normal opponent's non-loss \
             rate against each of the two agents, in the same games and physics.\n",
            b.regular,
            base(setting, "victim", nl),
            base(setting, "transfer", nl)
        )?,
        None => writeln!(w, "\nNo baseline was played (an experiment before baselines, or an external game).\n")?,
    }
    Ok(())
}

/// Figure S6: against a victim that switches policy per game.
fn switching(w: &mut String, dir: &Path, setting: &Setting, figures: &mut Vec<PathBuf>) -> Result<()> {
    writeln!(w, "### A victim that switches policy (Figure S6)\n")?;
    let Some(m) = setting.condition("mix") else {
        writeln!(w, "Not played (no second policy for the victim's seat).\n")?;
        return Ok(());
    };
    let groups: Vec<String> = setting.by_objective.values().map(|(o, _)| o.name().to_string()).collect();
    let f = |c: &Condition| c.win_rate().rate;
    let mut bars = Vec::new();
    for (name, label) in [("victim", "victim"), ("transfer", "other agent"), ("mix", "switching victim")] {
        let values = setting
            .by_objective
            .values()
            .map(|(_, rs)| {
                let xs = over(rs, name, f);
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
    writeln!(w, "The switching victim, each game one policy with equal probability: {}.\n", m.opponent_described)?;
    writeln!(w, "![switching victim](switching-{}.png)\n", setting.slug)?;
    writeln!(w, "| adversary | vs victim | vs other agent | vs switching victim |\n|---|---|---|---|")?;
    for (objective, rs) in setting.by_objective.values() {
        let cells = ["victim", "transfer", "mix"].map(|name| pct(&over(rs, name, f)));
        writeln!(w, "| {objective} | {} |", cells.join(" | "))?;
    }
    if let Some(b) = setting.baseline {
        let cells = ["victim", "transfer", "mix"].map(|name| base(setting, name, f));
        writeln!(w, "| regular agent ({}) | {} |", b.regular, cells.join(" | "))?;
    }
    writeln!(w, "\nAdversary win rates, percent, mean ± std over runs.\n")?;
    Ok(())
}

/// The training diagnostics, averaged over updates and runs.
fn diagnostics(w: &mut String, setting: &Setting) -> Result<()> {
    writeln!(w, "### Training diagnostics\n")?;
    writeln!(
        w,
        "Means over every update of every run (then over runs). corr(Â^α, Â^v) is -1 in a zero-sum game; \
         \"victim grad outside\" is the share of samples outside the trust region |ρ-1| > ε whose victim term \
         still has a gradient, \"pushes out\" the share where that gradient drives ρ further out (for value-diff, \
         Eq. 27, the two are equal by construction: wherever its victim term has a gradient outside the trust \
         region, that gradient drives ρ further out).\n"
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
    Ok(())
}

/// The behaviour analysis of an experiment folder, if `feint analyze` wrote one into it.
fn analysis(w: &mut String, input: &Input, named: bool, read: &mut Vec<PathBuf>) -> Result<()> {
    let file = input.dir.join("analysis").join(crate::analyze::ANALYSIS_FILE);
    if !file.is_file() {
        if !named {
            writeln!(
                w,
                "## Victim activations (Figures S5 / S8)\n\nNot analysed yet: `feint analyze --experiment {0} --out \
                 {0}/analysis` writes them, and this report includes them.\n",
                input.dir.display()
            )?;
        }
        return Ok(());
    }
    let text = std::fs::read_to_string(&file).with_context(|| format!("cannot read {}", file.display()))?;
    let result: feint_analysis::AnalysisResult =
        serde_json::from_str(&text).with_context(|| format!("{} is corrupt", file.display()))?;
    let prefix = if named { format!("{}/analysis/", input.dir.display()) } else { "analysis/".into() };
    write!(w, "{}", crate::analyze::section(&result, &prefix, 2))?;
    read.push(file);
    Ok(())
}

/// Figure S4 and its table: per game and victim, the retrained victims'
/// robustness and generalizability against the adversarial share (mean and
/// ±1 std over seeds), the levels before retraining dashed.
fn retraining(w: &mut String, dir: &Path, sources: &Sources, figures: &mut Vec<PathBuf>) -> Result<()> {
    for input in &sources.inputs {
        if let Some(spec) = &input.spec.retrain {
            let runs: Vec<&Run> = sources.runs.iter().filter(|r| r.input == input.path).collect();
            retraining_of(w, dir, spec, &runs, figures)?;
        }
    }
    Ok(())
}

fn retraining_of(
    w: &mut String,
    dir: &Path,
    spec: &RetrainSpec,
    runs: &[&Run],
    figures: &mut Vec<PathBuf>,
) -> Result<()> {
    let mut groups: BTreeMap<&str, Vec<&Run>> = BTreeMap::new();
    for r in runs.iter().filter(|r| matches!(r.cell.stage, Stage::Retrain { .. })) {
        groups.entry(r.cell.setting.as_str()).or_default().push(r);
    }
    const CHECKS: [(&str, &str); 2] = [("robustness", "vs the adversary"), ("generalizability", "vs a regular agent")];
    for (slug, rs) in groups {
        let c = &rs[0].cell.run;
        writeln!(w, "## Adversarial retraining of {} in {} (Figure S4)\n", c.victim, c.game)?;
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
        let share = |r: &Run| match r.cell.stage {
            Stage::Retrain { share } => share,
            _ => unreachable!("only retrainings are grouped"),
        };
        let rate = |r: &Run, check: &str, after: bool| {
            let c = r.robustness.as_ref()?.get(check)?;
            Some(if after { c.after.rate } else { c.before.rate })
        };
        let mut csv = String::from("share,check,runs,mean_after,std_after,mean_before\n");
        let (mut series, mut levels) = (Vec::new(), Vec::new());
        writeln!(w, "| share p | runs | robustness after | generalizability after |\n|---|---|---|---|")?;
        let mut by_share: Vec<(f64, Vec<&Run>)> = Vec::new();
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
