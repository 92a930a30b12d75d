//! A fully connected layer `y = x·W + b` over a batch of row-major inputs,
//! with `W` stored `[inputs, outputs]` row-major as TensorFlow (and the zoo
//! files) lay it out.

use crate::gemm::matmul_acc;

/// A dense layer: weight `[inputs, outputs]` row-major, bias `[outputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    inputs: usize,
    outputs: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    /// Builds the layer from its weight (`inputs * outputs` values, row-major
    /// `[inputs, outputs]`) and bias (`outputs` values).
    ///
    /// # Panics
    /// If a size is zero or a length does not match.
    pub fn new(inputs: usize, outputs: usize, weight: Vec<f32>, bias: Vec<f32>) -> Self {
        assert!(inputs > 0 && outputs > 0, "Dense: zero-sized layer {inputs}x{outputs}");
        assert_eq!(weight.len(), inputs * outputs, "Dense: weight is not {inputs}x{outputs}");
        assert_eq!(bias.len(), outputs, "Dense: bias is not {outputs} long");
        Self { inputs, outputs, weight, bias }
    }

    pub fn inputs(&self) -> usize {
        self.inputs
    }

    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// The weight, row-major `[inputs, outputs]`.
    pub fn weight(&self) -> &[f32] {
        &self.weight
    }

    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// Computes `y = x·W + b` for `x` of shape `[batch, inputs]` into `y` of
    /// shape `[batch, outputs]` (both row-major; `batch = x.len() / inputs`).
    ///
    /// # Panics
    /// If the lengths do not fit one batch size.
    pub fn forward(&self, x: &[f32], y: &mut [f32]) {
        let batch = x.len() / self.inputs;
        assert_eq!(y.len(), batch * self.outputs, "Dense::forward: y does not fit {batch} rows");
        for row in y.chunks_exact_mut(self.outputs) {
            row.copy_from_slice(&self.bias);
        }
        matmul_acc(x, &self.weight, y, self.inputs, self.outputs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm::tests::{assert_close, values};

    #[test]
    fn forward_matches_naive_loops() {
        for batch in [1, 2, 5, 8, 20] {
            let (i, o) = (37, 19);
            let layer = Dense::new(i, o, values(1, i * o), values(2, o));
            let x = values(3 + batch as u64, batch * i);
            let mut y = vec![f32::NAN; batch * o];
            layer.forward(&x, &mut y);
            let mut want = vec![0.0f32; batch * o];
            for r in 0..batch {
                for j in 0..o {
                    let mut acc = f64::from(layer.bias()[j]);
                    for k in 0..i {
                        acc += f64::from(x[r * i + k]) * f64::from(layer.weight()[k * o + j]);
                    }
                    want[r * o + j] = acc as f32;
                }
            }
            assert_close(&y, &want, 1e-5);
        }
    }

    #[test]
    #[should_panic(expected = "is not 4x3")]
    fn new_checks_weight_length() {
        Dense::new(4, 3, vec![0.0; 11], vec![0.0; 3]);
    }
}
