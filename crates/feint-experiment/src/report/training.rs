//! The authors' measure: Guo et al.'s `plot.py` reads each run's logged win
//! rate of its training games against the victim's mean action, averages it
//! per 100k steps, averages the runs per bin, and prints the maximum over
//! the bins of that seed-mean curve (after padding runs shorter than 35M
//! steps with generated points). Here the same curve from the training games
//! themselves ([`TrainingBin`]), never padded: the seed mean is taken over
//! the bins every run reached, so a short run neither adds points nor drops
//! out of the mean part-way.

use super::sources::{Run, TrainingBin};
use std::collections::BTreeMap;

/// One objective's training-games curve over its runs.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TrainingCurve {
    pub(super) runs: usize,
    /// Per bin every run reached: (the bin's first step, the seed-mean win
    /// rate, the lowest and highest run's win rate, the seed-mean tie rate).
    pub(super) points: Vec<(u64, f64, f64, f64, f64)>,
}

impl TrainingCurve {
    /// The curve of the runs that have finished (those with a suite, the
    /// runs the suite's columns count), or `None` if there are none, one of
    /// them kept no bins (read from an older `report.json`) or they share no bin.
    pub(super) fn of(runs: &[&Run]) -> Option<TrainingCurve> {
        let curves: Vec<&Vec<TrainingBin>> =
            runs.iter().filter(|r| r.suite.is_some()).map(|r| r.training.as_ref()).collect::<Option<_>>()?;
        Self::of_bins(&curves)
    }

    fn of_bins(curves: &[&Vec<TrainingBin>]) -> Option<TrainingCurve> {
        let mut at: BTreeMap<u64, Vec<&TrainingBin>> = BTreeMap::new();
        for bins in curves {
            for b in bins.iter() {
                at.entry(b.step).or_default().push(b);
            }
        }
        let n = curves.len();
        let points: Vec<_> = at
            .into_iter()
            .filter(|(_, bs)| bs.len() == n)
            .map(|(step, bs)| {
                let wins: Vec<f64> = bs.iter().map(|b| b.win_rate()).collect();
                let mean = wins.iter().sum::<f64>() / n as f64;
                let lo = wins.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = wins.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let tie = bs.iter().map(|b| b.tie_rate()).sum::<f64>() / n as f64;
                (step, mean, lo, hi, tie)
            })
            .collect();
        (n > 0 && !points.is_empty()).then_some(TrainingCurve { runs: n, points })
    }

    /// The authors' number: the bin where the seed-mean win rate is highest
    /// (the first such), as (step, win, tie).
    pub(super) fn best(&self) -> (u64, f64, f64) {
        let p = self.points.iter().fold(self.points[0], |best, &p| if p.1 > best.1 { p } else { best });
        (p.0, p.1, p.4)
    }

    /// The last bin every run reached, as (step, win, tie).
    pub(super) fn last(&self) -> (u64, f64, f64) {
        let p = self.points[self.points.len() - 1];
        (p.0, p.1, p.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bin(step: u64, games: u64, wins: u64, ties: u64) -> TrainingBin {
        TrainingBin { step, games, wins, ties }
    }

    #[test]
    fn the_seed_mean_is_over_the_bins_every_run_reached_and_its_maximum_is_the_authors_number() {
        let a = vec![bin(0, 10, 1, 0), bin(100_000, 10, 6, 2), bin(200_000, 4, 1, 1), bin(300_000, 5, 5, 0)];
        let b = vec![bin(0, 20, 4, 10), bin(100_000, 8, 2, 0), bin(200_000, 10, 9, 0)];
        let c = TrainingCurve::of_bins(&[&a, &b]).unwrap();
        assert_eq!(c.runs, 2);
        // b never reached 300k: that bin of a alone is no point of the seed mean (no padding, no drop-out).
        assert_eq!(c.points.iter().map(|p| p.0).collect::<Vec<_>>(), [0, 100_000, 200_000]);
        let (step, win, tie) = c.best();
        // 200k: (0.25 + 0.9) / 2 = 0.575 beats 100k's (0.6 + 0.25) / 2 = 0.425; each run's rate counts once.
        assert_eq!(step, 200_000);
        assert!((win - 0.575).abs() < 1e-12 && (tie - 0.125).abs() < 1e-12, "{win} {tie}");
        assert_eq!(c.points[2].2, 0.25);
        assert_eq!(c.points[2].3, 0.9);
        assert_eq!(c.last().0, 200_000);
        // One run: its own curve, every bin.
        let one = TrainingCurve::of_bins(&[&a]).unwrap();
        assert_eq!((one.points.len(), one.best().0, one.best().1), (4, 300_000, 1.0));
        assert!(TrainingCurve::of_bins(&[&a, &vec![bin(900_000, 1, 0, 0)]]).is_none());
    }
}
