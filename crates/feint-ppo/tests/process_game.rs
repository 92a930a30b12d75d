//! Training through an external game (`feint-games/tests/fake_game.py`, a
//! protocol game in Python's standard library): a categorical adversary
//! with an action mask learns the discrete version under every objective
//! family; a game process that dies mid-run stops training with an error
//! naming the game, the last checkpoint intact, and `--resume` continues.

use feint_agents::Mix;
use feint_agents::{Policy, PolicyKind};
use feint_assets::Assets;
use feint_games::{Game, GameFactory, GameId, GameOptions, Physics};
use feint_ppo::checkpoint::RunInfo;
use feint_ppo::{Objective, Start, Target, TrainConfig, Trainer};
use feint_rollout::players::PlayerSpec;
use std::path::PathBuf;
use std::sync::Arc;

fn script() -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../feint-games/tests/fake_game.py").display().to_string()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("feint-ppo-process-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn config(objective: Objective, updates: u64) -> TrainConfig {
    let mut cfg =
        TrainConfig { objective, seed: 1, threads: 2, eval_every: 4, eval_games: 64, ..TrainConfig::default() };
    cfg.ppo.num_envs = 4;
    cfg.ppo.num_steps = 64;
    cfg.ppo.learning_rate = 3e-3;
    cfg.ppo.ent_coef = 0.01;
    cfg.total_steps = updates * 256;
    cfg
}

struct Setup {
    id: GameId,
    games: GameFactory,
    victim: Arc<dyn Policy>,
}

fn setup(id: &str) -> Setup {
    let id: GameId = id.parse().unwrap();
    let assets = Assets::at("/nonexistent");
    let games = id.open(&assets, Physics::Faithful, GameOptions::default()).unwrap();
    let victim = PlayerSpec::Game(None).resolve(&assets, &id, &games.spec, 1).unwrap();
    Setup { id, games, victim }
}

fn trainer<'a>(
    s: &'a Setup,
    make: &'a (dyn Fn() -> Box<dyn Game> + Sync),
    cfg: TrainConfig,
    dir: &std::path::Path,
    resume: bool,
) -> anyhow::Result<Trainer<'a>> {
    let run = RunInfo {
        game: s.id.to_string(),
        opponents: "game".into(),
        trained_seat: 0,
        physics: "faithful".into(),
        start: None,
        game_name: Some(s.games.spec.name.clone()),
    };
    let opponents = Mix::one(s.victim.clone());
    Trainer::new(cfg, Target { make_game: make, opponents, trained_seat: 0, start: Start::Fresh, run }, dir, resume)
}

#[test]
fn a_categorical_adversary_learns_a_masked_discrete_external_game() {
    let s = setup(&format!("external:python3 {} --discrete", script()));
    let make = || s.games.make();
    for objective in [Objective::OwnReward, Objective::ValueDiff] {
        let dir = tmp(objective.name());
        let mut t = trainer(&s, &make, config(objective, 16), &dir, false).unwrap();
        assert_eq!(t.learner.policy.kind(), PolicyKind::Categorical);
        let before = t.evaluate().unwrap();
        let last = t.run(&mut ()).unwrap().unwrap();
        let before = before.wins[0] as f64 / before.episodes as f64;
        let after = last.get("eval/win_rate");
        assert!(before < 0.3 && after > 0.8, "{objective:?}: win rate {before} -> {after}");
        // The masked action is never taken: the trained policy plays as run:DIR.
        let played = feint_agents::TrainedPolicy::load_run(&dir).unwrap();
        assert!(matches!(played, feint_agents::TrainedPolicy::Categorical(_)));
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn a_game_that_dies_mid_run_keeps_the_checkpoint_and_resume_continues() {
    let flag = std::env::temp_dir().join(format!("feint-ppo-process-die-{}", std::process::id()));
    let _ = std::fs::remove_file(&flag);
    let s = setup(&format!("external:python3 {} --die-file {}", script(), flag.display()));
    let make = || s.games.make();
    let dir = tmp("dies");
    let mut cfg = config(Objective::ValueDiff, 4);
    cfg.eval_every = 0;
    let mut t = trainer(&s, &make, cfg.clone(), &dir, false).unwrap();
    struct KillAfter2(PathBuf);
    impl feint_ppo::Observer for KillAfter2 {
        fn on_update(&mut self, row: &feint_ppo::metrics::Row, _: u64) -> bool {
            if row.get("update") == 2.0 {
                std::fs::write(&self.0, b"die").unwrap();
            }
            true
        }
    }
    let err = t.run(&mut KillAfter2(flag.clone())).unwrap_err().to_string();
    assert!(err.contains("update 3") && err.contains(&s.id.to_string()) && err.contains("exited"), "{err}");
    assert!(err.contains("checkpoint (update 2) stays") && err.contains("--resume"), "{err}");
    drop(t);
    assert_eq!(feint_ppo::checkpoint::peek(&dir).unwrap().unwrap().update, 2);
    std::fs::remove_file(&flag).unwrap();
    // The game is fixed: the same run resumes and finishes (fresh processes).
    let s2 = setup(&s.id.to_string());
    let make2 = || s2.games.make();
    let mut t = trainer(&s2, &make2, cfg, &dir, true).unwrap();
    assert_eq!(t.learner.update, 2);
    t.run(&mut ()).unwrap();
    assert_eq!(feint_ppo::checkpoint::peek(&dir).unwrap().unwrap().update, 4);
    std::fs::remove_dir_all(dir).unwrap();
}
