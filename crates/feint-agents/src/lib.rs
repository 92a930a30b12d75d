//! The agents that play the competition games. For now these are the frozen
//! agent-zoo policies of Bansal et al. (2018), the victims of the attacks:
//! [`pickle`] reads their numpy-pickle parameter files and [`zoo`] rebuilds
//! and runs their networks, with weights shareable across threads and one
//! small recurrent state per game.

pub mod agent;
pub mod pickle;
pub mod zoo;

pub use agent::{Agent, Policy, Random, Zero, Zoo};
pub use pickle::{PickleError, load_f32_array};
pub use zoo::{Arch, Layout, ZooError, ZooPolicy, ZooState};
