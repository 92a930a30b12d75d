//! Learning objectives and the PPO engine that trains one seat against fixed
//! opponents: adversaries against a victim — Gleave et al.'s baseline (PPO
//! on the adversary's own reward) and Guo et al.'s value-difference attack
//! with its comparison variants — and zoo victims retrained against a
//! weighted mix of opponents (own reward).
//!
//! Start reading at [`update`]: one PPO update, as CleanRL writes it, with
//! each objective's loss in [`objective`]. The data path around it: [`env`]
//! plays the games and shapes rewards; [`collect`] gathers each update's
//! traces from them in parallel (the crate `feint-rollout`, by contrast,
//! plays whole matches); [`train`], the loop, scales the rewards into the
//! [`buffer`] and computes its advantages ([`gae`]); [`update`] changes the
//! [`learner`]'s networks, with the policy's likelihood in [`likelihood`] and
//! the parallel slicing of its minibatches in [`slices`]; [`metrics`] and
//! [`checkpoint`] are on disk, configured by [`config`].

pub mod buffer;
pub mod checkpoint;
pub mod collect;
pub mod config;
pub mod env;
pub mod gae;
pub mod learner;
pub mod likelihood;
pub mod metrics;
pub mod objective;
pub mod slices;
pub mod train;
pub mod update;

pub use config::{PpoConfig, Preset, RewardNorm, Shaping, TrainConfig};
pub use objective::Objective;
pub use train::{Observer, Start, Target, Trainer};

pub(crate) use feint_assets as output;
