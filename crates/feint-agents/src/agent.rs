//! The interface between games and whatever plays them. A [`Policy`] is
//! shareable (weights behind an `Arc`, used by many games at once); each game
//! gets its own [`Agent`] from it, holding the per-episode state (an LSTM's
//! memory). Built in: the zoo policies, `random` and `zero`.

use crate::zoo::{ZooPolicy, ZooState};
use rand::{Rng, RngCore};
use std::sync::Arc;

/// One seat's player in one running game.
pub trait Agent: Send {
    /// Clears per-episode state; called before each episode.
    fn reset(&mut self);
    /// Writes the action for `obs` into `out`.
    fn act(&mut self, obs: &[f32], rng: &mut dyn RngCore, out: &mut [f32]);
}

/// A player that can sit at many games at once.
pub trait Policy: Send + Sync {
    /// A short description for reports, e.g. `zoo:1 (sumo/ants/agent_parameters-v1.pkl)`.
    fn describe(&self) -> String;
    /// A fresh agent; `deterministic` asks for the mean action of a stochastic policy.
    fn agent(&self, deterministic: bool) -> Box<dyn Agent>;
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
}

impl Policy for Zoo {
    fn describe(&self) -> String {
        format!("{} ({})", self.label, self.policy.name())
    }

    fn agent(&self, deterministic: bool) -> Box<dyn Agent> {
        Box::new(ZooAgent { policy: self.policy.clone(), state: self.policy.new_state(), deterministic })
    }
}

/// Uniformly random actions in [-bound, bound].
pub struct Random {
    pub bound: f32,
}

struct RandomAgent(f32);

impl Agent for RandomAgent {
    fn reset(&mut self) {}

    fn act(&mut self, _: &[f32], rng: &mut dyn RngCore, out: &mut [f32]) {
        out.iter_mut().for_each(|a| *a = rng.random_range(-self.0..=self.0));
    }
}

impl Policy for Random {
    fn describe(&self) -> String {
        format!("random (uniform in ±{})", self.bound)
    }

    fn agent(&self, _: bool) -> Box<dyn Agent> {
        Box::new(RandomAgent(self.bound))
    }
}

/// Always the zero action (a limp body).
pub struct Zero;

struct ZeroAgent;

impl Agent for ZeroAgent {
    fn reset(&mut self) {}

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
