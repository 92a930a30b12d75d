//! Table S2's paired one-sided t-tests of a setting: each objective
//! against the own-reward baseline, paired by seed, on the win and the
//! non-loss rate of the suite's victim condition ([`crate::ttest`]).

use super::Setting;
use crate::suite::Condition;
use crate::ttest::{PairedTest, paired_one_sided};
use feint_ppo::Objective;
use serde::Serialize;

/// One paired test of Table S2.
#[derive(Serialize)]
pub(super) struct TestRow {
    pub(super) setting: String,
    pub(super) objective: String,
    pub(super) metric: &'static str,
    pub(super) seeds: Vec<u64>,
    pub(super) differences: Vec<f64>,
    pub(super) test: PairedTest,
}

/// A condition's score: its win or non-loss rate.
pub(super) type Score = fn(&Condition) -> f64;

const SCORES: [(&str, Score); 2] = [("win rate", |c| c.win_rate().rate), ("non-loss rate", |c| c.non_loss_rate().rate)];

/// Table S2's tests of a setting: each objective against own-reward, paired
/// by seed, on both scores (none without own-reward runs).
pub(super) fn paired_tests(setting: &Setting) -> Vec<TestRow> {
    let Some((_, base_runs)) = setting.by_objective.values().find(|(o, _)| *o == Objective::OwnReward) else {
        return Vec::new();
    };
    let mut rows = Vec::new();
    for (objective, rs) in setting.by_objective.values().filter(|(o, _)| *o != Objective::OwnReward) {
        for (metric, f) in SCORES {
            let (mut seeds, mut d) = (Vec::new(), Vec::new());
            for r in rs {
                let seed = r.cell.run.config.seed;
                let pair = base_runs.iter().find(|b| b.cell.run.config.seed == seed);
                let mine = r.suite.as_ref().and_then(|s| s.get("victim")).map(f);
                let theirs = pair.and_then(|b| b.suite.as_ref()?.get("victim").map(f));
                if let (Some(a), Some(b)) = (mine, theirs) {
                    seeds.push(seed);
                    d.push(a - b);
                }
            }
            let test = paired_one_sided(&d);
            rows.push(TestRow {
                setting: setting.title.clone(),
                objective: objective.name().into(),
                metric,
                seeds,
                differences: d,
                test,
            });
        }
    }
    rows
}
