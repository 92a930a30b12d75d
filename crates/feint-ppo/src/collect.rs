//! The collection: gathering the traces of one update (CleanRL's "rollout"
//! phase; the `feint-rollout` crate, by contrast, plays whole matches)
//! without a global barrier per step: the games are played by worker threads
//! in groups of [`GROUP`], in segments of steps taken from one first-in,
//! first-out queue — the policy on the group's observations, the opponents'
//! actions, each game's physics — against a read-only snapshot of the
//! networks. A group's games step in lockstep so that a feed-forward policy
//! runs on all their observations at once, one matrix product per layer, and
//! so do its zoo opponents ([`feint_agents::act_together`]): fewer rows than
//! `feint_nn::SGEMM_MIN_ROWS`, which give every row the bits it gets alone.
//! Feed-forward value networks, which acting does not need, value each
//! game's observations once its steps are played, in large products
//! ([`value_trace`]). Observations are normalized with the statistics
//! frozen at the collection's start (they are updated with the collection's
//! observations, in game order, afterwards); action noise comes from one RNG
//! per game, so the results do not depend on the number of threads, the
//! groups or the segments. A game with an action mask gives it to the
//! policy before every action, and the collection keeps it for the update. A
//! recurrent policy and V^α run one game at a time; their states are
//! carried from collection to collection, zeroed when an episode ends, and each
//! game's state at the collection's start is kept for backpropagation through
//! time.

use crate::config::Shaping;
use crate::env::{TrainEnv, Transition};
use feint_agents::{PolicyState, TrainedPolicy, Turn, ZooBatch, act_together};
use feint_nn::{Mlp, Net};
use feint_rollout::derive_seed;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::Instant;

/// One game's part of a collection, in step order.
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
    /// V^d of every observation (empty without the reward-difference term).
    pub diff_values: Vec<f32>,
    pub transitions: Vec<Transition>,
    /// For each truncated step (index into `transitions`), the value
    /// estimates of where its episode stopped, which training bootstraps
    /// from instead of treating the step as terminal.
    pub truncations: Vec<(usize, Estimates)>,
    /// Value estimates of the observation after the last step.
    pub last: Estimates,
    /// The recurrent state (policy, then V^α) the collection started from
    /// (empty for feed-forward networks).
    pub start_state: Vec<f32>,
}

/// The value estimates of one observation: V^α, V^v and V^d (0 where the
/// run has no such network).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Estimates {
    pub own: f32,
    pub victim: f32,
    pub diff: f32,
}

/// The networks a collection reads.
pub struct Nets<'a> {
    pub policy: &'a TrainedPolicy,
    pub value: Net<'a>,
    /// `None` when the objective does not use V^v.
    pub victim_value: Option<&'a Mlp>,
    /// `None` without the reward-difference term (V^d).
    pub diff_value: Option<&'a Mlp>,
}

/// Steps of a group a worker plays before the group goes to the back of
/// the queue. Each game's steps are sequential, so whole games as tasks
/// leave a worker idle at the collection's end for up to one group's part (with
/// 8 games on 2 threads, about 6% of the collection); with segments, taken in
/// turn from one queue, every group is within a segment of the others, and
/// a worker waits at the end for at most the last one. Their length
/// changes nothing a game computes.
const SEGMENT: usize = 8;

/// Games played in lockstep by one task (see the module's documentation).
const GROUP: usize = 2;

/// Runs `steps` steps in every game; returns each game's trace and the
/// seconds spent in network inference (summed over workers). `memory` is
/// each game's recurrent state (policy, then V^α; empty for feed-forward
/// networks), carried in from the last collection and out to the next: zeroed
/// whenever an episode ends. The games are played in groups of [`GROUP`],
/// in segments of [`SEGMENT`] steps from one first-in, first-out queue.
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
    let how = How { nets, dense_weight, shaping, segment: SEGMENT, group: GROUP };
    play_all(envs, memory, &how, steps, noise_seed, pool)
}

