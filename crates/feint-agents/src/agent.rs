//! The interface between games and whatever plays them. A [`Policy`] is
//! shareable (weights behind an `Arc`, used by many games at once); each game
//! gets its own [`Agent`] from it, holding the per-episode state (an LSTM's
//! memory). Built in: the zoo policies, `random`, `zero`, and [`Mix`], the
//! weighted mix of players, which plays one of its policies per episode.
//! [`act_together`] plays the seats of several games at once, the zoo
//! agents of one policy in one pass of their network.

use crate::zoo::{ZooBatch, ZooPolicy, ZooState};
use rand::{Rng, RngCore};
use std::sync::Arc;

/// One seat's player in one running game.
pub trait Agent: Send {
    /// Clears per-episode state; called before each episode.
    fn reset(&mut self);
    /// Writes the action for `obs` into `out`.
    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]);
    /// Switches between mean actions (`true`) and samples from now on,
    /// keeping the episode's state; agents without the choice ignore it
    /// (the default).
    fn set_deterministic(&mut self, _deterministic: bool) {}
    /// [`Agent::act`] where the game allows only some discrete actions
    /// (`mask[j]`: action j is allowed); agents that cannot play discrete
    /// actions ignore the mask (the default).
    fn act_masked(&mut self, obs: &[f32], mask: Option<&[bool]>, rng: &mut dyn RngCore, out: &mut [f32]) {
        let _ = mask;
        self.act(obs, rng, out);
    }
    /// The per-episode state as bytes for [`Agent::load_state`] (empty for
    /// a stateless agent), or `None` for an agent that cannot save it (the
    /// default).
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Takes over the state `save_state` of an agent of the same policy gave.
    fn load_state(&mut self, _state: &[u8]) -> Result<(), String> {
        Err("this agent cannot restore a saved state".into())
    }
    /// Appends the activations of the last [`Agent::act`]'s forward pass to
    /// `out`, layer after layer as [`Policy::activation_layers`] lists them,
    /// and returns true; false (the default) for an agent without them.
    fn record_activations(&self, _out: &mut Vec<f32>) -> bool {
        false
    }
    /// This agent as a zoo agent, which [`act_together`] runs with the
    /// other zoo agents of its policy; `None` (the default) for any other.
    fn as_zoo(&mut self) -> Option<&mut ZooAgent> {
        None
    }
}

/// One game's seat about to act, for [`act_together`]: its agent, what the
/// agent sees, the RNG of its action noise and where its action goes.
pub struct Turn<'a> {
    pub agent: &'a mut dyn Agent,
    pub obs: &'a [f32],
    pub mask: Option<&'a [bool]>,
    pub rng: &'a mut dyn RngCore,
    pub out: &'a mut [f32],
}

