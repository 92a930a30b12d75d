//! The agent-zoo policies of Bansal et al. (2018): a frozen observation
//! filter, then either an MLP (two tanh layers of 64) or an LSTM network
//! (ReLU dense 128, LSTM 128), each with separate value and policy branches,
//! and a diagonal Gaussian with state-independent `logstd`. A file is a flat
//! float32 vector whose length fixes the layout once the game's observation
//! and action sizes are known (`docs/zoo.md` §3 gives the order). [`ZooPolicy`]
//! holds the immutable weights (`Send + Sync`, so one `Arc` can serve many
//! games); [`ZooState`] holds one game's recurrent state and scratch buffers,
//! so a step allocates nothing.

use std::fmt;

use feint_nn::{Dense, LstmCell, relu_inplace, tanh_inplace};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::pickle::{PickleError, load_f32_array};

/// Width of both hidden layers of the MLP policies.
const MLP_HIDDEN: usize = 64;
/// Width of the dense layer and of the LSTM in the recurrent policies.
const LSTM_HIDDEN: usize = 128;
/// Bound of the normalized observation, and floor of the filter variance.
const OBS_CLIP: f32 = 5.0;
const MIN_VARIANCE: f32 = 1e-2;

/// The network family of a zoo policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arch {
    /// Feed-forward: tanh(64), tanh(64), linear.
    Mlp,
    /// Recurrent: ReLU dense(128), LSTM(128), linear.
    Lstm,
}

impl Arch {
    pub const ALL: [Arch; 2] = [Arch::Mlp, Arch::Lstm];
}

impl fmt::Display for Arch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Arch::Mlp => "MLP",
            Arch::Lstm => "LSTM",
        })
    }
}

/// A network family with its observation and action sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Layout {
    pub arch: Arch,
    pub obs_dim: usize,
    pub act_dim: usize,
}

const fn dense_len(inputs: usize, outputs: usize) -> usize {
    inputs * outputs + outputs
}

const fn lstm_len(inputs: usize, hidden: usize) -> usize {
    (inputs + hidden) * 4 * hidden + 4 * hidden
}

impl Layout {
    /// Length of the flat parameter vector of this layout.
    pub fn param_count(&self) -> usize {
        let (o, a) = (self.obs_dim, self.act_dim);
        // retfilter (sum, sumsq, count), obsfilter (sum, sumsq, count), logstd.
        let filters = 3 + 2 * o + 1 + a;
        filters
            + match self.arch {
                Arch::Mlp => {
                    let trunk = dense_len(o, MLP_HIDDEN) + dense_len(MLP_HIDDEN, MLP_HIDDEN);
                    2 * trunk + dense_len(MLP_HIDDEN, 1) + dense_len(MLP_HIDDEN, a)
                }
                Arch::Lstm => {
                    let trunk = dense_len(o, LSTM_HIDDEN) + lstm_len(LSTM_HIDDEN, LSTM_HIDDEN);
                    2 * trunk + dense_len(LSTM_HIDDEN, 1) + dense_len(LSTM_HIDDEN, a)
                }
            }
    }

    /// The layout of family `arch` with `act_dim` actions and `params`
    /// parameters, if some observation size gives exactly that many.
    fn solve(arch: Arch, params: usize, act_dim: usize) -> Option<Layout> {
        // The count is affine in obs_dim.
        let base = Layout { arch, obs_dim: 0, act_dim }.param_count();
        let per_obs = Layout { arch, obs_dim: 1, act_dim }.param_count() - base;
        let extra = params.checked_sub(base)?;
        (extra % per_obs == 0 && extra > 0).then_some(Layout { arch, obs_dim: extra / per_obs, act_dim })
    }
}

impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}->{} {}", self.obs_dim, self.act_dim, self.arch)
    }
}

/// Why a zoo policy could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ZooError {
    #[error("policy {name}: {source}")]
    Pickle {
        name: String,
        #[source]
        source: PickleError,
    },
    #[error(
        "policy {name} has {params} parameters, {}; the game needs {obs_dim} observations and {act_dim} actions: {}",
        found_text(.found),
        expected_text(*.obs_dim, *.act_dim)
    )]
    ParamCount {
        name: String,
        params: usize,
        obs_dim: usize,
        act_dim: usize,
        /// What the file most likely is: the layout with the game's action
        /// count that fits, else the guess of [`ZooPolicy::detect`].
        found: Option<Layout>,
    },
}

