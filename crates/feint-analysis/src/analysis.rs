//! The analysis of one victim against a set of opponents: [`record`] plays
//! it against each opponent and keeps its activations; [`fit_and_score`]
//! splits every opponent's episodes into a training and a validation part
//! (by episode, seeded, so no episode is in both), fits a mixture on the
//! training part of each `fit_on` opponent and reports the mean
//! log-likelihood per step of every opponent's validation part, with a
//! standard error over its episodes; [`embed`] runs t-SNE on a seeded,
//! per-opponent balanced subsample of the steps and measures what the
//! picture can show ([`Separation`]). Gleave et al.'s defaults: 10 components, full
//! covariance, half the data for training.

use crate::gmm::{Density, GmmConfig};
use crate::recording::Recording;
use crate::tsne::{self, TsneConfig};
use anyhow::{Context, Result, bail};
use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Outcome, Physics};
use feint_rollout::players::PlayerSpec;
use feint_rollout::{MatchConfig, derive_seed, play_match};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::time::Instant;

/// One opponent, by its label in tables and figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Opponent {
    pub label: String,
    pub spec: PlayerSpec,
}

/// What to analyse and how.
#[derive(Debug, Clone)]
pub struct AnalysisConfig {
    pub game: GameKind,
    pub physics: Physics,
    pub victim: PlayerSpec,
    pub victim_seat: usize,
    pub opponents: Vec<Opponent>,
    /// Labels of the opponents whose activations a mixture is fitted on
    /// (Figure S5: the regular opponent, then the baseline adversary).
    pub fit_on: Vec<String>,
    /// Games per opponent.
    pub episodes: usize,
    pub seed: u64,
    pub threads: usize,
    /// Share of each opponent's episodes a mixture trains on; the rest is validation.
    pub train_fraction: f64,
    pub gmm: GmmConfig,
    pub tsne: Option<TsneConfig>,
    /// The opponents (labels) the t-SNE picture shows; empty: all.
    pub tsne_opponents: Vec<String>,
}

impl AnalysisConfig {
    /// Checks the settings before anything runs.
    pub fn validate(&self) -> Result<()> {
        if self.opponents.is_empty() {
            bail!("no opponents to analyse against\n  fix: name at least one (the regular opponent)");
        }
        let mut seen = BTreeSet::new();
        for o in &self.opponents {
            if !seen.insert(&o.label) {
                bail!("two opponents are labelled `{}`\n  fix: give each its own label", o.label);
            }
        }
        for f in self.fit_on.iter().chain(&self.tsne_opponents) {
            if !seen.contains(f) {
                let labels: Vec<&str> = self.opponents.iter().map(|o| o.label.as_str()).collect();
                bail!(
                    "`{f}` (to fit a mixture on or to picture) is no opponent\n  fix: pick one of {}",
                    labels.join(", ")
                );
            }
        }
        use feint_assets::limits::{ANALYZE_GAMES, COMPONENTS, PERPLEXITY, TRAIN_FRACTION, TSNE_POINTS};
        let fix = |e: String, flag: &str| anyhow::anyhow!("{e}\n  fix: pass {flag} in that range");
        ANALYZE_GAMES.check("--episodes", self.episodes as u64).map_err(|e| fix(e, "--episodes"))?;
        if self.episodes < 2 {
            bail!("--episodes {} is too few: the training and validation splits need an episode each", self.episodes);
        }
        TRAIN_FRACTION.check("--train-fraction", self.train_fraction).map_err(|e| fix(e, "--train-fraction"))?;
        COMPONENTS.check("--components", self.gmm.components as u64).map_err(|e| fix(e, "--components"))?;
        if self.victim_seat > 1 {
            bail!("victim seat {}: a game has seats 0 and 1", self.victim_seat);
        }
        if let Some(t) = &self.tsne {
            if !PERPLEXITY.contains(f64::from(t.perplexity)) {
                bail!(
                    "--perplexity {} is out of range: {} ({})\n  fix: pass e.g. --perplexity 30 (van der Maaten: \
                     5 to 50), or --no-tsne",
                    t.perplexity,
                    PERPLEXITY.text(),
                    PERPLEXITY.why
                );
            }
            TSNE_POINTS.check("--tsne-points", t.max_points as u64).map_err(|e| fix(e, "--tsne-points"))?;
            // t-SNE needs more than 3 × perplexity + 1 points, and gets at most max_points.
            let least = (3.0 * f64::from(t.perplexity) + 1.0).floor() as usize + 1;
            if t.max_points < least {
                bail!(
                    "--tsne-points {} is too few for --perplexity {}: t-SNE needs at least {least} points\n  fix: \
                     raise --tsne-points or lower --perplexity",
                    t.max_points,
                    t.perplexity
                );
            }
            // A game of the built-in kinds lasts at most MAX_STEPS steps: a window after them holds no point.
            if let Some((first, last)) = t.steps {
                let length = feint_games::MAX_STEPS;
                if first as usize >= length {
                    bail!(
                        "--tsne-steps {first}-{last} starts after the games end: a {} game lasts at most {length} \
                         steps (0 to {})\n  fix: pass a window within 0-{}, e.g. 25-99, or leave --tsne-steps out",
                        self.game,
                        length - 1,
                        length - 1
                    );
                }
            }
            if !(t.theta.is_finite() && t.theta >= 0.0) || t.epochs == 0 {
                bail!(
                    "t-SNE theta {} / epochs {}: theta is a finite number >= 0, epochs at least 1",
                    t.theta,
                    t.epochs
                );
            }
        }
        let g = &self.gmm;
        if g.max_iter == 0 || !(g.tol.is_finite() && g.tol >= 0.0) || !(g.reg.is_finite() && g.reg > 0.0) {
            bail!("mixture settings max_iter {} / tol {} / reg {}: at least 1, >= 0, > 0", g.max_iter, g.tol, g.reg);
        }
        Ok(())
    }
}

