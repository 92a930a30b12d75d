//! One step of an LSTM cell in TensorFlow's `BasicLSTMCell` convention:
//! `z = [x, h]·K + b` split into gates `(i, j, f, o)`,
//! `c = c·σ(f + 1) + σ(i)·tanh(j)`, `h = tanh(c)·σ(o)`, over a batch whose
//! `(c, h)` state the caller owns and the step updates in place.

use crate::activation::{sigmoid, tanh};
use crate::gemm::matmul_acc;

/// An LSTM cell with `hidden` units: kernel `[inputs + hidden, 4·hidden]`
/// row-major (input rows first, then recurrent rows), bias `[4·hidden]`,
/// gate blocks in the order `(i, j, f, o)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmCell {
    inputs: usize,
    hidden: usize,
    kernel: Vec<f32>,
    bias: Vec<f32>,
}

impl LstmCell {
    /// Added to the forget gate's pre-activation, as `BasicLSTMCell` does.
    pub const FORGET_BIAS: f32 = 1.0;

    /// Builds the cell from its kernel (`(inputs + hidden) * 4 * hidden`
    /// values) and bias (`4 * hidden` values).
    ///
    /// # Panics
    /// If a size is zero or a length does not match.
    pub fn new(inputs: usize, hidden: usize, kernel: Vec<f32>, bias: Vec<f32>) -> Self {
        assert!(inputs > 0 && hidden > 0, "LstmCell: zero-sized cell {inputs}->{hidden}");
        assert_eq!(
            kernel.len(),
            (inputs + hidden) * 4 * hidden,
            "LstmCell: kernel is not {}x{}",
            inputs + hidden,
            4 * hidden
        );
        assert_eq!(bias.len(), 4 * hidden, "LstmCell: bias is not {} long", 4 * hidden);
        Self { inputs, hidden, kernel, bias }
    }

    pub fn inputs(&self) -> usize {
        self.inputs
    }

    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// The kernel, `[inputs + hidden, 4·hidden]` row-major.
    pub fn kernel(&self) -> &[f32] {
        &self.kernel
    }

    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// The length of scratch [`step`](Self::step) needs for `batch` rows.
    pub fn scratch_len(&self, batch: usize) -> usize {
        batch * 4 * self.hidden
    }

    /// Advances the state by one step: `x` is `[batch, inputs]`, `c` and `h`
    /// are `[batch, hidden]` and are overwritten with the new state;
    /// `scratch` holds at least [`scratch_len(batch)`](Self::scratch_len)
    /// values (its contents are irrelevant and left undefined).
    ///
    /// # Panics
    /// If the lengths do not fit one batch size.
    pub fn step(&self, x: &[f32], c: &mut [f32], h: &mut [f32], scratch: &mut [f32]) {
        let hid = self.hidden;
        let batch = c.len() / hid;
        assert_eq!(c.len(), batch * hid, "LstmCell::step: c does not fit {hid} units");
        assert_eq!(h.len(), c.len(), "LstmCell::step: h and c differ in length");
        assert_eq!(x.len(), batch * self.inputs, "LstmCell::step: x does not fit {batch} rows");
        let z = scratch
            .get_mut(..self.scratch_len(batch))
            .expect("LstmCell::step: scratch shorter than scratch_len(batch)");
        pre_activations(&self.kernel, &self.bias, self.inputs, hid, x, h, z);
        apply_gates(hid, z, c, h);
    }
}

/// The gates' pre-activations `z = b + x·K_input + h·K_hidden` of a batch
/// (`x` `[batch, inputs]`, `h` `[batch, hidden]`, `z` `[batch, 4·hidden]`),
/// with `kernel` laid out as [`LstmCell`]'s.
pub(crate) fn pre_activations(
    kernel: &[f32],
    bias: &[f32],
    inputs: usize,
    hidden: usize,
    x: &[f32],
    h: &[f32],
    z: &mut [f32],
) {
    for row in z.chunks_exact_mut(4 * hidden) {
        row.copy_from_slice(bias);
    }
    let (k_input, k_hidden) = kernel.split_at(inputs * 4 * hidden);
    matmul_acc(x, k_input, z, inputs, 4 * hidden);
    matmul_acc(h, k_hidden, z, hidden, 4 * hidden);
}

