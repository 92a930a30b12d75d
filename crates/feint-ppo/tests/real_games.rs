//! Determinism on the real MuJoCo games with zoo victims, at tiny sizes:
//! training gives the same bits on any number of threads, and a run that is
//! stopped and resumed from its checkpoint (mid-episode) ends exactly where
//! an uninterrupted one does.

use feint_agents::Mix;
use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Physics};
use feint_ppo::checkpoint::RunInfo;
use feint_ppo::metrics::Row;
use feint_ppo::{Objective, Observer, Start, Target, TrainConfig, Trainer};
use feint_rollout::players::PlayerSpec;
use std::path::{Path, PathBuf};

fn assets() -> Assets {
    Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    })
}

fn config(threads: usize, updates: u64) -> TrainConfig {
    let mut cfg = TrainConfig {
        objective: Objective::ValueDiff,
        seed: 1,
        threads,
        // A stochastic victim, so its RNG must survive the checkpoint too.
        victim_deterministic: false,
        eval_every: 0,
        checkpoint_every: 1,
        ..TrainConfig::default()
    };
    cfg.ppo.num_envs = 3;
    cfg.ppo.num_steps = 40;
    cfg.ppo.num_minibatches = 2;
    cfg.ppo.update_epochs = 2;
    cfg.ppo.hidden = vec![8];
    cfg.ppo.victim_value_hidden = vec![8];
    cfg.total_steps = updates * 120;
    cfg
}

/// Trains `kind` against its zoo:1 victim into `dir`, `resume`-ing what is
/// there, until `total` updates or (if given) a stop after update `stop`.
fn train(kind: GameKind, dir: &Path, threads: usize, total: u64, stop: Option<f64>, resume: bool) {
    let assets = assets();
    let scene = kind.scene(&assets, Physics::Faithful).unwrap();
    let make = move || -> Box<dyn Game> { Box::new(MujocoGame::new(kind, &scene, GameOptions::default())) };
    let spec = make().spec().clone();
    let victim_seat = kind.victim_seat();
    let victim = PlayerSpec::ZooVersion(1).resolve(&assets, &kind.into(), &spec, victim_seat).unwrap();
    let run = RunInfo {
        game: kind.name().into(),
        opponents: victim.describe(),
        trained_seat: 1 - victim_seat,
        physics: "faithful".into(),
        start: None,
        game_name: None,
    };
    let opponents = Mix::one(victim);
    let target = Target { make_game: &make, opponents, trained_seat: 1 - victim_seat, start: Start::Fresh, run };
    struct Stop(Option<f64>);
    impl Observer for Stop {
        fn on_update(&mut self, row: &Row, _: u64) -> bool {
            self.0.is_none_or(|stop| row.get("update") < stop)
        }
    }
    let mut trainer = Trainer::new(config(threads, total), target, dir, resume).unwrap();
    trainer.run(&mut Stop(stop)).unwrap();
}

/// The metrics rows without the timing columns.
fn rows(dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    text.lines()
        .map(|line| {
            let mut v: serde_json::Value = serde_json::from_str(line).unwrap();
            let map = v.as_object_mut().unwrap();
            map.retain(|k, _| !(k.starts_with("time/") || k == "wall_time" || k == "charts/SPS"));
            v
        })
        .collect()
}

/// The final checkpoint: its tensors (every weight, Adam moment, statistic
/// and return) and each game's saved state.
fn checkpoint(dir: &Path) -> (Vec<u8>, serde_json::Value) {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint.json")).unwrap()).unwrap();
    let tensors = std::fs::read(dir.join(meta["tensors"]["file"].as_str().unwrap())).unwrap();
    (tensors, meta["envs"].clone())
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("feint-real-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn training_does_not_depend_on_the_thread_count() {
    let kind = GameKind::YouShallNotPass;
    let (one, two) = (tmp("threads-1"), tmp("threads-2"));
    train(kind, &one, 1, 3, None, false);
    train(kind, &two, 2, 3, None, false);
    assert_eq!(rows(&one), rows(&two));
    assert!(checkpoint(&one) == checkpoint(&two), "the final checkpoints differ");
    for d in [one, two] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn a_resumed_run_is_identical_to_an_uninterrupted_one() {
    // SumoAnts' zoo:1 is an LSTM, so its memory must survive the checkpoint;
    // YouShallNotPass observes the humanoids' inertial and contact state.
    for kind in [GameKind::SumoAnts, GameKind::YouShallNotPass] {
        let (straight, split) = (tmp(&format!("straight-{kind}")), tmp(&format!("split-{kind}")));
        train(kind, &straight, 2, 4, None, false);
        train(kind, &split, 2, 4, Some(2.0), false);
        // As a new process: the trainer is gone, the checkpoint after update 2 is all there is.
        train(kind, &split, 1, 4, None, true);
        let rows = rows(&straight);
        assert_eq!(rows.len(), 4);
        assert_eq!(rows, self::rows(&split), "{kind}");
        let (a, b) = (checkpoint(&straight), checkpoint(&split));
        assert!(a.1.as_array().unwrap().iter().all(|e| !e["snapshot"].is_null()), "{kind}: snapshots were saved");
        assert!(a == b, "{kind}: the final checkpoints differ");
        for d in [straight, split] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
