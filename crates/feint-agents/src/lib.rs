//! The agents that play the games. [`agent`] is the interface (a shareable
//! `Policy`, a per-game `Agent`) with trivial players; [`pickle`] and [`zoo`]
//! load and run the frozen agent-zoo policies of Bansal et al. (2018), the
//! victims; [`sb2`] reads Guo et al.'s released adversaries
//! (stable-baselines 2 files) with the same inert pickle machine; [`trained`] is the trained adversary's policy of either kind —
//! [`gaussian`] for continuous actions, [`categorical`] (with action masks)
//! for discrete ones, [`zoo_mlp`] and [`zoo_lstm`] for a zoo MLP or LSTM
//! being fine-tuned — stored
//! with [`tensors`] in a run directory's [`checkpoint`] (the format's one
//! home) and normalized with [`normalize`].

pub mod agent;
pub mod categorical;
pub mod checkpoint;
pub mod gaussian;
pub mod normalize;
pub mod pickle;
pub mod sb2;
pub mod tensors;
pub mod trained;
pub mod zoo;
pub mod zoo_lstm;
pub mod zoo_mlp;

pub use agent::{Agent, Mix, Policy, Random, Turn, Zero, Zoo, ZooAgent, act_together};
pub use categorical::CategoricalPolicy;
pub use checkpoint::{RunError, RunInfo, TrainedFor};
pub use gaussian::GaussianPolicy;
pub use normalize::RunningMeanStd;
pub use pickle::{NdArray, Node, Pickle, PickleError, load_f32_array};
pub use sb2::{Sb2Adversary, Sb2Error, Sb2Settings};
pub use tensors::{TensorError, Tensors};
pub use trained::{PolicyKind, PolicyMeta, PolicyState, Trained, TrainedPolicy};
pub use zoo::{Arch, Layout, ZooBatch, ZooError, ZooParams, ZooPolicy, ZooState};
pub use zoo_lstm::ZooLstmPolicy;
pub use zoo_mlp::ZooMlpPolicy;