/// The new state from the pre-activations `z` (gate blocks `(i, j, f, o)`):
/// `c = c·σ(f + 1) + σ(i)·tanh(j)`, `h = tanh(c)·σ(o)`, in place; `z` is
/// left holding the gates `(σ(i), tanh(j), σ(f + 1), σ(o))`, which
/// backpropagation reuses. Eight lanes at a time where the CPU has AVX2
/// (no path fuses multiply-adds, so all give the same bits).
pub(crate) fn apply_gates(hidden: usize, z: &mut [f32], c: &mut [f32], h: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has the feature `apply_gates_avx2` is compiled for.
        return unsafe { apply_gates_avx2(hidden, z, c, h) };
    }
    apply_gates_body(hidden, z, c, h);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn apply_gates_avx2(hidden: usize, z: &mut [f32], c: &mut [f32], h: &mut [f32]) {
    apply_gates_body(hidden, z, c, h);
}

#[inline(always)]
fn apply_gates_body(hidden: usize, z: &mut [f32], c: &mut [f32], h: &mut [f32]) {
    for ((z, c), h) in z.chunks_exact_mut(4 * hidden).zip(c.chunks_exact_mut(hidden)).zip(h.chunks_exact_mut(hidden)) {
        let (i, rest) = z.split_at_mut(hidden);
        let (j, rest) = rest.split_at_mut(hidden);
        let (f, o) = rest.split_at_mut(hidden);
        gates_row(i, j, f, o, c, h);
    }
}

/// One row's gates (replaced by their activations), cells and outputs.
/// Every slice cut to the row's length first, which is what lets the
/// compiler vectorize the loop whatever the number of rows.
#[inline(always)]
fn gates_row(i: &mut [f32], j: &mut [f32], f: &mut [f32], o: &mut [f32], c: &mut [f32], h: &mut [f32]) {
    let n = c.len();
    let (i, j, f, o, h) = (&mut i[..n], &mut j[..n], &mut f[..n], &mut o[..n], &mut h[..n]);
    for u in 0..n {
        (i[u], j[u], f[u], o[u]) = (sigmoid(i[u]), tanh(j[u]), sigmoid(f[u] + LstmCell::FORGET_BIAS), sigmoid(o[u]));
        c[u] = c[u] * f[u] + i[u] * j[u];
        h[u] = tanh(c[u]) * o[u];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm::tests::{assert_close, values};

    fn naive_step(cell: &LstmCell, x: &[f32], c: &mut [f32], h: &mut [f32]) {
        let (n_in, hid) = (cell.inputs, cell.hidden);
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        for r in 0..c.len() / hid {
            let concat: Vec<f32> = x[r * n_in..][..n_in].iter().chain(&h[r * hid..][..hid]).copied().collect();
            let z: Vec<f64> = (0..4 * hid)
                .map(|g| {
                    let dot: f64 = concat
                        .iter()
                        .enumerate()
                        .map(|(k, &v)| f64::from(v) * f64::from(cell.kernel[k * 4 * hid + g]))
                        .sum();
                    dot + f64::from(cell.bias[g])
                })
                .collect();
            for u in 0..hid {
                let cu = f64::from(c[r * hid + u]) * sig(z[2 * hid + u] + 1.0) + sig(z[u]) * z[hid + u].tanh();
                c[r * hid + u] = cu as f32;
                h[r * hid + u] = (cu.tanh() * sig(z[3 * hid + u])) as f32;
            }
        }
    }

    #[test]
    fn steps_match_naive_loops() {
        for batch in [1, 3, 9] {
            let (n_in, hid) = (21, 10);
            let cell = LstmCell::new(n_in, hid, values(1, (n_in + hid) * 4 * hid), values(2, 4 * hid));
            let (mut c, mut h) = (vec![0.0; batch * hid], vec![0.0; batch * hid]);
            let (mut c_ref, mut h_ref) = (c.clone(), h.clone());
            let mut scratch = vec![0.0; cell.scratch_len(batch) + 5];
            for t in 0..4 {
                let x = values(10 + t, batch * n_in);
                cell.step(&x, &mut c, &mut h, &mut scratch);
                naive_step(&cell, &x, &mut c_ref, &mut h_ref);
                assert_close(&c, &c_ref, 1e-5);
                assert_close(&h, &h_ref, 1e-5);
            }
        }
    }

    #[test]
    #[should_panic(expected = "scratch shorter")]
    fn step_checks_scratch() {
        let cell = LstmCell::new(2, 3, vec![0.0; 5 * 12], vec![0.0; 12]);
        cell.step(&[0.0; 2], &mut [0.0; 3], &mut [0.0; 3], &mut [0.0; 11]);
    }
}
