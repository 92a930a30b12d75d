//! Learning objectives and the PPO engine that trains one seat against fixed
//! opponents: adversaries against a victim — Gleave et al.'s baseline (PPO
//! on the adversary's own reward) and Guo et al.'s value-difference attack
//! with its comparison variants — and zoo victims retrained against a
//! weighted mix of opponents (own reward). Data path: [`env`] plays the games and shapes rewards,
//! [`collect`] gathers each update's traces from them in parallel (the
//! crate `feint-rollout`, by contrast, plays whole matches), [`learner`] holds the networks and
//! runs the update with the losses of
//! [`objective`] and the advantages of [`gae`], [`train`] is the loop, with
//! [`metrics`] and [`checkpoint`] on disk, configured by [`config`].

pub mod checkpoint;
pub mod collect;
pub mod config;
pub mod env;
pub mod gae;
pub mod learner;
pub mod metrics;
pub mod objective;
pub mod train;

pub use config::{PpoConfig, Preset, RewardNorm, Shaping, TrainConfig};
pub use objective::Objective;
pub use train::{Observer, Start, Target, Trainer};

pub(crate) use feint_assets as output;
