//! The speed work of an update, behind one call ([`UpdateScratch::gradients`]):
//! a minibatch's gradients computed in slices on the pool's threads and
//! summed in slice order, so that an update gives the same bits on any
//! `--threads`, with the feed-forward networks' first layers run as one
//! matrix product ([`FirstLayers`]). The algorithm ([`crate::update`]) says
//! what one slice computes; this module only cuts, runs and sums.

use crate::buffer::Buffer;
use crate::learner::Learner;
use feint_nn::{FirstLayers, Net, NetCache, Sequences, gather_rows};
use rayon::prelude::*;

/// At most this many tasks each minibatch is cut into: slices of
/// ⌈size / 16⌉ samples, or for a recurrent policy slices of ⌈games / 8⌉
/// games but at least two, each two tasks ([`Task`]). The cut is a function
/// of the configuration alone: the pool computes the tasks' gradients in
/// parallel and they are summed in task order, so an update gives the same
/// bits on any `--threads`. 16 keeps up to 16 threads busy.
const GRADIENT_SLICES: usize = 16;

/// Which networks a task of a minibatch slice trains: a feed-forward
/// slice is one task for all of them; a recurrent slice's games are two
/// tasks, the policy and the value functions, so that each task runs its
/// games' sequences together (the recurrence then multiplies several rows by
/// each load of a kernel) and the pool still has a task per thread when a
/// minibatch holds only two games.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    All,
    Policy,
    Values,
}

impl Task {
    /// The tasks of one slice.
    pub fn of_slice(recurrent: bool) -> &'static [Task] {
        if recurrent { &[Task::Policy, Task::Values] } else { &[Task::All] }
    }

    pub fn trains_policy(self) -> bool {
        self != Task::Values
    }

    pub fn trains_values(self) -> bool {
        self != Task::Policy
    }
}

/// The learner's networks, by name, in the order their first layers are
/// joined ([`FirstLayers`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Slot {
    Policy,
    Value,
    VictimValue,
}

/// The gradients of the networks an update trains, by network.
#[derive(Debug, Default, Clone)]
pub struct Gradients {
    pub policy: Vec<f32>,
    /// The Gaussian's log-stds (empty for a categorical policy).
    pub logstd: Vec<f32>,
    pub value: Vec<f32>,
    /// V^v's (empty where the objective does not use it).
    pub victim_value: Vec<f32>,
}

/// Sums over samples of what an update reports: each slice of a minibatch
/// adds its samples', the minibatch sums its slices' in slice order, and
/// [`crate::update::UpdateStats`] averages them per sample, then over
/// minibatches.
#[derive(Debug, Default, Clone, Copy)]
pub struct Totals {
    /// The loss terms, each sample's share ([`crate::update`]).
    pub policy_loss: f64,
    pub value_loss: f64,
    pub victim_value_loss: f64,
    /// A categorical policy's sample entropies (the Gaussian's is the same
    /// for every sample and taken from its log-stds).
    pub entropy: f64,
    pub approx_kl: f64,
    pub old_approx_kl: f64,
    /// Samples outside the trust region; of those, samples whose victim term
    /// still has a gradient and samples where it pushes ρ further out
    /// ([`crate::objective::PolicyLoss`]).
    pub clipped: usize,
    pub victim_grad_outside: usize,
    pub victim_push_out: usize,
}

impl std::ops::AddAssign<&Totals> for Totals {
    fn add_assign(&mut self, o: &Totals) {
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.victim_value_loss += o.victim_value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.old_approx_kl += o.old_approx_kl;
        self.clipped += o.clipped;
        self.victim_grad_outside += o.victim_grad_outside;
        self.victim_push_out += o.victim_push_out;
    }
}