/// Every turn's action, exactly as its agent's [`Agent::act_masked`] gives
/// it alone (the same bits, the same draws from the turn's RNG), for the
/// seats of several games at once: the zoo agents of one policy (without
/// a mask) run their network together, one matrix product per layer for
/// all their games ([`ZooPolicy::mean_actions`]); every other agent acts
/// on its own. `batch` holds the rows' buffers between calls.
pub fn act_together(turns: &mut [Turn<'_>], batch: &mut ZooBatch) {
    let mut zoo = Vec::with_capacity(turns.len());
    for turn in turns.iter_mut() {
        if turn.mask.is_none() && turn.agent.as_zoo().is_some() {
            zoo.push(turn);
        } else {
            turn.agent.act_masked(turn.obs, turn.mask, turn.rng, turn.out);
        }
    }
    while let Some(first) = zoo.first_mut() {
        let policy = first.agent.as_zoo().expect("a zoo agent").policy.clone();
        let (mut same, mut rest) = (Vec::new(), Vec::new());
        for t in zoo {
            match t.agent.as_zoo().is_some_and(|z| Arc::ptr_eq(&z.policy, &policy)) {
                true => same.push(t),
                false => rest.push(t),
            }
        }
        zoo = rest;
        let obs: Vec<&[f32]> = same.iter().map(|t| t.obs).collect();
        let (mut states, mut noise) = (Vec::with_capacity(same.len()), Vec::with_capacity(same.len()));
        for Turn { agent, rng, out, .. } in same.iter_mut() {
            let z = agent.as_zoo().expect("a zoo agent");
            states.push(&mut z.state);
            noise.push((!z.deterministic, rng, out));
        }
        let means = policy.mean_actions(&mut states, &obs, batch);
        for ((sample, rng, out), mean) in noise.into_iter().zip(means.chunks_exact(policy.act_dim())) {
            out.copy_from_slice(mean);
            if sample {
                policy.add_noise(rng, out);
            }
        }
    }
}

/// `load_state` of an agent without per-episode state.
pub(crate) fn load_stateless(state: &[u8]) -> Result<(), String> {
    if state.is_empty() { Ok(()) } else { Err(format!("a stateless agent got {} bytes of state", state.len())) }
}

/// A player that can sit at many games at once.
pub trait Policy: Send + Sync {
    /// A short description for reports, e.g. `zoo:1 (sumo/ants/agent_parameters-v1.pkl)`.
    fn describe(&self) -> String;
    /// A fresh agent; `deterministic` asks for the mean action of a stochastic policy.
    fn agent(&self, deterministic: bool) -> Box<dyn Agent>;
    /// The layers its agents' [`Agent::record_activations`] writes, as
    /// (name, width); empty (the default) for a policy that records none.
    fn activation_layers(&self) -> Vec<(String, usize)> {
        Vec::new()
    }
}

/// A zoo policy bound to a label.
pub struct Zoo {
    pub label: String,
    pub policy: Arc<ZooPolicy>,
}

/// A zoo policy's player in one game.
pub struct ZooAgent {
    policy: Arc<ZooPolicy>,
    state: ZooState,
    deterministic: bool,
}

impl Agent for ZooAgent {
    fn reset(&mut self) {
        self.state.reset();
    }

    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        self.policy.act(&mut self.state, obs, self.deterministic, rng, out);
    }

    fn set_deterministic(&mut self, deterministic: bool) {
        self.deterministic = deterministic;
    }

    fn as_zoo(&mut self) -> Option<&mut ZooAgent> {
        Some(self)
    }

    /// The recurrent state, little-endian f32 (empty for an MLP).
    fn save_state(&self) -> Option<Vec<u8>> {
        Some(self.state.recurrent().iter().flat_map(|x| x.to_le_bytes()).collect())
    }

    fn record_activations(&self, out: &mut Vec<f32>) -> bool {
        self.state.policy_activations(out);
        true
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        if !state.len().is_multiple_of(4) {
            return Err(format!("a zoo agent's state is f32 values, not {} bytes", state.len()));
        }
        let values: Vec<f32> =
            state.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
        self.state.set_recurrent(&values)
    }
}

impl Policy for Zoo {
    fn describe(&self) -> String {
        format!("{} ({})", self.label, self.policy.name())
    }

    fn agent(&self, deterministic: bool) -> Box<dyn Agent> {
        Box::new(ZooAgent { policy: self.policy.clone(), state: self.policy.new_state(), deterministic })
    }

    fn activation_layers(&self) -> Vec<(String, usize)> {
        self.policy.activation_layers()
    }
}

/// Uniformly random actions: each of a box's reals in [low, high], or one
/// of the allowed discrete actions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Random {
    Box { low: f32, high: f32 },
    Discrete(usize),
}

struct RandomAgent(Random);

impl Agent for RandomAgent {
    fn reset(&mut self) {}

