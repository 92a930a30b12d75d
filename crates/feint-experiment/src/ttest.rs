//! The paired one-sided t-test of Table S2: per seed, D = s_objective -
//! s_baseline; H0: E[D] ≤ 0 against E[D] > 0, with Student's t distribution
//! from statrs.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean, sample standard deviation, n, t and one-sided p of the differences.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairedTest {
    pub mean: f64,
    /// Sample std (n - 1); NaN for n < 2.
    pub std: f64,
    pub n: usize,
    /// NaN where undefined (n < 2, or every difference equal).
    pub t: f64,
    pub p: f64,
}

/// The one-sided paired t-test of H0: E[D] ≤ 0 on the differences `d`.
pub fn paired_one_sided(d: &[f64]) -> PairedTest {
    let n = d.len();
    let mean = if n == 0 { f64::NAN } else { d.iter().sum::<f64>() / n as f64 };
    if n < 2 {
        return PairedTest { mean, std: f64::NAN, n, t: f64::NAN, p: f64::NAN };
    }
    let std = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let t = mean / (std / (n as f64).sqrt());
    let p = match StudentsT::new(0.0, 1.0, (n - 1) as f64) {
        Ok(dist) if t.is_finite() => 1.0 - dist.cdf(t),
        _ => f64::NAN,
    };
    PairedTest { mean, std, n, t, p }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from scipy 1.14.1:
    /// `scipy.stats.ttest_1samp(d, 0, alternative="greater")`.
    #[test]
    fn matches_scipy() {
        let cases: [(&[f64], f64, f64, f64, f64); 3] = [
            (
                &[0.05, 0.12, -0.03, 0.08, 0.10, 0.02],
                0.056666666666666664,
                0.05537749241945383,
                2.506513254633251,
                0.027028927099323953,
            ),
            (&[0.241, 0.1, 0.35], 0.2303333333333333, 0.12534086856781124, 3.182912649070994, 0.043072155998134604),
            (
                &[-0.1, 0.02, -0.05],
                -0.043333333333333335,
                0.060277137733417085,
                -1.2451741707874966,
                0.8304135690539767,
            ),
        ];
        for (d, mean, std, t, p) in cases {
            let r = paired_one_sided(d);
            assert_eq!(r.n, d.len());
            for (got, want, what) in [(r.mean, mean, "mean"), (r.std, std, "std"), (r.t, t, "t"), (r.p, p, "p")] {
                assert!((got - want).abs() < 1e-9, "{d:?} {what}: {got} vs {want}");
            }
        }
        let one = paired_one_sided(&[0.3]);
        assert!(one.mean == 0.3 && one.p.is_nan() && one.std.is_nan());
    }
}
