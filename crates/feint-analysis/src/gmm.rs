//! Gaussian mixtures fitted by expectation-maximization, written here
//! because the Rust alternatives fit only full covariances, keep held-out
//! log-likelihoods private, or overflow at a hundred dimensions.
//!
//! [`Density`] is what the analysis uses: it standardizes the data with the
//! training set's per-dimension mean and standard deviation, fits a [`Gmm`]
//! there, and reports log-likelihoods in the data's own units (the
//! standardization's Jacobian, `-Σ log σ_d`, added back), so that scaling
//! the data shifts every log-likelihood by the same known constant and
//! nothing depends on the activations' scale. [`Gmm`] itself works in
//! log space throughout (log-sum-exp over components, Cholesky factors of the
//! precisions) and runs its products on feint-nn's kernels: `(x - μ)·P` for
//! every point and component in the E-step, the weighted scatter `Aᵀ·A` in
//! the M-step, in f32, with everything else (Cholesky, sums, likelihoods)
//! in f64.

use feint_nn::{matmul_acc, matmul_tn_acc};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// The covariance of each component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Covariance {
    /// A full `d × d` matrix per component (scikit-learn's default, which
    /// Gleave et al. used).
    Full,
    /// Independent dimensions: `d` variances per component.
    Diagonal,
}

impl std::str::FromStr for Covariance {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Covariance::Full),
            "diagonal" | "diag" => Ok(Covariance::Diagonal),
            _ => Err(format!("unknown covariance `{s}`; write full or diagonal")),
        }
    }
}

impl std::fmt::Display for Covariance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Covariance::Full => "full",
            Covariance::Diagonal => "diagonal",
        })
    }
}

/// How to fit a mixture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GmmConfig {
    /// Number of components.
    pub components: usize,
    pub covariance: Covariance,
    /// EM stops after this many iterations...
    pub max_iter: usize,
    /// ... or once the mean log-likelihood per point gains less than this.
    pub tol: f64,
    /// Added to every variance (in standardized units for [`Density`]).
    pub reg: f64,
    /// Seeds the k-means++ initialization.
    pub seed: u64,
}

impl Default for GmmConfig {
    /// Gleave et al.'s density model: 10 components, full covariance, and
    /// scikit-learn's 100 iterations and tolerance 1e-3; 1e-4 is added to
    /// every standardized variance (scikit-learn adds 1e-6 to raw ones),
    /// which keeps 128-dimensional full covariances of a few thousand
    /// f32-accumulated points positive definite.
    fn default() -> Self {
        GmmConfig { components: 10, covariance: Covariance::Full, max_iter: 100, tol: 1e-3, reg: 1e-4, seed: 0 }
    }
}

/// Why a fit failed.
#[derive(Debug, thiserror::Error)]
pub enum GmmError {
    #[error("cannot fit {components} components to {points} points; fewer components or more data (more episodes)")]
    TooFewPoints { components: usize, points: usize },
    #[error("the data hold a non-finite value at row {row}")]
    NonFinite { row: usize },
    #[error("component {component}'s covariance stays singular even with {reg:e} added to its variances")]
    Singular { component: usize, reg: f64 },
}

/// A fitted Gaussian mixture.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Gmm {
    pub dim: usize,
    pub covariance: Covariance,
    pub weights: Vec<f64>,
    /// `components × dim`, row-major.
    pub means: Vec<f64>,
    /// Full: per component the upper-triangular `P = L⁻ᵀ` (`Σ = L·Lᵀ`),
    /// `dim × dim` row-major, so that `‖(x - μ)·P‖²` is the Mahalanobis
    /// distance; diagonal: per component `1 / σ_d`.
    pub precision_factors: Vec<f64>,
    /// Per component `log det P = -½ log det Σ`.
    pub log_det_precision: Vec<f64>,
    /// Mean log-likelihood per training point after each iteration.
    pub history: Vec<f64>,
    pub converged: bool,
}

fn check_finite(x: &[f32], dim: usize) -> Result<(), GmmError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(GmmError::NonFinite { row: i / dim }),
        None => Ok(()),
    }
}

