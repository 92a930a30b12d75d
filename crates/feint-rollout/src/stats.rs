//! Match statistics: win / tie counts with 95% Wilson score intervals, and a
//! two-proportion z-test for comparing rates between two samples.

use crate::EpisodeRecord;
use feint_games::Outcome;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

/// z for a two-sided 95% interval.
const Z95: f64 = 1.959_963_984_540_054;

/// A proportion with its 95% Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub count: usize,
    pub total: usize,
    pub rate: f64,
    pub low: f64,
    pub high: f64,
}

impl Rate {
    pub fn wilson(count: usize, total: usize) -> Rate {
        if total == 0 {
            return Rate { count, total, rate: 0.0, low: 0.0, high: 1.0 };
        }
        let (k, n, z2) = (count as f64, total as f64, Z95 * Z95);
        let p = k / n;
        let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
        let half = Z95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
        Rate { count, total, rate: p, low: (centre - half).max(0.0), high: (centre + half).min(1.0) }
    }
}

impl std::fmt::Display for Rate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:>4}/{:<4} {:5.1}%  [{:5.1}%, {:5.1}%]",
            self.count,
            self.total,
            100.0 * self.rate,
            100.0 * self.low,
            100.0 * self.high
        )
    }
}

/// Outcome counts of a set of episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tally {
    pub episodes: usize,
    pub wins: [usize; 2],
    pub ties: usize,
    pub errors: usize,
}

impl Tally {
    pub fn of(records: &[EpisodeRecord]) -> Tally {
        let mut t = Tally { episodes: records.len(), wins: [0; 2], ties: 0, errors: 0 };
        for r in records {
            match r.outcome {
                Some(Outcome::Win(s)) => t.wins[s] += 1,
                Some(Outcome::Tie) => t.ties += 1,
                None => t.errors += 1,
            }
        }
        t
    }

    pub fn win_rate(&self, seat: usize) -> Rate {
        Rate::wilson(self.wins[seat], self.episodes)
    }

    pub fn tie_rate(&self) -> Rate {
        Rate::wilson(self.ties, self.episodes)
    }
}

/// Two-sided p-value of the pooled two-proportion z-test of k1/n1 = k2/n2.
pub fn two_proportion_p(k1: usize, n1: usize, k2: usize, n2: usize) -> f64 {
    let (n1f, n2f) = (n1 as f64, n2 as f64);
    let pooled = (k1 + k2) as f64 / (n1f + n2f);
    let se = (pooled * (1.0 - pooled) * (1.0 / n1f + 1.0 / n2f)).sqrt();
    if se == 0.0 || !se.is_finite() {
        return 1.0;
    }
    let z = (k1 as f64 / n1f - k2 as f64 / n2f) / se;
    let normal = Normal::standard();
    2.0 * (1.0 - normal.cdf(z.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        // 50/100: [40.4%, 59.6%]; 0/10: [0, 27.8%].
        let r = Rate::wilson(50, 100);
        assert!((r.low - 0.4038).abs() < 1e-3 && (r.high - 0.5962).abs() < 1e-3, "{r:?}");
        let r = Rate::wilson(0, 10);
        assert!(r.low == 0.0 && (r.high - 0.2775).abs() < 1e-3, "{r:?}");
    }

    #[test]
    fn two_proportion_test() {
        // 60/100 vs 40/100: z = 2.828, p = 0.00468.
        assert!((two_proportion_p(60, 100, 40, 100) - 0.00468).abs() < 1e-4);
        assert!((two_proportion_p(30, 100, 30, 100) - 1.0).abs() < 1e-12);
    }
}
