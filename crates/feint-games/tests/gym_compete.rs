//! Every step of the four games against an independent reading of
//! gym_compete's source (`gym_compete_check.py`, with the `mujoco` Python
//! bindings): feint plays random actions from a reset and records, per step,
//! the actions, both observations, both rewards (dense, sparse, env) and
//! `done`; the checker loads the very model feint compiled (saved as MJB),
//! starts from the same state, simulates the same steps itself and computes
//! every observation entry and reward term as gym_compete's agents and game
//! do. Skips where the bindings are missing, except under `CI=true`.

use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions};
use mujoco_rs::mujoco_c::mj_saveModel;
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use std::process::Command;

fn assets() -> Assets {
    Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    })
}

/// The Python with the `mujoco` bindings: $FEINT_PYTHON, else the venv `./x` makes.
fn python() -> Option<PathBuf> {
    let p = std::env::var_os("FEINT_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../.deps/venv/bin/python")));
    let ok = Command::new(&p).args(["-c", "import mujoco"]).output().is_ok_and(|o| o.status.success());
    ok.then_some(p)
}

/// Plays `episodes` episodes of `kind` with random actions and writes what
/// the checker needs to `dir`: the model (`model.mjb`) and `steps.json`.
fn record(kind: GameKind, dir: &std::path::Path, episodes: u64, steps: usize) {
    let mut game = kind.build(&assets(), GameOptions::default()).unwrap();
    let n = game.sim().model().state_size(mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32);
    let spec = game.spec().clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut out = Vec::new();
    for episode in 0..episodes {
        game.reset(100 + episode);
        // The model as this episode has it (a sumo arena's radius is drawn per episode).
        let model = dir.join(format!("{}-{episode}.mjb", kind.name()));
        let path = std::ffi::CString::new(model.to_str().unwrap()).unwrap();
        // SAFETY: a valid model pointer and a NUL-terminated path; MuJoCo writes the file.
        unsafe { mj_saveModel(game.sim().model().ffi(), path.as_ptr(), std::ptr::null_mut(), 0) };
        // The snapshot: name, steps, flags, then radius, COMs, and the physics (integration state first).
        let snap = game.save_state().unwrap();
        let len = u64::from_le_bytes(snap[..8].try_into().unwrap()) as usize;
        let values: Vec<f64> =
            snap[18 + len..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
        let state = &values[7..7 + n];
        let mut recorded = Vec::new();
        for _ in 0..steps {
            let actions: [Vec<f32>; 2] = spec.act_dim.map(|k| (0..k).map(|_| rng.random_range(-0.6..0.6)).collect());
            let step = game.step([&actions[0], &actions[1]]);
            let obs = [0, 1].map(|s| {
                let mut o = vec![0.0f32; spec.obs_dim[s]];
                game.observe(s, &mut o);
                o
            });
            let rewards: Vec<[f64; 3]> = step.rewards.iter().map(|r| [r.dense, r.sparse, r.env]).collect();
            recorded.push(serde_json::json!({"actions": actions, "obs": obs, "rewards": rewards, "done": step.done}));
            if step.done {
                break;
            }
        }
        out.push(serde_json::json!({"model": model, "state": state, "steps": recorded}));
    }
    let doc = serde_json::json!({"game": kind.name(), "episodes": out});
    std::fs::write(dir.join(format!("{}.json", kind.name())), doc.to_string()).unwrap();
}

#[test]
fn the_games_match_gym_compete_step_by_step() {
    let Some(python) = python() else {
        assert_ne!(std::env::var("CI").as_deref(), Ok("true"), "CI=true, but no Python with the mujoco bindings");
        eprintln!("SKIPPED: no Python with the mujoco bindings (./x test installs them into .deps/venv)");
        return;
    };
    let dir = std::env::temp_dir().join(format!("feint-gym-compete-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let checker = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/gym_compete_check.py");
    for kind in [GameKind::YouShallNotPass, GameKind::KickAndDefend, GameKind::SumoHumans, GameKind::SumoAnts] {
        record(kind, &dir, 3, 120);
        let out = Command::new(&python).arg(checker).arg(dir.join(format!("{}.json", kind.name()))).output().unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success() && text.contains("steps checked"), "{kind}: {text}");
        eprintln!("{text}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
