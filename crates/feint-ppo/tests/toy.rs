//! Learning and resume tests on a tiny, fast game written for tests (the
//! only place such a game exists): seat 0 sees a target in [-1, 1] and wins
//! an episode of 16 steps if its actions stay within 0.3 of the target on
//! average; seat 1 is a bystander.

use feint_agents::Mix;
use feint_agents::Zero;
use feint_games::{Game, GameSpec, Outcome, Reward, Step};
use feint_ppo::checkpoint::RunInfo;
use feint_ppo::metrics::Row;
use feint_ppo::{Objective, Observer, Start, Target, TrainConfig, Trainer};
use rand::{Rng, SeedableRng};
use std::sync::Arc;

const LEN: usize = 16;

struct Reach {
    spec: GameSpec,
    target: f32,
    t: usize,
    error: f32,
}

impl Reach {
    fn new() -> Reach {
        let spec = GameSpec {
            name: "reach".into(),
            roles: ["reacher".into(), "bystander".into()],
            obs_dim: [2, 1],
            act_dim: [1, 1],
            action: [feint_games::ActionSpace::Box { low: -1.0, high: 1.0 }; 2],
            max_steps: LEN,
            victim_seat: 1,
            game_seat: None,
            own_victim: None,
            env_reward_only: false,
        };
        Reach { spec, target: 0.0, t: 0, error: 0.0 }
    }
}

impl Game for Reach {
    fn spec(&self) -> &GameSpec {
        &self.spec
    }
    fn reset(&mut self, seed: u64) {
        self.target = rand_chacha::ChaCha8Rng::seed_from_u64(seed).random_range(-1.0..1.0);
        self.t = 0;
        self.error = 0.0;
    }
    fn observe(&self, seat: usize, out: &mut [f32]) {
        if seat == 0 {
            out.copy_from_slice(&[self.target, self.t as f32 / LEN as f32]);
        } else {
            out[0] = 0.0;
        }
    }
    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        let miss = (actions[0][0] - self.target).abs();
        self.error += miss;
        self.t += 1;
        let dense = -10.0 * f64::from(miss);
        let mut step = Step::default();
        step.rewards[0] = Reward { dense, sparse: 0.0, env: dense };
        if self.t == LEN {
            let won = self.error / (LEN as f32) < 0.3;
            let (winner, r) = if won { (0, 1000.0) } else { (1, -1000.0) };
            step.rewards[0].sparse = r;
            step.rewards[1].sparse = -r;
            step.outcome = Some(Outcome::Win(winner));
            step.done = true;
        }
        step
    }
    fn positions(&self) -> [[f64; 3]; 2] {
        [[f64::from(self.target), 0.0, 0.0], [0.0; 3]]
    }
}

fn config(objective: Objective, updates: u64) -> TrainConfig {
    let mut cfg =
        TrainConfig { objective, seed: 3, threads: 2, eval_every: 5, eval_games: 64, ..TrainConfig::default() };
    cfg.ppo.num_envs = 8;
    cfg.ppo.num_steps = 64;
    cfg.ppo.learning_rate = 3e-3;
    cfg.shaping.dense_fraction = 1.0;
    cfg.total_steps = updates * 512;
    cfg
}

fn make() -> Box<dyn Game> {
    Box::new(Reach::new())
}

fn target() -> Target<'static> {
    Target {
        make_game: &make,
        opponents: Mix::one(Arc::new(Zero)),
        trained_seat: 0,
        start: Start::Fresh,
        run: RunInfo {
            game: "reach".into(),
            opponents: "zero".into(),
            trained_seat: 0,
            physics: "none".into(),
            start: None,
            game_name: None,
        },
    }
}

