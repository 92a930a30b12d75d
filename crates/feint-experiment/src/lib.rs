//! Experiments on top of the attack engine: a spec's grid of runs
//! ([`spec`]), each one a [`job`] trained in its own folder, run several at a
//! time and resumably ([`experiment`]); the evaluation suite every trained
//! adversary gets ([`suite`]) and a retrained victim's robustness checks
//! ([`robustness`]); and the report with the paper's tables,
//! figures and paired t-tests ([`report`], [`plot`], [`ttest`]); and the
//! behaviour-analysis folder of a victim against its opponents, drawn as
//! Figures S5 and S8 ([`analyze`]); and the training throughput of a run,
//! measured ([`bench`]).

pub mod analyze;
pub mod bench;
pub mod experiment;
pub mod job;
pub mod plot;
pub mod report;
pub mod robustness;
pub mod spec;
pub mod suite;
pub mod ttest;

pub use experiment::{Event, Events, Experiment, RunCommand};
pub use job::{Job, RunSpec, RunState};
pub use spec::{Cell, RetrainSpec, Spec, Stage, SuiteSpec};