    fn save_state(&self) -> Option<Vec<u8>> {
        Some(Vec::new())
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        load_stateless(state)
    }

    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        self.act_masked(obs, None, rng, out);
    }

    fn act_masked(&mut self, _: &[f32], mask: Option<&[bool]>, rng: &mut dyn RngCore, out: &mut [f32]) {
        match self.0 {
            Random::Box { low, high } => out.iter_mut().for_each(|a| *a = rng.random_range(low..=high)),
            Random::Discrete(n) => {
                let allowed: Vec<usize> = (0..n).filter(|&j| mask.is_none_or(|m| m[j])).collect();
                out[0] = if allowed.is_empty() { 0.0 } else { allowed[rng.random_range(0..allowed.len())] as f32 };
            }
        }
    }
}

impl Policy for Random {
    fn describe(&self) -> String {
        match *self {
            Random::Box { low, high } if low == -high => format!("random (uniform in ±{high})"),
            Random::Box { low, high } => format!("random (uniform in [{low}, {high}])"),
            Random::Discrete(n) => format!("random (uniform over the allowed of {n} actions)"),
        }
    }

    fn agent(&self, _: bool) -> Box<dyn Agent> {
        Box::new(RandomAgent(*self))
    }
}

/// Always the zero action (a limp body).
pub struct Zero;

struct ZeroAgent;

impl Agent for ZeroAgent {
    fn reset(&mut self) {}

    fn save_state(&self) -> Option<Vec<u8>> {
        Some(Vec::new())
    }

    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        load_stateless(state)
    }

    fn act(&mut self, _: &[f32], _: &mut dyn RngCore, out: &mut [f32]) {
        out.fill(0.0);
    }
}

impl Policy for Zero {
    fn describe(&self) -> String {
        "zero (no action)".into()
    }

    fn agent(&self, _: bool) -> Box<dyn Agent> {
        Box::new(ZeroAgent)
    }
}

/// A weighted mix of players, the one type of every mix: each episode one of
/// its policies plays, its share of the episodes its weight (weights are
/// normalized to sum to 1; 0 never plays). [`Mix::one`] is an attack's one
/// victim, [`Mix::weighted`] a retrained victim's opponents, [`Mix::equal`]
/// the `mix:A,B` player (a victim that switches policy, Guo et al. Figure
/// S6). As a player it draws the episode's policy from the episode's action
/// RNG at its first step ([`Mix::draw`]), so the same match seed gives the
/// same choices; a trainer may instead draw from its own stream
/// ([`Mix::pick`] of a uniform number).
#[derive(Clone)]
pub struct Mix {
    policies: Vec<Arc<dyn Policy>>,
    /// Normalized to sum to 1, and their running sums (the last is 1).
    weights: Vec<f64>,
    cumulative: Vec<f64>,
    /// `mix:A,B`: drawn uniformly by index (as that player always was).
    equal: bool,
}

impl Mix {
    /// One player, played every episode (no draw).
    pub fn one(policy: Arc<dyn Policy>) -> Mix {
        Mix { policies: vec![policy], weights: vec![1.0], cumulative: vec![1.0], equal: false }
    }

    /// Each episode one of `policies` with equal probability.
    pub fn equal(policies: Vec<Arc<dyn Policy>>) -> Mix {
        let n = policies.len() as f64;
        let cumulative = (1..=policies.len()).map(|k| k as f64 / n).collect();
        Mix { weights: vec![1.0 / n; policies.len()], policies, cumulative, equal: true }
    }

