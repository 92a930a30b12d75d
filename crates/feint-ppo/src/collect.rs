//! Collecting the traces of one update (CleanRL's rollout phase; not the
//! `feint-rollout` crate, which plays matches) without a global barrier per
//! step: each game is one
//! task that a worker thread plays for the whole rollout on its own — policy
//! and value inference on that game's observations, its victim, its physics —
//! against a read-only snapshot of the networks. Observations are normalized
//! with the statistics frozen at the rollout's start (they are updated with
//! the rollout's observations, in game order, afterwards); action noise comes
//! from one RNG per game and every network runs on one observation at a time,
//! so the results do not depend on the number of threads. A game with an
//! action mask gives it to the policy before every action, and the rollout
//! keeps it for the update. A recurrent policy's and V^α's states are carried
//! from rollout to rollout, zeroed when an episode ends, and each game's
//! state at the rollout's start is kept for backpropagation through time.

use crate::config::Shaping;
use crate::env::{TrainEnv, Transition};
use feint_agents::TrainedPolicy;
use feint_nn::{Mlp, Net};
use feint_rollout::derive_seed;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

/// One game's part of a rollout, in step order.
#[derive(Debug, Default)]
pub struct Trace {
    /// Normalized observations the policy acted on.
    pub obs: Vec<f32>,
    /// The raw observations (to update the normalizer).
    pub raw: Vec<f32>,
    pub actions: Vec<f32>,
    /// The action masks the policy saw (empty where the game has none).
    pub masks: Vec<bool>,
    pub logp: Vec<f32>,
    pub values: Vec<f32>,
    pub victim_values: Vec<f32>,
    pub transitions: Vec<Transition>,
    /// For each truncated step (index into `transitions`), the value
    /// estimates (V^α, V^v) of where its episode stopped, which training
    /// bootstraps from instead of treating the step as terminal.
    pub truncations: Vec<(usize, f32, f32)>,
    /// Value estimates of the observation after the last step.
    pub last_value: f32,
    pub last_victim_value: f32,
    /// The recurrent state (policy, then V^α) the rollout started from
    /// (empty for feed-forward networks).
    pub start_state: Vec<f32>,
}

/// The networks a rollout reads.
pub struct Nets<'a> {
    pub policy: &'a TrainedPolicy,
    pub value: Net<'a>,
    /// `None` when the objective does not use V^v.
    pub victim_value: Option<&'a Mlp>,
}

/// Runs `steps` steps in every game; returns each game's trace and the
/// seconds spent in network inference (summed over workers). `memory` is
/// each game's recurrent state (policy, then V^α; empty for feed-forward
/// networks), carried in from the last rollout and out to the next: zeroed
/// whenever an episode ends.
#[allow(clippy::too_many_arguments)]
pub fn collect(
    envs: &mut [TrainEnv],
    memory: &mut [Vec<f32>],
    nets: &Nets,
    steps: usize,
    noise_seed: u64,
    dense_weight: f64,
    shaping: &Shaping,
    pool: &rayon::ThreadPool,
) -> (Vec<Trace>, f64) {
    let results: Vec<(Trace, f64)> = pool.install(|| {
        envs.par_iter_mut()
            .zip(memory.par_iter_mut())
            .enumerate()
            .map(|(i, (env, memory))| run_game(env, memory, i, nets, steps, noise_seed, dense_weight, shaping))
            .collect()
    });
    let inference = results.iter().map(|r| r.1).sum();
    (results.into_iter().map(|r| r.0).collect(), inference)
}

/// Plays game `index`'s part of the rollout, with its networks run on one
/// observation at a time so that no result depends on which games share a worker.
#[allow(clippy::too_many_arguments)]
fn run_game(
    env: &mut TrainEnv,
    memory: &mut [f32],
    index: usize,
    nets: &Nets,
    steps: usize,
    noise_seed: u64,
    dense_weight: f64,
    shaping: &Shaping,
) -> (Trace, f64) {
    let policy = nets.policy;
    let (obs_dim, act_dim) = (policy.obs_dim(), policy.act_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(noise_seed, index as u64));
    let mut tr = Trace { start_state: memory.to_vec(), ..Trace::default() };
    let (mut raw, mut obs) = (vec![0.0f32; obs_dim], vec![0.0f32; obs_dim]);
    let (mut value, mut vvalue) = ([0.0f32], [0.0f32]);
    let mut action = vec![0.0f32; act_dim];
    let mut acting = policy.new_state();
    let (policy_memory, value_memory) = memory.split_at_mut(acting.recurrent.len());
    acting.recurrent.copy_from_slice(policy_memory);
    let networks = [Some(nets.value), nets.victim_value.map(Net::Mlp)];
    let mut scratch = vec![0.0f32; networks.iter().flatten().map(|n| n.scratch_len()).max().unwrap_or(0)];
    let mut inference = 0.0;
    let observe = |env: &mut TrainEnv, raw: &mut [f32], obs: &mut [f32]| {
        env.observe(raw);
        obs.copy_from_slice(raw);
        policy.normalize(obs);
    };
    let evaluate = |obs: &[f32], state: &mut [f32], value: &mut [f32], vvalue: &mut [f32], scratch: &mut [f32]| {
        nets.value.step(obs, state, scratch, value);
        if let Some(vv) = nets.victim_value {
            vv.forward_into(obs, 1, scratch, vvalue);
        }
    };
    observe(env, &mut raw, &mut obs);
    for _ in 0..steps {
        let t = Instant::now();
        let mask = env.action_mask();
        let logp = policy.sample(&obs, mask, false, &mut rng, &mut acting, &mut action);
        if let Some(m) = mask {
            tr.masks.extend_from_slice(m);
        }
        evaluate(&obs, value_memory, &mut value, &mut vvalue, &mut scratch);
        inference += t.elapsed().as_secs_f64();
        tr.obs.extend_from_slice(&obs);
        tr.raw.extend_from_slice(&raw);
        tr.values.push(value[0]);
        tr.victim_values.push(vvalue[0]);
        tr.logp.push(logp);
        let transition = env.step(&action, dense_weight, shaping);
        if transition.truncated {
            // Where the cut-off episode stopped, valued from the state it reached (not advancing it).
            let mut stopped = env.final_observation().to_vec();
            policy.normalize(&mut stopped);
            let (mut v, mut vv) = ([0.0f32], [0.0f32]);
            evaluate(&stopped, &mut value_memory.to_vec(), &mut v, &mut vv, &mut scratch);
            tr.truncations.push((tr.transitions.len(), v[0], vv[0]));
        }
        if transition.done {
            acting.reset();
            value_memory.fill(0.0);
        }
        tr.transitions.push(transition);
        tr.actions.extend_from_slice(&action);
        observe(env, &mut raw, &mut obs);
    }
    let t = Instant::now();
    // The bootstrap value must not advance the state the next rollout starts from.
    evaluate(&obs, &mut value_memory.to_vec(), &mut value, &mut vvalue, &mut scratch);
    inference += t.elapsed().as_secs_f64();
    (tr.last_value, tr.last_victim_value) = (value[0], vvalue[0]);
    policy_memory.copy_from_slice(&acting.recurrent);
    (tr, inference)
}
