//! The interface between games and whatever plays them. A [`Policy`] is
//! shareable (weights behind an `Arc`, used by many games at once); each game
//! gets its own [`Agent`] from it, holding the per-episode state (an LSTM's
//! memory). Built in: the zoo policies, `random`, `zero`, and [`Mix`], which
//! plays one of several policies per episode.

use crate::zoo::{ZooPolicy, ZooState};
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

struct ZooAgent {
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

/// How a [`Mix`] chooses an episode's policy (an index into its policies)
/// from the episode's action RNG, at the episode's first step.
pub type Pick = Arc<dyn Fn(&mut dyn RngCore) -> usize + Send + Sync>;

/// A player that, each episode, plays one of its policies: with equal
/// probability ([`Mix::equal`], a victim that switches policy, Guo et al.
/// Figure S6) or as a [`Pick`] draws it (a retrained victim's opponents by
/// weight). The choice is drawn from the episode's action RNG at its first
/// step, so the same match seed gives the same choices.
pub struct Mix {
    policies: Vec<Arc<dyn Policy>>,
    pick: Pick,
}

impl Mix {
    /// Each episode one of `policies` with equal probability.
    pub fn equal(policies: Vec<Arc<dyn Policy>>) -> Mix {
        let n = policies.len();
        Mix { policies, pick: Arc::new(move |rng| rng.random_range(0..n)) }
    }

    /// Each episode the policy `pick` chooses.
    pub fn new(policies: Vec<Arc<dyn Policy>>, pick: Pick) -> Mix {
        Mix { policies, pick }
    }
}

struct MixAgent {
    agents: Vec<Box<dyn Agent>>,
    pick: Pick,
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
            None => *self.playing.insert((self.pick)(&mut *rng)),
        };
        self.agents[k].act_masked(obs, mask, rng, out);
    }
}

impl Policy for Mix {
    fn describe(&self) -> String {
        let parts: Vec<String> = self.policies.iter().map(|p| p.describe()).collect();
        format!("mix of {}", parts.join(" | "))
    }

    fn agent(&self, deterministic: bool) -> Box<dyn Agent> {
        Box::new(MixAgent {
            agents: self.policies.iter().map(|p| p.agent(deterministic)).collect(),
            pick: self.pick.clone(),
            playing: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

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