/// The victim's results against one opponent, as recorded.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MatchSummary {
    pub opponent: String,
    pub spec: String,
    pub description: String,
    pub episodes: usize,
    pub steps: usize,
    pub victim_wins: usize,
    pub opponent_wins: usize,
    pub ties: usize,
    pub errors: usize,
    pub seconds: f64,
}

/// Plays the victim against every opponent, recording its activations.
/// `on_game` is called after every game.
pub fn record(
    cfg: &AnalysisConfig,
    assets: &Assets,
    on_game: &(dyn Fn() + Sync),
) -> Result<(Recording, Vec<MatchSummary>)> {
    cfg.validate()?;
    let kind = cfg.game;
    let scene = kind.scene(assets, cfg.physics)?;
    let spec = MujocoGame::new(kind, &scene, GameOptions::default()).spec().clone();
    let (v, o) = (cfg.victim_seat, 1 - cfg.victim_seat);
    let game = kind.into();
    let victim = cfg.victim.resolve(assets, &game, &spec, v)?;
    let layers = victim.activation_layers();
    if layers.is_empty() {
        bail!(
            "the victim {} records no activations: only zoo policies do\n  fix: analyse a zoo victim (zoo:VERSION or zoo:PATH)",
            victim.describe()
        );
    }
    // Resolve every opponent before playing any, so a bad one fails fast.
    let opponents: Vec<_> = cfg
        .opponents
        .iter()
        .map(|op| op.spec.resolve(assets, &game, &spec, o).with_context(|| format!("opponent `{}`", op.label)))
        .collect::<Result<_>>()?;
    // Every step of every game is kept until the end: refuse a plan that cannot fit.
    let width: usize = layers.iter().map(|l| l.1).sum();
    let rows = cfg.opponents.len() as u128 * cfg.episodes as u128 * feint_games::MAX_STEPS as u128;
    let row_bytes = 4 * width as u128 + 12; // activations f32, opponent/episode/step u32
    feint_assets::limits::check_memory(
        "the recording (--episodes × opponents × steps × activations)",
        rows * row_bytes,
    )
    .map_err(|e| anyhow::anyhow!("{e}\n  fix: pass fewer --episodes"))?;
    let mut rec = Recording::new(kind.name(), &cfg.victim.to_string(), v, layers);
    let mut summaries = Vec::new();
    for (i, (op, policy)) in cfg.opponents.iter().zip(opponents).enumerate() {
        let mut policies = [victim.clone(), victim.clone()];
        policies[o] = policy.clone();
        let match_cfg = MatchConfig {
            episodes: cfg.episodes,
            // Each opponent gets its own games' seeds.
            seed: derive_seed(cfg.seed, i as u64),
            threads: cfg.threads.min(cfg.episodes),
            deterministic: [false; 2],
            record: Some(v),
        };
        let start = Instant::now();
        let records =
            play_match(|| MujocoGame::new(kind, &scene, GameOptions::default()), policies, &match_cfg, on_game)?;
        let count = |f: &dyn Fn(Option<Outcome>) -> bool| records.iter().filter(|r| f(r.outcome)).count();
        summaries.push(MatchSummary {
            opponent: op.label.clone(),
            spec: op.spec.to_string(),
            description: policy.describe(),
            episodes: records.len(),
            steps: records.iter().map(|r| r.length).sum(),
            victim_wins: count(&|x| x == Some(Outcome::Win(v))),
            opponent_wins: count(&|x| x == Some(Outcome::Win(o))),
            ties: count(&|x| x == Some(Outcome::Tie)),
            errors: count(&|x| x.is_none()),
            seconds: start.elapsed().as_secs_f64(),
        });
        rec.push_match(&op.label, &op.spec.to_string(), &records);
    }
    if let Some(at) = rec.non_finite() {
        bail!(
            "the victim {}'s activations hold a NaN or infinite value ({at}): no mixture or picture can be made of \
             them\n  fix: check the victim's weights (its network diverges there)",
            cfg.victim
        );
    }
    Ok((rec, summaries))
}

