//! A trainable recurrent network in the agent zoo's LSTM-branch shape: a
//! ReLU dense embedding of the input, an
//! [`LstmCell`](crate::LstmCell)-convention LSTM over it, and a linear
//! head on the LSTM's `h`, with all parameters in one flat vector in the
//! zoo's own order (embedding weight `[inputs, hidden]` and
//! bias, LSTM kernel `[2·hidden, 4·hidden]` and bias, head weight
//! `[hidden, outputs]` and bias). [`LstmNet::step`] advances one
//! observation's state, as an agent acts; [`LstmNet::forward`] runs several
//! sequences from recorded initial states, zeroing the state where a
//! sequence marks an episode start, and keeps what [`LstmNet::backward`]
//! needs for backpropagation through time over the whole sequences
//! (truncated at their starts and at every reset). What does not depend on
//! the state (the embedding, the gates' input terms, the head) is one
//! matrix product over all steps; only the recurrent term is taken step by
//! step, for all sequences at once, forward and backward. The products
//! differ from [`LstmNet::step`]'s one-row ones in rounding only.

use crate::activation::{relu_inplace, tanh};
use crate::gemm::{matmul_acc, matmul_nt_acc, matmul_tn_acc};
use crate::lstm::{apply_gates, pre_activations};

/// Embedding, LSTM and head of `sizes = [inputs, hidden, outputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmNet {
    sizes: [usize; 3],
    params: Vec<f32>,
}

/// Sequences stored one after another (`count` of them, equally long): the
/// state each starts from (`init`, per sequence its `c` then its `h`) and,
/// per step, whether the state is zeroed before it (an episode starts).
#[derive(Debug, Clone, Copy)]
pub struct Sequences<'a> {
    pub count: usize,
    pub init: &'a [f32],
    pub resets: &'a [bool],
}

/// What [`LstmNet::forward`] keeps for [`LstmNet::backward`], time-major
/// (row `t·count + b` is sequence `b`'s step `t`), and the backward pass's
/// buffers; they grow to the largest batch seen and are reused.
#[derive(Debug, Clone, Default)]
pub struct LstmCache {
    count: usize,
    steps: usize,
    resets: Vec<bool>,
    x: Vec<f32>,
    /// The ReLU embedding, the gates (`apply_gates` leaves them where the
    /// pre-activations were), the state before and after each step.
    u: Vec<f32>,
    z: Vec<f32>,
    c_prev: Vec<f32>,
    h_prev: Vec<f32>,
    c: Vec<f32>,
    h: Vec<f32>,
    /// The output, sequence-major as the input, and time-major as the head computes it.
    out: Vec<f32>,
    head: Vec<f32>,
    d_out: Vec<f32>,
    d_h: Vec<f32>,
    d_z: Vec<f32>,
    d_u: Vec<f32>,
    d_h_next: Vec<f32>,
    d_c_next: Vec<f32>,
    /// The recurrent kernel transposed, `[4·hidden, hidden]`.
    k_hidden_t: Vec<f32>,
}

/// The parameter vector's pieces, in order.
struct Parts<T> {
    embed_w: T,
    embed_b: T,
    kernel: T,
    bias: T,
    head_w: T,
    head_b: T,
}

impl LstmNet {
    /// A network of `sizes = [inputs, hidden, outputs]` with the flat
    /// parameter vector `params` (the zoo's order, see the module).
    ///
    /// # Panics
    /// If `sizes` is not three non-zero sizes or `params` does not fit them.
    pub fn from_params(sizes: &[usize], params: Vec<f32>) -> Self {
        let sizes: [usize; 3] = sizes.try_into().expect("LstmNet: sizes are [inputs, hidden, outputs]");
        assert!(!sizes.contains(&0), "LstmNet: zero-sized layer in {sizes:?}");
        let want = Self::param_count(&sizes);
        assert_eq!(params.len(), want, "LstmNet: {sizes:?} takes {want} parameters");
        Self { sizes, params }
    }