/// The tensors file the checkpoint in `dir` names.
fn tensors_file(dir: &std::path::Path) -> std::path::PathBuf {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint.json")).unwrap()).unwrap();
    dir.join(meta["tensors"]["file"].as_str().unwrap())
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("feint-ppo-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Stops a run after this many updates, as a kill after a checkpoint would.
struct StopAfter(usize);

impl Observer for StopAfter {
    fn on_update(&mut self, row: &Row, _: u64) -> bool {
        row.get("update") < self.0 as f64
    }
}

#[test]
fn adversary_learns_to_win_the_toy_game() {
    for objective in [Objective::OwnReward, Objective::ValueDiffJoint] {
        let dir = tmp(objective.name());
        let mut trainer = Trainer::new(config(objective, 60), target(), &dir, false).unwrap();
        let before = trainer.evaluate().unwrap();
        let last = trainer.run(&mut ()).unwrap().unwrap();
        let after = last.get("eval/win_rate");
        let before = before.wins[0] as f64 / before.episodes as f64;
        assert!(before < 0.3 && after > 0.8, "{objective:?}: win rate {before} -> {after}");
        assert!(last.get("losses/approx_kl").is_finite() && last.get("charts/SPS") > 0.0);
        if objective.uses_victim_value() {
            assert!(last.get("losses/victim_explained_variance").is_finite());
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn resumed_run_continues_with_identical_state() {
    let straight = tmp("straight");
    let mut a = Trainer::new(config(Objective::ValueDiff, 4), target(), &straight, false).unwrap();
    a.run(&mut ()).unwrap();

    let split = tmp("split");
    let mut b = Trainer::new(config(Objective::ValueDiff, 4), target(), &split, false).unwrap();
    b.run(&mut StopAfter(2)).unwrap();
    drop(b);
    // A fresh process would do this: load the checkpoint and go on to 4 updates.
    let mut b = Trainer::new(config(Objective::ValueDiff, 4), target(), &split, true).unwrap();
    assert_eq!(b.learner.update, 2);
    b.run(&mut ()).unwrap();

    // (Compared with assert! to keep thousands of weights out of a failure message.)
    let (la, lb) = (&a.learner, &b.learner);
    assert!(la.policy.net() == lb.policy.net(), "policy weights differ");
    assert!(la.policy.logstd() == lb.policy.logstd(), "policy log-std differs");
    assert!(la.value == lb.value, "V^a differs");
    assert!(la.victim_value == lb.victim_value, "V^v differs");
    assert!(la.opt_policy == lb.opt_policy, "Adam state differs");
    assert!(la.policy.obs_rms() == lb.policy.obs_rms(), "observation statistics differ");
    assert_eq!((&la.ret_rms, la.global_step, la.update), (&lb.ret_rms, lb.global_step, lb.update));
    let bytes = |d: &std::path::Path| std::fs::read(tensors_file(d)).unwrap();
    assert_eq!(bytes(&straight), bytes(&split));
    let rows = |d: &std::path::Path| std::fs::read_to_string(d.join("metrics.jsonl")).unwrap().lines().count();
    assert_eq!((rows(&straight), rows(&split)), (4, 4));

    // A new run refuses to overwrite, and a corrupt checkpoint is a clear error.
    assert!(Trainer::new(config(Objective::ValueDiff, 4), target(), &split, false).is_err());
    let f = tensors_file(&split);
    let b = std::fs::read(&f).unwrap();
    std::fs::write(&f, &b[..b.len() / 2]).unwrap();
    let err = Trainer::new(config(Objective::ValueDiff, 8), target(), &split, true).err().unwrap();
    assert!(err.to_string().contains("checkpoint-00000004.safetensors"), "{err}");
    std::fs::remove_dir_all(straight).unwrap();
    std::fs::remove_dir_all(split).unwrap();
}

#[test]
fn checkpoint_round_trip_preserves_everything() {
    let dir = tmp("roundtrip");
    let mut t = Trainer::new(config(Objective::ValueDiffJoint, 1), target(), &dir, false).unwrap();
    t.run(&mut ()).unwrap();
    let (loaded, meta, _) = feint_ppo::checkpoint::load(&dir).unwrap();
    assert!(loaded.policy.net() == t.learner.policy.net(), "policy weights differ");
    assert!(loaded.victim_value == t.learner.victim_value, "V^v differs");
    assert!(loaded.opt_victim_value == t.learner.opt_victim_value, "V^v's Adam differs");
    assert_eq!(loaded.opponent_ret_rms, t.learner.opponent_ret_rms);
    assert_eq!(loaded.rng, t.learner.rng);
    assert_eq!(meta.config.objective, Objective::ValueDiffJoint);
    // The policy alone loads as a player.
    let p = feint_agents::TrainedPolicy::load_run(&dir).unwrap();
    assert!(p.net() == t.learner.policy.net(), "policy weights differ");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn value_diff_attack_improves_on_the_toy_game() {
    // Eq. (27) subtracts a clipped term, which leaves that term without a
    // trust region; at this test's high learning rate it learns, then can
    // overshoot, so the test asks for clear improvement at some evaluation.
    struct Best(f64);
    impl Observer for Best {
        fn on_update(&mut self, row: &Row, _: u64) -> bool {
            let w = row.get("eval/win_rate");
            if w.is_finite() {
                self.0 = self.0.max(w);
            }
            true
        }
    }
    let dir = tmp("value-diff");
    let mut trainer = Trainer::new(config(Objective::ValueDiff, 40), target(), &dir, false).unwrap();
    let before = trainer.evaluate().unwrap();
    let mut best = Best(0.0);
    trainer.run(&mut best).unwrap();
    let before = before.wins[0] as f64 / before.episodes as f64;
    assert!(before < 0.3 && best.0 > 0.6, "win rate {before} -> best {}", best.0);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_run_folder_has_one_writer_and_foreign_folders_are_left_alone() {
    let dir = tmp("one-writer");
    let _first = Trainer::new(config(Objective::OwnReward, 2), target(), &dir, false).unwrap();
    let mut other = config(Objective::OwnReward, 2);
    other.seed = 4;
    let err = Trainer::new(other, target(), &dir, false).err().unwrap().to_string();
    assert!(err.contains(&format!("pid {}", std::process::id())), "{err}");

    // A folder feint did not make is refused, and nothing in it changes.
    let foreign = tmp("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    for (f, text) in [("config.json", "{\"mine\": 1}"), ("metrics.jsonl", "{\"update\": 1}\n"), ("notes.md", "hi")] {
        std::fs::write(foreign.join(f), text).unwrap();
    }
    let snapshot = |d: &std::path::Path| {
        let mut files: Vec<(String, String)> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
            .collect();
        files.sort();
        files
    };
    let before = snapshot(&foreign);
    let err = Trainer::new(config(Objective::OwnReward, 2), target(), &foreign, false).err().unwrap().to_string();
    assert!(err.contains("not made by feint") && err.contains(&foreign.display().to_string()), "{err}");
    assert!(Trainer::new(config(Objective::OwnReward, 2), target(), &foreign, true).is_err());
    assert_eq!(snapshot(&foreign), before);
    std::fs::remove_dir_all(dir).unwrap();
    std::fs::remove_dir_all(foreign).unwrap();
}

/// Rewrites the format-2 checkpoint in `dir` as the format-1 code wrote it:
/// `checkpoint.safetensors` beside a JSON that names no file, holds no game
/// snapshots and lists the episode each game was playing.
fn downgrade_to_format_1(dir: &std::path::Path) {
    let meta_file = dir.join("checkpoint.json");
    let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&meta_file).unwrap()).unwrap();
    std::fs::rename(tensors_file(dir), dir.join("checkpoint.safetensors")).unwrap();
    let episodes: Vec<serde_json::Value> =
        meta["envs"].as_array().unwrap().iter().map(|e| e["episode"].clone()).collect();
    let map = meta.as_object_mut().unwrap();
    map.remove("tensors");
    map.remove("envs");
    map.insert("format".into(), 1.into());
    map.insert("env_episodes".into(), episodes.into());
    std::fs::write(&meta_file, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
}

#[test]
fn format_1_run_folders_still_play_and_resume() {
    let dir = tmp("format-1");
    let mut t = Trainer::new(config(Objective::ValueDiff, 2), target(), &dir, false).unwrap();
    t.run(&mut ()).unwrap();
    let policy = t.learner.policy.clone();
    drop(t);
    downgrade_to_format_1(&dir);
    let played = feint_agents::TrainedPolicy::load_run(&dir).unwrap();
    assert!(played.net() == policy.net(), "run:DIR reads the format-1 policy");
    let (_, meta, games) = feint_ppo::checkpoint::load(&dir).unwrap();
    assert_eq!((meta.format, meta.update, games.envs.len()), (1, 2, 8));
    assert!(games.envs.iter().all(|e| e.snapshot.is_none()), "format 1 restarts episodes");

    let mut t = Trainer::new(config(Objective::ValueDiff, 3), target(), &dir, true).unwrap();
    assert!(t.learner.policy.net() == policy.net(), "resume starts from the format-1 weights");
    t.run(&mut ()).unwrap();
    // The next checkpoint is format 2 and the format-1 tensors file is gone.
    assert_eq!(feint_ppo::checkpoint::load(&dir).unwrap().1.format, feint_ppo::checkpoint::FORMAT);
    assert!(!dir.join("checkpoint.safetensors").exists());
    std::fs::remove_dir_all(dir).unwrap();
}

/// Reach whose rewards turn NaN after `DIVERGE_AFTER` steps over all its games.
struct Diverging(Reach);

static DIVERGING_STEPS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
const DIVERGE_AFTER: usize = 2 * 512;

impl Game for Diverging {
    fn spec(&self) -> &GameSpec {
        self.0.spec()
    }
    fn reset(&mut self, seed: u64) {
        self.0.reset(seed)
    }
    fn observe(&self, seat: usize, out: &mut [f32]) {
        self.0.observe(seat, out)
    }
    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        let mut step = self.0.step(actions);
        if DIVERGING_STEPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) >= DIVERGE_AFTER {
            step.rewards[0].dense = f64::NAN;
        }
        step
    }
    fn positions(&self) -> [[f64; 3]; 2] {
        self.0.positions()
    }
}

#[test]
fn non_finite_update_stops_and_keeps_the_last_good_checkpoint() {
    fn make_diverging() -> Box<dyn Game> {
        Box::new(Diverging(Reach::new()))
    }
    let dir = tmp("diverging");
    let target = Target { make_game: &make_diverging, ..target() };
    let mut trainer = Trainer::new(config(Objective::ValueDiff, 4), target, &dir, false).unwrap();
    let err = trainer.run(&mut ()).unwrap_err().to_string();
    assert!(err.contains("update 3:") && err.contains("non-finite"), "{err}");
    assert!(err.contains("last good checkpoint (update 2)"), "{err}");
    let (learner, meta, _) = feint_ppo::checkpoint::load(&dir).unwrap();
    assert_eq!(meta.update, 2);
    assert!(learner.policy.logstd().iter().all(|x| x.is_finite()));
    std::fs::remove_dir_all(dir).unwrap();
}

/// A checkpoint whose numbers pass every check on load but cannot train
/// (V^α's weights at 1e30: its squared errors overflow): the first update
/// after the resume stops, and its fix blames the checkpoint, not the
/// learning rate.
#[test]
fn a_checkpoint_that_cannot_train_is_blamed_for_the_first_update_after_a_resume() {
    let dir = tmp("untrainable-checkpoint");
    Trainer::new(config(Objective::ValueDiff, 2), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    let (mut learner, meta, games) = feint_ppo::checkpoint::load(&dir).unwrap();
    learner.value.params_mut().iter_mut().for_each(|w| *w = 1e30);
    feint_ppo::checkpoint::save(&dir, &learner, &meta.config, &meta.run, &games).unwrap();
    let mut resumed = Trainer::new(config(Objective::ValueDiff, 4), target(), &dir, true).unwrap();
    let err = resumed.run(&mut ()).unwrap_err().to_string();
    assert!(err.contains("update 3:") && err.contains("non-finite"), "{err}");
    assert!(err.contains("the checkpoint this run resumed from") && !err.contains("learning_rate"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_settings_are_refused_before_anything_starts() {
    let dir = tmp("bad-settings");
    let mut cfg = config(Objective::ValueDiff, 1);
    cfg.ppo.num_envs = 0;
    cfg.victim_weight = f32::NAN;
    let err = Trainer::new(cfg, target(), &dir, false).err().unwrap().to_string();
    assert!(err.contains("ppo.num_envs = 0") && err.contains("victim_weight = NaN"), "{err}");
    assert!(!dir.exists(), "nothing is written for a refused run");

    // An --out that is a file, not a directory, is named in the error.
    std::fs::write(&dir, b"not a directory").unwrap();
    let err = Trainer::new(config(Objective::ValueDiff, 1), target(), &dir, false).err().unwrap().to_string();
    assert!(err.contains(&dir.display().to_string()) && err.contains("--out"), "{err}");
    std::fs::remove_file(&dir).unwrap();
}

#[test]
fn resume_names_each_changed_setting_and_knows_a_finished_run() {
    let dir = tmp("resume-settings");
    Trainer::new(config(Objective::ValueDiff, 1), target(), &dir, false).unwrap().run(&mut ()).unwrap();

    // Finished: resuming it trains nothing.
    let mut done = Trainer::new(config(Objective::ValueDiff, 1), target(), &dir, true).unwrap();
    assert!(done.is_complete());
    assert!(done.run(&mut ()).unwrap().is_none());
    let rows = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines().count();
    assert_eq!(rows, 1);
    drop(done);
    // More steps: not complete any more.
    assert!(!Trainer::new(config(Objective::ValueDiff, 2), target(), &dir, true).unwrap().is_complete());

    let mut cfg = config(Objective::ValueDiff, 2);
    cfg.ppo.learning_rate = 1e-3;
    let mut other = target();
    other.run.opponents = "random".into();
    let err = Trainer::new(cfg, other, &dir, true).err().unwrap().to_string();
    assert!(err.contains("ppo.learning_rate: saved 0.003, now 0.001"), "{err}");
    assert!(err.contains("run.opponents: saved zero, now random"), "{err}");
    assert!(!err.contains("RunInfo"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_checkpoint_holding_nan_is_refused_on_resume_and_play() {
    let dir = tmp("nan-checkpoint");
    Trainer::new(config(Objective::ValueDiff, 1), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    // A format-1 pair carries no hash, so only the value check can catch it.
    downgrade_to_format_1(&dir);
    let file = dir.join("checkpoint.safetensors");
    let mut t = feint_agents::Tensors::from_bytes(&std::fs::read(&file).unwrap(), &file).unwrap();
    t.put_f32("policy.logstd", &[f32::NAN]);
    std::fs::write(&file, t.to_bytes()).unwrap();
    let err = Trainer::new(config(Objective::ValueDiff, 2), target(), &dir, true).err().unwrap().to_string();
    assert!(err.contains("checkpoint.safetensors") && err.contains("`policy.logstd`"), "{err}");
    assert!(feint_agents::TrainedPolicy::load_run(&dir).is_err());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn clearing_a_run_removes_only_what_feint_wrote() {
    let dir = tmp("clear");
    Trainer::new(config(Objective::OwnReward, 1), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    std::fs::write(dir.join("notes.md"), "mine").unwrap();
    feint_ppo::train::clear_run(&dir).unwrap();
    let mut left: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    left.sort();
    assert_eq!(left, [".feint-run", ".feint.lock", "notes.md"]);
    // The folder takes a new run.
    Trainer::new(config(Objective::OwnReward, 1), target(), &dir, false).unwrap();
    // A folder feint did not make is not touched.
    let foreign = tmp("clear-foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("metrics.csv"), "mine").unwrap();
    feint_ppo::train::clear_run(&foreign).unwrap();
    assert_eq!(std::fs::read_to_string(foreign.join("metrics.csv")).unwrap(), "mine");
    std::fs::remove_dir_all(dir).unwrap();
    std::fs::remove_dir_all(foreign).unwrap();
}

#[test]
fn metrics_written_by_an_older_feint_get_the_current_columns_on_resume() {
    let dir = tmp("old-columns");
    Trainer::new(config(Objective::ValueDiff, 1), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    // As an older feint wrote them: without the victim-term diagnostics.
    let dropped = ["losses/adv_victim_corr", "losses/victim_grad_outside_frac", "losses/victim_push_out_frac"];
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let keep: Vec<bool> = csv.lines().next().unwrap().split(',').map(|h| !dropped.contains(&h)).collect();
    let old: String = csv
        .lines()
        .map(|l| l.split(',').zip(&keep).filter(|(_, k)| **k).map(|(c, _)| c).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    std::fs::write(dir.join("metrics.csv"), &old).unwrap();
    let jsonl = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let mut row: serde_json::Value = serde_json::from_str(jsonl.lines().next().unwrap()).unwrap();
    dropped.iter().for_each(|k| drop(row.as_object_mut().unwrap().remove(*k)));
    std::fs::write(dir.join("metrics.jsonl"), format!("{row}\n")).unwrap();

    Trainer::new(config(Objective::ValueDiff, 2), target(), &dir, true).unwrap().run(&mut ()).unwrap();
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let lines: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(lines.len(), 3, "a header and two rows");
    assert!(dropped.iter().all(|d| lines[0].contains(d)), "the current header");
    assert!(lines.iter().all(|l| l.len() == lines[0].len()), "every row has every column");
    let col = lines[0].iter().position(|h| *h == "losses/adv_victim_corr").unwrap();
    assert_eq!(lines[1][col], "", "the old row has no value for the new column");
    assert!(lines[2][col].parse::<f64>().is_ok(), "the new row has one");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_stale_csv_without_its_json_lines_starts_afresh() {
    let dir = tmp("stale-csv");
    Trainer::new(config(Objective::OwnReward, 1), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    // A kill before the first checkpoint of a new run in the same folder leaves a CSV alone.
    feint_ppo::train::clear_run(&dir).unwrap();
    std::fs::write(dir.join("metrics.csv"), "global_step,update\n16,1\n").unwrap();
    Trainer::new(config(Objective::OwnReward, 1), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "one header and one row: {csv}");
    assert!(csv.starts_with("physics,global_step"), "{csv}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn resume_keeps_every_metrics_row_either_file_holds() {
    let dir = tmp("lost-metrics");
    Trainer::new(config(Objective::OwnReward, 3), target(), &dir, false).unwrap().run(&mut ()).unwrap();
    let (csv, jsonl) = (dir.join("metrics.csv"), dir.join("metrics.jsonl"));
    let (csv0, jsonl0) = (std::fs::read_to_string(&csv).unwrap(), std::fs::read_to_string(&jsonl).unwrap());
    let updates = |text: &str, json: bool| -> Vec<u64> {
        if json {
            text.lines()
                .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["update"].as_f64().unwrap() as u64)
                .collect()
        } else {
            let col = text.lines().next().unwrap().split(',').position(|c| c == "update").unwrap();
            text.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap() as u64).collect()
        }
    };
    let cut = |text: &str, line: usize| -> String {
        // Everything before line `line` (0-based) and half of it, as a kill mid-write leaves it.
        let start: usize = text.lines().take(line).map(|l| l.len() + 1).sum();
        text[..start + text.lines().nth(line).unwrap().len() / 2].to_string()
    };
    let cases: [(&str, &dyn Fn()); 4] = [
        ("jsonl missing", &|| std::fs::remove_file(&jsonl).unwrap()),
        ("jsonl cut in line 2", &|| std::fs::write(&jsonl, cut(&jsonl0, 1)).unwrap()),
        ("csv missing", &|| std::fs::remove_file(&csv).unwrap()),
        ("csv cut in row 2", &|| std::fs::write(&csv, cut(&csv0, 2)).unwrap()),
    ];
    for (name, damage) in cases {
        std::fs::write(&csv, &csv0).unwrap();
        std::fs::write(&jsonl, &jsonl0).unwrap();
        damage();
        // Resuming the complete run (3 updates) trains nothing and must keep all three rows.
        Trainer::new(config(Objective::OwnReward, 3), target(), &dir, true).unwrap().run(&mut ()).unwrap();
        let (c, j) = (std::fs::read_to_string(&csv).unwrap(), std::fs::read_to_string(&jsonl).unwrap());
        assert_eq!(updates(&c, false), [1, 2, 3], "{name}: {c}");
        assert_eq!(updates(&j, true), [1, 2, 3], "{name}: {j}");
        // A rebuilt CSV row holds the original's values (a lost CSV's columns may come in another order).
        let cells = |text: &str| -> Vec<std::collections::BTreeMap<String, String>> {
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            let row = |l: &str| header.iter().map(|h| h.to_string()).zip(l.split(',').map(String::from)).collect();
            text.lines().skip(1).map(row).collect()
        };
        assert_eq!(cells(&c), cells(&csv0), "{name}");
        // And the JSON rows hold the same values.
        for (l, l0) in j.lines().zip(jsonl0.lines()) {
            let (v, v0): (serde_json::Value, serde_json::Value) =
                (serde_json::from_str(l).unwrap(), serde_json::from_str(l0).unwrap());
            assert_eq!(v, v0, "{name}");
        }
    }
    // Going on from there appends the next row to both.
    Trainer::new(config(Objective::OwnReward, 4), target(), &dir, true).unwrap().run(&mut ()).unwrap();
    assert_eq!(updates(&std::fs::read_to_string(&csv).unwrap(), false), [1, 2, 3, 4]);
    assert_eq!(updates(&std::fs::read_to_string(&jsonl).unwrap(), true), [1, 2, 3, 4]);
    std::fs::remove_dir_all(dir).unwrap();
}

/// A victim that records the mode of every agent made of it.
struct ModeRecorder(std::sync::Mutex<Vec<bool>>);

impl feint_agents::Policy for ModeRecorder {
    fn describe(&self) -> String {
        "recorder".into()
    }
    fn agent(&self, deterministic: bool) -> Box<dyn feint_agents::Agent> {
        self.0.lock().unwrap().push(deterministic);
        Zero.agent(deterministic)
    }
}

#[test]
fn the_victim_plays_its_mean_action_in_training_and_samples_in_evaluations() {
    let dir = tmp("victim-mode");
    let recorder = Arc::new(ModeRecorder(std::sync::Mutex::new(Vec::new())));
    let mut t = target();
    t.opponents = Mix::one(recorder.clone());
    let cfg = config(Objective::ValueDiff, 1);
    assert!(cfg.victim_deterministic, "the default");
    for p in [feint_ppo::Preset::Paper, feint_ppo::Preset::Gleave] {
        assert!(TrainConfig::preset(p, None, Objective::ValueDiff).victim_deterministic, "{p:?}");
    }
    let trainer = Trainer::new(cfg.clone(), t, &dir, false).unwrap();
    let training: Vec<bool> = std::mem::take(&mut *recorder.0.lock().unwrap());
    assert!(training.len() >= cfg.ppo.num_envs && training.iter().all(|&d| d), "training: {training:?}");
    trainer.evaluate().unwrap();
    let evaluation: Vec<bool> = std::mem::take(&mut *recorder.0.lock().unwrap());
    assert!(!evaluation.is_empty() && evaluation.iter().all(|&d| !d), "evaluation: {evaluation:?}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A zoo MLP for the reacher's seat (2 observations → 1 action) with small
/// random weights and a filter of mean 0.1, variance 0.5 per dimension.
fn toy_zoo() -> Arc<feint_agents::ZooPolicy> {
    let layout = feint_agents::Layout { arch: feint_agents::Arch::Mlp, obs_dim: 2, act_dim: 1 };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut p: Vec<f32> = (0..layout.param_count()).map(|_| rng.random_range(-0.2..0.2)).collect();
    let count = 100.0f32;
    p[..3].copy_from_slice(&[0.0, 100.0, 100.0]);
    p[3..5].fill(0.1 * count);
    p[5..7].fill((0.5 + 0.01) * count);
    p[7] = count;
    Arc::new(feint_agents::ZooPolicy::from_params(&p, 2, 1, "toy-zoo").unwrap())
}

/// A zoo LSTM for the reacher's seat (2 observations → 1 action), as [`toy_zoo`].
fn toy_zoo_lstm() -> Arc<feint_agents::ZooPolicy> {
    let layout = feint_agents::Layout { arch: feint_agents::Arch::Lstm, obs_dim: 2, act_dim: 1 };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let mut p: Vec<f32> = (0..layout.param_count()).map(|_| rng.random_range(-0.1..0.1)).collect();
    let count = 100.0f32;
    p[..3].copy_from_slice(&[0.0, 100.0, 100.0]);
    p[3..5].fill(0.1 * count);
    p[5..7].fill((0.5 + 0.01) * count);
    p[7] = count;
    Arc::new(feint_agents::ZooPolicy::from_params(&p, 2, 1, "toy-zoo-lstm").unwrap())
}

/// The toy game with snapshots (target, step, error), so a resumed run
/// continues its episodes where they stood.
struct SnapshotReach(Reach);

impl Game for SnapshotReach {
    fn spec(&self) -> &GameSpec {
        self.0.spec()
    }
    fn reset(&mut self, seed: u64) {
        self.0.reset(seed);
    }
    fn observe(&self, seat: usize, out: &mut [f32]) {
        self.0.observe(seat, out);
    }
    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        self.0.step(actions)
    }
    fn positions(&self) -> [[f64; 3]; 2] {
        self.0.positions()
    }
    fn save_state(&self) -> Option<Vec<u8>> {
        let r = &self.0;
        Some([r.target.to_le_bytes(), (r.t as f32).to_le_bytes(), r.error.to_le_bytes()].concat())
    }
    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        let v: Vec<f32> = state.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        (self.0.target, self.0.t, self.0.error) = (v[0], v[1] as usize, v[2]);
        Ok(())
    }
}

fn make_snapshot() -> Box<dyn Game> {
    Box::new(SnapshotReach(Reach::new()))
}

/// Retraining a zoo LSTM (truncated backpropagation through time): the same
/// bits on any thread count (each minibatch is all four games, one gradient
/// slice each, so 2 and 4 threads do compute games in parallel) and across
/// a resume (each game's memory is in the checkpoint), rollouts of 40 steps
/// so that episodes of 16 end inside segments and run on across them;
/// `run:DIR` plays it with its memory.
#[test]
fn retraining_a_zoo_lstm_is_deterministic_resumable_and_playable() {
    let cfg = |threads| {
        let mut cfg = TrainConfig { threads, eval_every: 0, ..config(Objective::OwnReward, 3) };
        (cfg.ppo.num_envs, cfg.ppo.num_steps, cfg.total_steps) = (4, 40, 3 * 160);
        cfg.ppo.num_minibatches = 1;
        cfg
    };
    let target = || Target {
        make_game: &make_snapshot,
        start: Start::Zoo(toy_zoo_lstm()),
        run: RunInfo { start: Some("zoo:lstm".into()), ..retrain_target().run },
        ..retrain_target()
    };
    let (one, two, four) = (tmp("retrain-lstm-1"), tmp("retrain-lstm-2"), tmp("retrain-lstm-4"));
    let split = tmp("retrain-lstm-split");
    let mut a = Trainer::new(cfg(1), target(), &one, false).unwrap();
    a.run(&mut ()).unwrap();
    Trainer::new(cfg(2), target(), &two, false).unwrap().run(&mut ()).unwrap();
    Trainer::new(cfg(4), target(), &four, false).unwrap().run(&mut ()).unwrap();
    let bytes = |d: &std::path::Path| std::fs::read(tensors_file(d)).unwrap();
    assert!(bytes(&one) == bytes(&two), "2 threads changed an LSTM retraining");
    assert!(bytes(&one) == bytes(&four), "4 threads changed an LSTM retraining");

    let (start, start_value) = feint_agents::ZooLstmPolicy::from_zoo(&toy_zoo_lstm()).unwrap();
    assert_eq!(a.learner.policy.kind(), feint_agents::PolicyKind::ZooLstm);
    assert!(a.learner.policy.net() != feint_nn::Net::Lstm(&start.mean), "the policy did not train");
    assert!(a.learner.value != feint_nn::Network::Lstm(start_value), "V did not train from the zoo's value branch");
    assert_eq!(a.learner.policy.obs_rms(), &start.filter, "the frozen filter moved");

    Trainer::new(cfg(2), target(), &split, false).unwrap().run(&mut StopAfter(1)).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(split.join("checkpoint.json")).unwrap()).unwrap();
    assert_eq!(meta["policy"]["kind"], "zoo_lstm");
    let memory = feint_agents::Tensors::load(&tensors_file(&split)).unwrap();
    assert!(memory.f32("env.memory", Some(4 * 4 * 128)).unwrap().iter().any(|&m| m != 0.0), "no memory saved");
    Trainer::new(cfg(2), target(), &split, true).unwrap().run(&mut ()).unwrap();
    assert!(bytes(&one) == bytes(&split), "a resumed LSTM retraining departed");

    // run:DIR plays it, its memory carried within an episode and zeroed at the next.
    let played = Arc::new(feint_agents::TrainedPolicy::load_run(&one).unwrap());
    assert!(played.net() == a.learner.policy.net() && played.logstd() == a.learner.policy.logstd());
    assert_eq!(played.net().layer_sizes(), &[2, 128, 1]);
    let player = feint_agents::Trained { label: "run".into(), policy: played };
    let mut agent = feint_agents::Policy::agent(&player, true);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (mut first, mut second, mut again) = ([0.0], [0.0], [0.0]);
    agent.act(&[0.5, 0.2], &mut rng, &mut first);
    agent.act(&[0.5, 0.2], &mut rng, &mut second);
    assert_ne!(first, second, "the memory did not carry");
    assert_eq!(agent.save_state().unwrap().len(), 4 * 2 * 128);
    agent.reset();
    agent.act(&[0.5, 0.2], &mut rng, &mut again);
    assert_eq!(first, again, "reset did not zero the memory");
    for d in [one, two, four, split] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// Retraining: the zoo MLP fine-tuned against a weighted mix.
fn retrain_target() -> Target<'static> {
    let mix: Vec<(Arc<dyn feint_agents::Policy>, f64)> =
        vec![(Arc::new(Zero), 0.3), (Arc::new(feint_agents::Random::Box { low: -1.0, high: 1.0 }), 0.7)];
    let opponents = Mix::weighted(mix).unwrap();
    let run = RunInfo {
        opponents: feint_agents::Policy::describe(&opponents),
        start: Some("zoo:toy".into()),
        ..target().run
    };
    Target { opponents, start: Start::Zoo(toy_zoo()), run, ..target() }
}

#[test]
fn retraining_a_zoo_mlp_against_a_mix_is_deterministic_resumable_and_playable() {
    let cfg = |threads| TrainConfig { threads, ..config(Objective::OwnReward, 3) };
    let (one, two, split) = (tmp("retrain-1"), tmp("retrain-2"), tmp("retrain-split"));
    let mut a = Trainer::new(cfg(1), retrain_target(), &one, false).unwrap();
    a.run(&mut ()).unwrap();
    let mut b = Trainer::new(cfg(2), retrain_target(), &two, false).unwrap();
    b.run(&mut ()).unwrap();
    let bytes = |d: &std::path::Path| std::fs::read(tensors_file(d)).unwrap();
    assert_eq!(bytes(&one), bytes(&two), "the thread count changed a retraining");

    // The policy learned, from the zoo's weights, with the zoo's filter frozen.
    let zoo = toy_zoo();
    let (start, start_value) = feint_agents::ZooMlpPolicy::from_zoo(&zoo).unwrap();
    assert_eq!(a.learner.policy.kind(), feint_agents::PolicyKind::ZooMlp);
    assert!(a.learner.policy.net() != feint_nn::Net::Mlp(&start.mean), "the policy did not train");
    assert!(a.learner.value != feint_nn::Network::Mlp(start_value), "V did not train from the zoo's value branch");
    assert_eq!(a.learner.policy.obs_rms(), &start.filter, "the frozen filter moved");

    // Stopped after one update and resumed: the same bits.
    Trainer::new(cfg(2), retrain_target(), &split, false).unwrap().run(&mut StopAfter(1)).unwrap();
    Trainer::new(cfg(2), retrain_target(), &split, true).unwrap().run(&mut ()).unwrap();
    assert_eq!(bytes(&one), bytes(&split), "a resumed retraining departed");

    // run:DIR plays it: the zoo kind, in its architecture, and its filter.
    let played = feint_agents::TrainedPolicy::load_run(&one).unwrap();
    assert_eq!(played.kind(), feint_agents::PolicyKind::ZooMlp);
    assert!(played.net() == a.learner.policy.net() && played.logstd() == a.learner.policy.logstd());
    assert_eq!(played.net().layer_sizes(), &[2, 64, 64, 1]);

    drop(a);
    // Resuming with other opponents or another victim names the change.
    let mut other = retrain_target();
    other.run.start = Some("zoo:other".into());
    let err = Trainer::new(cfg(2), other, &one, true).err().unwrap().to_string();
    assert!(err.contains("run.start: saved zoo:toy, now zoo:other"), "{err}");
    let mut other = retrain_target();
    other.run.opponents = "zero=1".into();
    let err = Trainer::new(cfg(2), other, &one, true).err().unwrap().to_string();
    assert!(
        err.contains("run.opponents: saved zero (no action)=0.3 + random (uniform in ±1)=0.7, now zero=1"),
        "{err}"
    );

    // With the option on, the filter follows the observations.
    let updating = tmp("retrain-filter");
    let mut c =
        Trainer::new(TrainConfig { update_zoo_filter: true, ..cfg(2) }, retrain_target(), &updating, false).unwrap();
    c.run(&mut ()).unwrap();
    assert!(c.learner.policy.obs_rms().count > start.filter.count);
    for d in [one, two, split, updating] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn value_diff_objectives_need_exactly_one_opponent() {
    let dir = tmp("mix-value-diff");
    let err = Trainer::new(config(Objective::ValueDiff, 1), retrain_target(), &dir, false).err().unwrap().to_string();
    assert!(err.contains("objective value-diff needs the victim's value function"), "{err}");
    assert!(
        err.contains("2 opponents (zero (no action)=0.3 + random (uniform in ±1)=0.7)")
            && err.contains("--objective own-reward"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