/// `log Σ exp(v)`, stable for any finite or `-∞` entries.
pub fn logsumexp(v: &[f64]) -> f64 {
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + v.iter().map(|&x| (x - max).exp()).sum::<f64>().ln()
}

/// Lower Cholesky factor of the symmetric positive-definite `a` (`n × n`), or `None`.
fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// `(L⁻¹)ᵀ` of a lower-triangular `l`: upper triangular.
fn inverse_transpose_lower(l: &[f64], n: usize) -> Vec<f64> {
    // Solve L·X = I column by column (forward substitution); X = L⁻¹ is lower.
    let mut inv = vec![0.0; n * n];
    for c in 0..n {
        for i in c..n {
            let rhs = if i == c { 1.0 } else { 0.0 };
            let s: f64 = rhs - (c..i).map(|k| l[i * n + k] * inv[k * n + c]).sum::<f64>();
            inv[i * n + c] = s / l[i * n + i];
        }
    }
    let mut t = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            t[j * n + i] = inv[i * n + j];
        }
    }
    t
}

impl Gmm {
    /// A mixture with the given parameters (`covariances`: per component a
    /// `dim × dim` matrix for `Full`, `dim` variances for `Diagonal`).
    pub fn from_parameters(
        dim: usize,
        covariance: Covariance,
        weights: &[f64],
        means: &[f64],
        covariances: &[f64],
    ) -> Result<Gmm, GmmError> {
        let k = weights.len();
        assert_eq!(means.len(), k * dim, "means are components × dim");
        let mut gmm = Gmm {
            dim,
            covariance,
            weights: weights.to_vec(),
            means: means.to_vec(),
            precision_factors: Vec::new(),
            log_det_precision: Vec::new(),
            history: Vec::new(),
            converged: false,
        };
        gmm.set_covariances(covariances, 0.0)?;
        Ok(gmm)
    }

    pub fn components(&self) -> usize {
        self.weights.len()
    }

    /// The covariance matrices (full) or variances (diagonal), recomputed from the factors.
    pub fn covariances(&self) -> Vec<f64> {
        let d = self.dim;
        match self.covariance {
            Covariance::Diagonal => self.precision_factors.iter().map(|p| 1.0 / (p * p)).collect(),
            Covariance::Full => {
                let mut out = Vec::with_capacity(self.components() * d * d);
                for p in self.precision_factors.chunks(d * d) {
                    // Σ = L·Lᵀ with L = P⁻ᵀ; Σ⁻¹ = P·Pᵀ, so invert P·Pᵀ through its Cholesky factor.
                    let mut prec = vec![0.0; d * d];
                    for i in 0..d {
                        for j in 0..d {
                            prec[i * d + j] = (0..d).map(|k| p[i * d + k] * p[j * d + k]).sum();
                        }
                    }
                    let lp = cholesky(&prec, d).expect("a precision from a Cholesky factor is positive definite");
                    let u = inverse_transpose_lower(&lp, d); // (Lp⁻¹)ᵀ; Σ = Lp⁻ᵀ·Lp⁻¹ = u·uᵀ
                    for i in 0..d {
                        for j in 0..d {
                            out.push((0..d).map(|k| u[i * d + k] * u[j * d + k]).sum());
                        }
                    }
                }
                out
            }
        }
    }

    /// Factorizes the covariances plus `reg` on the diagonal; a singular one
    /// is retried with ten and a hundred times `reg` (at least 1e-9).
    fn set_covariances(&mut self, covariances: &[f64], reg: f64) -> Result<(), GmmError> {
        let (k, d) = (self.components(), self.dim);
        self.precision_factors.clear();
        self.log_det_precision.clear();
        for c in 0..k {
            match self.covariance {
                Covariance::Diagonal => {
                    let var = &covariances[c * d..(c + 1) * d];
                    let mut log_det = 0.0;
                    for &v in var {
                        let v = v + reg;
                        if v <= 0.0 || !v.is_finite() {
                            return Err(GmmError::Singular { component: c, reg });
                        }
                        self.precision_factors.push(1.0 / v.sqrt());
                        log_det -= 0.5 * v.ln();
                    }
                    self.log_det_precision.push(log_det);
                }
                Covariance::Full => {
                    let cov = &covariances[c * d * d..(c + 1) * d * d];
                    let mut tried = reg;
                    let l = loop {
                        let mut a = cov.to_vec();
                        (0..d).for_each(|i| a[i * d + i] += tried);
                        if let Some(l) = cholesky(&a, d) {
                            break l;
                        }
                        if tried >= 100.0 * reg.max(1e-9) {
                            return Err(GmmError::Singular { component: c, reg: tried });
                        }
                        tried = if tried == 0.0 { 1e-9 } else { tried * 10.0 };
                    };
                    self.log_det_precision.push(-(0..d).map(|i| l[i * d + i].ln()).sum::<f64>());
                    self.precision_factors.extend(inverse_transpose_lower(&l, d));
                }
            }
        }
        Ok(())
    }

