//! Small hand-written float32 kernels for running little policy networks
//! fast at batch sizes near one: a [`Dense`] layer (`y = x·W + b`, weights
//! row-major `[inputs, outputs]`), an [`LstmCell`] in TensorFlow's
//! `BasicLSTMCell` convention, and in-place activations. Batches of a few rows
//! go through a packing-free, allocation-free kernel (AVX2/FMA when the CPU has
//! it) that also skips zero inputs, which ReLU layers produce in plenty; larger
//! batches go to `matrixmultiply::sgemm`. All shapes are checked with
//! assertions: a mismatch is a programming error, not a data error.

mod activation;
mod dense;
mod gemm;
mod lstm;

pub use activation::{relu_inplace, sigmoid, sigmoid_inplace, tanh, tanh_inplace};
pub use dense::Dense;
pub use gemm::{SGEMM_MIN_ROWS, matmul_acc};
pub use lstm::LstmCell;
