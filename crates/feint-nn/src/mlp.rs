//! A trainable multilayer perceptron: `tanh` on every hidden layer, a linear
//! output, and all parameters in one flat vector laid out layer by layer
//! (each layer's `[inputs, outputs]` row-major weight, then its bias), so that
//! an optimizer and global gradient-norm clipping see them as a single slice
//! and a gradient is a vector of the same layout. [`Mlp::forward`] keeps the
//! activations backpropagation needs in a reusable [`MlpCache`];
//! [`Mlp::backward`] adds the parameter gradient of a loss into a flat
//! gradient vector; [`Mlp::forward_into`] is the cache-free inference path.
//! Initialization follows CleanRL's `layer_init`: orthogonal weights (gain
//! `√2` on hidden layers, the caller's on the output layer) and zero biases.

use std::ops::Range;

use rand::Rng;
use rand_distr::StandardNormal;

use crate::activation::tanh_inplace;
use crate::gemm::{Out, matmul_acc, matmul_nt_into, matmul_tn_into};

/// A multilayer perceptron over row-major batches: layer `l` maps
/// `sizes[l]` inputs to `sizes[l + 1]` outputs, followed by `tanh` on all
/// but the last layer.
///
/// One optimization step of a value head on the loss `½·Σ(v - R)²`, whose
/// gradient with respect to the output `v` is `v - R`:
///
/// ```
/// use feint_nn::{Adam, Mlp, MlpCache, clip_grad_norm};
/// use rand::SeedableRng;
///
/// let mut value = Mlp::new(&[4, 64, 64, 1], 1.0, &mut rand::rngs::StdRng::seed_from_u64(0));
/// let mut adam = Adam::new(value.num_params(), 3e-4, 1e-5);
/// let (mut cache, mut grad) = (MlpCache::default(), vec![0.0; value.num_params()]);
/// let (obs, returns) = ([0.1f32; 8], [1.0f32, -1.0]);
///
/// let v = value.forward(&obs, 2, &mut cache);
/// let d_out: Vec<f32> = v.iter().zip(&returns).map(|(v, r)| v - r).collect();
/// grad.fill(0.0);
/// value.backward(&obs, &mut cache, &d_out, &mut grad);
/// let norm = clip_grad_norm(&mut [&mut grad], 0.5);
/// adam.step(value.params_mut(), &grad);
/// assert!(norm > 0.0 && adam.t == 1);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    params: Vec<f32>,
}

/// The activations of one [`Mlp::forward`] pass, kept for
/// [`Mlp::backward`], and the backward pass's working buffers. Buffers grow
/// to the largest batch seen and are reused after that without allocating.
#[derive(Debug, Clone, Default)]
pub struct MlpCache {
    batch: usize,
    /// Every layer's output (after `tanh` on hidden layers) at `acts[l + 1]`;
    /// `acts[0]` stays empty (the input is the caller's, which `backward`
    /// is given again rather than a copy kept here).
    acts: Vec<Vec<f32>>,
    /// Ping-pong buffers for the gradient with respect to a hidden layer.
    delta: [Vec<f32>; 2],
}

impl Mlp {
    /// Gain of the orthogonal initialization of hidden layers, as CleanRL's
    /// `layer_init` default `std=np.sqrt(2)`.
    pub const HIDDEN_GAIN: f32 = std::f32::consts::SQRT_2;

    /// A freshly initialized network with layer widths `sizes` (input first,
    /// output last): every weight orthogonal as `torch.nn.init.orthogonal_`
    /// draws it, with gain [`HIDDEN_GAIN`](Self::HIDDEN_GAIN) on hidden layers
    /// and `output_gain` on the output layer (CleanRL uses 0.01 for a policy
    /// mean and 1.0 for a value head), every bias zero.
    ///
    /// # Panics
    /// If `sizes` has fewer than two entries or a zero entry.
    pub fn new<R: Rng + ?Sized>(sizes: &[usize], output_gain: f32, rng: &mut R) -> Self {
        let mut mlp = Self::from_params(sizes, vec![0.0; param_count(sizes)]);
        let last = mlp.num_layers() - 1;
        for l in 0..=last {
            let gain = if l == last { output_gain } else { Self::HIDDEN_GAIN };
            let weight = orthogonal(sizes[l], sizes[l + 1], gain, rng);
            mlp.layer_mut(l).0.copy_from_slice(&weight);
        }
        mlp
    }