    /// `log w_k + log N(x_n | μ_k, Σ_k)` for every point (rows of `x`) and component: `n × k`.
    fn weighted_log_prob(&self, x: &[f32]) -> Vec<f64> {
        let (k, d) = (self.components(), self.dim);
        let n = x.len() / d;
        let mut out = vec![0.0; n * k];
        let mut y = vec![0.0f32; n * d];
        for c in 0..k {
            let mean = &self.means[c * d..(c + 1) * d];
            let constant = self.weights[c].ln() - 0.5 * d as f64 * LN_2PI + self.log_det_precision[c];
            match self.covariance {
                Covariance::Full => {
                    let p = &self.precision_factors[c * d * d..(c + 1) * d * d];
                    // y = x·P - μ·P, the product on feint-nn's kernel.
                    let p32: Vec<f32> = p.iter().map(|&v| v as f32).collect();
                    y.fill(0.0);
                    matmul_acc(x, &p32, &mut y, d, d);
                    let shift: Vec<f64> = (0..d).map(|j| (0..d).map(|i| mean[i] * p[i * d + j]).sum()).collect();
                    for (row, o) in y.chunks(d).zip(out.iter_mut().skip(c).step_by(k)) {
                        let q: f64 = row.iter().zip(&shift).map(|(&v, &s)| (f64::from(v) - s).powi(2)).sum();
                        *o = constant - 0.5 * q;
                    }
                }
                Covariance::Diagonal => {
                    let p = &self.precision_factors[c * d..(c + 1) * d];
                    for (row, o) in x.chunks(d).zip(out.iter_mut().skip(c).step_by(k)) {
                        let q: f64 =
                            row.iter().zip(mean).zip(p).map(|((&v, &m), &pr)| ((f64::from(v) - m) * pr).powi(2)).sum();
                        *o = constant - 0.5 * q;
                    }
                }
            }
        }
        out
    }

    /// The log-likelihood of every point (rows of `x`, `dim` wide).
    ///
    /// # Panics
    /// If `x` is not a whole number of rows.
    pub fn score_samples(&self, x: &[f32]) -> Vec<f64> {
        assert_eq!(x.len() % self.dim, 0, "points are rows of {} values", self.dim);
        self.weighted_log_prob(x).chunks(self.components()).map(logsumexp).collect()
    }

    /// Fits a mixture to the rows of `x` by EM from a k-means++ start.
    pub fn fit(x: &[f32], dim: usize, cfg: &GmmConfig) -> Result<Gmm, GmmError> {
        assert!(dim > 0 && x.len().is_multiple_of(dim), "points are rows of {dim} values");
        check_finite(x, dim)?;
        let (n, k) = (x.len() / dim, cfg.components);
        if k == 0 || n < 2 * k {
            return Err(GmmError::TooFewPoints { components: k, points: n });
        }
        let mut resp = kmeans_start(x, dim, k, cfg.seed);
        let mut gmm = Gmm {
            dim,
            covariance: cfg.covariance,
            weights: vec![1.0 / k as f64; k],
            means: vec![0.0; k * dim],
            precision_factors: Vec::new(),
            log_det_precision: Vec::new(),
            history: Vec::new(),
            converged: false,
        };
        gmm.m_step(x, &resp, cfg.reg)?;
        for _ in 0..cfg.max_iter {
            let log_prob = gmm.weighted_log_prob(x);
            let mut total = 0.0;
            for (lp, r) in log_prob.chunks(k).zip(resp.chunks_mut(k)) {
                let norm = logsumexp(lp);
                total += norm;
                r.iter_mut().zip(lp).for_each(|(r, &l)| *r = (l - norm).exp());
            }
            let mean = total / n as f64;
            let gain = gmm.history.last().map_or(f64::INFINITY, |&prev| mean - prev);
            gmm.history.push(mean);
            if gain.abs() < cfg.tol {
                gmm.converged = true;
                break;
            }
            gmm.m_step(x, &resp, cfg.reg)?;
        }
        Ok(gmm)
    }

