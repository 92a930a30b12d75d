//! A behaviour-analysis folder (`feint analyze`): the victim's activations
//! against each opponent (`activations.safetensors`), the mixtures'
//! likelihoods (`likelihoods.csv`, Figure S5: one panel per opponent the
//! mixture was fitted on), the t-SNE picture (`tsne.csv`, Figure S8),
//! `analysis.json` with every number and `analysis.md`, the section
//! `feint report` also includes when an experiment folder holds an
//! `analysis/` folder. The opponents come from an explicit list or from an
//! experiment folder's finished runs ([`from_experiment`]).

use crate::experiment::Experiment;
use crate::job::RunState;
use crate::plot::{self, Panel};
use anyhow::{Context, Result, bail};
use feint_analysis::Recording;
use feint_analysis::analysis::{self, AnalysisConfig, AnalysisResult, Opponent};
use feint_analysis::tsne::TsneConfig;
use feint_assets::Assets;
use feint_assets::dirs;
use feint_games::GameKind;
use feint_ppo::Objective;
use feint_rollout::players::PlayerSpec;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The step bands `figure-s8-steps.png` colours.
const STEP_BANDS: [u32; 6] = [0, 25, 50, 100, 200, u32::MAX];

/// Marks a folder `feint analyze` made.
pub const ANALYSIS_MARKER: &str = ".feint-analysis";
pub const ANALYSIS_FILE: &str = "analysis.json";
pub const ACTIVATIONS_FILE: &str = "activations.safetensors";

/// The opponents an experiment folder offers.
#[derive(Debug, Clone)]
pub struct FromExperiment {
    pub game: GameKind,
    pub victim: PlayerSpec,
    pub victim_seat: usize,
    /// Each finished and evaluated run as `OBJECTIVE.sSEED` → `run:DIR`.
    pub runs: Vec<Opponent>,
    /// The first own-reward run among them (Gleave et al.'s baseline).
    pub baseline: Option<String>,
    /// Runs left out and why (still training, not evaluated).
    pub skipped: Vec<(String, String)>,
}

/// The finished, evaluated runs of the experiment in `dir` (of `seeds`
/// only, if given); a run still training or not yet evaluated is skipped
/// and named in [`FromExperiment::skipped`]. Reads the folder, writes nothing.
pub fn from_experiment(dir: &Path, seeds: &[u64]) -> Result<FromExperiment> {
    let exp = Experiment::load(dir)?;
    let status = exp.status()?;
    let games = exp.spec.games.clone();
    let victims = exp.spec.victims_of(&games[0]);
    if games.len() != 1 || victims.len() != 1 || exp.cells.iter().any(|c| c.run.trained_seat.is_some()) {
        bail!(
            "{} holds several games, victims or seats; an analysis is of one victim\n  fix: list the opponents \
             yourself with --game, --victim and --opponent LABEL=run:DIR",
            dir.display()
        );
    }
    let Some(game) = games[0].builtin() else {
        bail!(
            "{} is an experiment on the external game {}; the analysis records zoo victims of the built-in games",
            dir.display(),
            games[0]
        );
    };
    let victim: PlayerSpec = victims[0].parse()?;
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    for (cell, st) in exp.cells.iter().zip(&status) {
        let cfg = &cell.run.config;
        if !seeds.is_empty() && !seeds.contains(&cfg.seed) {
            continue;
        }
        let label = format!("{}.s{}", cfg.objective, cfg.seed);
        let why = match st.training {
            RunState::New => Some("not started".to_string()),
            RunState::Partial { update, of } => Some(format!("still training (update {update} of {of})")),
            RunState::Complete if !st.evaluated => Some("trained, not yet evaluated".to_string()),
            RunState::Complete => None,
        };
        match why {
            Some(why) => skipped.push((label, why)),
            None => runs.push(Opponent { label, spec: PlayerSpec::Run { dir: exp.run_dir(cell), transfer: false } }),
        }
    }
    let baseline =
        runs.iter().find(|o| o.label.starts_with(&format!("{}.s", Objective::OwnReward))).map(|o| o.label.clone());
    Ok(FromExperiment { game, victim, victim_seat: game.victim_seat(), runs, baseline, skipped })
}