fn found_text(found: &Option<Layout>) -> String {
    match found {
        Some(layout) => format!("a {layout}"),
        None => "which fits no MLP or LSTM layout".into(),
    }
}

fn expected_text(obs_dim: usize, act_dim: usize) -> String {
    let counts: Vec<String> = Arch::ALL
        .iter()
        .map(|&arch| {
            let layout = Layout { arch, obs_dim, act_dim };
            format!("a {layout} has {} parameters", layout.param_count())
        })
        .collect();
    counts.join(", ")
}

/// Mean and standard deviation of a frozen running filter, as the zoo code
/// computes them: `mean = sum / count`, `std = sqrt(max(sumsq / count - mean², 1e-2))`.
fn filter_stats(sum: f32, sumsq: f32, count: f32) -> (f32, f32) {
    let mean = sum / count;
    (mean, (sumsq / count - mean * mean).max(MIN_VARIANCE).sqrt())
}

/// Hands out consecutive pieces of the flat parameter vector.
struct Params<'a>(&'a [f32]);

impl<'a> Params<'a> {
    /// The next `len` values; the caller has checked the total length.
    fn take(&mut self, len: usize) -> &'a [f32] {
        let (head, rest) = self.0.split_at(len);
        self.0 = rest;
        head
    }

    fn scalar(&mut self) -> f32 {
        self.take(1)[0]
    }

    fn dense(&mut self, inputs: usize, outputs: usize) -> Dense {
        let weight = self.take(inputs * outputs).to_vec();
        Dense::new(inputs, outputs, weight, self.take(outputs).to_vec())
    }

    fn lstm(&mut self, inputs: usize, hidden: usize) -> LstmCell {
        let kernel = self.take((inputs + hidden) * 4 * hidden).to_vec();
        LstmCell::new(inputs, hidden, kernel, self.take(4 * hidden).to_vec())
    }
}

#[derive(Debug)]
struct MlpBranch {
    fc1: Dense,
    fc2: Dense,
    head: Dense,
}

impl MlpBranch {
    fn read(p: &mut Params<'_>, obs_dim: usize, outputs: usize) -> Self {
        MlpBranch {
            fc1: p.dense(obs_dim, MLP_HIDDEN),
            fc2: p.dense(MLP_HIDDEN, MLP_HIDDEN),
            head: p.dense(MLP_HIDDEN, outputs),
        }
    }

    /// The forward pass of the rows of `x`, its hidden layers left in `hidden` and `scratch`.
    fn forward(&self, x: &[f32], hidden: &mut [f32], scratch: &mut [f32], out: &mut [f32]) {
        let rows = x.len() / self.fc1.inputs();
        let h1 = &mut hidden[..rows * MLP_HIDDEN];
        self.fc1.forward(x, h1);
        tanh_inplace(h1);
        let h2 = &mut scratch[..rows * MLP_HIDDEN];
        self.fc2.forward(h1, h2);
        tanh_inplace(h2);
        self.head.forward(h2, out);
    }
}

#[derive(Debug)]
struct LstmBranch {
    embed: Dense,
    cell: LstmCell,
    head: Dense,
}

impl LstmBranch {
    fn read(p: &mut Params<'_>, obs_dim: usize, outputs: usize) -> Self {
        LstmBranch {
            embed: p.dense(obs_dim, LSTM_HIDDEN),
            cell: p.lstm(LSTM_HIDDEN, LSTM_HIDDEN),
            head: p.dense(LSTM_HIDDEN, outputs),
        }
    }

    /// One step of the rows of `x`, whose states are the rows of `recurrent`.
    fn step(&self, x: &[f32], recurrent: &mut Recurrent, hidden: &mut [f32], scratch: &mut [f32], out: &mut [f32]) {
        let u = &mut hidden[..x.len() / self.embed.inputs() * LSTM_HIDDEN];
        self.embed.forward(x, u);
        relu_inplace(u);
        self.cell.step(u, &mut recurrent.c, &mut recurrent.h, scratch);
        self.head.forward(&recurrent.h, out);
    }
}

#[derive(Debug)]
enum Net {
    Mlp { value: MlpBranch, policy: MlpBranch },
    Lstm { value: LstmBranch, policy: LstmBranch },
}