    /// A network with layer widths `sizes` and the flat parameter vector
    /// `params` (as [`params`](Self::params) returns it), for loading
    /// checkpoints.
    ///
    /// # Panics
    /// If `sizes` has fewer than two entries or a zero entry, or `params`
    /// does not have [`num_params`](Self::num_params) values for them.
    pub fn from_params(sizes: &[usize], params: Vec<f32>) -> Self {
        assert!(sizes.len() >= 2, "Mlp: needs at least an input and an output size, got {sizes:?}");
        assert!(!sizes.contains(&0), "Mlp: zero-sized layer in {sizes:?}");
        let want = param_count(sizes);
        assert_eq!(params.len(), want, "Mlp: {sizes:?} takes {want} parameters");
        Self { sizes: sizes.to_vec(), params }
    }

    /// The layer widths, input first and output last.
    pub fn layer_sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The number of (weight, bias) layers: `layer_sizes().len() - 1`.
    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    pub fn outputs(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// The parameter count of a network with layer sizes `sizes`.
    pub fn param_count(sizes: &[usize]) -> usize {
        sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// The length of the parameter vector, and of a gradient vector.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters: layer by layer, the `[inputs, outputs]` row-major
    /// weight followed by the bias.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Where layer `l`'s weight and bias lie in the parameter vector (and in
    /// any gradient vector of the same layout).
    ///
    /// # Panics
    /// If `l >= num_layers()`.
    pub fn layer_ranges(&self, l: usize) -> (Range<usize>, Range<usize>) {
        assert!(l < self.num_layers(), "Mlp: no layer {l} in {:?}", self.sizes);
        let start = param_count(&self.sizes[..=l]);
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let bias_start = start + n_in * n_out;
        (start..bias_start, bias_start..bias_start + n_out)
    }

    /// Layer `l`'s weight (`[inputs, outputs]` row-major) and bias.
    ///
    /// # Panics
    /// If `l >= num_layers()`.
    pub fn layer(&self, l: usize) -> (&[f32], &[f32]) {
        let (w, b) = self.layer_ranges(l);
        (&self.params[w], &self.params[b])
    }

    /// Layer `l`'s weight and bias, mutably.
    ///
    /// # Panics
    /// If `l >= num_layers()`.
    pub fn layer_mut(&mut self, l: usize) -> (&mut [f32], &mut [f32]) {
        let (w, b) = self.layer_ranges(l);
        let (weight, bias) = self.params[w.start..b.end].split_at_mut(w.len());
        (weight, bias)
    }

    /// Runs the network on `x` (`[batch, inputs]` row-major) and returns its
    /// output (`[batch, outputs]`), keeping in `cache` what
    /// [`backward`](Self::backward) needs. Allocates only while `cache` grows
    /// to a batch size or network shape larger than it has seen.
    ///
    /// # Panics
    /// If `x` is not `batch * inputs()` long.
    pub fn forward<'c>(&self, x: &[f32], batch: usize, cache: &'c mut MlpCache) -> &'c [f32] {
        assert_eq!(x.len(), batch * self.inputs(), "Mlp::forward: x is not {batch}x{}", self.inputs());
        self.prepare(cache, batch);
        self.layer_forward(0, x, &mut cache.acts[1]);
        self.forward_rest(cache)
    }