/// One task of a minibatch: its samples' rows, the buffers its passes
/// reuse, and what it adds to the minibatch (gradients, totals).
#[derive(Debug, Default)]
pub struct Slice {
    pub cache: NetCache,
    pub obs: Vec<f32>,
    pub act: Vec<f32>,
    /// The networks' first layers on `obs`, run together (feed-forward only).
    first: Vec<f32>,
    /// A recurrent slice's episode starts and the initial states of its
    /// games (policy, V^α), sequence after sequence.
    pub resets: Vec<bool>,
    pub init_policy: Vec<f32>,
    pub init_value: Vec<f32>,
    /// The policy network's outputs (Gaussian: means; categorical: log-probabilities).
    pub out: Vec<f32>,
    pub d_out: Vec<f32>,
    pub d_logp: Vec<f32>,
    pub grads: Gradients,
    pub totals: Totals,
}

impl Slice {
    /// Makes the slice ready for its `task` on the buffer's rows `samples`:
    /// [`Slice::reset`], then [`Slice::gather`].
    pub fn prepare(
        &mut self,
        l: &Learner,
        buffer: &Buffer,
        samples: &[usize],
        (task, victim): (Task, bool),
        fused: Fused,
    ) {
        self.reset(l, task, victim);
        self.gather(l, buffer, samples, fused);
    }

    /// Sizes the gradients for `l`'s networks (V^v's only if `victim`: the
    /// minibatch trains it) and zeroes the sums. What `task` computes is
    /// written over its buffer ([`Net::gradient`]); the rest are zeroed, since
    /// the slices' gradients are summed: the log-stds' (which the policy's
    /// samples add to), and for a recurrent slice's task the other task's.
    fn reset(&mut self, l: &Learner, task: Task, victim: bool) {
        let (policy, values) = (task.trains_policy(), task.trains_values());
        let g = &mut self.grads;
        for (g, n, written) in [
            (&mut g.policy, l.policy.net().num_params(), policy),
            (&mut g.logstd, l.policy.logstd().len(), false),
            (&mut g.value, l.value.net().num_params(), values),
            (&mut g.victim_value, if victim { l.victim_value.num_params() } else { 0 }, values),
        ] {
            if !written {
                g.clear();
            }
            g.resize(n, 0.0);
        }
        self.totals = Totals::default();
    }

    /// Gathers the rows `idx` of the buffer's observations and actions, and
    /// runs the fused first layers on them where there are some.
    fn gather(&mut self, l: &Learner, buffer: &Buffer, idx: &[usize], fused: Fused) {
        self.obs.clear();
        self.act.clear();
        gather_rows(&buffer.obs, l.policy.obs_dim(), idx, &mut self.obs);
        gather_rows(&buffer.actions, l.policy.act_dim(), idx, &mut self.act);
        if let Some(joined) = fused.0 {
            joined.forward(&self.obs, &mut self.first);
        }
    }

    /// The training pass of network `net` in `slot` on the slice's
    /// observations: from the first layers the slice ran together where it
    /// did (the same bits as on its own, one matrix product less per
    /// network), else on its own. `seqs`: a recurrent network's sequences.
    pub fn forward(&mut self, net: Net, slot: Slot, seqs: Option<&Sequences>, fused: Fused) -> &[f32] {
        match (net, fused.0) {
            (Net::Mlp(m), Some(joined)) => m.forward_from(joined, slot as usize, &self.first, self.cache.mlp()),
            _ => net.forward(&self.obs, seqs, &mut self.cache),
        }
    }
}

/// The fused first layers of a minibatch, where every network is
/// feed-forward ([`join_first_layers`]); `Fused(None)` runs each on its own.
#[derive(Debug, Clone, Copy)]
pub struct Fused<'a>(pub Option<&'a FirstLayers>);

/// The learner's first layers side by side into `joined` in [`Slot`] order
/// where every network is feed-forward with a hidden layer (the policy,
/// V^α, then V^v if `victim`); false where one is not.
pub fn join_first_layers(l: &Learner, victim: bool, joined: &mut FirstLayers) -> bool {
    let nets = [Some(l.policy.net()), Some(l.value.net()), victim.then_some(Net::Mlp(&l.victim_value))];
    let mut mlps = Vec::with_capacity(3);
    for net in nets.into_iter().flatten() {
        match net {
            Net::Mlp(m) if m.num_layers() > 1 => mlps.push(m),
            _ => return false,
        }
    }
    joined.join(&mlps);
    true
}

