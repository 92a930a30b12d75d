//! Fuzz targets of the experiment spec parser and the run-folder readers
//! (fuzz/engine.rs; docs/fuzzing.md): hostile bytes are refused with an
//! error, never a panic.

#[path = "../../../fuzz/engine.rs"]
mod engine;

use feint_experiment::robustness::Robustness;
use feint_experiment::spec::Spec;
use feint_experiment::suite::SuiteResult;

#[test]
fn spec() {
    engine::fuzz("spec", |bytes| {
        let _ = Spec::parse(&String::from_utf8_lossy(bytes));
    });
}

/// The same bytes as each file a run folder holds, read back by each reader.
#[test]
fn run_folder() {
    let dir = engine::scratch("run-folder");
    engine::fuzz("run-folder", |bytes| {
        for name in ["suite.json", "robustness.json", "checkpoint.json", "metrics.jsonl", "metrics.csv"] {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        let _ = SuiteResult::load(&dir);
        let _ = Robustness::load(&dir);
        let _ = feint_ppo::checkpoint::peek(&dir);
        let _ = feint_ppo::checkpoint::load(&dir);
        let _ = feint_agents::TrainedPolicy::load_run(&dir);
        let _ = feint_experiment::job::run_state(&dir);
        let _ = feint_ppo::metrics::Metrics::open(&dir, 4);
    });
    std::fs::remove_dir_all(&dir).unwrap();
}