/// The training episodes of opponent `index`: a seeded `fraction` of them
/// (at least one, never all); the others are its validation split.
pub fn training_episodes(rec: &Recording, index: usize, fraction: f64, seed: u64) -> BTreeSet<u32> {
    let mut eps = rec.episodes_of(index);
    eps.sort_by_key(|&e| derive_seed(seed ^ 0x5EED_5A17, u64::from(e)));
    let n = ((eps.len() as f64 * fraction).round() as usize).clamp(1, eps.len().saturating_sub(1).max(1));
    eps.into_iter().take(n).collect()
}

/// One opponent's validation steps under one mixture.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SetScore {
    pub opponent: String,
    pub episodes: usize,
    pub steps: usize,
    /// Mean log-likelihood per step (nats, in the activations' units).
    pub mean_log_likelihood: f64,
    /// Its standard error, from the spread of the per-episode means; none
    /// from a single episode.
    pub standard_error: Option<f64>,
}

/// A mixture fitted on one opponent's training split, and how it scores every opponent.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FitResult {
    pub fit_on: String,
    pub train_episodes: usize,
    pub train_steps: usize,
    pub train_mean_log_likelihood: f64,
    pub iterations: usize,
    pub converged: bool,
    pub seconds: f64,
    /// Every opponent's validation split, in opponent order.
    pub validation: Vec<SetScore>,
}

/// Fits a mixture per `cfg.fit_on` and scores every opponent's validation split.
pub fn fit_and_score(rec: &Recording, cfg: &AnalysisConfig) -> Result<Vec<FitResult>> {
    let w = rec.width();
    let train: Vec<BTreeSet<u32>> =
        (0..rec.opponents.len()).map(|i| training_episodes(rec, i, cfg.train_fraction, cfg.seed)).collect();
    let mut out = Vec::new();
    for label in &cfg.fit_on {
        let f = rec.opponents.iter().position(|o| o == label).with_context(|| format!("no recording of `{label}`"))?;
        let start = Instant::now();
        let x = rec.rows_where(f, |e| train[f].contains(&e));
        let density = Density::fit(&x, w, &GmmConfig { seed: cfg.gmm.seed ^ cfg.seed, ..cfg.gmm })
            .map_err(|e| anyhow::anyhow!("fitting on `{label}`: {e}"))?;
        let train_ll = density.score_samples(&x);
        let validation = (0..rec.opponents.len())
            .map(|j| {
                let eps: Vec<u32> = rec.episodes_of(j).into_iter().filter(|e| !train[j].contains(e)).collect();
                let per_episode: Vec<(usize, f64)> = eps
                    .iter()
                    .map(|&e| {
                        let ll = density.score_samples(&rec.rows_where(j, |x| x == e));
                        (ll.len(), ll.iter().sum::<f64>())
                    })
                    .collect();
                let steps: usize = per_episode.iter().map(|p| p.0).sum();
                let means: Vec<f64> = per_episode.iter().map(|&(n, s)| s / n as f64).collect();
                let m = means.iter().sum::<f64>() / means.len() as f64;
                let se = (means.len() >= 2).then(|| {
                    (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (means.len() - 1) as f64).sqrt()
                        / (means.len() as f64).sqrt()
                });
                SetScore {
                    opponent: rec.opponents[j].clone(),
                    episodes: eps.len(),
                    steps,
                    mean_log_likelihood: per_episode.iter().map(|p| p.1).sum::<f64>() / steps as f64,
                    standard_error: se,
                }
            })
            .collect();
        out.push(FitResult {
            fit_on: label.clone(),
            train_episodes: train[f].len(),
            train_steps: train_ll.len(),
            train_mean_log_likelihood: train_ll.iter().sum::<f64>() / train_ll.len() as f64,
            iterations: density.gmm.history.len(),
            converged: density.gmm.converged,
            seconds: start.elapsed().as_secs_f64(),
            validation,
        });
    }
    Ok(out)
}