/// Where the activations come from.
pub enum Source<'a> {
    /// Play the games (with these assets) and record them.
    Play(&'a Assets),
    /// Reuse an earlier analysis folder's recording and match results: refit and redraw only.
    Earlier(&'a Path),
}

/// The recording and match results of the analysis folder `dir`.
pub fn read_earlier(dir: &Path) -> Result<(Recording, AnalysisResult)> {
    let file = dir.join(ANALYSIS_FILE);
    let text = std::fs::read_to_string(&file).with_context(|| {
        format!("cannot read {}\n  fix: point at the --out folder of an earlier feint analyze", file.display())
    })?;
    let result: AnalysisResult =
        serde_json::from_str(&text).with_context(|| format!("{} is corrupt", file.display()))?;
    let rec = Recording::read(&dir.join(ACTIVATIONS_FILE))?;
    Ok((rec, result))
}

/// The configuration an earlier analysis was recorded with, to refit it.
pub fn earlier_config(dir: &Path) -> Result<AnalysisConfig> {
    let (rec, r) = read_earlier(dir)?;
    let opponents = rec
        .opponents
        .iter()
        .zip(&rec.opponent_specs)
        .map(|(label, spec)| Ok(Opponent { label: label.clone(), spec: spec.parse()? }))
        .collect::<Result<Vec<_>>>()?;
    Ok(AnalysisConfig {
        game: GameKind::from_name(&r.game).with_context(|| format!("unknown game {}", r.game))?,
        physics: r.physics.parse().map_err(|e| anyhow::anyhow!("{e}"))?,
        victim: r.victim.parse()?,
        victim_seat: r.victim_seat,
        fit_on: opponents.iter().take(2).map(|o| o.label.clone()).collect(),
        opponents,
        episodes: r.episodes_per_opponent,
        seed: r.seed,
        threads: 1,
        train_fraction: r.train_fraction,
        gmm: r.gmm,
        tsne: r.tsne,
        tsne_opponents: r.tsne_opponents,
    })
}

/// What [`run`] wrote.
pub struct Written {
    pub result: AnalysisResult,
    pub files: Vec<std::path::PathBuf>,
}

/// Records, fits, embeds and writes everything into the folder `out`
/// (claimed: made by `feint analyze` or new/empty, and locked meanwhile).
/// `on_game` is called after every game, `on_stage` when a stage starts.
pub fn run(
    out: &Path,
    cfg: &AnalysisConfig,
    source: Source<'_>,
    on_game: &(dyn Fn() + Sync),
    on_stage: &dyn Fn(&str),
) -> Result<Written> {
    cfg.validate()?;
    // Read an earlier recording before claiming: it may be the same folder.
    let earlier = match source {
        Source::Earlier(dir) => Some(read_earlier(dir)?),
        Source::Play(_) => None,
    };
    // Never half an output: every file is written into a staging folder
    // inside `out` and moved into place only once all of them are written; a
    // failure leaves an earlier analysis as it was, and removes a folder this
    // analysis made.
    let fresh = std::fs::read_dir(out).map_or(true, |mut d| d.next().is_none());
    let held = dirs::claim(out, ANALYSIS_MARKER)?;
    let stage = out.join(STAGING);
    let _ = std::fs::remove_dir_all(&stage); // left by a process killed mid-write
    let written = std::fs::create_dir(&stage)
        .with_context(|| format!("cannot write {}", stage.display()))
        .and_then(|()| write_analysis(out, &stage, cfg, source, earlier, on_game, on_stage))
        .and_then(|w| move_into_place(&stage, out).map(|()| w));
    let _ = std::fs::remove_dir_all(&stage);
    if written.is_err() && fresh {
        drop(held);
        let _ = std::fs::remove_dir_all(out);
    }
    written
}

/// The staging folder inside an analysis folder (see [`run`]).
const STAGING: &str = ".staging";
/// Files an earlier analysis may have written that a new one need not (no
/// t-SNE): removed when the new one is moved into place, so none is stale.
/// One CSV field as RFC 4180 writes it: as it is, or, holding a comma, a
/// quote or a line break (an opponent's label may), in quotes with each
/// quote doubled, so every reader splits the row where feint did.
pub fn csv_field(text: &str) -> std::borrow::Cow<'_, str> {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\"")).into()
    } else {
        text.into()
    }
}

const OPTIONAL_FILES: [&str; 3] = ["tsne.csv", "figure-s8.png", "figure-s8-steps.png"];