    /// Weights, means and covariances from the responsibilities `resp` (`n × k`).
    fn m_step(&mut self, x: &[f32], resp: &[f64], reg: f64) -> Result<(), GmmError> {
        let (k, d) = (self.components(), self.dim);
        let n = x.len() / d;
        // As scikit-learn: a tiny floor so an empty component divides by something.
        let nk: Vec<f64> = (0..k).map(|c| resp.iter().skip(c).step_by(k).sum::<f64>() + 10.0 * f64::EPSILON).collect();
        self.weights = nk.iter().map(|&m| m / n as f64).collect();
        self.means.fill(0.0);
        for (row, r) in x.chunks(d).zip(resp.chunks(k)) {
            for (mean, &rc) in self.means.chunks_mut(d).zip(r) {
                mean.iter_mut().zip(row).for_each(|(m, &v)| *m += rc * f64::from(v));
            }
        }
        for (mean, &total) in self.means.chunks_mut(d).zip(&nk) {
            mean.iter_mut().for_each(|m| *m /= total);
        }
        let mut covs = Vec::with_capacity(k * if self.covariance == Covariance::Full { d * d } else { d });
        let mut a = vec![0.0f32; n * d];
        for c in 0..k {
            let mean = &self.means[c * d..(c + 1) * d];
            match self.covariance {
                Covariance::Diagonal => {
                    let mut var = vec![0.0; d];
                    for (row, r) in x.chunks(d).zip(resp.chunks(k)) {
                        var.iter_mut()
                            .zip(row)
                            .zip(mean)
                            .for_each(|((s, &v), &m)| *s += r[c] * (f64::from(v) - m).powi(2));
                    }
                    covs.extend(var.iter().map(|s| s / nk[c]));
                }
                Covariance::Full => {
                    // A = √r ⊙ (x - μ); Σ = AᵀA / N_k on feint-nn's kernel.
                    for ((arow, row), r) in a.chunks_mut(d).zip(x.chunks(d)).zip(resp.chunks(k)) {
                        let w = r[c].sqrt();
                        arow.iter_mut()
                            .zip(row)
                            .zip(mean)
                            .for_each(|((o, &v), &m)| *o = (w * (f64::from(v) - m)) as f32);
                    }
                    let mut scatter = vec![0.0f32; d * d];
                    matmul_tn_acc(&a, &a, &mut scatter, d, d);
                    // Symmetrize what f32 rounding left unsymmetric.
                    for i in 0..d {
                        for j in 0..d {
                            let s = 0.5 * (f64::from(scatter[i * d + j]) + f64::from(scatter[j * d + i]));
                            covs.push(s / nk[c]);
                        }
                    }
                }
            }
        }
        self.set_covariances(&covs, reg)
    }
}

/// k-means restarts of the initialization; the one of least inertia starts EM.
const KMEANS_RESTARTS: usize = 4;

/// One-hot responsibilities from the best of [`KMEANS_RESTARTS`] k-means runs.
fn kmeans_start(x: &[f32], dim: usize, k: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (label, _) = (0..KMEANS_RESTARTS)
        .map(|_| kmeans(x, dim, k, &mut rng))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one restart");
    let mut resp = vec![0.0; label.len() * k];
    label.iter().enumerate().for_each(|(i, &l)| resp[i * k + l] = 1.0);
    resp
}