    /// [`forward`](Self::forward) of the input of which `first` holds the
    /// first layers of `joined` ([`FirstLayers::forward`]'s output), this
    /// network being `joined`'s network `i`: the same output, bits and cache.
    ///
    /// # Panics
    /// If network `i` of `joined` does not have this network's first layer's
    /// shape, or `first` is not whole rows of `joined`.
    pub fn forward_from<'c>(
        &self,
        joined: &FirstLayers,
        i: usize,
        first: &[f32],
        cache: &'c mut MlpCache,
    ) -> &'c [f32] {
        let (offset, width) = joined.columns[i];
        let fits = joined.inputs == self.inputs() && width == self.sizes[1] && self.num_layers() > 1;
        assert!(
            fits,
            "Mlp::forward_from: network {i} of the joined first layers is not this {:?} network's",
            self.sizes
        );
        let total = joined.width();
        let batch = first.len() / total;
        assert_eq!(first.len(), batch * total, "Mlp::forward_from: first is not whole rows of {total}");
        self.prepare(cache, batch);
        for (dst, src) in cache.acts[1].chunks_exact_mut(width).zip(first.chunks_exact(total)) {
            dst.copy_from_slice(&src[offset..offset + width]);
        }
        self.forward_rest(cache)
    }

    /// Sizes `cache` for a forward pass of `batch` rows.
    fn prepare(&self, cache: &mut MlpCache, batch: usize) {
        cache.batch = batch;
        cache.acts.resize_with(self.sizes.len(), Vec::new);
        for (act, &width) in cache.acts.iter_mut().zip(&self.sizes).skip(1) {
            act.resize(batch * width, 0.0);
        }
        for delta in &mut cache.delta {
            delta.resize(batch * self.max_hidden(), 0.0);
        }
    }

    /// The layers after the first, from the first's output in `cache`.
    fn forward_rest<'c>(&self, cache: &'c mut MlpCache) -> &'c [f32] {
        for l in 1..self.num_layers() {
            let (done, rest) = cache.acts.split_at_mut(l + 1);
            self.layer_forward(l, &done[l], &mut rest[0]);
        }
        &cache.acts[self.num_layers()]
    }

    /// Adds to `grad` (laid out as [`params`](Self::params)) the gradient of
    /// a loss with respect to the parameters, given `d_out`, the loss's
    /// gradient with respect to the output of the [`forward`](Self::forward)
    /// pass of `x` whose activations `cache` holds (which must have run with
    /// the current parameters). Adding rather than overwriting lets several
    /// losses, or several batches, sum into one gradient;
    /// [`gradient`](Self::gradient) writes a fresh one. `cache` stays valid
    /// for further backward passes.
    ///
    /// # Panics
    /// If `cache` does not hold a forward pass of a network of this shape,
    /// `x` or `d_out` is not `[batch, inputs]` or `[batch, outputs]` for
    /// that pass's batch, or `grad` is not [`num_params`](Self::num_params) long.
    pub fn backward(&self, x: &[f32], cache: &mut MlpCache, d_out: &[f32], grad: &mut [f32]) {
        self.backprop(x, cache, d_out, grad, Out::Add);
    }

    /// [`backward`](Self::backward) into `grad` whatever it held: the same
    /// bits as adding to zeros, without zeroing it first.
    pub fn gradient(&self, x: &[f32], cache: &mut MlpCache, d_out: &[f32], grad: &mut [f32]) {
        self.backprop(x, cache, d_out, grad, Out::Write);
    }

    fn backprop(&self, x: &[f32], cache: &mut MlpCache, d_out: &[f32], grad: &mut [f32], out: Out) {
        let batch = cache.batch;
        let fits = cache.acts.len() == self.sizes.len()
            && cache.acts.iter().zip(&self.sizes).skip(1).all(|(act, &width)| act.len() == batch * width);
        assert!(fits, "Mlp::backward: cache does not hold a forward pass of an {:?} network", self.sizes);
        assert_eq!(x.len(), batch * self.inputs(), "Mlp::backward: x is not the forward pass's {batch} rows");
        assert_eq!(d_out.len(), batch * self.outputs(), "Mlp::backward: d_out is not {batch}x{}", self.outputs());
        assert_eq!(grad.len(), self.num_params(), "Mlp::backward: grad is not {} long", self.num_params());
        let last = self.num_layers() - 1;
        let MlpCache { acts, delta: [d_layer, d_below], .. } = cache;
        for l in (0..=last).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            // The gradient with respect to this layer's pre-activation output.
            let dz = if l == last { d_out } else { &d_layer[..batch * n_out] };
            let (w, b) = self.layer_ranges(l);
            let input = if l == 0 { x } else { &acts[l] };
            matmul_tn_into(input, dz, &mut grad[w.clone()], n_in, n_out, out);
            let d_bias = &mut grad[b];
            if out == Out::Write {
                d_bias.fill(0.0);
            }
            for row in dz.chunks_exact(n_out) {
                for (g, d) in d_bias.iter_mut().zip(row) {
                    *g += d;
                }
            }
            if l > 0 {
                // Through the weight to the layer's input, a tanh output.
                let dx = &mut d_below[..batch * n_in];
                matmul_nt_into(dz, &self.params[w], dx, n_out, n_in, Out::Write);
                for (d, &a) in dx.iter_mut().zip(&acts[l]) {
                    *d *= 1.0 - a * a;
                }
                std::mem::swap(d_layer, d_below);
            }
        }
    }

    /// The scratch length [`forward_into`](Self::forward_into) needs for
    /// `batch` rows.
    pub fn scratch_len(&self, batch: usize) -> usize {
        (self.num_layers() - 1).min(2) * batch * self.max_hidden()
    }

    /// Runs the network on `x` (`[batch, inputs]` row-major) into `out`
    /// (`[batch, outputs]`) without keeping activations, for rollouts;
    /// `scratch` holds at least [`scratch_len(batch)`](Self::scratch_len)
    /// values (its contents are irrelevant and left undefined). Gives the
    /// same output as [`forward`](Self::forward).
    ///
    /// # Panics
    /// If `x` or `out` does not fit `batch`, or `scratch` is too short.
    pub fn forward_into(&self, x: &[f32], batch: usize, scratch: &mut [f32], out: &mut [f32]) {
        assert_eq!(x.len(), batch * self.inputs(), "Mlp::forward_into: x is not {batch}x{}", self.inputs());
        assert_eq!(out.len(), batch * self.outputs(), "Mlp::forward_into: out is not {batch}x{}", self.outputs());
        let scratch = scratch
            .get_mut(..self.scratch_len(batch))
            .expect("Mlp::forward_into: scratch shorter than scratch_len(batch)");
        // Hidden layer l writes half l % 2 and reads the other half.
        let (even, odd) = scratch.split_at_mut(batch * self.max_hidden());
        let last = self.num_layers() - 1;
        for l in 0..last {
            let (src, dst) = if l % 2 == 0 { (&*odd, &mut *even) } else { (&*even, &mut *odd) };
            let src = if l == 0 { x } else { &src[..batch * self.sizes[l]] };
            self.layer_forward(l, src, &mut dst[..batch * self.sizes[l + 1]]);
        }
        let src = match last {
            0 => x,
            _ if last % 2 == 1 => &even[..batch * self.sizes[last]],
            _ => &odd[..batch * self.sizes[last]],
        };
        self.layer_forward(last, src, out);
    }

    /// `y = x·W + b` for layer `l`, then `tanh` unless it is the output layer.
    fn layer_forward(&self, l: usize, x: &[f32], y: &mut [f32]) {
        let (weight, bias) = self.layer(l);
        for row in y.chunks_exact_mut(bias.len()) {
            row.copy_from_slice(bias);
        }
        matmul_acc(x, weight, y, self.sizes[l], self.sizes[l + 1]);
        if l + 1 < self.num_layers() {
            tanh_inplace(y);
        }
    }

    /// The widest hidden layer, or 0 without hidden layers.
    fn max_hidden(&self) -> usize {
        self.sizes[1..self.sizes.len() - 1].iter().copied().max().unwrap_or(0)
    }
}