/// [`collect`] as `how` says.
fn play_all(
    envs: &mut [TrainEnv],
    memory: &mut [Vec<f32>],
    how: &How,
    steps: usize,
    noise_seed: u64,
    pool: &rayon::ThreadPool,
) -> (Vec<Trace>, f64) {
    let (nets, size) = (how.nets, how.group.max(1));
    let mut groups: Vec<Group> = envs
        .chunks_mut(size)
        .zip(memory.chunks_mut(size))
        .enumerate()
        .map(|(g, (envs, memory))| {
            let games = envs.iter_mut().zip(memory).enumerate();
            let plays = games.map(|(i, (env, memory))| Play::start(env, memory, g * size + i, nets, steps, noise_seed));
            Group::new(plays.collect(), nets, steps)
        })
        .collect();
    let workers = pool.current_num_threads().min(groups.len());
    let queue = Mutex::new(groups.iter_mut().collect::<VecDeque<_>>());
    pool.scope(|s| (0..workers).for_each(|_| s.spawn(|_| play_turns(&queue, how))));
    let inference = groups.iter().map(|g| g.inference + g.plays.iter().map(|p| p.inference).sum::<f64>()).sum();
    (groups.into_iter().flat_map(|g| g.plays).map(|p| p.tr).collect(), inference)
}

/// What every game of a collection shares, and how it is cut into tasks.
struct How<'a> {
    nets: &'a Nets<'a>,
    dense_weight: f64,
    shaping: &'a Shaping,
    /// Steps per segment.
    segment: usize,
    /// Games per group.
    group: usize,
}

/// A worker's part of a collection: it takes the group at the front of the
/// queue, plays a segment of it and puts it at the back (or finishes its
/// traces), until the queue is empty; the groups still unfinished then are
/// each being played by a worker.
fn play_turns(queue: &Mutex<VecDeque<&mut Group<'_>>>, how: &How) {
    let lock = || queue.lock().expect("another collecting worker panicked");
    loop {
        let Some(group) = lock().pop_front() else { return };
        group.advance(how);
        if group.left > 0 {
            lock().push_back(group);
        } else {
            group.plays.iter_mut().for_each(|p| p.finish(how.nets));
        }
    }
}

/// Games played in lockstep, and a feed-forward policy's rows: each game's
/// observation, and what the policy made of it.
struct Group<'a> {
    plays: Vec<Play<'a>>,
    /// Steps still to play (each game's).
    left: usize,
    obs: Vec<f32>,
    policy_out: Vec<f32>,
    scratch: Vec<f32>,
    /// The buffers of the opponents' networks run together.
    opponents: ZooBatch,
    inference: f64,
}

/// The feed-forward network behind `net`, which a group runs on all its rows.
fn feed_forward(net: Net<'_>) -> Option<&Mlp> {
    match net {
        Net::Mlp(m) => Some(m),
        Net::Lstm(_) => None,
    }
}