/// How an update cuts its minibatches: `units` per minibatch (samples, or
/// a recurrent policy's whole games of `unit` samples each), slices of
/// `slice` samples, each slice `tasks`.
#[derive(Debug, Clone, Copy)]
pub struct Cut {
    tasks: &'static [Task],
    slice: usize,
    size: usize,
}

impl Cut {
    pub fn new(units: usize, unit: usize, recurrent: bool) -> Cut {
        let tasks = Task::of_slice(recurrent);
        // A recurrent slice runs at least two games together (see [`Task`]).
        let least = if tasks.len() > 1 { 2 } else { 1 };
        let slice = units.div_ceil(GRADIENT_SLICES / tasks.len()).max(least).min(units.max(1)) * unit;
        Cut { tasks, slice, size: units * unit }
    }
}

/// Scratch buffers reused across updates: one [`Slice`] per task of a
/// minibatch, and the fused first layers.
#[derive(Debug, Default)]
pub struct UpdateScratch {
    slices: Vec<Slice>,
    first_layers: FirstLayers,
}

impl UpdateScratch {
    /// The gradients and totals of the minibatch `idx` of `buffer`:
    /// `slice_gradients(slice, samples, offset, task, fused)` runs on every
    /// task of `cut` (its samples at `offset` of the minibatch) on the pool's
    /// threads, and their sums come back in task order. Returns them with
    /// the seconds spent in the slices' passes.
    pub fn gradients<F>(
        &mut self,
        l: &Learner,
        buffer: &Buffer,
        (idx, cut): (&[usize], Cut),
        victim: bool,
        pool: &rayon::ThreadPool,
        slice_gradients: F,
    ) -> (&mut Gradients, Totals, f64)
    where
        F: Fn(&mut Slice, &[usize], usize, Task, Fused) + Sync,
    {
        self.slices.resize_with(cut.size.div_ceil(cut.slice) * cut.tasks.len(), Slice::default);
        // The first layers as they are now (the last minibatch's step changed them).
        let fused = Fused(join_first_layers(l, victim, &mut self.first_layers).then_some(&self.first_layers));
        let started = std::time::Instant::now();
        let tasks = cut.tasks;
        pool.install(|| {
            self.slices.par_iter_mut().enumerate().for_each(|(t, slice)| {
                let (at, task) = ((t / tasks.len()) * cut.slice, tasks[t % tasks.len()]);
                let samples = &idx[at..(at + cut.slice).min(idx.len())];
                slice.prepare(l, buffer, samples, (task, victim), fused);
                slice_gradients(slice, samples, at, task, fused);
            })
        });
        let seconds = started.elapsed().as_secs_f64();
        let (first, rest) = self.slices.split_first_mut().expect("at least one slice");
        pool.install(|| sum_gradients(first, rest));
        (&mut first.grads, first.totals, seconds)
    }
}

/// Sums the slices `rest` into `first`, in slice order: each gradient value's
/// sum in that order (stretches of values on the pool's threads), then the
/// totals.
pub fn sum_gradients(first: &mut Slice, rest: &[Slice]) {
    sum_into(&mut first.grads.policy, rest, |s| &s.grads.policy);
    sum_into(&mut first.grads.logstd, rest, |s| &s.grads.logstd);
    sum_into(&mut first.grads.value, rest, |s| &s.grads.value);
    sum_into(&mut first.grads.victim_value, rest, |s| &s.grads.victim_value);
    for slice in rest {
        first.totals += &slice.totals;
    }
}

/// Adds every slice's gradient (`of` picks which) into `acc`, slice after
/// slice: the bits of adding them one whole slice at a time, on the threads
/// of the pool it runs in.
fn sum_into(acc: &mut [f32], slices: &[Slice], of: fn(&Slice) -> &[f32]) {
    const STRETCH: usize = 8192;
    acc.par_chunks_mut(STRETCH).enumerate().for_each(|(c, acc)| {
        let at = c * STRETCH;
        for slice in slices {
            let len = acc.len();
            acc.iter_mut().zip(&of(slice)[at..at + len]).for_each(|(a, b)| *a += b);
        }
    });
}
