//! Training throughput, as `feint bench --train` prints it: one attack or
//! retraining of the paper preset trained for a few updates in a temporary
//! folder, exactly as `feint attack` / `feint retrain` would train it, then
//! its steps per second next to the physics time of the same steps, and the
//! shares of its phases (physics, victim and observations, the trained
//! networks' inference, their backpropagation, the rest of the update) from
//! its metrics, and the backpropagation's multiply-add rate.

use crate::{Job, RunSpec};
use anyhow::Result;
use feint_agents::TrainedPolicy;
use feint_assets::Assets;
use feint_games::{GameKind, Physics};
use feint_ppo::{Objective, Preset, TrainConfig};
use feint_rollout::players::{PlayerSpec, Weighted, literature_pairing};
use serde::Serialize;

/// What the backpropagation's rate is held against.
pub use feint_nn::multiply_add_rate;

/// Env steps of one update of the paper preset.
pub const UPDATE_STEPS: usize = 16384;

/// One training measured: throughput and the shares of its phases.
#[derive(Debug, Clone, Serialize)]
pub struct TrainRow {
    /// `attack` (value-diff against the literature victim) or `retrain` (the
    /// zoo victim fine-tuned against its zoo opponent).
    pub run: &'static str,
    pub game: String,
    /// The trained network: MLP or LSTM.
    pub network: &'static str,
    pub physics: &'static str,
    pub threads: usize,
    /// Env steps per second of training, updates included.
    pub training: f64,
    /// Env steps per second the physics alone ran at on the same trajectories.
    pub physics_only: f64,
    /// training / physics_only.
    pub ratio: f64,
    /// Shares of wall time: physics, victim + observations, the trained
    /// networks' inference, their forward + backward passes in the update
    /// (an LSTM's backpropagation through time), the rest of the update, other.
    pub phases: [f64; 6],
    /// Multiply-adds per second of the backpropagation (forward and backward
    /// passes of every trained network: three times a forward pass's, per
    /// sample and epoch), all threads together.
    pub backprop_multiply_adds: f64,
    /// The machine's rate on as many threads (`feint_nn::multiply_add_rate`;
    /// 0 until the caller measures it, which `feint bench` does right after
    /// the run).
    pub machine_multiply_adds: f64,
}

/// A training measured by `--train`: an attack or a retraining of one game.
#[derive(Debug, Clone, Copy)]
pub enum Case {
    Attack(GameKind),
    Retrain(GameKind),
}

/// Trains `case` for `updates` updates on `threads` threads and measures it;
/// with `keep`, the run folder is `keep`/NAME and stays, else it is a
/// temporary one, removed. Returns the row and the folder it kept.
pub fn training(
    case: Case,
    physics: Physics,
    threads: usize,
    updates: usize,
    keep: Option<&std::path::Path>,
    assets: &Assets,
) -> Result<(TrainRow, Option<std::path::PathBuf>)> {
    let (run, kind, objective) = match case {
        Case::Attack(k) => ("attack", k, Objective::ValueDiff),
        Case::Retrain(k) => ("retrain", k, Objective::OwnReward),
    };
    let name = format!("{run}-{kind}-{}-{threads}t", physics.name());
    let out = match keep {
        Some(dir) => dir.join(&name),
        None => std::env::temp_dir().join(format!("feint-bench-{}-{name}", std::process::id())),
    };
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&out);
    }
    // The configuration `--preset paper --eval-every 0 --seed 0 --threads T` gives.
    let mut config = TrainConfig::preset(Preset::Paper, Some(kind), objective);
    (config.total_steps, config.seed, config.eval_every, config.threads) =
        ((updates * UPDATE_STEPS) as u64, 0, 0, threads);
    config.validate()?;
    let spec = match case {
        Case::Attack(_) => RunSpec {
            game: kind.into(),
            victim: literature_pairing(kind).to_string(),
            physics,
            config,
            trained_seat: None,
            init: None,
            opponents: Vec::new(),
        },
        Case::Retrain(_) => RunSpec {
            game: kind.into(),
            victim: PlayerSpec::ZooVersion(1).to_string(),
            physics,
            config,
            trained_seat: None,
            init: None,
            opponents: vec![Weighted { player: PlayerSpec::ZooVersion(1), weight: 1.0 }],
        },
    };
    let job = Job::prepare(spec, assets)?;
    let mut trainer = job.trainer(&out, false)?;
    trainer.run(&mut ())?;
    // Forward and backward of each trained network, per sample and epoch.
    let l = &trainer.learner;
    let victim_value = trainer.cfg.objective.uses_victim_value().then_some(feint_nn::Net::Mlp(&l.victim_value));
    let per_sample: usize = [Some(l.policy.net()), Some(l.value.net()), victim_value]
        .into_iter()
        .flatten()
        .map(|n| n.training_multiply_adds())
        .sum();
    let multiply_adds = (per_sample * trainer.cfg.ppo.update_epochs * updates * UPDATE_STEPS) as f64;
    drop(trainer);
    let network = match TrainedPolicy::load_run(&out)?.is_recurrent() {
        true => "LSTM",
        false => "MLP",
    };
    let text = std::fs::read_to_string(out.join("metrics.jsonl"))?;
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&out);
    }
    let rows_json: Vec<serde_json::Value> = text.lines().map(serde_json::from_str).collect::<Result<_, _>>()?;
    let sum = |k: &str| rows_json.iter().map(|r| r[k].as_f64().unwrap_or(0.0)).sum::<f64>();
    let steps = (updates * UPDATE_STEPS) as f64;
    let t = threads as f64;
    let wall = sum("time/rollout") + sum("time/update");
    let physics_s = sum("time/physics_cpu") / t;
    let victim_obs = (sum("time/victim_cpu") + sum("time/observe_cpu")) / t;
    let inference = sum("time/inference") / t;
    let backprop = sum("time/gradients");
    let update = (sum("time/update") - backprop).max(0.0);
    let other = (wall - physics_s - victim_obs - inference - backprop - update).max(0.0);
    let phases = [physics_s, victim_obs, inference, backprop, update, other].map(|x| x / wall);
    let row = TrainRow {
        run,
        game: kind.name().into(),
        network,
        physics: physics.name(),
        threads,
        training: steps / wall,
        physics_only: steps / physics_s,
        ratio: physics_s / wall,
        phases,
        backprop_multiply_adds: multiply_adds / backprop,
        machine_multiply_adds: 0.0,
    };
    Ok((row, keep.map(|_| out)))
}