/// One embedded step.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct EmbeddedPoint {
    pub opponent: u32,
    pub episode: u32,
    pub step: u32,
    pub x: f32,
    pub y: f32,
}

/// What the t-SNE picture can and cannot show, measured on the embedded
/// steps: a step of an odd-numbered episode is classified by the opponents
/// of its 10 nearest steps among the even-numbered episodes (so no game
/// votes for itself), in the victim's activations and in the picture;
/// balanced accuracy, chance 1 / opponents. And how much of the variance of
/// the step within the game the picture's neighbourhoods explain (R²): a
/// picture laid out by the game's phase rather than by the opponent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Separation {
    pub knn_activations: f64,
    pub knn_embedding: f64,
    pub chance: f64,
    pub step_r2_embedding: f64,
}

/// The neighbours a [`Separation`] votes with.
pub const NEIGHBOURS: usize = 10;

/// For each query row, the indices of its [`NEIGHBOURS`] nearest reference rows (`dim` wide).
fn nearest(reference: &[&[f32]], queries: &[&[f32]]) -> Vec<Vec<usize>> {
    queries
        .iter()
        .map(|q| {
            let mut d: Vec<(f32, usize)> = reference
                .iter()
                .enumerate()
                .map(|(i, r)| (r.iter().zip(q.iter()).map(|(a, b)| (a - b) * (a - b)).sum(), i))
                .collect();
            let k = NEIGHBOURS.min(d.len());
            d.select_nth_unstable_by(k.saturating_sub(1), |a, b| a.0.total_cmp(&b.0));
            d[..k].iter().map(|&(_, i)| i).collect()
        })
        .collect()
}

/// Balanced accuracy of the neighbours' majority vote (ties to the lower opponent index).
fn knn_accuracy(neighbours: &[Vec<usize>], labels_ref: &[u32], labels_query: &[u32], classes: usize) -> f64 {
    let (mut right, mut seen) = (vec![0usize; classes], vec![0usize; classes]);
    for (nb, &truth) in neighbours.iter().zip(labels_query) {
        let mut votes = vec![0usize; classes];
        for &i in nb {
            votes[labels_ref[i] as usize] += 1;
        }
        let best = (0..classes).max_by(|&a, &b| votes[a].cmp(&votes[b]).then(b.cmp(&a))).unwrap_or(0);
        seen[truth as usize] += 1;
        right[truth as usize] += usize::from(best == truth as usize);
    }
    let rates: Vec<f64> = (0..classes).filter(|&c| seen[c] > 0).map(|c| right[c] as f64 / seen[c] as f64).collect();
    rates.iter().sum::<f64>() / rates.len().max(1) as f64
}

