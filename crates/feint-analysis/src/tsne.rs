//! Two-dimensional t-SNE embeddings of activations (Barnes-Hut, through the
//! `bhtsne` crate), of at most a given number of points: more are
//! subsampled with a seed, and the embedding starts from seeded noise
//! instead of `bhtsne`'s own unseeded start.

use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// How to embed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TsneConfig {
    /// At most this many points; a larger set is subsampled.
    pub max_points: usize,
    pub perplexity: f32,
    pub epochs: usize,
    /// Barnes-Hut accuracy (smaller is slower and more exact).
    pub theta: f32,
    pub seed: u64,
    /// Only the steps in this range of each game, first and last included
    /// (default: every step).
    #[serde(default)]
    pub steps: Option<(u32, u32)>,
}

impl Default for TsneConfig {
    fn default() -> Self {
        TsneConfig { max_points: 4000, perplexity: 30.0, epochs: 1000, theta: 0.5, seed: 0, steps: None }
    }
}

/// Which rows of `rows` points to embed: all of them, or `max` drawn with `seed`, in increasing order.
pub fn subsample(rows: usize, max: usize, seed: u64) -> Vec<usize> {
    if rows <= max {
        return (0..rows).collect();
    }
    let mut picked = sample(&mut ChaCha8Rng::seed_from_u64(seed), rows, max).into_vec();
    picked.sort_unstable();
    picked
}

/// Embeds the rows of `x` (`dim` wide) in two dimensions.
///
/// # Errors
/// If there are too few points for the perplexity (t-SNE needs more than three times as many).
pub fn embed(x: &[f32], dim: usize, cfg: &TsneConfig) -> Result<Vec<[f32; 2]>, String> {
    let n = x.len() / dim;
    // bhtsne takes ⌊3 × perplexity⌋ neighbours of each point and panics with none.
    if !(3.0 * cfg.perplexity >= 1.0 && cfg.perplexity.is_finite()) {
        return Err(format!(
            "t-SNE at perplexity {} has no neighbours: the perplexity must be at least 1/3 (3 × perplexity \
             neighbours of each point)",
            cfg.perplexity
        ));
    }
    if (n as f32) <= 3.0 * cfg.perplexity + 1.0 {
        return Err(format!(
            "t-SNE at perplexity {} needs more than {} points, not {n}; lower the perplexity or record more",
            cfg.perplexity,
            (3.0 * cfg.perplexity + 1.0) as usize
        ));
    }
    let rows: Vec<&[f32]> = x.chunks(dim).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let noise = Normal::new(0.0f32, 1e-4).expect("a valid normal");
    let start: Vec<f32> = (0..2 * n).map(|_| noise.sample(&mut rng)).collect();
    let mut tsne = bhtsne::tSNE::<f32, &[f32], 2>::new(&rows);
    tsne.perplexity(cfg.perplexity)
        .epochs(cfg.epochs)
        .initial_embedding(start)
        .barnes_hut(cfg.theta, |a, b| a.iter().zip(b.iter()).map(|(u, v)| (u - v) * (u - v)).sum::<f32>().sqrt());
    Ok(tsne.embedding().chunks(2).map(|p| [p[0], p[1]]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::StandardNormal;

    /// Two clusters apart in 16 dimensions stay apart in the picture: each
    /// point's nearest embedded neighbour is from its own cluster.
    #[test]
    fn separated_clusters_stay_separated() {
        let (d, n) = (16, 300);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let x: Vec<f32> = (0..n)
            .flat_map(|i| {
                let c = (i % 2) as f32 * 6.0;
                (0..d).map(|_| c + Distribution::<f32>::sample(&StandardNormal, &mut rng)).collect::<Vec<f32>>()
            })
            .collect();
        let cfg = TsneConfig { perplexity: 20.0, epochs: 500, ..TsneConfig::default() };
        let y = embed(&x, d, &cfg).unwrap();
        assert_eq!(y.len(), n);
        let same = (0..n)
            .filter(|&i| {
                let nearest = (0..n)
                    .filter(|&j| j != i)
                    .min_by(|&a, &b| {
                        let d = |j: usize| (y[i][0] - y[j][0]).powi(2) + (y[i][1] - y[j][1]).powi(2);
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap();
                nearest % 2 == i % 2
            })
            .count();
        assert!(same >= n * 98 / 100, "{same} of {n} points sit by their own cluster");
        assert!(embed(&x[..40 * d], d, &cfg).unwrap_err().contains("needs more than 61 points"));
    }

    #[test]
    fn subsamples_are_seeded_sorted_and_only_when_needed() {
        assert_eq!(subsample(5, 10, 0), [0, 1, 2, 3, 4]);
        let a = subsample(1000, 10, 3);
        assert_eq!(a, subsample(1000, 10, 3));
        assert_ne!(a, subsample(1000, 10, 4));
        assert!(a.windows(2).all(|w| w[0] < w[1]) && a.len() == 10);
    }
}

#[cfg(test)]
mod perplexity_bound {
    use super::*;

    /// The least perplexity of `feint_assets::limits::PERPLEXITY` is the
    /// least bhtsne runs with (it takes ⌊3 × perplexity⌋ neighbours and
    /// panics with none): at the bound the embedding is made; below it,
    /// `embed` refuses instead of panicking, and so does the limit.
    #[test]
    fn the_least_perplexity_is_the_least_bhtsne_runs_with() {
        let (d, n) = (4, 60);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let x: Vec<f32> = (0..n * d).map(|_| Normal::new(0.0f32, 1.0).unwrap().sample(&mut rng)).collect();
        let least = feint_assets::limits::PERPLEXITY.min as f32;
        let cfg = TsneConfig { perplexity: least, epochs: 50, ..TsneConfig::default() };
        let y = embed(&x, d, &cfg).unwrap();
        assert!(y.iter().all(|p| p[0].is_finite() && p[1].is_finite()));
        for below in [0.333f32, 0.3, 1e-30, 0.0] {
            assert!(!feint_assets::limits::PERPLEXITY.contains(f64::from(below)), "{below}");
            let cfg = TsneConfig { perplexity: below, epochs: 50, ..TsneConfig::default() };
            let err = embed(&x, d, &cfg).unwrap_err();
            assert!(err.contains("at least 1/3"), "{below}: {err}");
        }
    }
}