/// k-means++ seeding and ten Lloyd iterations: each point's cluster, and the inertia.
fn kmeans(x: &[f32], dim: usize, k: usize, rng: &mut ChaCha8Rng) -> (Vec<usize>, f64) {
    let n = x.len() / dim;
    let dist2 = |a: &[f32], b: &[f64]| a.iter().zip(b).map(|(&u, &v)| (f64::from(u) - v).powi(2)).sum::<f64>();
    let row = |i: usize| &x[i * dim..(i + 1) * dim];
    let mut centers: Vec<f64> = row(rng.random_range(0..n)).iter().map(|&v| f64::from(v)).collect();
    let mut nearest: Vec<f64> = (0..n).map(|i| dist2(row(i), &centers[..dim])).collect();
    while centers.len() < k * dim {
        let total: f64 = nearest.iter().sum();
        let pick = if total > 0.0 {
            let mut t = rng.random_range(0.0..total);
            nearest.iter().position(|&d| {
                t -= d;
                t < 0.0
            })
        } else {
            None
        }
        .unwrap_or_else(|| rng.random_range(0..n));
        let start = centers.len();
        centers.extend(row(pick).iter().map(|&v| f64::from(v)));
        for (i, d) in nearest.iter_mut().enumerate() {
            *d = d.min(dist2(row(i), &centers[start..]));
        }
    }
    let mut label = vec![0usize; n];
    for _ in 0..10 {
        for (i, l) in label.iter_mut().enumerate() {
            *l = (0..k)
                .min_by(|&a, &b| {
                    dist2(row(i), &centers[a * dim..(a + 1) * dim])
                        .total_cmp(&dist2(row(i), &centers[b * dim..(b + 1) * dim]))
                })
                .expect("k > 0");
        }
        let mut sums = vec![0.0; k * dim];
        let mut counts = vec![0usize; k];
        for (i, &l) in label.iter().enumerate() {
            counts[l] += 1;
            sums[l * dim..(l + 1) * dim].iter_mut().zip(row(i)).for_each(|(s, &v)| *s += f64::from(v));
        }
        for c in 0..k {
            if counts[c] > 0 {
                for j in 0..dim {
                    centers[c * dim + j] = sums[c * dim + j] / counts[c] as f64;
                }
            }
        }
    }
    let inertia = (0..n).map(|i| dist2(row(i), &centers[label[i] * dim..(label[i] + 1) * dim])).sum();
    (label, inertia)
}

/// A mixture fitted on standardized data, scoring in the data's own units.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Density {
    /// The training set's per-dimension mean and standard deviation (floored at [`Density::MIN_STD`]).
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    pub gmm: Gmm,
}

impl Density {
    /// A dimension that barely varies in training (a saturated unit) is
    /// scaled as if its standard deviation were this.
    pub const MIN_STD: f64 = 1e-3;

    /// Standardizes the rows of `x` (`dim` wide) and fits `cfg` there.
    pub fn fit(x: &[f32], dim: usize, cfg: &GmmConfig) -> Result<Density, GmmError> {
        assert!(dim > 0 && x.len().is_multiple_of(dim), "points are rows of {dim} values");
        check_finite(x, dim)?;
        let n = (x.len() / dim).max(1) as f64;
        let mut mean = vec![0.0; dim];
        for row in x.chunks(dim) {
            mean.iter_mut().zip(row).for_each(|(m, &v)| *m += f64::from(v) / n);
        }
        let mut var = vec![0.0; dim];
        for row in x.chunks(dim) {
            var.iter_mut().zip(row).zip(&mean).for_each(|((s, &v), &m)| *s += (f64::from(v) - m).powi(2) / n);
        }
        let std: Vec<f64> = var.iter().map(|v| v.sqrt().max(Self::MIN_STD)).collect();
        let z = standardize(x, &mean, &std);
        Ok(Density { gmm: Gmm::fit(&z, dim, cfg)?, mean, std })
    }

    /// The log-likelihood of every row of `x`, in `x`'s units.
    pub fn score_samples(&self, x: &[f32]) -> Vec<f64> {
        let jacobian: f64 = -self.std.iter().map(|s| s.ln()).sum::<f64>();
        self.gmm.score_samples(&standardize(x, &self.mean, &self.std)).into_iter().map(|l| l + jacobian).collect()
    }
}