    /// The parameter count of a network of `sizes = [inputs, hidden, outputs]`.
    pub fn param_count(sizes: &[usize]) -> usize {
        let [n, h, o] = sizes.try_into().expect("LstmNet: sizes are [inputs, hidden, outputs]");
        n * h + h + 2 * h * 4 * h + 4 * h + h * o + o
    }

    /// `[inputs, hidden, outputs]`.
    pub fn layer_sizes(&self) -> &[usize] {
        &self.sizes
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    pub fn hidden(&self) -> usize {
        self.sizes[1]
    }

    pub fn outputs(&self) -> usize {
        self.sizes[2]
    }

    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    pub fn params(&self) -> &[f32] {
        &self.params
    }

    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// The length of one sequence's state: `c` then `h`.
    pub fn state_len(&self) -> usize {
        2 * self.hidden()
    }

    /// The scratch length [`step`](Self::step) needs.
    pub fn scratch_len(&self) -> usize {
        5 * self.hidden()
    }

    fn offsets(&self) -> [usize; 6] {
        let [n, h, o] = self.sizes;
        [n * h, h, 2 * h * 4 * h, 4 * h, h * o, o]
    }

    fn parts(&self) -> Parts<&[f32]> {
        let [a, b, c, d, e, _] = self.offsets();
        let (embed_w, rest) = self.params.split_at(a);
        let (embed_b, rest) = rest.split_at(b);
        let (kernel, rest) = rest.split_at(c);
        let (bias, rest) = rest.split_at(d);
        let (head_w, head_b) = rest.split_at(e);
        Parts { embed_w, embed_b, kernel, bias, head_w, head_b }
    }

    fn parts_of<'g>(&self, grad: &'g mut [f32]) -> Parts<&'g mut [f32]> {
        let [a, b, c, d, e, _] = self.offsets();
        let (embed_w, rest) = grad.split_at_mut(a);
        let (embed_b, rest) = rest.split_at_mut(b);
        let (kernel, rest) = rest.split_at_mut(c);
        let (bias, rest) = rest.split_at_mut(d);
        let (head_w, head_b) = rest.split_at_mut(e);
        Parts { embed_w, embed_b, kernel, bias, head_w, head_b }
    }

    /// `u = relu(x·W + b)` for rows of `x`.
    fn embed(&self, p: &Parts<&[f32]>, x: &[f32], u: &mut [f32]) {
        dense(p.embed_w, p.embed_b, self.inputs(), x, u);
        relu_inplace(u);
    }

    /// One step of one sequence: `x` is one input, `state` its `c` then `h`
    /// (advanced in place), `out` the head's output; `scratch` holds at
    /// least [`scratch_len`](Self::scratch_len) values.
    ///
    /// # Panics
    /// If a length does not fit.
    pub fn step(&self, x: &[f32], state: &mut [f32], scratch: &mut [f32], out: &mut [f32]) {
        let hid = self.hidden();
        assert_eq!(x.len(), self.inputs(), "LstmNet::step: x is not {} long", self.inputs());
        assert_eq!(state.len(), 2 * hid, "LstmNet::step: state is not {} long", 2 * hid);
        assert_eq!(out.len(), self.outputs(), "LstmNet::step: out is not {} long", self.outputs());
        let p = self.parts();
        let (u, z) =
            scratch.get_mut(..5 * hid).expect("LstmNet::step: scratch shorter than scratch_len()").split_at_mut(hid);
        let (c, h) = state.split_at_mut(hid);
        self.embed(&p, x, u);
        pre_activations(p.kernel, p.bias, hid, hid, u, h, z);
        apply_gates(hid, z, c, h);
        dense(p.head_w, p.head_b, hid, h, out);
    }

    /// Runs `seqs.count` sequences stored one after another in `x` (each
    /// `steps` rows of `inputs()`), every one from its initial state and
    /// reset where `seqs.resets` says, and returns the outputs in the same
    /// order; `cache` keeps what [`backward`](Self::backward) needs.
    ///
    /// # Panics
    /// If the lengths do not fit `seqs.count` equally long sequences.
    pub fn forward<'c>(&self, x: &[f32], seqs: &Sequences, cache: &'c mut LstmCache) -> &'c [f32] {
        let [n, hid, o] = self.sizes;
        let count = seqs.count;
        let rows = x.len() / n;
        assert!(
            count > 0 && x.len() == rows * n && rows.is_multiple_of(count),
            "LstmNet::forward: x is not {count} sequences"
        );
        assert_eq!(seqs.resets.len(), rows, "LstmNet::forward: resets do not fit {rows} rows");
        assert_eq!(seqs.init.len(), count * 2 * hid, "LstmNet::forward: init is not {count} states");
        let steps = rows / count;
        let c = cache;
        (c.count, c.steps) = (count, steps);
        c.resets.resize(rows, false);
        for (buf, width) in [
            (&mut c.x, n),
            (&mut c.u, hid),
            (&mut c.z, 4 * hid),
            (&mut c.c_prev, hid),
            (&mut c.h_prev, hid),
            (&mut c.c, hid),
            (&mut c.h, hid),
            (&mut c.out, o),
            (&mut c.head, o),
        ] {
            buf.resize(rows * width, 0.0);
        }
        // Time-major copies of the inputs and resets.
        for t in 0..steps {
            for b in 0..count {
                let (src, dst) = (b * steps + t, t * count + b);
                c.x[dst * n..][..n].copy_from_slice(&x[src * n..][..n]);
                c.resets[dst] = seqs.resets[src];
            }
        }
        let p = self.parts();
        // What does not depend on the state, for all steps at once: the
        // embedding and the gates' bias and input terms.
        self.embed(&p, &c.x, &mut c.u);
        for row in c.z.chunks_exact_mut(4 * hid) {
            row.copy_from_slice(p.bias);
        }
        let (k_input, k_hidden) = p.kernel.split_at(hid * 4 * hid);
        matmul_acc(&c.u, k_input, &mut c.z, hid, 4 * hid);
        // The recurrence: each step's state, then its recurrent term and gates.
        let width = count * hid;
        for t in 0..steps {
            let now = t * width..(t + 1) * width;
            if t == 0 {
                for (b, init) in seqs.init.chunks_exact(2 * hid).enumerate() {
                    c.c_prev[b * hid..][..hid].copy_from_slice(&init[..hid]);
                    c.h_prev[b * hid..][..hid].copy_from_slice(&init[hid..]);
                }
            } else {
                let before = now.start - width..now.start;
                c.c_prev[now.clone()].copy_from_slice(&c.c[before.clone()]);
                c.h_prev[now.clone()].copy_from_slice(&c.h[before]);
            }
            for b in (0..count).filter(|&b| c.resets[t * count + b]) {
                c.c_prev[now.start + b * hid..][..hid].fill(0.0);
                c.h_prev[now.start + b * hid..][..hid].fill(0.0);
            }
            let z = &mut c.z[4 * now.start..4 * now.end];
            matmul_acc(&c.h_prev[now.clone()], k_hidden, z, hid, 4 * hid);
            c.c[now.clone()].copy_from_slice(&c.c_prev[now.clone()]);
            apply_gates(hid, z, &mut c.c[now.clone()], &mut c.h[now]);
        }
        // The head on all steps at once, its outputs back in sequence order.
        dense(p.head_w, p.head_b, hid, &c.h, &mut c.head);
        for t in 0..steps {
            for b in 0..count {
                c.out[(b * steps + t) * o..][..o].copy_from_slice(&c.head[(t * count + b) * o..][..o]);
            }
        }
        &c.out
    }

    /// Adds to `grad` (laid out as [`params`](Self::params)) the gradient of
    /// a loss given `d_out`, its gradient with respect to the outputs of the
    /// [`forward`](Self::forward) pass `cache` holds (same order), through
    /// time back to each sequence's start; nothing flows past a reset or
    /// into the initial states.
    ///
    /// # Panics
    /// If `cache` holds no pass of a network of this shape, or `d_out` or
    /// `grad` does not fit.
    pub fn backward(&self, cache: &mut LstmCache, d_out: &[f32], grad: &mut [f32]) {
        let [n, hid, o] = self.sizes;
        let c = cache;
        let (count, steps) = (c.count, c.steps);
        let rows = count * steps;
        assert!(
            rows > 0 && c.x.len() == rows * n && c.out.len() == rows * o,
            "LstmNet::backward: cache does not hold a forward pass of a {:?} network",
            self.sizes
        );
        assert_eq!(d_out.len(), rows * o, "LstmNet::backward: d_out is not {rows}x{o}");
        assert_eq!(grad.len(), self.num_params(), "LstmNet::backward: grad is not {} long", self.num_params());
        let p = self.parts();
        let g = self.parts_of(grad);
        // The head, on all steps at once (time-major).
        c.d_out.resize(rows * o, 0.0);
        for t in 0..steps {
            for b in 0..count {
                c.d_out[(t * count + b) * o..][..o].copy_from_slice(&d_out[(b * steps + t) * o..][..o]);
            }
        }
        matmul_tn_acc(&c.h, &c.d_out, g.head_w, hid, o);
        add_rows(&c.d_out, g.head_b);
        c.d_h.clear();
        c.d_h.resize(rows * hid, 0.0);
        matmul_nt_acc(&c.d_out, p.head_w, &mut c.d_h, o, hid);

        // Through time: the gates' pre-activation gradients of every step.
        c.d_z.resize(rows * 4 * hid, 0.0);
        c.d_h_next.clear();
        c.d_h_next.resize(count * hid, 0.0);
        c.d_c_next.clear();
        c.d_c_next.resize(count * hid, 0.0);
        // Each step's product with the recurrent kernel's transpose, for
        // fewer than eight sequences, takes `matmul_acc`'s few-rows path.
        let k_hidden = &p.kernel[hid * 4 * hid..];
        c.k_hidden_t.resize(k_hidden.len(), 0.0);
        for (g, col) in c.k_hidden_t.chunks_exact_mut(hid).enumerate() {
            col.iter_mut().zip(k_hidden[g..].iter().step_by(4 * hid)).for_each(|(t, &k)| *t = k);
        }
        for t in (0..steps).rev() {
            for b in 0..count {
                let row = t * count + b;
                let step = GateStep {
                    gates: &c.z[row * 4 * hid..][..4 * hid],
                    c: &c.c[row * hid..][..hid],
                    c_prev: &c.c_prev[row * hid..][..hid],
                    d_h: &c.d_h[row * hid..][..hid],
                    d_h_next: &c.d_h_next[b * hid..][..hid],
                };
                gate_gradients(&step, &mut c.d_c_next[b * hid..][..hid], &mut c.d_z[row * 4 * hid..][..4 * hid]);
            }
            c.d_h_next.fill(0.0);
            let dz = &c.d_z[t * count * 4 * hid..(t + 1) * count * 4 * hid];
            matmul_acc(dz, &c.k_hidden_t, &mut c.d_h_next, 4 * hid, hid);
            // A reset cut the state: nothing flows to the step before it.
            for b in (0..count).filter(|&b| c.resets[t * count + b]) {
                c.d_h_next[b * hid..][..hid].fill(0.0);
                c.d_c_next[b * hid..][..hid].fill(0.0);
            }
        }
        let (g_k_input, g_k_hidden) = g.kernel.split_at_mut(hid * 4 * hid);
        matmul_tn_acc(&c.u, &c.d_z, g_k_input, hid, 4 * hid);
        matmul_tn_acc(&c.h_prev, &c.d_z, g_k_hidden, hid, 4 * hid);
        add_rows(&c.d_z, g.bias);

        // The embedding, through its ReLU.
        c.d_u.clear();
        c.d_u.resize(rows * hid, 0.0);
        matmul_nt_acc(&c.d_z, &p.kernel[..hid * 4 * hid], &mut c.d_u, 4 * hid, hid);
        for (d, &u) in c.d_u.iter_mut().zip(&c.u) {
            if u <= 0.0 {
                *d = 0.0;
            }
        }
        matmul_tn_acc(&c.x, &c.d_u, g.embed_w, n, hid);
        add_rows(&c.d_u, g.embed_b);
    }
}

