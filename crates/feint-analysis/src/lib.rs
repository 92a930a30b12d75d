//! Behaviour analysis (Gleave et al. 2020 §5.2; Guo et al. 2021 Figures S5
//! and S8): how differently does a victim's network respond to an
//! adversary than to a regular opponent? [`record`] plays the victim against
//! each opponent with a hook on its forward pass and keeps every step's
//! activations ([`Recording`], a safetensors file numpy reads); [`gmm`]
//! fits Gaussian mixtures to one opponent's activations (hand-written EM on
//! feint-nn's kernels, standardized, full or diagonal covariance) and scores
//! the held-out steps of every opponent; [`tsne`] embeds a seeded subsample
//! in two dimensions with `bhtsne`. [`analysis`] strings them together into
//! the numbers behind the figures; drawing them is the report's job.

pub mod analysis;
pub mod gmm;
pub mod recording;
pub mod tsne;

pub use analysis::{AnalysisConfig, AnalysisResult, Opponent};
pub use gmm::{Covariance, Density, Gmm, GmmConfig};
pub use recording::Recording;