/// An agent-zoo policy's weights. Immutable and `Send + Sync`: share one
/// (e.g. in an `Arc`) among any number of games, each with its own
/// [`ZooState`] from [`new_state`](Self::new_state).
#[derive(Debug)]
pub struct ZooPolicy {
    name: String,
    layout: Layout,
    obs_mean: Vec<f32>,
    obs_std: Vec<f32>,
    ret_mean: f32,
    ret_std: f32,
    /// The observation filter as the file holds it: sum, sum of squares, count.
    obs_sums: (Vec<f32>, Vec<f32>, f32),
    net: Net,
    logstd: Vec<f32>,
    std: Vec<f32>,
}

/// A zoo policy's parameters in the layout of a trainable network, for
/// fine-tuning it: an MLP's as a [`feint_nn::Mlp`]'s (layer by layer, each
/// `[inputs, outputs]` weight then its bias; the zoo's `Dense` layers store
/// theirs the same way), an LSTM's as a [`feint_nn::LstmNet`]'s (the zoo's
/// own order: embedding, LSTM kernel and bias, head).
#[derive(Debug, Clone, PartialEq)]
pub struct ZooParams {
    pub arch: Arch,
    /// Layer sizes of both branches: `[obs, 64, 64, out]` (MLP),
    /// `[obs, 128, out]` (LSTM).
    pub policy_layers: Vec<usize>,
    pub policy: Vec<f32>,
    pub value_layers: Vec<usize>,
    /// The value branch, whose output is the normalized value (before the
    /// return filter de-normalizes it).
    pub value: Vec<f32>,
    pub logstd: Vec<f32>,
    /// The observation filter's sum, sum of squares and count.
    pub obs_sum: Vec<f32>,
    pub obs_sumsq: Vec<f32>,
    pub obs_count: f32,
    /// The return filter's mean and std (what de-normalizes the value).
    pub ret_mean: f32,
    pub ret_std: f32,
}

/// Bound of the zoo's normalized observations and floor of its filter variance.
pub const ZOO_OBS_CLIP: f32 = OBS_CLIP;
pub const ZOO_MIN_VARIANCE: f32 = MIN_VARIANCE;

/// One LSTM branch's `(c, h)` (of several games, row after row, in a [`ZooBatch`]).
#[derive(Debug, Clone, Default)]
struct Recurrent {
    c: Vec<f32>,
    h: Vec<f32>,
}

impl Recurrent {
    fn zeros(len: usize) -> Self {
        Recurrent { c: vec![0.0; len], h: vec![0.0; len] }
    }

    fn reset(&mut self) {
        self.c.fill(0.0);
        self.h.fill(0.0);
    }
}

/// The buffers of [`ZooPolicy::mean_actions`]: its games' rows, kept
/// between calls so that a step allocates nothing once they have grown.
#[derive(Debug, Default)]
pub struct ZooBatch {
    actions: Vec<f32>,
    x: Vec<f32>,
    hidden: Vec<f32>,
    scratch: Vec<f32>,
    recurrent: Recurrent,
}

/// One game's state for a [`ZooPolicy`]: the recurrent state of both
/// branches (empty for an MLP) and scratch buffers.
///
/// The policy and value branches are independent networks with separate
/// LSTM states. [`ZooPolicy::mean_action`] and [`ZooPolicy::act`] advance
/// only the policy branch, [`ZooPolicy::value`] only the value branch; so for
/// a recurrent policy, values are those of the episode so far only if
/// `value` is called with every observation (typically right after `act`,
/// with the same observation).
#[derive(Debug, Clone)]
pub struct ZooState {
    layout: Layout,
    policy: Recurrent,
    value: Recurrent,
    /// The normalized observation.
    x: Vec<f32>,
    /// First hidden layer (MLP) or ReLU embedding (LSTM).
    hidden: Vec<f32>,
    /// Second hidden layer (MLP) or LSTM gate pre-activations.
    scratch: Vec<f32>,
}

impl ZooState {
    /// Zeroes the recurrent state, as at the start of an episode.
    pub fn reset(&mut self) {
        self.policy.reset();
        self.value.reset();
    }

    /// The recurrent state: the policy branch's `c`, `h`, then the value
    /// branch's (empty for an MLP).
    pub fn recurrent(&self) -> Vec<f32> {
        [&self.policy.c, &self.policy.h, &self.value.c, &self.value.h].into_iter().flatten().copied().collect()
    }

