//! `feint retrain` end to end, through the binary: a short retraining of the
//! zoo runner against the shipped adversary and the zoo blocker, then the
//! robustness and generalizability checks it writes to robustness.json,
//! whose "before" rates are those of the same games played by `feint match`;
//! an LSTM victim; and bad input refused, naming the value, with nothing of
//! an existing run overwritten.

use std::path::PathBuf;
use std::process::{Command, Output};

const SHARED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition");
const REPO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn run_feint(args: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_feint"));
    if std::env::var_os("FEINT_ASSETS").is_none() {
        cmd.env("FEINT_ASSETS", SHARED);
    }
    cmd.args(args).output().unwrap()
}

fn feint(args: &[&str]) -> Output {
    let out = run_feint(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn strs(a: &[String]) -> Vec<&str> {
    a.iter().map(String::as_str).collect()
}

/// The error `feint` stops with.
fn refused(args: &[&str]) -> String {
    let out = run_feint(args);
    assert!(!out.status.success(), "{args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn retraining_reports_robustness_and_generalizability_before_and_after() {
    let dir = std::env::temp_dir().join(format!("feint-retrain-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("small.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 128\n").unwrap();
    let (run, adversary) = (dir.join("run"), format!("run:{REPO}/policies/ysnp-value-diff"));
    feint(&[
        "retrain",
        "--game",
        "you-shall-not-pass",
        "--opponent",
        &format!("{adversary}=0.5"),
        "--opponent",
        "zoo:1=0.5",
        "--steps",
        "256",
        "--physics",
        "fast",
        "--eval-every",
        "0",
        "--robustness-games",
        "6",
        "--config",
        config.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("robustness.json")).unwrap()).unwrap();
    let checks = record["checks"].as_array().unwrap();
    let names: Vec<&str> = checks.iter().map(|c| c["check"].as_str().unwrap()).collect();
    assert_eq!(names, ["robustness", "generalizability"]);
    assert_eq!(checks[0]["opponent"].as_str().unwrap(), adversary, "the first trained opponent by default");
    assert_eq!(record["victim_after"].as_str().unwrap(), format!("run:{}", run.display()));
    for c in checks {
        // The zoo runner before retraining, in the same games as `feint match` plays them.
        let json = dir.join(format!("{}.json", c["check"].as_str().unwrap()));
        let opponent = c["opponent"].as_str().unwrap();
        feint(&[
            "match",
            "--game",
            "you-shall-not-pass",
            "--agent0",
            opponent,
            "--agent1",
            "zoo:1",
            "--episodes",
            "6",
            "--seed",
            "0",
            "--json",
            json.to_str().unwrap(),
        ]);
        let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let non_losses = m["wins"][1].as_u64().unwrap() + m["ties"].as_u64().unwrap();
        assert_eq!(c["before"]["count"].as_u64().unwrap(), non_losses, "{c}");
        for when in ["before", "after"] {
            assert_eq!(c[when]["total"].as_u64().unwrap(), 6, "{c}");
        }
    }
    std::fs::remove_dir_all(PathBuf::from(&dir)).unwrap();
}

/// A zoo LSTM victim (the KickAndDefend kicker) retrained for two tiny
/// updates, resumed for a third, then played by `run:DIR` in a match.
#[test]
fn an_lstm_victim_retrains_resumes_and_plays() {
    let dir = std::env::temp_dir().join(format!("feint-retrain-lstm-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("small.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 32\nnum_minibatches = 2\nupdate_epochs = 2\n").unwrap();
    let run = dir.join("run");
    let retrain = |steps: &str, resume: bool| {
        let mut args = vec![
            "retrain",
            "--game",
            "kick-and-defend",
            "--opponent",
            "zoo:1=1",
            "--steps",
            steps,
            "--physics",
            "fast",
            "--eval-every",
            "0",
            "--robustness-games",
            "0",
            "--config",
            config.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ];
        if resume {
            args.push("--resume");
        }
        feint(&args);
    };
    retrain("128", false);
    let meta = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap()).unwrap()
    };
    assert_eq!(meta()["policy"]["kind"], "zoo_lstm");
    assert_eq!(meta()["policy"]["layers"], serde_json::json!([384, 128, 17]));
    assert_eq!(meta()["update"], 2);
    retrain("192", true);
    assert_eq!(meta()["update"], 3, "the resumed run trained one more update");
    let json = dir.join("match.json");
    let played = format!("run:{}", run.display());
    feint(&[
        "match",
        "--game",
        "kick-and-defend",
        "--agent0",
        &played,
        "--agent1",
        "zoo:1",
        "--episodes",
        "2",
        "--physics",
        "fast",
        "--json",
        json.to_str().unwrap(),
    ]);
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(m["episodes"], 2, "{m}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A zoo file of another game or seat, a negative weight, a mix summing to
/// zero and a resume with other opponents are each refused, naming the
/// value; the existing run keeps its checkpoint and metrics byte for byte.
#[test]
fn bad_retraining_input_is_refused_and_leaves_the_run_as_it_was() {
    let dir = std::env::temp_dir().join(format!("feint-retrain-bad-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("small.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 64\n").unwrap();
    let run = dir.join("run");
    let args = |victim: &str, opponents: &[&str], extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> =
            ["retrain", "--game", "you-shall-not-pass", "--victim", victim].map(String::from).into();
        for o in opponents {
            a.extend(["--opponent".into(), o.to_string()]);
        }
        let rest = ["--steps", "128", "--physics", "fast", "--eval-every", "0", "--robustness-games", "0"];
        a.extend(rest.map(String::from));
        a.extend(["--config".into(), config.display().to_string(), "--out".into(), run.display().to_string()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    feint(&strs(&args("zoo:1", &["zoo:1=1"], &[])));
    let files = ["checkpoint.json", "metrics.jsonl", "config.json"];
    let before: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(run.join(f)).unwrap()).collect();

    let kicker = "zoo:kick-and-defend/kicker/agent1_parameters-v1.pkl";
    let err = refused(&strs(&args(kicker, &["zoo:1=1"], &["--resume"])));
    assert!(
        err.contains("is the zoo's kick-and-defend seat 0 policy, not you-shall-not-pass's seat 1 (runner)"),
        "{err}"
    );
    let err = refused(&strs(&args("zoo:1", &["zoo:1=-1"], &["--resume"])));
    assert!(err.contains("opponent zoo:1 (") && err.contains("has weight -1"), "{err}");
    let err = refused(&strs(&args("zoo:1", &["zoo:1=0", "random=0"], &["--resume"])));
    assert!(err.contains("weights sum to 0"), "{err}");
    let err = refused(&strs(&args("zoo:1", &["zoo:1=0.5", "random=0.5"], &["--resume"])));
    assert!(err.contains("run.opponents: saved"), "{err}");
    // Without --resume the folder is not started over either.
    let err = refused(&strs(&args("zoo:1", &["zoo:1=1"], &[])));
    assert!(err.contains("--resume"), "{err}");

    let after: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(run.join(f)).unwrap()).collect();
    assert!(before == after, "the run's files changed");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A reader that stops reading (`feint retrain ... | head -1`) does not stop
/// feint: the retraining still checks its robustness and writes its file.
#[test]
fn a_closed_stdout_does_not_stop_a_retraining() {
    let dir = std::env::temp_dir().join(format!("feint-retrain-pipe-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("small.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 128\nhidden = [16]\n").unwrap();
    let run = dir.join("run");
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_feint"));
    if std::env::var_os("FEINT_ASSETS").is_none() {
        cmd.env("FEINT_ASSETS", SHARED);
    }
    let adversary = format!("run:{REPO}/policies/ysnp-value-diff");
    let out = cmd
        .args(["retrain", "--game", "you-shall-not-pass", "--opponent", &format!("{adversary}=1")])
        .args(["--steps", "256", "--physics", "fast", "--eval-every", "0", "--robustness-games", "2", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&run)
        .stdout(writer)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(run.join("robustness.json").is_file(), "the robustness check ran: {err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