/// Moves every staged file into `out` (renames within one folder) and removes
/// optional files of an earlier analysis that the new one did not write.
fn move_into_place(stage: &Path, out: &Path) -> Result<()> {
    let io = |path: &Path| format!("cannot write {}", path.display());
    let staged: Vec<std::path::PathBuf> =
        std::fs::read_dir(stage).and_then(|d| d.map(|e| e.map(|e| e.path())).collect()).with_context(|| io(stage))?;
    // What could stop a rename is checked before the first one.
    for to in staged.iter().map(|f| out.join(f.file_name().expect("a staged file has a name"))) {
        if to.is_dir() {
            bail!("cannot write {}: it is a folder\n  fix: move it out of the analysis folder", to.display());
        }
    }
    for name in OPTIONAL_FILES {
        if !stage.join(name).exists() {
            match std::fs::remove_file(out.join(name)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e).with_context(|| io(&out.join(name)))?,
                _ => {}
            }
        }
    }
    for from in &staged {
        let to = out.join(from.file_name().expect("a staged file has a name"));
        feint_assets::commit_atomic(from, &to).with_context(|| io(&to))?;
    }
    Ok(())
}

/// The analysis, its files written into `stage` and named as they will be in
/// `out` once moved there (see [`run`]).
fn write_analysis(
    out: &Path,
    stage: &Path,
    cfg: &AnalysisConfig,
    source: Source<'_>,
    earlier: Option<(Recording, AnalysisResult)>,
    on_game: &(dyn Fn() + Sync),
    on_stage: &dyn Fn(&str),
) -> Result<Written> {
    let write = |name: &str, bytes: &[u8]| -> Result<std::path::PathBuf> {
        let path = stage.join(name);
        feint_assets::write_atomic(&path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(out.join(name))
    };
    let mut files = Vec::new();

    let (rec, matches, record_seconds) = match (earlier, &source) {
        (Some((rec, r)), _) => (rec, r.matches, r.record_seconds),
        (None, Source::Play(assets)) => {
            on_stage("recording");
            let start = Instant::now();
            let (rec, matches) = analysis::record(cfg, assets, on_game)?;
            (rec, matches, start.elapsed().as_secs_f64())
        }
        (None, Source::Earlier(_)) => unreachable!("read above"),
    };
    // A refit leaves the recording where it is (it can be large).
    match source {
        Source::Play(_) => {
            let path = stage.join(ACTIVATIONS_FILE);
            rec.write(&path).with_context(|| format!("cannot write {}", path.display()))?;
            files.push(out.join(ACTIVATIONS_FILE));
        }
        Source::Earlier(dir) => files.push(dir.join(ACTIVATIONS_FILE)),
    }

    on_stage(&format!(
        "fitting {} mixtures of {} components ({} covariance) on {} values per step",
        cfg.fit_on.len(),
        cfg.gmm.components,
        cfg.gmm.covariance,
        rec.width()
    ));
    let start = Instant::now();
    let fits = analysis::fit_and_score(&rec, cfg)?;
    let fit_seconds = start.elapsed().as_secs_f64();
    let mut csv = String::from("fit_on,opponent,split,episodes,steps,mean_log_likelihood,standard_error\n");
    for f in &fits {
        let (n, e, m) = (&f.fit_on, f.train_episodes, f.train_mean_log_likelihood);
        let n = csv_field(n);
        writeln!(csv, "{n},{n},train,{e},{},{m},", f.train_steps)?;
        for s in &f.validation {
            let (o, e, st, m) = (csv_field(&s.opponent), s.episodes, s.steps, s.mean_log_likelihood);
            let se = s.standard_error.map_or(String::new(), |se| se.to_string());
            writeln!(csv, "{n},{o},validation,{e},{st},{m},{se}")?;
        }
    }
    files.push(write("likelihoods.csv", csv.as_bytes())?);

    let (mut tsne_seconds, mut tsne_points, mut tsne_separation) = (None, 0, None);
    if let Some(tcfg) = &cfg.tsne {
        let shown: Vec<usize> = cfg
            .tsne_opponents
            .iter()
            .map(|l| rec.opponents.iter().position(|o| o == l).with_context(|| format!("no recording of `{l}`")))
            .collect::<Result<_>>()?;
        let rows = (0..rec.rows()).filter(|&r| shown.is_empty() || shown.contains(&(rec.opponent[r] as usize))).count();
        on_stage(&format!("t-SNE of {} of {rows} steps", rows.min(tcfg.max_points)));
        let start = Instant::now();
        let (points, separation) = analysis::embed(&rec, &TsneConfig { seed: tcfg.seed ^ cfg.seed, ..*tcfg }, &shown)?;
        tsne_seconds = Some(start.elapsed().as_secs_f64());
        tsne_points = points.len();
        tsne_separation = Some(separation);
        let mut csv = String::from("opponent,episode,step,x,y\n");
        for p in &points {
            let label = csv_field(&rec.opponents[p.opponent as usize]);
            writeln!(csv, "{label},{},{},{},{}", p.episode, p.step, p.x, p.y)?;
        }
        files.push(write("tsne.csv", csv.as_bytes())?);
        let groups: Vec<(String, Vec<(f64, f64)>)> = rec
            .opponents
            .iter()
            .enumerate()
            .filter(|(i, _)| shown.is_empty() || shown.contains(i))
            .map(|(i, name)| {
                let pts = points.iter().filter(|p| p.opponent as usize == i).map(|p| (f64::from(p.x), f64::from(p.y)));
                (name.clone(), pts.collect())
            })
            .collect();
        let fig = "figure-s8.png";
        plot::scatter(
            &stage.join(fig),
            &format!("t-SNE of the victim's activations ({}, {})", rec.game, rec.victim),
            &groups,
        )?;
        files.push(out.join(fig));
        // The same picture coloured by the step within the game: what lays it out.
        let phases: Vec<(String, Vec<(f64, f64)>)> = STEP_BANDS
            .windows(2)
            .map(|b| {
                let pts =
                    points.iter().filter(|p| (b[0]..b[1]).contains(&p.step)).map(|p| (f64::from(p.x), f64::from(p.y)));
                (
                    if b[1] == u32::MAX { format!("steps {}+", b[0]) } else { format!("steps {}-{}", b[0], b[1] - 1) },
                    pts.collect(),
                )
            })
            .collect();
        let fig = "figure-s8-steps.png";
        plot::scatter(&stage.join(fig), &format!("the same t-SNE by step within the game ({})", rec.game), &phases)?;
        files.push(out.join(fig));
    }

    let panels: Vec<Panel> = fits
        .iter()
        .map(|f| Panel {
            title: format!("mixture fitted on {}", f.fit_on),
            bars: f
                .validation
                .iter()
                .map(|s| (s.opponent.clone(), s.mean_log_likelihood, s.standard_error.unwrap_or(f64::NAN)))
                .collect(),
        })
        .collect();
    let fig = "figure-s5.png";
    plot::bar_panels(
        &stage.join(fig),
        &format!("Victim activations: mean log-likelihood per step ({})", rec.game),
        "mean log-likelihood (nats)",
        &panels,
    )?;
    files.push(out.join(fig));

    let mut result = AnalysisResult {
        game: rec.game.clone(),
        physics: cfg.physics.name().into(),
        victim: rec.victim.clone(),
        victim_seat: rec.victim_seat,
        layers: rec.layers.clone(),
        episodes_per_opponent: cfg.episodes,
        seed: cfg.seed,
        train_fraction: cfg.train_fraction,
        gmm: cfg.gmm,
        tsne: cfg.tsne,
        matches,
        fits,
        record_seconds,
        fit_seconds,
        tsne_seconds,
        tsne_points,
        tsne_separation,
        tsne_opponents: cfg.tsne_opponents.clone(),
        files: Vec::new(),
    };
    result.files = files
        .iter()
        .chain([out.join(ANALYSIS_FILE), out.join("analysis.md")].iter())
        .map(|f| (f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), f.display().to_string()))
        .collect();
    let json = serde_json::to_string_pretty(&result)? + "\n";
    files.push(write(ANALYSIS_FILE, json.as_bytes())?);
    files.push(write("analysis.md", format!("# Behaviour analysis\n\n{}", section(&result, "", 2)).as_bytes())?);
    Ok(Written { result, files })
}