    /// Appends the policy branch's activations of the last
    /// [`ZooPolicy::mean_action`] / [`ZooPolicy::act`] to `out`, in the order
    /// of [`ZooPolicy::activation_layers`]: the MLP's two tanh layers; the
    /// LSTM's output `h` after the step (what the action head reads; the
    /// cell state `c`, the ReLU embedding and the value branch are not
    /// recorded). These are the buffers the forward pass wrote, read back,
    /// not a second forward pass.
    pub fn policy_activations(&self, out: &mut Vec<f32>) {
        match self.layout.arch {
            Arch::Mlp => {
                out.extend_from_slice(&self.hidden[..MLP_HIDDEN]);
                out.extend_from_slice(&self.scratch[..MLP_HIDDEN]);
            }
            Arch::Lstm => out.extend_from_slice(&self.policy.h),
        }
    }

    /// Restores what [`recurrent`](Self::recurrent) returned.
    pub fn set_recurrent(&mut self, values: &[f32]) -> Result<(), String> {
        let n = self.policy.c.len();
        if values.len() != 4 * n {
            return Err(format!("a {} state has {} values, not {}", self.layout, 4 * n, values.len()));
        }
        let mut rest = values;
        for part in [&mut self.policy.c, &mut self.policy.h, &mut self.value.c, &mut self.value.h] {
            let (head, tail) = rest.split_at(n);
            part.copy_from_slice(head);
            rest = tail;
        }
        Ok(())
    }
}

impl ZooPolicy {
    /// Builds the policy from its flat parameter vector, for a game with
    /// `obs_dim` observations and `act_dim` actions; the parameter count
    /// decides between MLP and LSTM. `name` (usually the file path) only
    /// labels errors and [`name`](Self::name).
    pub fn from_params(params: &[f32], obs_dim: usize, act_dim: usize, name: &str) -> Result<Self, ZooError> {
        let layout = Arch::ALL
            .into_iter()
            .map(|arch| Layout { arch, obs_dim, act_dim })
            .find(|layout| obs_dim > 0 && act_dim > 0 && layout.param_count() == params.len())
            .ok_or_else(|| ZooError::ParamCount {
                name: name.into(),
                params: params.len(),
                obs_dim,
                act_dim,
                found: Arch::ALL
                    .into_iter()
                    .find_map(|arch| Layout::solve(arch, params.len(), act_dim))
                    .or_else(|| Self::detect(params.len())),
            })?;
        let mut p = Params(params);
        let (ret_sum, ret_sumsq, ret_count) = (p.scalar(), p.scalar(), p.scalar());
        let (ret_mean, ret_std) = filter_stats(ret_sum, ret_sumsq, ret_count);
        let (obs_sum, obs_sumsq) = (p.take(obs_dim), p.take(obs_dim));
        let obs_count = p.scalar();
        let (obs_mean, obs_std) = obs_sum.iter().zip(obs_sumsq).map(|(&s, &sq)| filter_stats(s, sq, obs_count)).unzip();
        let net = match layout.arch {
            Arch::Mlp => {
                let value = MlpBranch::read(&mut p, obs_dim, 1);
                Net::Mlp { value, policy: MlpBranch::read(&mut p, obs_dim, act_dim) }
            }
            Arch::Lstm => {
                let value = LstmBranch::read(&mut p, obs_dim, 1);
                Net::Lstm { value, policy: LstmBranch::read(&mut p, obs_dim, act_dim) }
            }
        };
        let logstd = p.take(act_dim).to_vec();
        debug_assert!(p.0.is_empty(), "param_count and the reader disagree");
        Ok(ZooPolicy {
            name: name.into(),
            layout,
            obs_mean,
            obs_std,
            ret_mean,
            ret_std,
            obs_sums: (obs_sum.to_vec(), obs_sumsq.to_vec(), obs_count),
            net,
            std: logstd.iter().map(|l| l.exp()).collect(),
            logstd,
        })
    }

    /// Parses a zoo pickle (see [`crate::pickle`]) and builds the policy as
    /// [`from_params`](Self::from_params) does.
    pub fn from_pickle_bytes(bytes: &[u8], obs_dim: usize, act_dim: usize, name: &str) -> Result<Self, ZooError> {
        let params = load_f32_array(bytes).map_err(|source| ZooError::Pickle { name: name.into(), source })?;
        Self::from_params(&params, obs_dim, act_dim, name)
    }