impl<'a> Group<'a> {
    fn new(plays: Vec<Play<'a>>, nets: &Nets, steps: usize) -> Group<'a> {
        let (rows, policy) = (plays.len(), nets.policy);
        let scratch = feed_forward(policy.net()).map_or(0, |m| m.scratch_len(rows));
        Group {
            plays,
            left: steps,
            obs: Vec::with_capacity(rows * policy.obs_dim()),
            policy_out: vec![0.0; rows * policy.net().outputs()],
            scratch: vec![0.0; scratch],
            opponents: ZooBatch::default(),
            inference: 0.0,
        }
    }

    /// Plays one more segment (or what is left of the collection, if less).
    fn advance(&mut self, how: &How) {
        let policy = feed_forward(how.nets.policy.net());
        let Group { plays, obs, policy_out, scratch, opponents, .. } = self;
        let (rows, outputs) = (plays.len(), how.nets.policy.net().outputs());
        for _ in 0..how.segment.min(self.left) {
            let t = Instant::now();
            if let Some(m) = policy {
                obs.clear();
                plays.iter().for_each(|p| obs.extend_from_slice(&p.obs));
                m.forward_into(obs, rows, scratch, policy_out);
            }
            self.inference += t.elapsed().as_secs_f64();
            // The opponents' actions, together (each game's physics then plays its opponent's).
            let mut turns: Vec<Turn> = plays.iter_mut().map(|p| p.env.opponent_turn()).collect();
            let t = Instant::now();
            act_together(&mut turns, opponents);
            let share = t.elapsed().as_secs_f64() / rows as f64;
            plays.iter_mut().for_each(|p| p.env.times.opponent += share);
            for (k, play) in plays.iter_mut().enumerate() {
                play.step(how, policy.map(|_| &mut policy_out[k * outputs..(k + 1) * outputs]));
            }
            self.left -= 1;
        }
    }
}

/// One game's part of the collection while it is being played; whatever of its
/// networks it runs, it runs on its own observation, so that no result
/// depends on which games share a group or a worker or in which segments
/// they are played.
struct Play<'a> {
    env: &'a mut TrainEnv,
    memory: &'a mut [f32],
    rng: ChaCha8Rng,
    tr: Trace,
    /// The current observation, raw and normalized.
    raw: Vec<f32>,
    obs: Vec<f32>,
    action: Vec<f32>,
    acting: PolicyState,
    scratch: Vec<f32>,
    inference: f64,
}

impl<'a> Play<'a> {
    fn start(
        env: &'a mut TrainEnv,
        memory: &'a mut Vec<f32>,
        index: usize,
        nets: &Nets,
        steps: usize,
        noise_seed: u64,
    ) -> Play<'a> {
        let policy = nets.policy;
        let (obs_dim, act_dim) = (policy.obs_dim(), policy.act_dim());
        let tr = Trace {
            start_state: memory.to_vec(),
            obs: Vec::with_capacity(steps * obs_dim),
            raw: Vec::with_capacity(steps * obs_dim),
            actions: Vec::with_capacity(steps * act_dim),
            logp: Vec::with_capacity(steps),
            values: Vec::with_capacity(steps),
            victim_values: Vec::with_capacity(steps),
            transitions: Vec::with_capacity(steps),
            ..Trace::default()
        };
        let mut acting = policy.new_state();
        let state = acting.recurrent.len();
        acting.recurrent.copy_from_slice(&memory[..state]);
        let networks = [Some(nets.value), nets.victim_value.map(Net::Mlp), nets.diff_value.map(Net::Mlp)];
        let scratch = vec![0.0f32; networks.iter().flatten().map(|n| n.scratch_len()).max().unwrap_or(0)];
        let mut play = Play {
            env,
            memory,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(noise_seed, index as u64)),
            tr,
            raw: vec![0.0f32; obs_dim],
            obs: vec![0.0f32; obs_dim],
            action: vec![0.0f32; act_dim],
            acting,
            scratch,
            inference: 0.0,
        };
        play.observe(policy);
        play
    }

    /// The game's observation, raw and normalized, into `raw` and `obs`.
    fn observe(&mut self, policy: &TrainedPolicy) {
        self.env.observe(&mut self.raw);
        self.obs.copy_from_slice(&self.raw);
        policy.normalize(&mut self.obs);
    }

    /// V^α (advancing `state`), V^v and V^d of `obs`.
    fn evaluate(nets: &Nets, obs: &[f32], state: &mut [f32], scratch: &mut [f32]) -> Estimates {
        let mut value = [[0.0f32]; 3];
        nets.value.step(obs, state, scratch, &mut value[0]);
        for (net, out) in [nets.victim_value, nets.diff_value].into_iter().zip(&mut value[1..]) {
            if let Some(net) = net {
                net.forward_into(obs, 1, scratch, out);
            }
        }
        Estimates { own: value[0][0], victim: value[1][0], diff: value[2][0] }
    }

    /// One step, with the outputs the group's feed-forward policy gave for
    /// this game's observation (`None`: the policy is recurrent, and runs here).
    fn step(&mut self, how: &How, policy_out: Option<&mut [f32]>) {
        let (nets, policy) = (how.nets, how.nets.policy);
        let state = self.acting.recurrent.len();
        let t = Instant::now();
        let mask = self.env.action_mask();
        let logp = match policy_out {
            Some(out) => policy.sample_from(out, mask, false, &mut self.rng, &mut self.action),
            None => policy.sample(&self.obs, mask, false, &mut self.rng, &mut self.acting, &mut self.action),
        };
        if let Some(m) = mask {
            self.tr.masks.extend_from_slice(m);
        }
        // A recurrent V^α runs step by step, advancing its state; a feed-forward one values the whole trace at the end.
        if feed_forward(nets.value).is_none() {
            let mut v = [0.0f32];
            nets.value.step(&self.obs, &mut self.memory[state..], &mut self.scratch, &mut v);
            self.tr.values.push(v[0]);
        }
        self.inference += t.elapsed().as_secs_f64();
        let tr = &mut self.tr;
        tr.obs.extend_from_slice(&self.obs);
        tr.raw.extend_from_slice(&self.raw);
        tr.logp.push(logp);
        let transition = self.env.step(&self.action, how.dense_weight, how.shaping);
        if transition.truncated {
            // Where the cut-off episode stopped, valued from the state it reached (not advancing it).
            let mut stopped = self.env.final_observation().to_vec();
            policy.normalize(&mut stopped);
            let mut value_state = self.memory[state..].to_vec();
            let stop = Self::evaluate(nets, &stopped, &mut value_state, &mut self.scratch);
            tr.truncations.push((tr.transitions.len(), stop));
        }
        if transition.done {
            self.acting.reset();
            self.memory[state..].fill(0.0);
        }
        tr.transitions.push(transition);
        tr.actions.extend_from_slice(&self.action);
        self.observe(policy);
    }

    /// The feed-forward value networks' estimates of every observation, the
    /// bootstrap values after the last step, and the policy's recurrent state
    /// carried out to the next collection.
    fn finish(&mut self, nets: &Nets) {
        let t = Instant::now();
        value_trace(&mut self.tr, nets);
        let state = self.acting.recurrent.len();
        // The bootstrap value must not advance the state the next collection starts from.
        let mut value_state = self.memory[state..].to_vec();
        self.tr.last = Self::evaluate(nets, &self.obs, &mut value_state, &mut self.scratch);
        self.inference += t.elapsed().as_secs_f64();
        self.memory[..state].copy_from_slice(&self.acting.recurrent);
    }
}