/// The first layers of MLPs that read the same input, side by side as one
/// `[inputs, Σ widths]` weight ([`join`](Self::join)):
/// [`forward`](Self::forward) computes all of them with one matrix product,
/// which reads (and packs) the input once instead of once per network, and
/// gives every network's part the bits of its own first layer (each output
/// is the same sum, term by term, whatever the product's width; the bias
/// and `tanh` are per value). [`Mlp::forward_from`] carries on from there.
#[derive(Debug, Clone, Default)]
pub struct FirstLayers {
    inputs: usize,
    /// Each network's columns: offset and width.
    columns: Vec<(usize, usize)>,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl FirstLayers {
    /// Rebuilds from the first layers of `nets` (after their parameters changed).
    ///
    /// # Panics
    /// If `nets` is empty, the networks differ in input width, or one has no
    /// hidden layer (its first layer is then its linear output).
    pub fn join(&mut self, nets: &[&Mlp]) {
        let inputs = nets.first().expect("FirstLayers::join: no networks").inputs();
        let ok = nets.iter().all(|m| m.inputs() == inputs && m.num_layers() > 1);
        assert!(ok, "FirstLayers::join: networks of different inputs, or without a hidden layer");
        self.inputs = inputs;
        self.columns.clear();
        let mut offset = 0;
        for m in nets {
            self.columns.push((offset, m.sizes[1]));
            offset += m.sizes[1];
        }
        self.weight.resize(inputs * offset, 0.0);
        self.bias.clear();
        for (m, &(at, width)) in nets.iter().zip(&self.columns) {
            let (weight, bias) = m.layer(0);
            for (dst, src) in self.weight.chunks_exact_mut(offset).zip(weight.chunks_exact(width)) {
                dst[at..at + width].copy_from_slice(src);
            }
            self.bias.extend_from_slice(bias);
        }
    }

    /// Width of the joined output: all networks' first layers.
    pub fn width(&self) -> usize {
        self.bias.len()
    }

    /// `tanh(x·W + b)` of every network for `x` (`[batch, inputs]`), into
    /// `out` (`[batch, width]`, network after network in each row).
    ///
    /// # Panics
    /// If `x` is not whole rows of the networks' input.
    pub fn forward(&self, x: &[f32], out: &mut Vec<f32>) {
        let batch = x.len() / self.inputs.max(1);
        assert_eq!(x.len(), batch * self.inputs, "FirstLayers::forward: x is not rows of {}", self.inputs);
        out.clear();
        (0..batch).for_each(|_| out.extend_from_slice(&self.bias));
        matmul_acc(x, &self.weight, out, self.inputs, self.width());
        tanh_inplace(out);
    }
}

/// The number of parameters of layers with widths `sizes`.
fn param_count(sizes: &[usize]) -> usize {
    sizes.windows(2).map(|w| (w[0] + 1) * w[1]).sum()
}

/// A `[inputs, outputs]` row-major weight distributed as the transpose of
/// what `torch.nn.init.orthogonal_` draws for a `torch.nn.Linear`'s
/// `[outputs, inputs]` weight: the Q factor (with R's diagonal made
/// positive) of a Gaussian matrix, scaled by `gain`. Its columns are
/// orthogonal with norm `gain` when `inputs >= outputs`, its rows otherwise.
/// The QR factorization is modified Gram-Schmidt, run twice per column for
/// orthogonality to rounding ("twice is enough"), in float64.
fn orthogonal<R: Rng + ?Sized>(inputs: usize, outputs: usize, gain: f32, rng: &mut R) -> Vec<f32> {
    let (long, short) = (inputs.max(outputs), inputs.min(outputs));
    // `short` Gaussian columns of length `long`, one after another.
    let mut q: Vec<f64> = (0..long * short).map(|_| rng.sample(StandardNormal)).collect();
    for j in 0..short {
        let (done, rest) = q.split_at_mut(j * long);
        let col = &mut rest[..long];
        for _ in 0..2 {
            for prev in done.chunks_exact(long) {
                let dot: f64 = prev.iter().zip(&*col).map(|(p, c)| p * c).sum();
                for (c, p) in col.iter_mut().zip(prev) {
                    *c -= dot * p;
                }
            }
        }
        let norm = col.iter().map(|c| c * c).sum::<f64>().sqrt();
        for c in col.iter_mut() {
            *c /= norm;
        }
    }
    let gain = f64::from(gain);
    (0..inputs * outputs)
        .map(|idx| {
            let (i, o) = (idx / outputs, idx % outputs);
            // Column `o` of W is Q's column `o` when W is tall; row `i` is Q's column `i` otherwise.
            let q_idx = if inputs >= outputs { o * long + i } else { i * long + o };
            (gain * q[q_idx]) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    use super::*;

    fn rng(seed: u64) -> StdRng {
        StdRng::seed_from_u64(seed)
    }

    fn uniform(rng: &mut StdRng, len: usize, scale: f32) -> Vec<f32> {
        (0..len).map(|_| rng.random_range(-scale..scale)).collect()
    }

    /// A network with every parameter, biases included, random and nonzero.
    fn random_mlp(sizes: &[usize], seed: u64) -> Mlp {
        let mut rng = rng(seed);
        Mlp::from_params(sizes, uniform(&mut rng, param_count(sizes), 0.8))
    }

    /// `Σ out · r` of the network run in float64 with exact `tanh` on the
    /// float64 parameters `params`.
    fn reference_loss(sizes: &[usize], params: &[f64], x: &[f32], r: &[f32]) -> f64 {
        let mut act: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let mut offset = 0;
        for (l, pair) in sizes.windows(2).enumerate() {
            let (n_in, n_out) = (pair[0], pair[1]);
            let (weight, rest) = params[offset..].split_at(n_in * n_out);
            let bias = &rest[..n_out];
            offset += (n_in + 1) * n_out;
            act = act
                .chunks_exact(n_in)
                .flat_map(|row| {
                    (0..n_out).map(move |o| {
                        let z = bias[o] + row.iter().enumerate().map(|(i, v)| v * weight[i * n_out + o]).sum::<f64>();
                        if l + 2 < sizes.len() { z.tanh() } else { z }
                    })
                })
                .collect();
        }
        act.iter().zip(r).map(|(a, &r)| a * f64::from(r)).sum()
    }

    #[test]
    fn backward_matches_float64_central_differences_for_every_parameter() {
        let sizes = [5, 7, 6, 3];
        for (batch, seed) in [(4, 1), (11, 2)] {
            let mlp = random_mlp(&sizes, seed);
            let mut rng = rng(seed + 100);
            let x = uniform(&mut rng, batch * 5, 1.0);
            let r = uniform(&mut rng, batch * 3, 1.0);
            let mut cache = MlpCache::default();
            let out = mlp.forward(&x, batch, &mut cache).to_vec();
            // The loss is Σ out · r, so its gradient with respect to out is r.
            let mut grad = vec![0.0; mlp.num_params()];
            mlp.backward(&x, &mut cache, &r, &mut grad);

            let mut params: Vec<f64> = mlp.params().iter().map(|&p| f64::from(p)).collect();
            let loss: f64 = out.iter().zip(&r).map(|(o, r)| f64::from(o * r)).sum();
            assert!((loss - reference_loss(&sizes, &params, &x, &r)).abs() < 1e-5);
            let h = 1e-6;
            let mut max_err: f64 = 0.0;
            for (i, &g) in grad.iter().enumerate() {
                let p = params[i];
                params[i] = p + h;
                let up = reference_loss(&sizes, &params, &x, &r);
                params[i] = p - h;
                let down = reference_loss(&sizes, &params, &x, &r);
                params[i] = p;
                let want = (up - down) / (2.0 * h);
                let err = (f64::from(g) - want).abs();
                assert!(
                    err <= 3e-6 * (1.0 + want.abs()),
                    "batch {batch}, parameter {i}: backward {g}, differences {want}"
                );
                max_err = max_err.max(err);
            }
            let norm = grad.iter().map(|g| g * g).sum::<f32>().sqrt();
            assert!(norm > 1.0, "a gradient of norm {norm} is too small to test anything");
            eprintln!("batch {batch}: gradient norm {norm}, largest error {max_err:e}");
        }
    }

    /// Networks whose first layers run together give the outputs, bits
    /// and gradients each gives on its own, on both matrix-product paths.
    #[test]
    fn joined_first_layers_give_each_network_its_own_bits() {
        let nets = [random_mlp(&[9, 7, 6, 3], 21), random_mlp(&[9, 16, 1], 22), random_mlp(&[9, 5, 5, 5, 2], 23)];
        let mut joined = FirstLayers::default();
        joined.join(&nets.iter().collect::<Vec<_>>());
        assert_eq!(joined.width(), 7 + 16 + 5);
        for batch in [3, 40] {
            let x = uniform(&mut rng(24 + batch as u64), batch * 9, 2.0);
            let mut first = Vec::new();
            joined.forward(&x, &mut first);
            for (i, net) in nets.iter().enumerate() {
                let (mut alone, mut together) = (MlpCache::default(), MlpCache::default());
                let want = net.forward(&x, batch, &mut alone).to_vec();
                let got = net.forward_from(&joined, i, &first, &mut together).to_vec();
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "network {i}, {batch} rows");
                let d_out = uniform(&mut rng(25), want.len(), 1.0);
                let (mut g_alone, mut g_together) = (vec![0.0; net.num_params()], vec![0.0; net.num_params()]);
                net.backward(&x, &mut alone, &d_out, &mut g_alone);
                net.backward(&x, &mut together, &d_out, &mut g_together);
                assert_eq!(bits(&g_together), bits(&g_alone), "gradient of network {i}, {batch} rows");
            }
        }
    }

    #[test]
    fn backward_accumulates_into_grad() {
        let mlp = random_mlp(&[5, 7, 6, 3], 3);
        let mut rng = rng(4);
        let (x, d1, d2) = (uniform(&mut rng, 20, 1.0), uniform(&mut rng, 12, 1.0), uniform(&mut rng, 12, 1.0));
        let mut cache = MlpCache::default();
        mlp.forward(&x, 4, &mut cache);
        let fresh = |d: &[f32], cache: &mut MlpCache| {
            let mut grad = vec![0.0; mlp.num_params()];
            mlp.backward(&x, cache, d, &mut grad);
            grad
        };
        let (g1, g2) = (fresh(&d1, &mut cache), fresh(&d2, &mut cache));
        // Two backward passes into one vector give the sum of the gradients,
        // which is the gradient of the summed losses.
        let mut both = vec![0.0; mlp.num_params()];
        mlp.backward(&x, &mut cache, &d1, &mut both);
        mlp.backward(&x, &mut cache, &d2, &mut both);
        let summed: Vec<f32> = d1.iter().zip(&d2).map(|(a, b)| a + b).collect();
        let g_sum = fresh(&summed, &mut cache);
        for i in 0..mlp.num_params() {
            assert!((both[i] - (g1[i] + g2[i])).abs() < 1e-6, "parameter {i}");
            assert!((both[i] - g_sum[i]).abs() < 1e-5, "parameter {i}");
        }
        assert!(g1.iter().zip(&g2).any(|(a, b)| (a - b).abs() > 0.1));
    }

    /// `gradient` ignores what its buffer held and gives the bits of
    /// `backward` into zeros, on the few-rows and the `sgemm` paths.
    #[test]
    fn gradient_writes_the_bits_of_adding_to_zeros() {
        let mlp = random_mlp(&[5, 7, 6, 1], 5);
        let mut rng = rng(6);
        for batch in [3, 40] {
            let (x, d) = (uniform(&mut rng, batch * 5, 1.0), uniform(&mut rng, batch, 1.0));
            let mut cache = MlpCache::default();
            mlp.forward(&x, batch, &mut cache);
            let mut added = vec![0.0; mlp.num_params()];
            mlp.backward(&x, &mut cache, &d, &mut added);
            let mut written = vec![f32::NAN; mlp.num_params()];
            mlp.gradient(&x, &mut cache, &d, &mut written);
            assert!(added.iter().zip(&written).all(|(a, w)| a.to_bits() == w.to_bits()), "batch {batch}");
        }
    }

    #[test]
    fn batch_forward_matches_row_by_row_and_forward_into() {
        let mlp = random_mlp(&[5, 7, 6, 3], 5);
        let batch = 11;
        let x = uniform(&mut rng(6), batch * 5, 1.0);
        let mut cache = MlpCache::default();
        let out = mlp.forward(&x, batch, &mut cache).to_vec();
        let mut row_cache = MlpCache::default();
        for (row, want) in x.chunks_exact(5).zip(out.chunks_exact(3)) {
            let got = mlp.forward(row, 1, &mut row_cache);
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-6, "row output {g} vs batch output {w}");
            }
        }
        let mut scratch = vec![f32::NAN; mlp.scratch_len(batch)];
        let mut into = vec![f32::NAN; batch * 3];
        mlp.forward_into(&x, batch, &mut scratch, &mut into);
        assert_eq!(into, out);
    }