    /// Guesses the layout of a parameter vector from its length alone.
    ///
    /// The length does not determine the layout by itself (more actions can
    /// trade against fewer observations), so this returns the candidate with
    /// the fewest actions that has at least as many observations as actions,
    /// trying MLP before LSTM; that is right for every released zoo file.
    pub fn detect(params_len: usize) -> Option<Layout> {
        (1..)
            .take_while(|&act_dim| {
                Arch::ALL.iter().any(|&arch| Layout { arch, obs_dim: act_dim, act_dim }.param_count() <= params_len)
            })
            .find_map(|act_dim| {
                Arch::ALL
                    .into_iter()
                    .filter_map(|arch| Layout::solve(arch, params_len, act_dim))
                    .find(|layout| layout.obs_dim >= act_dim)
            })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.layout.act_dim
    }

    /// The layers [`ZooState::policy_activations`] records, as (name, width).
    pub fn activation_layers(&self) -> Vec<(String, usize)> {
        match self.layout.arch {
            Arch::Mlp => vec![("policy/fc1".into(), MLP_HIDDEN), ("policy/fc2".into(), MLP_HIDDEN)],
            Arch::Lstm => vec![("policy/lstm_h".into(), LSTM_HIDDEN)],
        }
    }

    /// Log standard deviation of the action distribution, per action.
    pub fn logstd(&self) -> &[f32] {
        &self.logstd
    }

    /// The frozen observation filter: per-dimension mean and std of the
    /// observations the policy saw in training.
    pub fn obs_filter(&self) -> (&[f32], &[f32]) {
        (&self.obs_mean, &self.obs_std)
    }

    /// The parameters of both branches, the log-stds and the filters, for fine-tuning.
    pub fn trainable_params(&self) -> ZooParams {
        let dense = |d: &Dense| d.weight().iter().chain(d.bias()).copied().collect::<Vec<f32>>();
        let mlp = |b: &MlpBranch| [&b.fc1, &b.fc2, &b.head].into_iter().flat_map(dense).collect();
        let lstm = |b: &LstmBranch| -> Vec<f32> {
            let cell = b.cell.kernel().iter().chain(b.cell.bias()).copied();
            dense(&b.embed).into_iter().chain(cell).chain(dense(&b.head)).collect()
        };
        let (o, a) = (self.layout.obs_dim, self.layout.act_dim);
        let (policy_layers, policy, value_layers, value) = match &self.net {
            Net::Mlp { value, policy } => {
                (vec![o, MLP_HIDDEN, MLP_HIDDEN, a], mlp(policy), vec![o, MLP_HIDDEN, MLP_HIDDEN, 1], mlp(value))
            }
            Net::Lstm { value, policy } => {
                (vec![o, LSTM_HIDDEN, a], lstm(policy), vec![o, LSTM_HIDDEN, 1], lstm(value))
            }
        };
        let (sum, sumsq, count) = &self.obs_sums;
        ZooParams {
            arch: self.layout.arch,
            policy_layers,
            policy,
            value_layers,
            value,
            logstd: self.logstd.clone(),
            obs_sum: sum.clone(),
            obs_sumsq: sumsq.clone(),
            obs_count: *count,
            ret_mean: self.ret_mean,
            ret_std: self.ret_std,
        }
    }

    /// A fresh per-game state (recurrent state zero).
    pub fn new_state(&self) -> ZooState {
        let recurrent = match self.layout.arch {
            Arch::Mlp => 0,
            Arch::Lstm => LSTM_HIDDEN,
        };
        let (hidden, scratch) = self.row_buffers();
        ZooState {
            layout: self.layout,
            policy: Recurrent::zeros(recurrent),
            value: Recurrent::zeros(recurrent),
            x: vec![0.0; self.layout.obs_dim],
            hidden: vec![0.0; hidden],
            scratch: vec![0.0; scratch],
        }
    }

    /// The lengths of a game's `hidden` and `scratch` buffers.
    fn row_buffers(&self) -> (usize, usize) {
        match self.layout.arch {
            Arch::Mlp => (MLP_HIDDEN, MLP_HIDDEN),
            Arch::Lstm => (LSTM_HIDDEN, 4 * LSTM_HIDDEN),
        }
    }