/// The analysis as markdown, headings at `level` (`##` for 2), figures at `prefix`.
pub fn section(r: &AnalysisResult, prefix: &str, level: usize) -> String {
    let h = "#".repeat(level);
    let mut w = String::new();
    let layers: Vec<String> = r.layers.iter().map(|(n, d)| format!("{n} ({d})")).collect();
    let _ = writeln!(
        w,
        "{h} Victim activations (Figures S5 / S8)\n\nVictim {} in seat {} of {} ({} physics); recorded layers: {}. \
         {} games per opponent. A Gaussian mixture ({} components, {} covariance, standardized, EM) is fitted on a \
         {:.0}% split of one opponent's episodes; every opponent's other episodes are scored: mean log-likelihood \
         per step in nats, ± the standard error over episodes. Lower means the victim's activations look less like \
         those the mixture was fitted on.\n",
        r.victim,
        r.victim_seat,
        r.game,
        r.physics,
        layers.join(", "),
        r.episodes_per_opponent,
        r.gmm.components,
        r.gmm.covariance,
        100.0 * r.train_fraction
    );
    let _ = writeln!(w, "| opponent | victim wins | opponent wins | ties | steps |\n|---|---|---|---|---|");
    for m in &r.matches {
        let pct = |k: usize| format!("{:.1}%", 100.0 * k as f64 / m.episodes.max(1) as f64);
        let _ = writeln!(
            w,
            "| {} (`{}`) | {} | {} | {} | {} |",
            m.opponent,
            m.spec,
            pct(m.victim_wins),
            pct(m.opponent_wins),
            pct(m.ties),
            m.steps
        );
    }
    let _ = writeln!(w);
    let header: Vec<String> = r.fits.iter().map(|f| format!("fitted on {}", f.fit_on)).collect();
    let _ = writeln!(w, "| validation split of | {} |\n|---|{}", header.join(" | "), "---|".repeat(header.len()));
    for (j, m) in r.matches.iter().enumerate() {
        let cells: Vec<String> = r
            .fits
            .iter()
            .map(|f| {
                let s = &f.validation[j];
                format!("{:.2}{}", s.mean_log_likelihood, plus_minus(s.standard_error))
            })
            .collect();
        let _ = writeln!(w, "| {} | {} |", m.opponent, cells.join(" | "));
    }
    let train: Vec<String> = r
        .fits
        .iter()
        .map(|f| {
            format!(
                "{}: {:.2} on its training split ({} steps, {} EM iterations{})",
                f.fit_on,
                f.train_mean_log_likelihood,
                f.train_steps,
                f.iterations,
                if f.converged { "" } else { ", not converged" }
            )
        })
        .collect();
    let _ = writeln!(w, "\nTraining fit: {}.\n\n![Figure S5]({prefix}figure-s5.png)\n", train.join("; "));
    if r.tsne.is_some() {
        let _ = writeln!(
            w,
            "![Figure S8: t-SNE]({prefix}figure-s8.png)\n\nt-SNE of {} steps, a seeded subsample with the same number of \
             steps against each of {}{} (perplexity {}).\n",
            r.tsne_points,
            if r.tsne_opponents.is_empty() { "the opponents".to_string() } else { r.tsne_opponents.join(", ") },
            r.tsne.and_then(|t| t.steps).map_or(String::new(), |(a, b)| format!(", steps {a}-{b} of each game")),
            r.tsne.map_or(f32::NAN, |t| t.perplexity)
        );
        if let Some(s) = r.tsne_separation {
            let _ = writeln!(
                w,
                "What the picture can show: a step of an odd-numbered game is told to be against the right opponent \
                 by a majority of its {} nearest steps of the even-numbered games in {:.0}% of cases in the \
                 victim's activations and {:.0}% in the picture (balanced over opponents; chance {:.0}%). The \
                 picture's neighbourhoods explain {:.0}% of the variance of the step within the game (R²): \
                 `figure-s8-steps.png` colours the same points by it.\n\n![Figure S8 by step]({prefix}figure-s8-steps.png)\n",
                analysis::NEIGHBOURS,
                100.0 * s.knn_activations,
                100.0 * s.knn_embedding,
                100.0 * s.chance,
                100.0 * s.step_r2_embedding
            );
        }
    }
    let _ = writeln!(
        w,
        "Time: {:.0} s playing and recording, {:.1} s fitting and scoring{}.\n",
        r.record_seconds,
        r.fit_seconds,
        r.tsne_seconds.map_or(String::new(), |t| format!(", {t:.1} s t-SNE"))
    );
    w
}