    #[test]
    fn forward_into_handles_every_depth() {
        for sizes in [&[4, 3][..], &[4, 9, 3], &[4, 9, 2, 3], &[4, 2, 9, 5, 3]] {
            let mlp = random_mlp(sizes, 7);
            for batch in [1, 3, 12] {
                let x = uniform(&mut rng(8), batch * 4, 1.0);
                let want = mlp.forward(&x, batch, &mut MlpCache::default()).to_vec();
                let mut scratch = vec![f32::NAN; mlp.scratch_len(batch)];
                let mut out = vec![f32::NAN; batch * 3];
                mlp.forward_into(&x, batch, &mut scratch, &mut out);
                assert_eq!(out, want, "{sizes:?} at batch {batch}");
            }
        }
    }

    #[test]
    fn cache_is_reused_across_batch_sizes() {
        let mlp = random_mlp(&[5, 7, 6, 3], 9);
        let mut cache = MlpCache::default();
        let x = uniform(&mut rng(10), 8 * 5, 1.0);
        mlp.forward(&x, 8, &mut cache);
        let capacity: Vec<usize> = cache.acts.iter().map(Vec::capacity).collect();
        // A smaller batch after a larger one reuses the buffers as they are.
        let small = mlp.forward(&x[..10], 2, &mut cache).to_vec();
        assert_eq!(small, mlp.forward(&x[..10], 2, &mut MlpCache::default()));
        assert_eq!(capacity, cache.acts.iter().map(Vec::capacity).collect::<Vec<_>>());
        let (mut grad, mut fresh) = (vec![0.0; mlp.num_params()], vec![0.0; mlp.num_params()]);
        mlp.backward(&x[..10], &mut cache, &[1.0; 6], &mut grad);
        let mut new_cache = MlpCache::default();
        mlp.forward(&x[..10], 2, &mut new_cache);
        mlp.backward(&x[..10], &mut new_cache, &[1.0; 6], &mut fresh);
        assert_eq!(grad, fresh);
    }