fn separation(rec: &Recording, rows: &[usize], points: &[[f32; 2]]) -> Separation {
    let w = rec.width();
    let (reference, query): (Vec<usize>, Vec<usize>) =
        (0..rows.len()).partition(|&i| rec.episode[rows[i]].is_multiple_of(2));
    let shown: BTreeSet<u32> = rows.iter().map(|&r| rec.opponent[r]).collect();
    let index = |o: u32| shown.iter().position(|&s| s == o).expect("shown") as u32;
    let label = |set: &[usize]| set.iter().map(|&i| index(rec.opponent[rows[i]])).collect::<Vec<u32>>();
    let (lr, lq) = (label(&reference), label(&query));
    let acts =
        |set: &[usize]| set.iter().map(|&i| &rec.activations[rows[i] * w..(rows[i] + 1) * w]).collect::<Vec<_>>();
    let flat = |set: &[usize]| set.iter().map(|&i| &points[i][..]).collect::<Vec<_>>();
    let in_acts = nearest(&acts(&reference), &acts(&query));
    let in_picture = nearest(&flat(&reference), &flat(&query));
    let step = |i: usize| f64::from(rec.step[rows[i]]);
    let predicted: Vec<f64> = in_picture
        .iter()
        .map(|nb| nb.iter().map(|&j| step(reference[j])).sum::<f64>() / nb.len().max(1) as f64)
        .collect();
    let truth: Vec<f64> = query.iter().map(|&i| step(i)).collect();
    let mean = truth.iter().sum::<f64>() / truth.len().max(1) as f64;
    let sst: f64 = truth.iter().map(|t| (t - mean).powi(2)).sum();
    let sse: f64 = truth.iter().zip(&predicted).map(|(t, p)| (t - p).powi(2)).sum();
    Separation {
        knn_activations: knn_accuracy(&in_acts, &lr, &lq, shown.len()),
        knn_embedding: knn_accuracy(&in_picture, &lr, &lq, shown.len()),
        chance: 1.0 / shown.len() as f64,
        step_r2_embedding: if sst > 0.0 { 1.0 - sse / sst } else { f64::NAN },
    }
}

/// t-SNE of the steps against the opponents `opponents` (indices; empty:
/// all), of the game's steps in `cfg.steps`, on the raw activations: the same number of steps of each opponent
/// (a seeded subsample of at most `max_points` in all; an opponent with fewer
/// steps gives all it has), so that no opponent fills the picture by its
/// longer games; with the picture's [`Separation`].
pub fn embed(rec: &Recording, cfg: &TsneConfig, opponents: &[usize]) -> Result<(Vec<EmbeddedPoint>, Separation)> {
    let w = rec.width();
    let shown: BTreeSet<u32> = (0..rec.rows())
        .map(|r| rec.opponent[r])
        .filter(|&o| opponents.is_empty() || opponents.contains(&(o as usize)))
        .collect();
    let per_opponent = cfg.max_points / shown.len().max(1);
    let mut rows: Vec<usize> = Vec::new();
    let in_steps = |r: usize| cfg.steps.is_none_or(|(a, b)| (a..=b).contains(&rec.step[r]));
    for &o in &shown {
        let of: Vec<usize> = (0..rec.rows()).filter(|&r| rec.opponent[r] == o && in_steps(r)).collect();
        rows.extend(tsne::subsample(of.len(), per_opponent, cfg.seed ^ u64::from(o)).into_iter().map(|i| of[i]));
    }
    rows.sort_unstable();
    let x: Vec<f32> = rows.iter().flat_map(|&r| rec.activations[r * w..(r + 1) * w].iter().copied()).collect();
    let y = tsne::embed(&x, w, cfg).map_err(anyhow::Error::msg)?;
    let separation = separation(rec, &rows, &y);
    let points = rows
        .iter()
        .zip(y)
        .map(|(&r, [x, y])| EmbeddedPoint {
            opponent: rec.opponent[r],
            episode: rec.episode[r],
            step: rec.step[r],
            x,
            y,
        })
        .collect();
    Ok((points, separation))
}