    /// Writes the normalized, clipped observation into `state`.
    fn normalize(&self, state: &mut ZooState, obs: &[f32]) {
        self.check_state(state);
        self.normalize_into(obs, &mut state.x);
    }

    fn check_state(&self, state: &ZooState) {
        assert_eq!(state.layout, self.layout, "policy {}: state was made for a {} policy", self.name, state.layout);
    }

    /// `obs` normalized and clipped, into `x`.
    fn normalize_into(&self, obs: &[f32], x: &mut [f32]) {
        assert_eq!(obs.len(), self.layout.obs_dim, "policy {}: observation has {} values", self.name, obs.len());
        for (((x, &o), &mean), &std) in x.iter_mut().zip(obs).zip(&self.obs_mean).zip(&self.obs_std) {
            *x = ((o - mean) / std).clamp(-OBS_CLIP, OBS_CLIP);
        }
    }

    /// The deterministic action (the Gaussian's mean) for `obs`, written to
    /// `out`; advances the policy branch's recurrent state.
    ///
    /// # Panics
    /// If `obs` or `out` has the wrong length, or `state` belongs to a policy
    /// of another layout.
    pub fn mean_action(&self, state: &mut ZooState, obs: &[f32], out: &mut [f32]) {
        assert_eq!(out.len(), self.layout.act_dim, "policy {}: action buffer has {} values", self.name, out.len());
        self.normalize(state, obs);
        let ZooState { policy: recurrent, x, hidden, scratch, .. } = state;
        match &self.net {
            Net::Mlp { policy, .. } => policy.forward(x, hidden, scratch, out),
            Net::Lstm { policy, .. } => policy.step(x, recurrent, hidden, scratch, out),
        }
    }

    /// Samples an action, `mean + exp(logstd) · N(0, I)`, or returns the mean
    /// when `deterministic`; otherwise as [`mean_action`](Self::mean_action).
    pub fn act<R: Rng + ?Sized>(
        &self,
        state: &mut ZooState,
        obs: &[f32],
        deterministic: bool,
        rng: &mut R,
        out: &mut [f32],
    ) {
        self.mean_action(state, obs, out);
        if !deterministic {
            self.add_noise(rng, out);
        }
    }