/// `y = x·w + b` for rows of `x` (`inputs` wide), as `Dense::forward`.
fn dense(w: &[f32], b: &[f32], inputs: usize, x: &[f32], y: &mut [f32]) {
    for row in y.chunks_exact_mut(b.len()) {
        row.copy_from_slice(b);
    }
    matmul_acc(x, w, y, inputs, b.len());
}

/// Adds every row of `rows` to `acc`.
fn add_rows(rows: &[f32], acc: &mut [f32]) {
    for row in rows.chunks_exact(acc.len()) {
        acc.iter_mut().zip(row).for_each(|(a, r)| *a += r);
    }
}

/// What one step's gate gradients are computed from: the gates the forward
/// pass kept (blocks `i, j, f, o`), the cell state and the one before, and
/// the gradients reaching `h` from the head (`d_h`) and from the next step
/// (`d_h_next`).
struct GateStep<'a> {
    gates: &'a [f32],
    c: &'a [f32],
    c_prev: &'a [f32],
    d_h: &'a [f32],
    d_h_next: &'a [f32],
}

/// One step's gate pre-activation gradients `dz` (blocks `i, j, f, o`), with
/// `d_c` the gradient reaching `c`, replaced by what flows on to the step
/// before. Eight lanes at a time where the CPU has AVX2 (no path fuses
/// multiply-adds: the same bits).
fn gate_gradients(s: &GateStep, d_c: &mut [f32], dz: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has the feature `gate_gradients_avx2` is compiled for.
        return unsafe { gate_gradients_avx2(s, d_c, dz) };
    }
    gate_gradients_body(s, d_c, dz);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gate_gradients_avx2(s: &GateStep, d_c: &mut [f32], dz: &mut [f32]) {
    gate_gradients_body(s, d_c, dz);
}

