//! Running mean and variance (the parallel-update rule of OpenAI baselines'
//! `RunningMeanStd`), used to normalize observations and to scale rewards by
//! the std of their discounted return, as `VecNormalize` does; saved in
//! checkpoints as the tensors `NAME.mean`, `NAME.var` and `NAME.count`.

use crate::tensors::{TensorError, Tensors};

/// Per-dimension running mean / variance over all samples seen so far.
#[derive(Debug, Clone, PartialEq)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    /// Baselines starts with count 1e-4, mean 0, var 1.
    pub fn new(dim: usize) -> RunningMeanStd {
        RunningMeanStd { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4 }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds in a batch of `batch.len() / dim` samples (row-major).
    pub fn update(&mut self, batch: &[f32]) {
        self.update_pieces(&[batch]);
    }

    /// Folds in the rows of `pieces`, in order, as one batch: the numbers
    /// [`RunningMeanStd::update`] gives their concatenation, without making
    /// it. The batch is read row by row, each column summed in row order
    /// from −0.0 (as `Iterator::sum` of the column would be), so the bits
    /// are those of the column-by-column reading, at memory speed.
    pub fn update_pieces(&mut self, pieces: &[&[f32]]) {
        let dim = self.dim();
        let n = (pieces.iter().map(|p| p.len()).sum::<usize>() / dim) as f64;
        if n == 0.0 {
            return;
        }
        let rows = pieces.iter().flat_map(|p| p.chunks_exact(dim));
        let mut sum = vec![-0.0f64; dim];
        for row in rows.clone() {
            sum.iter_mut().zip(row).for_each(|(s, &x)| *s += f64::from(x));
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
        let mut squares = vec![-0.0f64; dim];
        for row in rows {
            squares.iter_mut().zip(row).zip(&mean).for_each(|((q, &x), m)| *q += (f64::from(x) - m).powi(2));
        }
        for d in 0..dim {
            let var = squares[d] / n;
            let delta = mean[d] - self.mean[d];
            let total = self.count + n;
            self.mean[d] += delta * n / total;
            let m2 = self.var[d] * self.count + var * n + delta * delta * self.count * n / total;
            self.var[d] = m2 / total;
        }
        self.count += n;
    }

    /// Adds the statistics to `t` as `{name}.mean`, `{name}.var`, `{name}.count`.
    pub fn save_into(&self, t: &mut Tensors, name: &str) {
        t.put_f64(&format!("{name}.mean"), &self.mean);
        t.put_f64(&format!("{name}.var"), &self.var);
        t.put_f64(&format!("{name}.count"), &[self.count]);
    }

    /// The statistics of `dim` dimensions that [`RunningMeanStd::save_into`] saved as `name`.
    pub fn load_from(t: &Tensors, name: &str, dim: usize) -> Result<RunningMeanStd, TensorError> {
        Ok(RunningMeanStd {
            mean: t.f64(&format!("{name}.mean"), Some(dim))?.to_vec(),
            var: t.f64(&format!("{name}.var"), Some(dim))?.to_vec(),
            count: t.f64(&format!("{name}.count"), Some(1))?[0],
        })
    }

    /// [`load_from`](Self::load_from) for statistics that feint gathered
    /// itself (a trained adversary's observation filter), whose variances and
    /// count cannot be negative: one that is would normalize to NaN, and is
    /// evidence of a damaged file. (A zoo filter's variance, sumsq / count −
    /// mean², may be a rounding below 0; the zoo's normalization clamps it,
    /// so its readers use `load_from`.)
    pub fn load_checked(t: &Tensors, name: &str, dim: usize) -> Result<RunningMeanStd, TensorError> {
        Ok(RunningMeanStd {
            mean: t.f64(&format!("{name}.mean"), Some(dim))?.to_vec(),
            var: t.f64_at_least_zero(&format!("{name}.var"), Some(dim), "a variance is at least 0")?.to_vec(),
            count: t.f64_at_least_zero(&format!("{name}.count"), Some(1), "a count is at least 0")?[0],
        })
    }

    /// (x - mean) / sqrt(var + 1e-8), clipped to ±clip, for every row of `xs`.
    pub fn normalize(&self, xs: &mut [f32], clip: f32) {
        for row in xs.chunks_mut(self.dim()) {
            for ((x, mean), var) in row.iter_mut().zip(&self.mean).zip(&self.var) {
                let z = (f64::from(*x) - mean) / (var + 1e-8).sqrt();
                *x = (z as f32).clamp(-clip, clip);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The column-by-column reading the row-major one must equal bit for bit.
    fn by_columns(r: &mut RunningMeanStd, batch: &[f32]) {
        let (dim, n) = (r.dim(), (batch.len() / r.dim()) as f64);
        for d in 0..dim {
            let column = batch.iter().skip(d).step_by(dim).map(|&x| f64::from(x));
            let mean = column.clone().sum::<f64>() / n;
            let var = column.map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            let delta = mean - r.mean[d];
            let total = r.count + n;
            r.mean[d] += delta * n / total;
            let m2 = r.var[d] * r.count + var * n + delta * delta * r.count * n / total;
            r.var[d] = m2 / total;
        }
        r.count += n;
    }

    #[test]
    fn pieces_read_row_by_row_give_the_column_readings_bits() {
        let mut x = 0x2545_f491_u32;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x as f32 / u32::MAX as f32 - 0.5) * 1e3
        };
        let dim = 7;
        let mut data: Vec<f32> = (0..dim * 301).map(|_| next()).collect();
        // Zeros of both signs, and a column of them only.
        for r in 0..301 {
            data[r * dim + 3] = if r % 2 == 0 { -0.0 } else { 0.0 };
            data[r * dim + 5] = -0.0;
        }
        let (mut a, mut b) = (RunningMeanStd::new(dim), RunningMeanStd::new(dim));
        for _ in 0..3 {
            by_columns(&mut a, &data);
            b.update_pieces(&[&data[..dim * 100], &data[dim * 100..dim * 101], &data[dim * 101..]]);
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!((bits(&a.mean), bits(&a.var), a.count.to_bits()), (bits(&b.mean), bits(&b.var), b.count.to_bits()));
    }

    #[test]
    fn batches_combine_like_one_big_batch() {
        let data: Vec<f32> = (0..40).map(|i| ((i * 7) % 11) as f32 * 0.5 - 1.0).collect();
        let mut a = RunningMeanStd::new(2);
        a.update(&data[..16]);
        a.update(&data[16..]);
        let mut b = RunningMeanStd::new(2);
        b.update(&data);
        for d in 0..2 {
            assert!((a.mean[d] - b.mean[d]).abs() < 1e-9 && (a.var[d] - b.var[d]).abs() < 1e-9);
        }
        // Against the plain column statistics (the 1e-4 prior count barely matters).
        let col: Vec<f64> = data.iter().step_by(2).map(|&x| f64::from(x)).collect();
        let mean = col.iter().sum::<f64>() / 20.0;
        assert!((b.mean[0] - mean).abs() < 1e-4);
        let mut x = vec![data[0], data[1]];
        b.normalize(&mut x, 10.0);
        assert!(x[0].abs() < 10.0);
    }

    /// issue 33, fault 11: a trained adversary's filter whose variance is
    /// negative (or whose count is) is refused when it is read, naming the
    /// tensor and the index, instead of normalizing every observation to NaN;
    /// a zoo filter's rounding below 0 still loads.
    #[test]
    fn a_negative_variance_or_count_is_refused_when_read() {
        let mut r = RunningMeanStd::new(3);
        r.update(&[1.0, 2.0, 3.0, 2.0, 0.0, 5.0]);
        let mut t = Tensors::new();
        r.save_into(&mut t, "obs_rms");
        assert_eq!(RunningMeanStd::load_checked(&t, "obs_rms", 3).unwrap().var, r.var);
        let mut bad = r.clone();
        bad.var[1] = -0.5;
        bad.save_into(&mut t, "obs_rms");
        let err = RunningMeanStd::load_checked(&t, "obs_rms", 3).unwrap_err().to_string();
        assert!(err.contains("`obs_rms.var` holds -0.5 at index 1, but a variance is at least 0"), "{err}");
        let mut bad = r.clone();
        bad.count = -1.0;
        bad.save_into(&mut t, "obs_rms");
        let err = RunningMeanStd::load_checked(&t, "obs_rms", 3).unwrap_err().to_string();
        assert!(err.contains("`obs_rms.count` holds -1") && err.contains("a count is at least 0"), "{err}");
        assert_eq!(RunningMeanStd::load_from(&t, "obs_rms", 3).unwrap().count, -1.0);
    }
}