fn standardize(x: &[f32], mean: &[f64], std: &[f64]) -> Vec<f32> {
    let d = mean.len();
    x.chunks(d)
        .flat_map(|row| row.iter().zip(mean).zip(std).map(|((&v, &m), &s)| ((f64::from(v) - m) / s) as f32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, StandardNormal};

    /// Draws `n` points from a mixture given by means and lower Cholesky factors (`x = μ + L·z`).
    fn sample(n: usize, weights: &[f64], means: &[Vec<f64>], chols: &[Vec<f64>], seed: u64) -> (Vec<f32>, Vec<usize>) {
        let d = means[0].len();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut x = Vec::with_capacity(n * d);
        let mut labels = Vec::with_capacity(n);
        for _ in 0..n {
            let mut u: f64 = rng.random();
            let c = weights.iter().position(|&w| {
                u -= w;
                u < 0.0
            });
            let c = c.unwrap_or(weights.len() - 1);
            let z: Vec<f64> = (0..d).map(|_| StandardNormal.sample(&mut rng)).collect();
            for i in 0..d {
                let lz: f64 = (0..=i).map(|j| chols[c][i * d + j] * z[j]).sum();
                x.push((means[c][i] + lz) as f32);
            }
            labels.push(c);
        }
        (x, labels)
    }

    fn lower_times_transpose(l: &[f64], d: usize) -> Vec<f64> {
        let mut s = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                s[i * d + j] = (0..d).map(|k| l[i * d + k] * l[j * d + k]).sum();
            }
        }
        s
    }

    #[test]
    fn logsumexp_is_stable() {
        assert!((logsumexp(&[0.0, 0.0]) - 2f64.ln()).abs() < 1e-12);
        assert!((logsumexp(&[-1000.0, -1000.0]) - (-1000.0 + 2f64.ln())).abs() < 1e-9);
        assert!((logsumexp(&[1000.0, 0.0]) - 1000.0).abs() < 1e-9);
        assert_eq!(logsumexp(&[f64::NEG_INFINITY]), f64::NEG_INFINITY);
    }

    /// The mixture's log-density against the 2-D Gaussian density written
    /// out by hand (determinant and inverse of a 2 × 2 matrix).
    #[test]
    fn log_likelihood_equals_the_density_written_out() {
        let weights = [0.3, 0.7];
        let means = [1.0, -2.0, -0.5, 0.25];
        let covs = [[2.0, 0.6, 0.6, 1.0], [0.5, -0.2, -0.2, 0.8]];
        let full = Gmm::from_parameters(2, Covariance::Full, &weights, &means, &covs.concat()).unwrap();
        let diag_vars = [2.0, 1.0, 0.5, 0.8];
        let diag = Gmm::from_parameters(2, Covariance::Diagonal, &weights, &means, &diag_vars).unwrap();
        let density = |x: [f64; 2], full_cov: bool| -> f64 {
            (0..2)
                .map(|c| {
                    let [a, mut b, mut cc, d] = covs[c];
                    if !full_cov {
                        (b, cc) = (0.0, 0.0);
                    }
                    let det = a * d - b * cc;
                    let (dx, dy) = (x[0] - means[2 * c], x[1] - means[2 * c + 1]);
                    let q = (d * dx * dx - (b + cc) * dx * dy + a * dy * dy) / det;
                    weights[c] * (-0.5 * q).exp() / (2.0 * std::f64::consts::PI * det.sqrt())
                })
                .sum::<f64>()
                .ln()
        };
        let points: [[f64; 2]; 5] = [[0.0, 0.0], [1.0, -2.0], [3.5, 1.25], [-4.0, 2.0], [0.3, -0.9]];
        let x: Vec<f32> = points.iter().flat_map(|p| p.map(|v| v as f32)).collect();
        for (gmm, is_full) in [(&full, true), (&diag, false)] {
            for (p, got) in points.iter().zip(gmm.score_samples(&x)) {
                let want = density(*p, is_full);
                assert!((got - want).abs() < 1e-5, "{:?} at {p:?}: {got} vs {want}", gmm.covariance);
            }
        }
        // The factors give the covariances back.
        for (got, want) in full.covariances().iter().zip(covs.concat()) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    /// With one component EM's answer is the maximum-likelihood Gaussian:
    /// the sample mean and (biased) covariance, with mean log-likelihood
    /// `-½(d(1 + ln 2π) + ln det S)` on the training data.
    #[test]
    fn one_component_is_the_sample_mean_and_covariance() {
        let d = 3;
        let l = vec![1.0, 0.0, 0.0, 0.8, 0.6, 0.0, -0.3, 0.2, 0.5];
        let (x, _) = sample(4000, &[1.0], &[vec![2.0, -1.0, 0.5]], &[l], 7);
        let n = x.len() / d;
        let mean: Vec<f64> =
            (0..d).map(|j| x.iter().skip(j).step_by(d).map(|&v| f64::from(v)).sum::<f64>() / n as f64).collect();
        let mut s = vec![0.0; d * d];
        for row in x.chunks(d) {
            for i in 0..d {
                for j in 0..d {
                    s[i * d + j] += (f64::from(row[i]) - mean[i]) * (f64::from(row[j]) - mean[j]) / n as f64;
                }
            }
        }
        let cfg = GmmConfig { components: 1, reg: 0.0, ..GmmConfig::default() };
        for covariance in [Covariance::Full, Covariance::Diagonal] {
            let gmm = Gmm::fit(&x, d, &GmmConfig { covariance, ..cfg }).unwrap();
            gmm.means.iter().zip(&mean).for_each(|(a, b)| assert!((a - b).abs() < 1e-9, "{a} vs {b}"));
            let want: Vec<f64> = match covariance {
                Covariance::Full => s.clone(),
                Covariance::Diagonal => (0..d).map(|i| s[i * d + i]).collect(),
            };
            gmm.covariances().iter().zip(&want).for_each(|(a, b)| assert!((a - b).abs() < 1e-4, "{a} vs {b}"));
            let log_det: f64 = match covariance {
                Covariance::Full => 2.0 * (0..d).map(|i| cholesky(&s, d).unwrap()[i * d + i].ln()).sum::<f64>(),
                Covariance::Diagonal => want.iter().map(|v| v.ln()).sum(),
            };
            let analytic = -0.5 * (d as f64 * (1.0 + LN_2PI) + log_det);
            let got = gmm.score_samples(&x).iter().sum::<f64>() / n as f64;
            assert!((got - analytic).abs() < 1e-4, "{covariance}: {got} vs {analytic}");
        }
    }

    fn recovers(covariance: Covariance) {
        let d = 4;
        let weights = [0.5, 0.3, 0.2];
        let means = vec![vec![0.0, 0.0, 0.0, 0.0], vec![6.0, 6.0, 0.0, -3.0], vec![-5.0, 4.0, 5.0, 2.0]];
        let mut chols = vec![
            vec![1.0, 0.0, 0.0, 0.0, 0.5, 0.8, 0.0, 0.0, 0.0, 0.3, 0.6, 0.0, 0.2, 0.0, 0.1, 0.9],
            vec![0.7, 0.0, 0.0, 0.0, -0.4, 1.1, 0.0, 0.0, 0.3, 0.0, 0.5, 0.0, 0.0, 0.2, 0.0, 0.6],
            vec![1.2, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.6, 0.0, 0.8, 0.0, 0.0, 0.0, -0.3, 0.4],
        ];
        if covariance == Covariance::Diagonal {
            for l in &mut chols {
                (0..d).for_each(|i| (0..i).for_each(|j| l[i * d + j] = 0.0));
            }
        }
        let (x, _) = sample(6000, &weights, &means, &chols, 11);
        let (held_out, _) = sample(3000, &weights, &means, &chols, 12);
        let gmm = Gmm::fit(&x, d, &GmmConfig { components: 3, covariance, reg: 1e-6, ..GmmConfig::default() }).unwrap();
        assert!(gmm.converged, "{:?}", gmm.history);
        let cov = gmm.covariances();
        let per = if covariance == Covariance::Full { d * d } else { d };
        for c in 0..3 {
            let (f, _) = (0..3)
                .map(|f| (f, (0..d).map(|j| (gmm.means[f * d + j] - means[c][j]).powi(2)).sum::<f64>()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!((gmm.weights[f] - weights[c]).abs() < 0.03, "weight {c}: {:?}", gmm.weights);
            (0..d).for_each(|j| assert!((gmm.means[f * d + j] - means[c][j]).abs() < 0.1, "mean {c}"));
            let true_cov = lower_times_transpose(&chols[c], d);
            let true_cov: Vec<f64> =
                if covariance == Covariance::Full { true_cov } else { (0..d).map(|i| true_cov[i * d + i]).collect() };
            for (got, want) in cov[f * per..(f + 1) * per].iter().zip(&true_cov) {
                assert!((got - want).abs() < 0.15, "{covariance} covariance {c}: {got} vs {want}");
            }
        }
        // On held-out data the fitted mixture scores as the true one does.
        let covs: Vec<f64> = chols
            .iter()
            .flat_map(|l| {
                let s = lower_times_transpose(l, d);
                if covariance == Covariance::Full { s } else { (0..d).map(|i| s[i * d + i]).collect() }
            })
            .collect();
        let truth = Gmm::from_parameters(d, covariance, &weights, &means.concat(), &covs).unwrap();
        let mean = |g: &Gmm| g.score_samples(&held_out).iter().sum::<f64>() / 3000.0;
        assert!((mean(&gmm) - mean(&truth)).abs() < 0.02, "{covariance}: {} vs {}", mean(&gmm), mean(&truth));
        // EM never lowers the likelihood (up to f32 rounding of the products).
        assert!(gmm.history.windows(2).all(|w| w[1] >= w[0] - 1e-6), "{:?}", gmm.history);
    }

    #[test]
    fn em_recovers_a_known_full_covariance_mixture() {
        recovers(Covariance::Full);
    }

    #[test]
    fn em_recovers_a_known_diagonal_mixture() {
        recovers(Covariance::Diagonal);
    }

    /// At 128 dimensions and a scale of 10⁴ the fit stays finite, and scaling
    /// the data by `a` shifts every log-likelihood by exactly `-d ln a`.
    #[test]
    fn standardization_makes_the_fit_scale_free_at_128_dimensions() {
        let d = 128;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Two clusters with correlated dimensions: x = μ_c + A·z.
        let a: Vec<f64> = (0..d * 8).map(|_| StandardNormal.sample(&mut rng)).collect();
        let point = |rng: &mut ChaCha8Rng, c: usize| -> Vec<f64> {
            let z: Vec<f64> = (0..8).map(|_| StandardNormal.sample(rng)).collect();
            (0..d)
                .map(|i| {
                    3.0 * c as f64
                        + (0..8).map(|j| a[i * 8 + j] * z[j]).sum::<f64>()
                        + 0.3 * Distribution::<f64>::sample(&StandardNormal, rng)
                })
                .collect()
        };
        let raw: Vec<f64> = (0..1500).flat_map(|i| point(&mut rng, i % 2)).collect();
        let (scale, shift) = (1e4, 5.0);
        let x: Vec<f32> = raw.iter().map(|&v| v as f32).collect();
        let y: Vec<f32> = raw.iter().map(|&v| (v * scale + shift) as f32).collect();
        let cfg = GmmConfig { components: 2, ..GmmConfig::default() };
        let (fx, fy) = (Density::fit(&x, d, &cfg).unwrap(), Density::fit(&y, d, &cfg).unwrap());
        let (lx, ly) = (fx.score_samples(&x), fy.score_samples(&y));
        assert!(lx.iter().chain(&ly).all(|l| l.is_finite()));
        let expected = -(d as f64) * f64::ln(scale);
        for (a, b) in lx.iter().zip(&ly).take(50) {
            assert!((b - a - expected).abs() < 0.05, "{b} - {a} != {expected}");
        }
        // Without standardization the raw fit at that scale is a different, worse-conditioned problem;
        // the standardized one gives the two clusters about equal weight.
        assert!(fx.gmm.weights.iter().all(|&w| (w - 0.5).abs() < 0.05), "{:?}", fx.gmm.weights);
    }

    #[test]
    fn bad_input_is_named() {
        let cfg = GmmConfig::default();
        assert!(matches!(Gmm::fit(&[0.0; 10], 1, &cfg), Err(GmmError::TooFewPoints { components: 10, points: 10 })));
        let mut x = vec![0.5f32; 100];
        x[42] = f32::NAN;
        assert!(matches!(Gmm::fit(&x, 2, &cfg), Err(GmmError::NonFinite { row: 21 })));
    }
}
