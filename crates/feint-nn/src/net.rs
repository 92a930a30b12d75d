//! One interface over the trainable networks, for code that trains or runs
//! either kind: [`Network`] owns an [`Mlp`] or an [`LstmNet`], [`Net`]
//! borrows one. Both step one observation (an MLP ignores the state, whose
//! length is 0), run a batch for training — rows for an MLP, whole
//! [`Sequences`] for an LSTM — and backpropagate through a [`NetCache`].

use crate::lstm_net::{LstmCache, LstmNet, Sequences};
use crate::mlp::{Mlp, MlpCache};

/// A trainable network, feed-forward or recurrent.
#[derive(Debug, Clone, PartialEq)]
pub enum Network {
    Mlp(Mlp),
    Lstm(LstmNet),
}

/// A borrowed [`Network`] (or a policy's network field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Net<'a> {
    Mlp(&'a Mlp),
    Lstm(&'a LstmNet),
}

/// The caches of both kinds' training passes.
#[derive(Debug, Clone, Default)]
pub struct NetCache {
    mlp: MlpCache,
    lstm: LstmCache,
}

impl NetCache {
    /// The feed-forward part, for [`Mlp::forward_from`].
    pub fn mlp(&mut self) -> &mut MlpCache {
        &mut self.mlp
    }
}

impl Network {
    pub fn net(&self) -> Net<'_> {
        match self {
            Network::Mlp(m) => Net::Mlp(m),
            Network::Lstm(l) => Net::Lstm(l),
        }
    }

    pub fn params_mut(&mut self) -> &mut [f32] {
        match self {
            Network::Mlp(m) => m.params_mut(),
            Network::Lstm(l) => l.params_mut(),
        }
    }
}

impl<'a> Net<'a> {
    /// The layer sizes (an LSTM's: `[inputs, hidden, outputs]`).
    pub fn layer_sizes(self) -> &'a [usize] {
        match self {
            Net::Mlp(m) => m.layer_sizes(),
            Net::Lstm(l) => l.layer_sizes(),
        }
    }

    pub fn params(self) -> &'a [f32] {
        match self {
            Net::Mlp(m) => m.params(),
            Net::Lstm(l) => l.params(),
        }
    }

    pub fn num_params(self) -> usize {
        self.params().len()
    }

    /// Multiply-adds of one row's (one step's) forward pass: one per weight
    /// (an LSTM's embedding, its `[2·hidden, 4·hidden]` kernel and its head).
    pub fn multiply_adds(self) -> usize {
        let s = self.layer_sizes();
        match self {
            Net::Mlp(_) => s.windows(2).map(|w| w[0] * w[1]).sum(),
            Net::Lstm(_) => s[0] * s[1] + 8 * s[1] * s[1] + s[1] * s[2],
        }
    }

    /// Multiply-adds of one row's forward and backward pass: three products
    /// per weight matrix (forward, weight gradient, input gradient), less
    /// the input gradient of the first, which reads the observation and so
    /// is never computed.
    pub fn training_multiply_adds(self) -> usize {
        let s = self.layer_sizes();
        3 * self.multiply_adds() - s[0] * s[1]
    }

    pub fn outputs(self) -> usize {
        *self.layer_sizes().last().expect("at least one layer")
    }

    /// The recurrent state of one sequence (0 for an MLP).
    pub fn state_len(self) -> usize {
        match self {
            Net::Mlp(_) => 0,
            Net::Lstm(l) => l.state_len(),
        }
    }

    /// The scratch [`step`](Self::step) needs.
    pub fn scratch_len(self) -> usize {
        match self {
            Net::Mlp(m) => m.scratch_len(1),
            Net::Lstm(l) => l.scratch_len(),
        }
    }

    /// Runs one observation, advancing `state` (of [`state_len`](Self::state_len)).
    pub fn step(self, x: &[f32], state: &mut [f32], scratch: &mut [f32], out: &mut [f32]) {
        match self {
            Net::Mlp(m) => m.forward_into(x, 1, scratch, out),
            Net::Lstm(l) => l.step(x, state, scratch, out),
        }
    }

    /// The training pass: an MLP on the rows of `x`; an LSTM on the
    /// sequences `seqs` that `x` holds.
    ///
    /// # Panics
    /// For an LSTM without `seqs`, or lengths that do not fit.
    pub fn forward<'c>(self, x: &[f32], seqs: Option<&Sequences>, cache: &'c mut NetCache) -> &'c [f32] {
        match self {
            Net::Mlp(m) => m.forward(x, x.len() / m.inputs(), &mut cache.mlp),
            Net::Lstm(l) => l.forward(x, seqs.expect("an LSTM runs on sequences"), &mut cache.lstm),
        }
    }

    /// Adds the gradient of the last [`forward`](Self::forward) pass, of
    /// `x`, to `grad` (an MLP reads its input again from `x`; an LSTM
    /// keeps its own copy, reordered by time).
    pub fn backward(self, x: &[f32], cache: &mut NetCache, d_out: &[f32], grad: &mut [f32]) {
        match self {
            Net::Mlp(m) => m.backward(x, &mut cache.mlp, d_out, grad),
            Net::Lstm(l) => l.backward(&mut cache.lstm, d_out, grad),
        }
    }

    /// [`backward`](Self::backward) into `grad` whatever it held (the bits
    /// of adding to zeros).
    pub fn gradient(self, x: &[f32], cache: &mut NetCache, d_out: &[f32], grad: &mut [f32]) {
        match self {
            Net::Mlp(m) => m.gradient(x, &mut cache.mlp, d_out, grad),
            Net::Lstm(l) => {
                grad.fill(0.0);
                l.backward(&mut cache.lstm, d_out, grad);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm::MULTIPLY_ADDS;
    use crate::gemm::tests::values;

    /// Multiply-adds the products run for `pass`, counted product by product.
    fn counted(pass: impl FnOnce()) -> usize {
        MULTIPLY_ADDS.with(|c| c.set(0));
        pass();
        MULTIPLY_ADDS.with(|c| c.get())
    }

    /// A training pass does what `training_multiply_adds` says (what the
    /// benchmark's backpropagation rate counts), and a forward pass what
    /// `multiply_adds` says, for an MLP on rows and an LSTM through time.
    #[test]
    fn multiply_adds_are_what_the_products_do() {
        let mlp = Mlp::from_params(&[5, 7, 6, 3], values(1, Mlp::param_count(&[5, 7, 6, 3])));
        let lstm = LstmNet::from_params(&[3, 4, 2], values(2, LstmNet::param_count(&[3, 4, 2])));
        let (init, resets) = (values(3, 2 * lstm.state_len()), vec![false; 12]);
        let seqs = Sequences { count: 2, init: &init, resets: &resets };
        for (net, rows, seqs) in [(Net::Mlp(&mlp), 12, None), (Net::Lstm(&lstm), 12, Some(&seqs))] {
            let x = values(4, rows * net.layer_sizes()[0]);
            let mut cache = NetCache::default();
            let forward = counted(|| {
                net.forward(&x, seqs, &mut cache);
            });
            assert_eq!(forward, rows * net.multiply_adds(), "{:?}", net.layer_sizes());
            let (d_out, mut grad) = (values(5, rows * net.outputs()), vec![0.0; net.num_params()]);
            let backward = counted(|| net.backward(&x, &mut cache, &d_out, &mut grad));
            assert_eq!(forward + backward, rows * net.training_multiply_adds(), "{:?}", net.layer_sizes());
        }
    }
}