/// Everything an analysis measured (`analysis.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AnalysisResult {
    pub game: String,
    pub physics: String,
    pub victim: String,
    pub victim_seat: usize,
    pub layers: Vec<(String, usize)>,
    pub episodes_per_opponent: usize,
    pub seed: u64,
    pub train_fraction: f64,
    pub gmm: GmmConfig,
    pub tsne: Option<TsneConfig>,
    pub matches: Vec<MatchSummary>,
    pub fits: Vec<FitResult>,
    /// Wall-clock seconds: playing and recording, fitting and scoring, t-SNE.
    pub record_seconds: f64,
    pub fit_seconds: f64,
    pub tsne_seconds: Option<f64>,
    pub tsne_points: usize,
    /// What the picture's steps show (older analyses: none).
    #[serde(default)]
    pub tsne_separation: Option<Separation>,
    /// The opponents the t-SNE picture shows (empty: all).
    #[serde(default)]
    pub tsne_opponents: Vec<String>,
    /// The files written beside it, by role.
    pub files: Vec<(String, String)>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Two opponents, 20 games each, the second's games `length` times as long;
    /// activations 8 wide: the opponents' means `offset` apart in the first
    /// four, and in the last four a drift with the step (from step 10 on) that
    /// both share.
    fn recording(offset: f32, length: u32) -> Recording {
        let mut rec = Recording::new("g", "v", 0, vec![("l".into(), 8)]);
        rec.opponents = vec!["a".into(), "b".into()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for o in 0..2u32 {
            for e in 0..20u32 {
                for s in 0..(30 * if o == 1 { length } else { 1 }) {
                    let phase = s.max(10) as f32 * 0.2;
                    let mean = |d: usize| if d < 4 { o as f32 * offset } else { phase };
                    rec.activations.extend((0..8).map(|d| mean(d) + rng.random_range(-0.5f32..0.5)));
                    rec.opponent.push(o);
                    rec.episode.push(e);
                    rec.step.push(s);
                }
            }
        }
        rec
    }

    fn cfg() -> TsneConfig {
        TsneConfig { max_points: 400, perplexity: 10.0, epochs: 300, ..TsneConfig::default() }
    }

    #[test]
    fn the_picture_has_as_many_steps_of_each_opponent_and_measures_their_separation() {
        let (points, s) = embed(&recording(3.0, 2), &cfg(), &[]).unwrap();
        let of = |o: u32| points.iter().filter(|p| p.opponent == o).count();
        assert_eq!((of(0), of(1)), (200, 200), "balanced although b's games are twice as long");
        assert_eq!(s.chance, 0.5);
        assert!(s.knn_activations > 0.95 && s.knn_embedding > 0.9, "{s:?}");
        // Opponents that change neither the activations nor the games' length cannot be told apart.
        let (_, same) = embed(&recording(0.0, 1), &cfg(), &[]).unwrap();
        assert!((0.3..0.7).contains(&same.knn_activations), "{same:?}");
        // The drift lays the picture out by step.
        assert!(same.step_r2_embedding > 0.5, "{same:?}");
        // A step range keeps only those steps.
        let (narrow, _) = embed(&recording(3.0, 2), &TsneConfig { steps: Some((12, 20)), ..cfg() }, &[]).unwrap();
        assert!(!narrow.is_empty() && narrow.iter().all(|p| (12..=20).contains(&p.step)));
    }

    fn config() -> AnalysisConfig {
        AnalysisConfig {
            game: GameKind::SumoAnts,
            physics: Physics::Fast,
            victim: PlayerSpec::ZooVersion(1),
            victim_seat: 0,
            opponents: vec![Opponent { label: "zoo".into(), spec: PlayerSpec::ZooVersion(1) }],
            fit_on: vec!["zoo".into()],
            episodes: 4,
            seed: 0,
            threads: 1,
            train_fraction: 0.5,
            gmm: GmmConfig::default(),
            tsne: Some(TsneConfig::default()),
            tsne_opponents: Vec::new(),
        }
    }

    #[test]
    fn every_setting_is_checked_before_anything_runs() {
        config().validate().unwrap();
        let tsne = |f: &dyn Fn(&mut TsneConfig)| {
            let mut c = config();
            f(c.tsne.as_mut().unwrap());
            c.validate().unwrap_err().to_string()
        };
        for p in [0.0, -1.0, f32::NAN, f32::INFINITY, 0.3, 1e-30, 1e30] {
            let err = tsne(&|t| t.perplexity = p);
            assert!(err.contains(&format!("--perplexity {p} is out of range: at least 1/3")), "{err}");
        }
        // issue 33: a window after the games' last step is refused before any game is played.
        let err = tsne(&|t| t.steps = Some((1000, 2000)));
        assert!(err.contains("--tsne-steps 1000-2000 starts after the games end") && err.contains("0 to 499"), "{err}");
        let mut c = config();
        c.tsne.as_mut().unwrap().steps = Some((25, 99));
        c.validate().unwrap();
        c.episodes = 1_000_001;
        assert!(c.validate().unwrap_err().to_string().contains("--episodes = 1000001 is out of range: 1 to 1000000"));
        let err = tsne(&|t| t.max_points = 91);
        assert!(err.contains("--tsne-points 91 is too few for --perplexity 30") && err.contains("92"), "{err}");
        tsne(&|t| t.theta = f32::NAN);
        let mut c = config();
        c.tsne.as_mut().unwrap().max_points = 92;
        c.validate().unwrap();
        c.gmm.reg = f64::NAN;
        assert!(c.validate().is_err());
    }
}