    /// `mᵀ·m` of a row-major `[rows, cols]` matrix, in float64.
    fn gram(m: &[f32], rows: usize, cols: usize) -> Vec<f64> {
        (0..cols * cols)
            .map(|idx| {
                (0..rows).map(|r| f64::from(m[r * cols + idx / cols]) * f64::from(m[r * cols + idx % cols])).sum()
            })
            .collect()
    }

    #[test]
    fn init_is_orthogonal_with_the_layer_gains_and_zero_biases() {
        for (sizes, output_gain) in [(&[5, 7, 6, 3][..], 1.0), (&[380, 64, 64, 17], 0.01), (&[3, 8], 2.0)] {
            let mlp = Mlp::new(sizes, output_gain, &mut rng(11));
            for l in 0..mlp.num_layers() {
                let (n_in, n_out) = (sizes[l], sizes[l + 1]);
                let gain = if l + 1 == mlp.num_layers() { output_gain } else { Mlp::HIDDEN_GAIN };
                let (weight, bias) = mlp.layer(l);
                assert!(bias.iter().all(|&b| b == 0.0));
                // WᵀW = gain²·I for tall (and square) W, W·Wᵀ = gain²·I for wide W.
                let g = if n_in >= n_out {
                    gram(weight, n_in, n_out)
                } else {
                    let transposed: Vec<f32> =
                        (0..n_in * n_out).map(|i| weight[(i % n_in) * n_out + i / n_in]).collect();
                    gram(&transposed, n_out, n_in)
                };
                let n = n_in.min(n_out);
                let want_diag = f64::from(gain).powi(2);
                for (idx, &v) in g.iter().enumerate() {
                    let want = if idx / n == idx % n { want_diag } else { 0.0 };
                    assert!((v - want).abs() < 1e-5 * want_diag, "{sizes:?} layer {l} gram[{idx}] = {v}, want {want}");
                }
                // Random directions, not a permutation of the identity.
                let nonzero = weight.iter().filter(|w| w.abs() > 1e-3 * gain).count();
                assert!(nonzero > weight.len() * 9 / 10, "{sizes:?} layer {l}");
            }
        }
    }