    /// `exp(logstd) · N(0, I)` added to the mean action `out`.
    pub fn add_noise<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut [f32]) {
        for (a, &std) in out.iter_mut().zip(&self.std) {
            *a += std * rng.sample::<f32, _>(StandardNormal);
        }
    }

    /// [`mean_action`](Self::mean_action) for several games at once:
    /// `states[r]` acts on `obs[r]`; returns the actions, `[rows, act_dim]`.
    /// Each layer is one matrix product over all rows, with the rows' own
    /// bits (`feint_nn::matmul_acc` below `SGEMM_MIN_ROWS` rows, and
    /// row-wise activations), so every game gets exactly the action and
    /// the state it would get alone, and what
    /// [`ZooState::policy_activations`] records. `batch` holds the rows'
    /// buffers between calls.
    ///
    /// # Panics
    /// As [`mean_action`](Self::mean_action), or if `states` and `obs`
    /// differ in length.
    pub fn mean_actions<'b>(&self, states: &mut [&mut ZooState], obs: &[&[f32]], batch: &'b mut ZooBatch) -> &'b [f32] {
        let rows = states.len();
        assert_eq!(obs.len(), rows, "policy {}: {} observations for {rows} games", self.name, obs.len());
        let (hidden, scratch) = self.row_buffers();
        let b = batch;
        let out = &mut b.actions;
        out.resize(rows * self.layout.act_dim, 0.0);
        b.x.resize(rows * self.layout.obs_dim, 0.0);
        b.hidden.resize(rows * hidden, 0.0);
        b.scratch.resize(rows * scratch, 0.0);
        for ((state, obs), x) in states.iter().zip(obs).zip(b.x.chunks_exact_mut(self.layout.obs_dim)) {
            self.check_state(state);
            self.normalize_into(obs, x);
        }
        match &self.net {
            Net::Mlp { policy, .. } => {
                policy.forward(&b.x, &mut b.hidden, &mut b.scratch, out);
                // What each game's own forward pass would have left in its buffers (recorded activations).
                let n = MLP_HIDDEN;
                for (r, state) in states.iter_mut().enumerate() {
                    state.hidden[..n].copy_from_slice(&b.hidden[r * n..(r + 1) * n]);
                    state.scratch[..n].copy_from_slice(&b.scratch[r * n..(r + 1) * n]);
                }
            }
            Net::Lstm { policy, .. } => {
                let n = LSTM_HIDDEN;
                let recurrent = &mut b.recurrent;
                recurrent.c.clear();
                recurrent.h.clear();
                for state in states.iter() {
                    recurrent.c.extend_from_slice(&state.policy.c);
                    recurrent.h.extend_from_slice(&state.policy.h);
                }
                policy.step(&b.x, recurrent, &mut b.hidden, &mut b.scratch, out);
                for (r, state) in states.iter_mut().enumerate() {
                    state.policy.c.copy_from_slice(&recurrent.c[r * n..(r + 1) * n]);
                    state.policy.h.copy_from_slice(&recurrent.h[r * n..(r + 1) * n]);
                }
            }
        }
        &b.actions
    }

    /// The value estimate for `obs`, de-normalized with the return filter;
    /// advances the value branch's recurrent state (see [`ZooState`]).
    ///
    /// # Panics
    /// As [`mean_action`](Self::mean_action).
    pub fn value(&self, state: &mut ZooState, obs: &[f32]) -> f32 {
        self.normalize(state, obs);
        let ZooState { value: recurrent, x, hidden, scratch, .. } = state;
        let mut v = [0.0];
        match &self.net {
            Net::Mlp { value, .. } => value.forward(x, hidden, scratch, &mut v),
            Net::Lstm { value, .. } => value.step(x, recurrent, hidden, scratch, &mut v),
        }
        v[0] * self.ret_std + self.ret_mean
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A zoo policy of `arch` with random weights (smaller for an LSTM, whose
    /// gates saturate) and a filter of varied means and variances, one
    /// dimension below the variance floor.
    pub(crate) fn random_zoo(arch: Arch, obs_dim: usize, act_dim: usize, seed: u64) -> ZooPolicy {
        let layout = Layout { arch, obs_dim, act_dim };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let scale = if arch == Arch::Lstm { 0.1 } else { 0.3 };
        let mut p: Vec<f32> = (0..layout.param_count()).map(|_| rng.random_range(-scale..scale)).collect();
        let (o, count) = (obs_dim, 50.0f32);
        p[..3].copy_from_slice(&[20.0, 500.0, 10.0]);
        for d in 0..o {
            let (mean, var) = (d as f32 * 0.5 - 1.0, if d == 0 { 0.001 } else { 0.2 + d as f32 });
            p[3 + d] = mean * count;
            p[3 + o + d] = (var + mean * mean) * count;
        }
        p[3 + 2 * o] = count;
        ZooPolicy::from_params(&p, obs_dim, act_dim, "random").unwrap()
    }

    const RELEASED: [(Arch, usize, usize, usize); 5] = [
        (Arch::Mlp, 380, 17, 59039),
        (Arch::Mlp, 122, 8, 24905),
        (Arch::Lstm, 384, 17, 364839),
        (Arch::Lstm, 395, 17, 367677),
        (Arch::Lstm, 137, 8, 299943),
    ];

    #[test]
    fn counts_and_detection_match_the_released_files() {
        for (arch, obs_dim, act_dim, params) in RELEASED {
            let layout = Layout { arch, obs_dim, act_dim };
            assert_eq!(layout.param_count(), params, "{layout}");
            assert_eq!(ZooPolicy::detect(params), Some(layout));
            assert_eq!(Layout::solve(arch, params, act_dim), Some(layout));
        }
        assert_eq!(ZooPolicy::detect(10), None);
    }

    /// A synthetic policy whose every parameter is `fill`, except filters
    /// that make the normalization the identity.
    fn uniform_params(layout: Layout, fill: f32) -> Vec<f32> {
        let mut p = vec![fill; layout.param_count()];
        let o = layout.obs_dim;
        // retfilter: mean 2, variance 9 (std 3); obsfilter: mean 0, std 1.
        p[..3].copy_from_slice(&[2.0, 13.0, 1.0]);
        p[3..3 + o].fill(0.0);
        p[3 + o..3 + 2 * o].fill(1.0);
        p[3 + 2 * o] = 1.0;
        p
    }

    #[test]
    fn mlp_forward_and_value_follow_the_formulas() {
        let layout = Layout { arch: Arch::Mlp, obs_dim: 3, act_dim: 2 };
        let w = 0.01f32;
        let policy = ZooPolicy::from_params(&uniform_params(layout, w), 3, 2, "synthetic").unwrap();
        let mut state = policy.new_state();
        let obs = [1.0, -2.0, 9.0]; // 9 clips to 5
        let h1 = (w * (1.0 - 2.0 + 5.0) + w).tanh();
        let h2 = (64.0 * w * h1 + w).tanh();
        let mu = 64.0 * w * h2 + w;
        let mut out = [0.0; 2];
        policy.mean_action(&mut state, &obs, &mut out);
        assert!(out.iter().all(|&a| (a - mu).abs() < 1e-6), "{out:?} vs {mu}");
        assert!((policy.value(&mut state, &obs) - (mu * 3.0 + 2.0)).abs() < 1e-5);
        assert_eq!(policy.logstd(), &[w, w]);
        // The recorded activations are the forward pass's hidden layers.
        policy.mean_action(&mut state, &obs, &mut out);
        let mut recorded = Vec::new();
        state.policy_activations(&mut recorded);
        assert_eq!(policy.activation_layers(), [("policy/fc1".to_string(), 64), ("policy/fc2".to_string(), 64)]);
        assert_eq!(recorded.len(), 128);
        assert!(recorded[..64].iter().all(|&h| (h - h1).abs() < 1e-6), "{:?}", &recorded[..4]);
        assert!(recorded[64..].iter().all(|&h| (h - h2).abs() < 1e-6), "{:?}", &recorded[64..68]);
    }

    #[test]
    fn lstm_state_carries_and_resets() {
        let layout = Layout { arch: Arch::Lstm, obs_dim: 4, act_dim: 3 };
        let policy = ZooPolicy::from_params(&uniform_params(layout, 0.01), 4, 3, "synthetic").unwrap();
        let mut state = policy.new_state();
        let obs = [0.5, 0.1, -0.3, 2.0];
        let mut first = [0.0; 3];
        let mut second = [0.0; 3];
        policy.mean_action(&mut state, &obs, &mut first);
        let mut h_first = Vec::new();
        state.policy_activations(&mut h_first);
        assert_eq!(h_first, state.recurrent()[128..256], "the LSTM records its policy branch's h");
        policy.mean_action(&mut state, &obs, &mut second);
        assert_ne!(first, second, "the recurrent state did not change the output");
        let mut h_second = Vec::new();
        state.policy_activations(&mut h_second);
        assert_ne!(h_first, h_second);
        let v1 = policy.value(&mut state, &obs);
        assert_ne!(v1, policy.value(&mut state, &obs));
        state.reset();
        let mut again = [0.0; 3];
        policy.mean_action(&mut state, &obs, &mut again);
        assert_eq!(first, again);
        assert_eq!(v1, policy.value(&mut state, &obs));
        // A saved state carries on in another game's state.
        let saved = state.recurrent();
        let mut other = policy.new_state();
        other.set_recurrent(&saved).unwrap();
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        policy.mean_action(&mut state, &obs, &mut a);
        policy.mean_action(&mut other, &obs, &mut b);
        assert_eq!((a, policy.value(&mut state, &obs)), (b, policy.value(&mut other, &obs)));
        assert!(other.set_recurrent(&saved[1..]).is_err());
    }

    #[test]
    fn mismatch_errors_name_the_sizes() {
        let err = ZooPolicy::from_params(&vec![0.0; 59039], 395, 17, "ysnp/agent2").unwrap_err();
        assert_eq!(
            err.to_string(),
            "policy ysnp/agent2 has 59039 parameters, a 380->17 MLP; the game needs 395 observations and 17 actions: \
             a 395->17 MLP has 60989 parameters, a 395->17 LSTM has 367677 parameters"
        );
        let empty = Layout { arch: Arch::Mlp, obs_dim: 3, act_dim: 0 };
        assert!(ZooPolicy::from_params(&vec![0.0; empty.param_count()], 3, 0, "no actions").is_err());
        let err = ZooPolicy::from_params(&[0.0; 7], 3, 2, "tiny").unwrap_err();
        assert!(err.to_string().contains("has 7 parameters, which fits no MLP or LSTM layout"), "{err}");
    }

    #[test]
    fn policy_is_shareable() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<ZooPolicy>();
        send_sync::<ZooState>();
    }
}