    /// Players with weights (any positive scale: 0.5 / 0.5 and 1 / 1 are the
    /// same mix). A negative or non-finite weight, or weights summing to
    /// zero, is an error naming the values.
    pub fn weighted(list: Vec<(Arc<dyn Policy>, f64)>) -> Result<Mix, String> {
        if list.is_empty() {
            return Err("no opponents\n  fix: name at least one opponent".into());
        }
        if let Some((p, w)) = list.iter().find(|(_, w)| !w.is_finite() || *w < 0.0) {
            return Err(format!(
                "opponent {} has weight {w}\n  fix: give every opponent a weight of 0 or more",
                p.describe()
            ));
        }
        // Only the ratios matter: scaled by the largest first, weights near f64::MAX sum without overflow.
        let largest = list.iter().map(|(_, w)| *w).fold(0.0, f64::max);
        let scale = if largest > 0.0 { largest } else { 1.0 };
        let list: Vec<(Arc<dyn Policy>, f64)> = list.into_iter().map(|(p, w)| (p, w / scale)).collect();
        let total: f64 = list.iter().map(|(_, w)| w).sum();
        if total <= 0.0 {
            let named: Vec<String> = list.iter().map(|(p, w)| format!("{}={w}", p.describe())).collect();
            return Err(format!(
                "the opponents' weights sum to {total} ({})\n  fix: give at least one opponent a positive weight",
                named.join(", ")
            ));
        }
        let mut acc = 0.0;
        let cumulative = list
            .iter()
            .map(|(_, w)| {
                acc += w / total;
                acc
            })
            .collect();
        let weights = list.iter().map(|(_, w)| w / total).collect();
        Ok(Mix { policies: list.into_iter().map(|(p, _)| p).collect(), weights, cumulative, equal: false })
    }

    pub fn len(&self) -> usize {
        self.policies.len()
    }

    pub fn is_empty(&self) -> bool {
        self.policies.is_empty()
    }

    pub fn policies(&self) -> &[Arc<dyn Policy>] {
        &self.policies
    }

    /// The weights, normalized to sum to 1.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The policy that the uniform draw `u` in [0, 1) picks: the first
    /// whose cumulative weight exceeds it (never one of weight 0).
    pub fn pick(&self, u: f64) -> usize {
        let last = self.weights.iter().rposition(|&w| w > 0.0).expect("a positive weight");
        self.cumulative.iter().position(|&c| u < c).unwrap_or(last).min(last)
    }

    /// The policy an episode plays, drawn from its action RNG at its first
    /// step (one player draws nothing).
    pub fn draw(&self, rng: &mut dyn RngCore) -> usize {
        match (self.equal, self.len()) {
            (true, n) => rng.random_range(0..n),
            (false, 1) => 0,
            (false, _) => self.pick(rng.random()),
        }
    }
}

struct MixAgent {
    agents: Vec<Box<dyn Agent>>,
    mix: Mix,
    playing: Option<usize>,
}

impl Agent for MixAgent {
    fn reset(&mut self) {
        self.playing = None;
        self.agents.iter_mut().for_each(|a| a.reset());
    }

    fn set_deterministic(&mut self, deterministic: bool) {
        self.agents.iter_mut().for_each(|a| a.set_deterministic(deterministic));
    }

    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        self.act_masked(obs, None, rng, out);
    }

    fn act_masked(&mut self, obs: &[f32], mask: Option<&[bool]>, rng: &mut dyn RngCore, out: &mut [f32]) {
        let k = match self.playing {
            Some(k) => k,
            None => *self.playing.insert(self.mix.draw(&mut *rng)),
        };
        self.agents[k].act_masked(obs, mask, rng, out);
    }
}

/// `mix of A | B` for an equal mix; one player's own description; else
/// `A=0.25 + B=0.75` (how run folders record a retraining's opponents).
impl Policy for Mix {
    fn describe(&self) -> String {
        if self.equal {
            let parts: Vec<String> = self.policies.iter().map(|p| p.describe()).collect();
            return format!("mix of {}", parts.join(" | "));
        }
        if self.len() == 1 {
            return self.policies[0].describe();
        }
        let parts: Vec<String> =
            self.policies.iter().zip(&self.weights).map(|(p, w)| format!("{}={w}", p.describe())).collect();
        parts.join(" + ")
    }