    #[test]
    fn init_is_deterministic_in_the_rng() {
        let a = Mlp::new(&[5, 7, 3], 0.01, &mut rng(12));
        assert_eq!(a, Mlp::new(&[5, 7, 3], 0.01, &mut rng(12)));
        assert_ne!(a, Mlp::new(&[5, 7, 3], 0.01, &mut rng(13)));
    }

    #[test]
    fn layout_and_checkpoint_round_trip() {
        let mut mlp = Mlp::new(&[5, 7, 6, 3], 1.0, &mut rng(14));
        assert_eq!((mlp.num_layers(), mlp.inputs(), mlp.outputs()), (3, 5, 3));
        assert_eq!(mlp.num_params(), 6 * 7 + 8 * 6 + 7 * 3);
        assert_eq!(mlp.layer_ranges(1), (42..84, 84..90));
        mlp.layer_mut(2).1.copy_from_slice(&[1.0, 2.0, 3.0]);
        assert_eq!(&mlp.params()[108..], &[1.0, 2.0, 3.0]);
        let loaded = Mlp::from_params(mlp.layer_sizes(), mlp.params().to_vec());
        assert_eq!(loaded, mlp);
    }

    #[test]
    #[should_panic(expected = "takes 66 parameters")]
    fn from_params_checks_length() {
        Mlp::from_params(&[5, 7, 3], vec![0.0; 65]);
    }

