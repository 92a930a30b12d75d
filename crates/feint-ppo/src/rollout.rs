//! Collecting a rollout without a global barrier per step: the games are
//! split into one group per worker thread, and each worker runs its group
//! for the whole rollout on its own — batched policy and value inference for
//! its games, their victims, their physics — against a read-only snapshot of
//! the networks. Observations are normalized with the statistics frozen at
//! the rollout's start (they are updated with the rollout's observations
//! afterwards); action noise comes from one RNG per game, so the results do
//! not depend on the number of threads.

use crate::config::Shaping;
use crate::env::{TrainEnv, Transition};
use crate::learner::infer;
use feint_agents::GaussianPolicy;
use feint_nn::Mlp;
use feint_rollout::derive_seed;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use std::time::Instant;

pub(crate) const LOG_SQRT_2PI: f32 = 0.918_938_5;

/// One game's part of a rollout, in step order.
#[derive(Debug, Default)]
pub struct Trace {
    /// Normalized observations the policy acted on.
    pub obs: Vec<f32>,
    /// The raw observations (to update the normalizer).
    pub raw: Vec<f32>,
    pub actions: Vec<f32>,
    pub logp: Vec<f32>,
    pub values: Vec<f32>,
    pub victim_values: Vec<f32>,
    pub transitions: Vec<Transition>,
    /// Value estimates of the observation after the last step.
    pub last_value: f32,
    pub last_victim_value: f32,
}

/// The networks a rollout reads.
pub struct Nets<'a> {
    pub policy: &'a GaussianPolicy,
    pub value: &'a Mlp,
    /// `None` when the objective does not use V^v.
    pub victim_value: Option<&'a Mlp>,
}

/// Runs `steps` steps in every game; returns each game's trace and the
/// seconds spent in network inference (summed over workers).
#[allow(clippy::too_many_arguments)]
pub fn collect(
    envs: &mut [TrainEnv],
    nets: &Nets,
    steps: usize,
    noise_seed: u64,
    dense_weight: f64,
    shaping: &Shaping,
    pool: &rayon::ThreadPool,
) -> (Vec<Trace>, f64) {
    let group = envs.len().div_ceil(pool.current_num_threads().max(1));
    let results: Vec<(Vec<Trace>, f64)> = pool.install(|| {
        envs.par_chunks_mut(group)
            .enumerate()
            .map(|(g, chunk)| run_group(chunk, g * group, nets, steps, noise_seed, dense_weight, shaping))
            .collect()
    });
    let inference = results.iter().map(|r| r.1).sum();
    (results.into_iter().flat_map(|r| r.0).collect(), inference)
}

fn run_group(
    envs: &mut [TrainEnv],
    first: usize,
    nets: &Nets,
    steps: usize,
    noise_seed: u64,
    dense_weight: f64,
    shaping: &Shaping,
) -> (Vec<Trace>, f64) {
    let (n, obs_dim, act_dim) = (envs.len(), nets.policy.obs_dim(), nets.policy.act_dim());
    let mut rngs: Vec<ChaCha8Rng> =
        (0..n).map(|i| ChaCha8Rng::seed_from_u64(derive_seed(noise_seed, (first + i) as u64))).collect();
    let mut traces: Vec<Trace> = (0..n).map(|_| Trace::default()).collect();
    let (mut raw, mut obs) = (vec![0.0f32; n * obs_dim], vec![0.0f32; n * obs_dim]);
    let (mut mean, mut values, mut vvalues) = (vec![0.0f32; n * act_dim], vec![0.0f32; n], vec![0.0f32; n]);
    let std: Vec<f32> = nets.policy.logstd.iter().map(|l| l.exp()).collect();
    let logp_const: f32 = nets.policy.logstd.iter().map(|l| -l - LOG_SQRT_2PI).sum();
    let mut inference = 0.0;
    let observe = |envs: &mut [TrainEnv], raw: &mut [f32], obs: &mut [f32]| {
        envs.iter_mut().zip(raw.chunks_mut(obs_dim)).for_each(|(e, o)| e.observe(o));
        obs.copy_from_slice(raw);
        nets.policy.obs_rms.normalize(obs, nets.policy.clip_obs);
    };
    let evaluate = |obs: &[f32], values: &mut [f32], vvalues: &mut [f32]| {
        infer(nets.value, obs, n, values);
        if let Some(vv) = nets.victim_value {
            infer(vv, obs, n, vvalues);
        }
    };
    observe(envs, &mut raw, &mut obs);
    for _ in 0..steps {
        let t = Instant::now();
        infer(&nets.policy.mean, &obs, n, &mut mean);
        evaluate(&obs, &mut values, &mut vvalues);
        inference += t.elapsed().as_secs_f64();
        for (i, env) in envs.iter_mut().enumerate() {
            let tr = &mut traces[i];
            let mut logp = logp_const;
            let action: Vec<f32> = (0..act_dim)
                .map(|j| {
                    let z: f32 = StandardNormal.sample(&mut rngs[i]);
                    logp -= 0.5 * z * z;
                    mean[i * act_dim + j] + std[j] * z
                })
                .collect();
            tr.obs.extend_from_slice(&obs[i * obs_dim..(i + 1) * obs_dim]);
            tr.raw.extend_from_slice(&raw[i * obs_dim..(i + 1) * obs_dim]);
            tr.values.push(values[i]);
            tr.victim_values.push(vvalues[i]);
            tr.logp.push(logp);
            tr.transitions.push(env.step(&action, dense_weight, shaping));
            tr.actions.extend_from_slice(&action);
        }
        observe(envs, &mut raw, &mut obs);
    }
    let t = Instant::now();
    evaluate(&obs, &mut values, &mut vvalues);
    inference += t.elapsed().as_secs_f64();
    for (i, tr) in traces.iter_mut().enumerate() {
        tr.last_value = values[i];
        tr.last_victim_value = vvalues[i];
    }
    (traces, inference)
}
