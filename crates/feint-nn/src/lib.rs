//! Small hand-written float32 kernels for little policy networks: running
//! them fast at batch sizes near one, and training small ones. Inference has
//! a [`Dense`] layer (`y = x·W + b`, weights row-major `[inputs, outputs]`),
//! an [`LstmCell`] in TensorFlow's `BasicLSTMCell` convention, and in-place
//! activations. Batches of a few rows go through a packing-free,
//! allocation-free kernel (AVX2/FMA when the CPU has it) that also skips zero
//! inputs, which ReLU layers produce in plenty; larger batches go to
//! `matrixmultiply::sgemm`. Training, for a PPO learner, has a `tanh` [`Mlp`]
//! with CleanRL's orthogonal initialization, a cached forward pass and an
//! accumulating backward pass over one flat parameter vector, an
//! [`LstmNet`] (the zoo's ReLU embedding → LSTM → linear head) with
//! backpropagation through time over sequences with episode resets, [`Net`]
//! over both kinds, the [`Adam`]
//! optimizer with PyTorch's exact update, global [`clip_grad_norm`], and
//! [`gather_rows`] for a shuffled minibatch. All
//! shapes are checked with assertions: a mismatch is a programming error,
//! not a data error.

mod activation;
mod dense;
mod gather;
mod gemm;
mod lstm;
mod lstm_net;
mod mlp;
mod net;
mod optim;

pub use activation::{relu_inplace, sigmoid, sigmoid_inplace, tanh, tanh_inplace};
pub use dense::Dense;
pub use gather::gather_rows;
pub use gemm::{SGEMM_MIN_ROWS, matmul_acc, matmul_nt_acc, matmul_tn_acc, multiply_add_rate};
pub use lstm::LstmCell;
pub use lstm_net::{LstmCache, LstmNet, Sequences};
pub use mlp::{FirstLayers, Mlp, MlpCache};
pub use net::{Net, NetCache, Network};
pub use optim::{Adam, clip_grad_norm};