    #[test]
    #[should_panic(expected = "cache does not hold a forward pass")]
    fn backward_rejects_a_cache_of_another_network() {
        let (a, b) = (random_mlp(&[5, 7, 3], 15), random_mlp(&[5, 6, 3], 15));
        let mut cache = MlpCache::default();
        a.forward(&[0.0; 5], 1, &mut cache);
        b.backward(&[0.0; 5], &mut cache, &[0.0; 3], &mut vec![0.0; b.num_params()]);
    }

    /// Median wall time of `f` over `reps` runs after two warm-up runs.
    fn median_time(reps: usize, mut f: impl FnMut()) -> std::time::Duration {
        f();
        f();
        let mut times: Vec<_> = (0..reps)
            .map(|_| {
                let start = std::time::Instant::now();
                f();
                start.elapsed()
            })
            .collect();
        times.sort();
        times[reps / 2]
    }

    /// Timings of a PPO-sized policy network, single-threaded:
    /// `cargo test --release -p feint-nn -- --ignored --nocapture timings`.
    #[test]
    #[ignore = "a timing report, not a check"]
    fn timings() {
        let sizes = [380, 64, 64, 17];
        let mlp = Mlp::new(&sizes, 0.01, &mut rng(16));
        let mut rng = rng(17);
        let batch = 2048;
        let x = uniform(&mut rng, batch * sizes[0], 1.0);
        let d_out = uniform(&mut rng, batch * sizes[3], 1.0);
        let mut cache = MlpCache::default();
        let mut grad = vec![0.0; mlp.num_params()];
        let fwd = median_time(51, || {
            mlp.forward(&x, batch, &mut cache);
        });
        let bwd = median_time(51, || mlp.backward(&x, &mut cache, &d_out, &mut grad));
        let both = median_time(51, || {
            mlp.forward(&x, batch, &mut cache);
            mlp.backward(&x, &mut cache, &d_out, &mut grad);
        });
        eprintln!("{sizes:?} batch {batch}: forward {fwd:?}, backward {bwd:?}, forward+backward {both:?}");
        let machine = crate::gemm::multiply_add_rate(1, 1.0);
        for sizes in [[380, 64, 64, 17], [380, 128, 128, 1]] {
            let mlp = Mlp::new(&sizes, 0.01, &mut rng);
            let macs: usize = sizes.windows(2).map(|w| w[0] * w[1]).sum();
            for batch in [128, 256, 512, 1024, 4096] {
                let x = uniform(&mut rng, batch * sizes[0], 1.0);
                let d_out = uniform(&mut rng, batch * sizes[3], 1.0);
                let mut grad = vec![0.0; mlp.num_params()];
                let t = median_time(21, || {
                    mlp.forward(&x, batch, &mut cache);
                    mlp.backward(&x, &mut cache, &d_out, &mut grad);
                });
                let rate = (3 * macs * batch) as f64 / t.as_secs_f64();
                eprintln!("{sizes:?} batch {batch}: {t:?}, {:.0}% of sgemm 512", 100.0 * rate / machine);
            }
        }
        for batch in [1, 8, 16] {
            let mut scratch = vec![0.0; mlp.scratch_len(batch)];
            let mut out = vec![0.0; batch * sizes[3]];
            let t = median_time(2001, || mlp.forward_into(&x[..batch * sizes[0]], batch, &mut scratch, &mut out));
            eprintln!("{sizes:?} forward_into at batch {batch}: {t:?}");
        }
    }
}