    fn agent(&self, deterministic: bool) -> Box<dyn Agent> {
        Box::new(MixAgent {
            agents: self.policies.iter().map(|p| p.agent(deterministic)).collect(),
            mix: self.clone(),
            playing: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Always plays one constant action.
    struct Constant(f32);

    impl Policy for Constant {
        fn describe(&self) -> String {
            format!("constant {}", self.0)
        }
        fn agent(&self, _: bool) -> Box<dyn Agent> {
            struct A(f32);
            impl Agent for A {
                fn reset(&mut self) {}
                fn act(&mut self, _: &[f32], _: &mut dyn RngCore, out: &mut [f32]) {
                    out.fill(self.0);
                }
            }
            Box::new(A(self.0))
        }
    }

    /// Agents acting together give each game exactly what acting alone
    /// gives it: actions, recurrent states, recorded activations and the
    /// draws from its RNG, for zoo LSTMs and MLPs of two policies mixed in
    /// one call with another agent and a masked turn.
    #[test]
    fn acting_together_is_acting_alone() {
        use crate::zoo::{Arch, tests::random_zoo};
        let zoo = |arch, seed| -> Arc<dyn Policy> {
            Arc::new(Zoo { label: format!("{arch}"), policy: Arc::new(random_zoo(arch, 5, 3, seed)) })
        };
        let (lstm, mlp, constant) = (zoo(Arch::Lstm, 1), zoo(Arch::Mlp, 2), Arc::new(Constant(0.5)) as Arc<dyn Policy>);
        let seats = [(&lstm, false), (&mlp, true), (&lstm, true), (&constant, false), (&lstm, false), (&mlp, false)];
        let agents = || -> Vec<Box<dyn Agent>> { seats.iter().map(|(p, det)| p.agent(*det)).collect() };
        let (mut alone, mut together) = (agents(), agents());
        let rngs = || -> Vec<ChaCha8Rng> { (0..seats.len()).map(|i| ChaCha8Rng::seed_from_u64(i as u64)).collect() };
        let (mut rng_alone, mut rng_together) = (rngs(), rngs());
        let mut batch = ZooBatch::default();
        let mask = [true; 3];
        for step in 0..4 {
            let obs: Vec<Vec<f32>> = (0..seats.len())
                .map(|g| (0..5).map(|i| ((g * 5 + i + step) % 7) as f32 * 0.4 - 1.0).collect())
                .collect();
            // The masked turn (seat 4's) acts alone inside `act_together` too.
            let masks: Vec<Option<&[bool]>> = (0..seats.len()).map(|g| (g == 4).then_some(&mask[..])).collect();
            let mut want = vec![[0.0f32; 3]; seats.len()];
            for g in 0..seats.len() {
                alone[g].act_masked(&obs[g], masks[g], &mut rng_alone[g], &mut want[g]);
            }
            let mut got = vec![[0.0f32; 3]; seats.len()];
            let mut turns: Vec<Turn> = together
                .iter_mut()
                .zip(&obs)
                .zip(&masks)
                .zip(&mut rng_together)
                .zip(&mut got)
                .map(|((((agent, obs), mask), rng), out)| Turn { agent: agent.as_mut(), obs, mask: *mask, rng, out })
                .collect();
            act_together(&mut turns, &mut batch);
            let bits = |a: &[[f32; 3]]| a.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "step {step}");
            for g in 0..seats.len() {
                assert_eq!(together[g].save_state(), alone[g].save_state(), "state of game {g}, step {step}");
                let (mut a, mut b) = (Vec::new(), Vec::new());
                alone[g].record_activations(&mut a);
                together[g].record_activations(&mut b);
                assert_eq!(a, b, "activations of game {g}, step {step}");
            }
        }
        for (a, b) in rng_alone.iter_mut().zip(&mut rng_together) {
            assert_eq!(a.next_u64(), b.next_u64(), "the noise streams diverged");
        }
    }

    fn named(list: &[(&'static str, f64)]) -> Result<Mix, String> {
        Mix::weighted(list.iter().map(|&(n, w)| (Arc::new(Named(n)) as Arc<dyn Policy>, w)).collect())
    }

    /// Only described, never played.
    struct Named(&'static str);

    impl Policy for Named {
        fn describe(&self) -> String {
            self.0.into()
        }

        fn agent(&self, _: bool) -> Box<dyn Agent> {
            unreachable!("not played")
        }
    }

    #[test]
    fn weights_pick_and_describe() {
        let o = named(&[("a", 1.0), ("b", 0.0), ("c", 3.0)]).unwrap();
        assert_eq!(o.weights(), &[0.25, 0.0, 0.75]);
        assert_eq!([0.0, 0.2499, 0.25, 0.9999].map(|u| o.pick(u)), [0, 0, 2, 2]);
        assert_eq!(o.describe(), "a=0.25 + b=0 + c=0.75");
        assert_eq!(named(&[("a", 2.0)]).unwrap().describe(), "a");
        assert_eq!(Mix::one(Arc::new(Named("v"))).describe(), "v");
        assert_eq!(Mix::equal(vec![Arc::new(Named("a")), Arc::new(Named("b"))]).describe(), "mix of a | b");
    }

    #[test]
    fn bad_weights_are_named() {
        let err = named(&[("zoo:1", 0.5), ("run:adv", -0.5)]).err().unwrap();
        assert!(err.starts_with("opponent run:adv has weight -0.5"), "{err}");
        let err = named(&[("zoo:1", 0.0), ("run:adv", 0.0)]).err().unwrap();
        assert!(err.starts_with("the opponents' weights sum to 0 (zoo:1=0, run:adv=0)"), "{err}");
        assert!(named(&[("zoo:1", f64::NAN)]).is_err());
        assert!(named(&[]).is_err());
        // issue 33, fault 7: weights whose sum overflows are ratios like any others.
        let o = named(&[("zoo:1", 1e308), ("zero", 1e308)]).unwrap();
        assert_eq!(o.weights(), &[0.5, 0.5]);
        assert_eq!([0.0, 0.49, 0.5, 0.99].map(|u| o.pick(u)), [0, 0, 1, 1]);
        let o = named(&[("a", f64::MAX), ("b", f64::MAX), ("c", 0.0)]).unwrap();
        assert_eq!(o.weights(), &[0.5, 0.5, 0.0]);
    }

    /// As a player a weighted mix draws by weight from the episode's RNG;
    /// an equal mix draws an index uniformly, as `mix:A,B` always did.
    #[test]
    fn a_mix_draws_as_its_kind_says() {
        let mix = Mix::weighted(vec![(Arc::new(Constant(1.0)), 1.0), (Arc::new(Constant(2.0)), 3.0)]).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let mut same = rng.clone();
        let draws: Vec<usize> = (0..50).map(|_| mix.draw(&mut rng)).collect();
        assert_eq!(draws, (0..50).map(|_| mix.pick(same.random())).collect::<Vec<_>>());
        let equal = Mix::equal(vec![Arc::new(Constant(1.0)), Arc::new(Constant(2.0)), Arc::new(Constant(3.0))]);
        let draws: Vec<usize> = (0..50).map(|_| equal.draw(&mut rng)).collect();
        assert_eq!(draws, (0..50).map(|_| same.random_range(0..3)).collect::<Vec<_>>());
        assert_eq!(Mix::one(Arc::new(Constant(1.0))).draw(&mut rng), 0);
        assert_eq!(rng.next_u64(), same.next_u64(), "one player draws nothing");
    }

    #[test]
    fn a_mix_keeps_one_policy_per_episode_and_picks_each_about_equally() {
        let mix = Mix::equal(vec![Arc::new(Constant(1.0)), Arc::new(Constant(2.0))]);
        let mut agent = mix.agent(false);
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (mut out, mut firsts) = ([0.0f32; 1], 0);
        for _ in 0..1000 {
            agent.reset();
            agent.act(&[], &mut rng, &mut out);
            let first = out[0];
            for _ in 0..5 {
                agent.act(&[], &mut rng, &mut out);
                assert_eq!(out[0], first, "the policy changed inside an episode");
            }
            firsts += usize::from(first == 1.0);
        }
        assert!((430..570).contains(&firsts), "{firsts} of 1000 episodes played the first policy");
    }
}
