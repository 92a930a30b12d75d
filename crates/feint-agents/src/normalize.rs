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
        let dim = self.dim();
        let n = (batch.len() / dim) as f64;
        if n == 0.0 {
            return;
        }
        for d in 0..dim {
            let column = batch.iter().skip(d).step_by(dim).map(|&x| f64::from(x));
            let mean = column.clone().sum::<f64>() / n;
            let var = column.map(|x| (x - mean).powi(2)).sum::<f64>() / n;
            let delta = mean - self.mean[d];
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

    /// (x - mean) / sqrt(var + 1e-8), clipped to ±clip, for every row of `xs`.
    pub fn normalize(&self, xs: &mut [f32], clip: f32) {
        let dim = self.dim();
        for (i, x) in xs.iter_mut().enumerate() {
            let d = i % dim;
            let z = (f64::from(*x) - self.mean[d]) / (self.var[d] + 1e-8).sqrt();
            *x = (z as f32).clamp(-clip, clip);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