#[inline(always)]
fn gate_gradients_body(s: &GateStep, d_c: &mut [f32], dz: &mut [f32]) {
    let hid = s.c.len();
    let (si, rest) = s.gates.split_at(hid);
    let (tj, rest) = rest.split_at(hid);
    let (sf, so) = rest.split_at(hid);
    let (dz_i, rest) = dz.split_at_mut(hid);
    let (dz_j, rest) = rest.split_at_mut(hid);
    let (dz_f, dz_o) = rest.split_at_mut(hid);
    let (c_prev, d_h, d_h_next, d_c) = (&s.c_prev[..hid], &s.d_h[..hid], &s.d_h_next[..hid], &mut d_c[..hid]);
    let (so, dz_o) = (&so[..hid], &mut dz_o[..hid]);
    for k in 0..hid {
        let (si, tj, sf, so) = (si[k], tj[k], sf[k], so[k]);
        let tc = tanh(s.c[k]);
        let dh = d_h[k] + d_h_next[k];
        let dc = d_c[k] + dh * so * (1.0 - tc * tc);
        dz_i[k] = dc * tj * si * (1.0 - si);
        dz_j[k] = dc * si * (1.0 - tj * tj);
        dz_f[k] = dc * c_prev[k] * sf * (1.0 - sf);
        dz_o[k] = dh * tc * so * (1.0 - so);
        d_c[k] = dc * sf;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm::tests::{assert_close, values};

    fn random_net(sizes: &[usize], seed: u64) -> LstmNet {
        let params = values(seed, LstmNet::param_count(sizes)).iter().map(|v| v * 0.6).collect();
        LstmNet::from_params(sizes, params)
    }

    /// Two sequences of 6 steps, the first reset at step 2, the second at
    /// step 4, from non-zero initial states.
    fn sequences(net: &LstmNet) -> (Vec<f32>, Vec<f32>, Vec<bool>) {
        let (count, steps) = (2, 6);
        let x = values(7, count * steps * net.inputs()).iter().map(|v| 2.0 * v).collect();
        let init = values(8, count * net.state_len());
        let resets = (0..count * steps).map(|r| r == 2 || r == steps + 4).collect();
        (x, init, resets)
    }

    /// A seed whose network and inputs keep every ReLU input of [`sequences`] away from 0.
    const SMOOTH_SEED: u64 = 14;

    /// Every parameter's gradient of a weighted sum of the outputs against
    /// central differences of the loss (accumulated in f64).
    #[test]
    fn backward_matches_central_differences_through_time_and_resets() {
        let sizes = [3, 4, 2];
        let net = random_net(&sizes, SMOOTH_SEED);
        let (x, init, resets) = sequences(&net);
        // Central differences need every ReLU input farther from its kink than a step h moves it.
        let mut pre = vec![0.0; x.len() / 3 * 4];
        dense(net.parts().embed_w, net.parts().embed_b, 3, &x, &mut pre);
        assert!(pre.iter().all(|p| p.abs() > 0.025), "seed {SMOOTH_SEED} puts a ReLU input near 0");
        let seqs = Sequences { count: 2, init: &init, resets: &resets };
        let weights = values(9, x.len() / 3 * 2);
        let loss = |net: &LstmNet| -> f64 {
            let mut cache = LstmCache::default();
            let out = net.forward(&x, &seqs, &mut cache);
            out.iter().zip(&weights).map(|(&y, &w)| f64::from(y) * f64::from(w)).sum()
        };
        let mut cache = LstmCache::default();
        net.forward(&x, &seqs, &mut cache);
        let mut grad = vec![0.0; net.num_params()];
        net.backward(&mut cache, &weights, &mut grad);
        let h = 1e-2f32;
        for (k, &g) in grad.iter().enumerate() {
            let (mut up, mut down) = (net.clone(), net.clone());
            up.params_mut()[k] += h;
            down.params_mut()[k] -= h;
            let fd = (loss(&up) - loss(&down)) / (2.0 * f64::from(h));
            let g = f64::from(g);
            assert!((fd - g).abs() < 2e-3 * fd.abs().max(g.abs()) + 2e-4, "parameter {k}: fd {fd} vs {g}");
        }
        assert!(grad.iter().filter(|g| g.abs() > 1e-3).count() > grad.len() / 2, "a test with real gradients");
    }

    /// The recurrent kernel's gradient does cross time steps (it would not
    /// if every step were reset), and a reset stops it: the gradient of the
    /// last step's output alone does not reach an input before the reset.
    #[test]
    fn a_reset_stops_the_gradient_and_the_state() {
        let net = random_net(&[3, 4, 2], 2);
        let (x, init, resets) = sequences(&net);
        let seqs = Sequences { count: 2, init: &init, resets: &resets };
        let mut cache = LstmCache::default();
        let out = net.forward(&x, &seqs, &mut cache).to_vec();
        // Sequence 0's output from step 2 on does not depend on its inputs before.
        let mut changed = x.clone();
        changed[..2 * 3].iter_mut().for_each(|v| *v += 1.0);
        let again = net.forward(&changed, &seqs, &mut LstmCache::default()).to_vec();
        assert_ne!(out[..2 * 2], again[..2 * 2]);
        assert_eq!(out[2 * 2..], again[2 * 2..]);
        // The gradient of step 5 of sequence 0 does reach steps 2..5 only: the embedding bias
        // gradient equals that of a run over steps 2..5 alone.
        let mut d_out = vec![0.0; out.len()];
        d_out[5 * 2] = 1.0;
        let mut grad = vec![0.0; net.num_params()];
        net.backward(&mut cache, &d_out, &mut grad);
        let tail = Sequences { count: 1, init: &[0.0; 8], resets: &[false; 4] };
        let mut short = LstmCache::default();
        net.forward(&x[2 * 3..6 * 3], &tail, &mut short);
        let mut d_short = vec![0.0; 8];
        d_short[3 * 2] = 1.0;
        let mut g_short = vec![0.0; net.num_params()];
        net.backward(&mut short, &d_short, &mut g_short);
        assert_close(&grad, &g_short, 1e-6);
        assert!(g_short.iter().any(|g| g.abs() > 1e-3));
    }

    /// The sequences' forward pass gives, up to rounding, what stepping
    /// each sequence on its own gives (as an agent acts), resetting where
    /// marked: fewer rows than `SGEMM_MIN_ROWS` (every product row by row),
    /// more (the products over all steps through `sgemm`), and more
    /// sequences than that (each step's recurrent product through `sgemm`).
    #[test]
    fn forward_matches_stepping_each_sequence() {
        let net = random_net(&[5, 6, 3], 3);
        for (count, steps) in [(1, 5), (3, 4), (9, 2)] {
            let x = values(4, count * steps * 5);
            let init = values(5, count * net.state_len());
            let resets: Vec<bool> = (0..count * steps).map(|r| r % 5 == 3).collect();
            let seqs = Sequences { count, init: &init, resets: &resets };
            let out = net.forward(&x, &seqs, &mut LstmCache::default()).to_vec();
            let mut scratch = vec![0.0; net.scratch_len()];
            for b in 0..count {
                let mut state = init[b * 12..][..12].to_vec();
                for t in 0..steps {
                    let r = b * steps + t;
                    if resets[r] {
                        state.fill(0.0);
                    }
                    let mut y = [0.0; 3];
                    net.step(&x[r * 5..][..5], &mut state, &mut scratch, &mut y);
                    assert_close(&y, &out[r * 3..][..3], 1e-6);
                }
            }
        }
    }

    /// Sequences are independent: nine run together (more than
    /// `SGEMM_MIN_ROWS`, so each step's products go through `sgemm`) give,
    /// up to rounding, each one's outputs and the sum of the gradients of
    /// each run alone, as a learner that splits them over threads sums them.
    #[test]
    fn sequences_together_sum_their_gradients_alone() {
        let net = random_net(&[3, 4, 2], 2);
        let (count, steps) = (9, 3);
        let x = values(11, count * steps * 3);
        let init = values(12, count * net.state_len());
        let resets: Vec<bool> = (0..count * steps).map(|r| r % 4 == 1).collect();
        let d_out = values(13, count * steps * 2);
        let mut cache = LstmCache::default();
        let out = net.forward(&x, &Sequences { count, init: &init, resets: &resets }, &mut cache).to_vec();
        let mut grad = vec![0.0; net.num_params()];
        net.backward(&mut cache, &d_out, &mut grad);
        let mut sum = vec![0.0; net.num_params()];
        // One cache for all: it is reused across batch sizes.
        for b in 0..count {
            let rows = b * steps..(b + 1) * steps;
            let one = Sequences { count: 1, init: &init[b * 8..][..8], resets: &resets[rows.clone()] };
            let alone = net.forward(&x[rows.start * 3..rows.end * 3], &one, &mut cache);
            assert_close(alone, &out[rows.start * 2..rows.end * 2], 1e-6);
            net.backward(&mut cache, &d_out[rows.start * 2..rows.end * 2], &mut sum);
        }
        assert_close(&grad, &sum, 1e-5);
        assert!(grad.iter().filter(|g| g.abs() > 1e-3).count() > grad.len() / 2, "a test with real gradients");
    }

    #[test]
    #[should_panic(expected = "takes")]
    fn from_params_checks_length() {
        LstmNet::from_params(&[2, 3, 1], vec![0.0; 5]);
    }
}
