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
    /// A training pass, forward and backward, takes about three times this.
    pub fn multiply_adds(self) -> usize {
        let s = self.layer_sizes();
        match self {
            Net::Mlp(_) => s.windows(2).map(|w| w[0] * w[1]).sum(),
            Net::Lstm(_) => s[0] * s[1] + 8 * s[1] * s[1] + s[1] * s[2],
        }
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
}