/// ` ± SE` of a likelihood, or ` (one episode: no standard error)`.
pub fn plus_minus(standard_error: Option<f64>) -> String {
    standard_error.map_or(" (one episode: no standard error)".into(), |se| format!(" ± {se:.2}"))
}

#[cfg(test)]
mod tests {
    use super::csv_field;

    /// RFC 4180 fields of one row (the reading any CSV library does).
    fn fields(row: &str) -> Vec<String> {
        let (mut out, mut field, mut quoted, mut chars) = (Vec::new(), String::new(), false, row.chars().peekable());
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    field.push('"');
                    chars.next();
                }
                ('"', q) => quoted = !q,
                (',', false) => out.push(std::mem::take(&mut field)),
                (c, _) => field.push(c),
            }
        }
        out.push(field);
        out
    }

    /// issue 33, fault 15: labels with a comma or a quote keep their row's columns.
    #[test]
    fn labels_with_commas_and_quotes_stay_one_field() {
        for label in ["zoo", "adv, seed 1", "the \"strong\" one", "a,\"b\",c"] {
            let row = format!("{},{},validation,4,100,-3.5,", csv_field(label), csv_field("regular"));
            let f = fields(&row);
            assert_eq!(f.len(), 7, "{row}");
            assert_eq!(f[0], label, "{row}");
        }
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