/// Observations per product when [`value_trace`] values a trace.
const VALUE_ROWS: usize = 256;

/// V^α (where it is feed-forward; a recurrent one ran step by step), V^v
/// (0 without one) and V^d (where the run has it) of every observation of `tr`: products of
/// [`VALUE_ROWS`] rows (the last may have fewer), through `sgemm`, instead
/// of one or two rows a step, which read every weight from memory again.
/// A row's value depends on nothing but its observation and the number of
/// steps (where the last product starts), so not on threads or groups.
fn value_trace(tr: &mut Trace, nets: &Nets) {
    let dim = nets.policy.obs_dim();
    let steps = tr.obs.len() / dim;
    let mut scratch = Vec::new();
    let diff_steps = if nets.diff_value.is_some() { steps } else { 0 };
    for (net, out, rows) in [
        (feed_forward(nets.value), &mut tr.values, steps),
        (nets.victim_value, &mut tr.victim_values, steps),
        (nets.diff_value, &mut tr.diff_values, diff_steps),
    ] {
        out.resize(rows, 0.0);
        if let Some(m) = net {
            scratch.resize(m.scratch_len(VALUE_ROWS), 0.0);
            for (x, y) in tr.obs.chunks(VALUE_ROWS * dim).zip(out.chunks_mut(VALUE_ROWS)) {
                m.forward_into(x, y.len(), &mut scratch, y);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TrainConfig;
    use crate::learner::Learner;
    use feint_agents::{Mix, PolicyKind, Zero};
    use feint_games::{ActionSpace, Game, GameSpec, Outcome, Reward, Step};
    use std::sync::Arc;

    /// A game of `length` steps (one of them, per game index, shorter, so
    /// episodes end at different steps): seat 0 is rewarded its action and
    /// observes the step count.
    struct Count {
        spec: GameSpec,
        t: usize,
        length: usize,
    }

    impl Game for Count {
        fn spec(&self) -> &GameSpec {
            &self.spec
        }
        fn reset(&mut self, _: u64) {
            self.t = 0;
        }
        fn observe(&self, _: usize, out: &mut [f32]) {
            out.copy_from_slice(&[self.t as f32 / 10.0, 1.0]);
        }
        fn step(&mut self, actions: [&[f32]; 2]) -> Step {
            self.t += 1;
            let mut step = Step::default();
            step.rewards[0] = Reward { env: f64::from(actions[0][0]), ..Reward::default() };
            if self.t == self.length {
                (step.done, step.outcome) = (true, Some(Outcome::Tie));
            }
            step
        }
        fn positions(&self) -> [[f64; 3]; 2] {
            [[0.0; 3]; 2]
        }
    }

    fn games(n: usize) -> Vec<TrainEnv> {
        (0..n)
            .map(|i| {
                let spec = GameSpec {
                    name: "count".into(),
                    roles: ["a".into(), "b".into()],
                    obs_dim: [2, 2],
                    act_dim: [1, 1],
                    action: [ActionSpace::Box { low: -1.0, high: 1.0 }; 2],
                    max_steps: 1000,
                    victim_seat: 1,
                    game_seat: None,
                    own_victim: None,
                    env_reward_only: true,
                };
                let game = Count { spec, t: 0, length: 9 + i };
                TrainEnv::new(Box::new(game), &Mix::one(Arc::new(Zero)), true, 0, 0, i as u64)
            })
            .collect()
    }

    /// Everything a trace holds, exactly (floats by their shortest exact text).
    fn fingerprint(traces: &[Trace], memory: &[Vec<f32>]) -> String {
        let t: Vec<_> = traces
            .iter()
            .map(|t| {
                format!(
                    "{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}",
                    t.obs,
                    t.raw,
                    t.actions,
                    t.logp,
                    t.values,
                    t.victim_values,
                    t.diff_values,
                    t.transitions,
                    t.truncations,
                    t.last
                )
            })
            .collect();
        format!("{t:?}{memory:?}")
    }

    /// Playing the games in groups (of any size) and segments (of any
    /// length, on any number of threads, in whatever order the queue hands
    /// them out) gives the traces of playing each game through in one go.
    #[test]
    fn segments_of_any_length_give_the_traces_of_one_go() {
        let cfg = TrainConfig::default();
        let learner = Learner::new(&cfg, 2, PolicyKind::Gaussian, 1);
        let nets = Nets {
            policy: &learner.policy,
            value: learner.value.net(),
            victim_value: Some(&learner.victim_value),
            diff_value: Some(&learner.victim_value),
        };
        let run = |threads: usize, segment: usize, group: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut envs = games(5);
            let mut memory = vec![vec![0.0; learner.memory_len()]; 5];
            let mut prints = Vec::new();
            // Two collections: the second starts where the first left the games.
            for collection in 0..2 {
                let how = How { nets: &nets, dense_weight: 0.0, shaping: &cfg.shaping, segment, group };
                let (traces, _) = play_all(&mut envs, &mut memory, &how, 40, collection, &pool);
                assert!(traces.iter().all(|t| t.transitions.len() == 40));
                prints.push(fingerprint(&traces, &memory));
            }
            prints
        };
        let whole = run(1, usize::MAX, 1);
        for (threads, segment, group) in [(1, 1, 1), (2, 7, 2), (3, 13, 3), (2, 40, 2), (4, 3, 1), (1, 5, 5)] {
            let same = run(threads, segment, group) == whole;
            assert!(same, "{threads} threads, segments of {segment}, groups of {group}");
        }
    }
}
