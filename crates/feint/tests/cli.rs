//! The command line as a user meets it: refusals before any work, messages
//! that name the setting or path, progress without a terminal, a finished
//! run's resume, and help texts. Runs the built `feint` binary on the real
//! YouShallNotPass with tiny settings.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SHARED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition");

/// Runs feint with `args`; stdout and stderr are pipes, not a terminal.
fn feint(args: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_feint"));
    if std::env::var_os("FEINT_ASSETS").is_none() {
        cmd.env("FEINT_ASSETS", SHARED);
    }
    cmd.args(args).output().unwrap()
}

fn text(out: &Output) -> (String, String) {
    (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("feint-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn attack(out: &Path, extra: &[&str]) -> Output {
    let out = out.to_str().unwrap();
    let mut args = vec!["attack", "--game", "you-shall-not-pass", "--out", out];
    args.extend_from_slice(extra);
    feint(&args)
}

#[test]
fn attack_refuses_bad_settings_before_anything_starts() {
    let dir = tmp("bad-settings");
    for (args, message) in [
        (&["--steps", "0"][..], "--steps 0 is out of range: 1 to 100000000000"),
        (&["--steps", "100", "--victim-weight", "NaN"], "--victim-weight NaN is out of range: at least -1000000"),
        (&["--steps", "100", "--threads", "100000"], "--threads 100000 is out of range: 0 to 4096"),
        (&["--steps", "100", "--threads", "4096"], "threads = 4096: must be 0 (all cores) to"),
    ] {
        let out = attack(&dir, args);
        let (_, err) = text(&out);
        assert!(!out.status.success() && err.contains(message), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?}: nothing is written for a refused run");
    }
    let config = tmp("bad-settings.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 0\nnum_minibatches = 0\n").unwrap();
    let out = attack(&dir, &["--steps", "100", "--config", config.to_str().unwrap()]);
    let (_, err) = text(&out);
    assert!(err.contains("ppo.num_envs = 0") && err.contains("ppo.num_minibatches = 0"), "{err}");
    std::fs::remove_file(config).unwrap();

    // An --out that is an existing file is named.
    std::fs::write(&dir, b"a file").unwrap();
    let out = attack(&dir, &["--steps", "100", "--eval-every", "0"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains(&dir.display().to_string()), "{err}");
    std::fs::remove_file(&dir).unwrap();
}

#[test]
fn match_checks_threads_and_outputs_before_playing() {
    for threads in ["0", "100000"] {
        let out = feint(&["match", "--game", "you-shall-not-pass", "--threads", threads]);
        let (_, err) = text(&out);
        assert!(err.contains(&format!("--threads {threads} is out of range: 1 to")), "{err}");
    }
    let file = tmp("not-a-dir");
    std::fs::write(&file, b"a file").unwrap();
    for flag in ["--json", "--episodes-out"] {
        let path = file.join("results.json");
        let out = feint(&["match", "--game", "you-shall-not-pass", flag, path.to_str().unwrap()]);
        let (_, err) = text(&out);
        assert!(!out.status.success() && err.contains(&format!("{flag} {}", path.display())), "{err}");
        assert!(!err.contains("physics):"), "refused before the games start: {err}");
    }
    std::fs::remove_file(file).unwrap();
}

/// A one-update attack, its plain progress, its resume once finished, a
/// refused resume with another setting, and the printed match command.
#[test]
fn a_short_attack_reports_resumes_and_plays_as_printed() {
    let dir = tmp("short");
    let config = tmp("short.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 32\nnum_minibatches = 2\nupdate_epochs = 1\n").unwrap();
    let c = config.to_str().unwrap();
    let out = attack(&dir, &["--steps", "1", "--eval-every", "0", "--config", c]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("for 64 steps (1 update; --steps 1 rounds up to whole updates of 64)"), "{stderr}");
    assert!(stderr.contains("update 1/1: 64 steps"), "a plain line per update without a terminal: {stderr}");
    let play = format!("match --game you-shall-not-pass --agent0 run:{} --agent1 zoo:1 --episodes 100", dir.display());
    assert!(stdout.contains(&play), "{stdout}");

    let out = attack(&dir, &["--steps", "1", "--eval-every", "0", "--config", c, "--resume"]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success() && stdout.contains("is complete"), "{stdout}{stderr}");
    assert!(!stdout.contains("done:"), "nothing trained: {stdout}");
    assert_eq!(std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap().lines().count(), 1);

    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 32\nnum_minibatches = 2\nlearning_rate = 0.001\n")
        .unwrap();
    let out = attack(&dir, &["--steps", "128", "--eval-every", "0", "--config", c, "--resume"]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("ppo.learning_rate: saved 0.0003, now 0.001"), "{stderr}");
    assert!(stderr.contains("ppo.update_epochs: saved 1, now 4"), "{stderr}");

    // The printed command works as pasted (with fewer games).
    let args: Vec<&str> = play.split(' ').map(|a| if a == "100" { "2" } else { a }).collect();
    let out = feint(&args);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success() && stdout.contains("2 games"), "{stdout}{stderr}");
    assert!(stderr.contains("played 2/2 games"), "plain progress without a terminal: {stderr}");
    std::fs::remove_dir_all(dir).unwrap();
    std::fs::remove_file(config).unwrap();
}

#[test]
fn help_explains_players_defaults_and_rounding() {
    let (help, _) = text(&feint(&["match", "--help"]));
    let agent0 = &help[help.find("--agent0 <").unwrap()..help.find("--agent1 <").unwrap()];
    assert!(agent0.contains("run:DIR") && agent0.contains("transfer:DIR"), "{agent0}");
    let (help, _) = text(&feint(&["attack", "--help"]));
    let seed = help.split("      --seed <SEED>").nth(1).unwrap();
    let seed = &seed[..seed.find("      --").unwrap()];
    assert!(seed.contains("Training seed") && seed.contains("initialization"), "{seed}");
    for words in ["default 10", "default 100", "rounded up to whole updates", "after every update"] {
        assert!(help.contains(words), "attack --help lacks `{words}`:\n{help}");
    }
}

#[test]
fn x_help_lists_every_command_and_nothing_else() {
    let x = concat!(env!("CARGO_MANIFEST_DIR"), "/../../x");
    let out = Command::new("bash").arg(x).output().unwrap();
    let (stdout, _) = text(&out);
    assert!(out.status.success(), "{stdout}");
    for cmd in ["./x demo", "./x test", "./x setup", "./x feint", "./x bench"] {
        assert!(stdout.contains(cmd), "{stdout}");
    }
    assert!(!stdout.contains("set -e") && !stdout.contains("#"), "{stdout}");
}

/// `feint match --activations` records the victim's every step; bad analysis
/// requests are refused naming the thing and the fix, before any game.
#[test]
fn match_records_activations_and_analyze_refuses_bad_requests() {
    let dir = tmp("activations");
    let (acts, episodes) = (dir.join("acts.safetensors"), dir.join("episodes.csv"));
    let out = feint(&[
        "match",
        "--game",
        "you-shall-not-pass",
        "--episodes",
        "2",
        "--record-seat",
        "1",
        "--activations",
        acts.to_str().unwrap(),
        "--episodes-out",
        episodes.to_str().unwrap(),
    ]);
    let (_, err) = text(&out);
    assert!(out.status.success(), "{err}");
    let steps: usize = std::fs::read_to_string(&episodes)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse::<usize>().unwrap())
        .sum();
    let bytes = std::fs::read(&acts).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    assert_eq!(header["activations"]["shape"], serde_json::json!([steps, 128]), "{header}");
    assert_eq!(header["step"]["shape"], serde_json::json!([steps]));
    assert!(err.contains(&format!("wrote {steps} steps × 128 activations of seat 1")), "{err}");

    // A seat without activations, and analysis requests that cannot work.
    let out = feint(&[
        "match",
        "--game",
        "you-shall-not-pass",
        "--agent0",
        "zero",
        "--record-seat",
        "0",
        "--activations",
        acts.to_str().unwrap(),
    ]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("--record-seat 0: zero (no action) records no activations"), "{err}");
    let out_dir = dir.join("analysis");
    let o = out_dir.to_str().unwrap();
    for (args, message) in [
        (&["--game", "you-shall-not-pass", "--opponent", "zoo:1", "--out", o][..], "`zoo:1` is not LABEL=SPEC"),
        (
            &["--game", "you-shall-not-pass", "--opponent", "a=zoo:1", "--fit-on", "b", "--out", o],
            "`b` (to fit a mixture on or to picture) is no opponent",
        ),
        (
            &["--game", "you-shall-not-pass", "--opponent", "a=zoo:1", "--opponent", "a=zero", "--out", o],
            "two opponents are labelled `a`",
        ),
        (
            &["--game", "you-shall-not-pass", "--victim", "zero", "--opponent", "a=zoo:1", "--out", o],
            "records no activations: only zoo policies do",
        ),
        (&["--opponent", "a=zoo:1", "--out", o], "name the game (--game)"),
        (&["--game", "you-shall-not-pass", "--opponent", "a=zoo:1", "--perplexity", "0", "--out", o], "--perplexity 0"),
        (&["--game", "you-shall-not-pass", "--opponent", "a=zoo:1", "--perplexity", "NaN", "--out", o], "out of range"),
        (&["--game", "you-shall-not-pass", "--opponent", "a=zoo:1", "--perplexity=-1", "--out", o], "--perplexity -1"),
        (
            &["--experiment", dir.to_str().unwrap(), "--out", o],
            "fix: point at the --out folder of a `feint experiment` run",
        ),
    ] {
        let out = feint(&[&["analyze"][..], args].concat());
        let (_, err) = text(&out);
        assert!(!out.status.success() && err.contains(message), "{args:?}: {err}");
        assert!(!err.contains("played"), "{args:?}: refused before any game: {err}");
        assert!(!out_dir.exists(), "{args:?}: nothing written");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Replacing an analysis folder is all or nothing: an analysis that fails
/// after its computations leaves the earlier one byte for byte, and one that
/// draws no t-SNE leaves no stale t-SNE files behind.
#[test]
fn a_replaced_analysis_is_whole_or_untouched() {
    let dir = tmp("analysis-replace");
    let o = dir.to_str().unwrap();
    let analyze = |extra: &[&str]| feint(&[&["analyze"][..], extra].concat());
    let out = analyze(&[
        "--game",
        "you-shall-not-pass",
        "--opponent",
        "zoo=zoo:1",
        "--opponent",
        "still=zero",
        "--episodes",
        "2",
        "--components",
        "2",
        "--covariance",
        "diagonal",
        "--perplexity",
        "5",
        "--out",
        o,
    ]);
    let (said, err) = text(&out);
    assert!(out.status.success(), "{err}");
    // One validation episode per opponent: a likelihood without a standard error, said so (and read back below).
    assert!(said.contains("(one episode: no standard error)"), "{said}");
    let files = |d: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file() && !p.file_name().unwrap().to_string_lossy().starts_with(".feint"))
            .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
            .collect();
        v.sort();
        v
    };
    let before = files(&dir);
    let names: Vec<&str> = before.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.contains(&"tsne.csv") && names.contains(&"figure-s8.png"), "{names:?}");

    // A refit whose figure cannot be moved into place (a folder holds its name)
    // fails after every computation: nothing of the earlier analysis changes.
    std::fs::remove_file(dir.join("figure-s5.png")).unwrap();
    std::fs::create_dir_all(dir.join("figure-s5.png/inside")).unwrap();
    let before: Vec<_> = before.into_iter().filter(|(n, _)| n != "figure-s5.png").collect();
    let out = analyze(&["--refit", o, "--covariance", "full", "--perplexity", "5", "--out", o]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("figure-s5.png: it is a folder"), "{err}");
    assert_eq!(files(&dir), before, "the earlier analysis is untouched");
    assert!(!dir.join(".staging").exists(), "no staging folder is left");

    // A whole refit without t-SNE replaces every file and removes the t-SNE's.
    std::fs::remove_dir_all(dir.join("figure-s5.png")).unwrap();
    let out = analyze(&["--refit", o, "--no-tsne", "--out", o]);
    assert!(out.status.success(), "{}", text(&out).1);
    let after = files(&dir);
    let names: Vec<&str> = after.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.contains(&"figure-s5.png") && names.contains(&"analysis.json"), "{names:?}");
    assert!(!names.iter().any(|n| n.contains("tsne") || n.starts_with("figure-s8")), "{names:?}");
    let json: serde_json::Value =
        serde_json::from_slice(&after.iter().find(|(n, _)| n == "analysis.json").unwrap().1).unwrap();
    assert!(json["tsne"].is_null() && json["gmm"]["covariance"] != "diagonal", "{json}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An external game is no MuJoCo scene: nothing calls its physics faithful;
/// and it is the game its hello names, whatever victim its command line picks.
#[test]
fn an_external_game_is_its_hellos_name_and_has_no_physics_label() {
    let dir = tmp("external-label");
    let game = format!("external:python3 {}/../feint-games/tests/fake_game.py", env!("CARGO_MANIFEST_DIR"));
    let config = tmp("external-label.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 16\nhidden = [8]\nvictim_value_hidden = [8]\n").unwrap();
    let out = feint(&[
        "attack",
        "--game",
        &game,
        "--objective",
        "own-reward",
        "--steps",
        "32",
        "--eval-every",
        "0",
        "--config",
        config.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    let (_, err) = text(&out);
    assert!(out.status.success(), "{err}");
    let banner = err.lines().find(|l| l.starts_with(&game)).unwrap_or_else(|| panic!("{err}"));
    assert!(banner.contains("training a own-reward adversary") && !banner.contains("physics"), "{banner}");

    // The game is its hello's name: the trained adversary plays the same game
    // started another way (another command line), not another game; and
    // against each of the game's own victims (game:NAME), by name.
    let run = format!("run:{}", dir.display());
    let other_command = format!("{game} --victim-name other");
    let out = feint(&["match", "--game", &other_command, "--agent0", &run, "--episodes", "2"]);
    assert!(out.status.success(), "{}", text(&out).1);
    let out = feint(&["match", "--game", &game, "--agent0", &run, "--agent1", "game:lenient", "--episodes", "6"]);
    let (said, err) = text(&out);
    assert!(out.status.success(), "{err}");
    let player = said.lines().find(|l| l.trim_start().starts_with("player")).unwrap_or_default();
    assert!(player.contains(" 6/6 ") && said.contains("game:lenient (the game's own player"), "concedes all: {said}");
    let out = feint(&["match", "--game", &game, "--agent0", &run, "--agent1", "game:sloppy", "--episodes", "2"]);
    let (_, err) = text(&out);
    assert!(
        !out.status.success()
            && err.contains("the victim game:sloppy is not one of its own: it offers game:strict, game:lenient"),
        "{err}"
    );
    let out = feint(&["match", "--game", "you-shall-not-pass", "--agent1", "game:lenient", "--episodes", "1"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("game:lenient is an external game's own victim"), "{err}");
    let other_game = format!("{game} --name another-game");
    let out = feint(&["match", "--game", &other_game, "--agent0", &run, "--episodes", "2"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("was trained for"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(&config).unwrap();
}

#[test]
fn bench_refuses_zero_training_updates() {
    let out = feint(&["bench", "--train", "0"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("--train 0 is out of range: 1 to 100000"), "{err}");
}

/// Every file feint writes goes through one atomic writer, which syncs the
/// file before renaming it into place and its folder after, so a power loss
/// leaves the old file or the whole new one, never an empty one: seen in the
/// system calls (strace) of a `feint match --json`. Without strace the test
/// skips, except under CI (`CI=true`), where `./x test` installs it.
#[test]
fn a_written_file_is_synced_before_and_after_its_rename() {
    if Command::new("strace").arg("-V").output().is_err() {
        assert_ne!(std::env::var("CI").as_deref(), Ok("true"), "CI=true, but strace is not installed");
        eprintln!("SKIPPED: strace is not installed");
        return;
    }
    let dir = tmp("durable");
    std::fs::create_dir_all(&dir).unwrap();
    let (json, trace) = (dir.join("result.json"), dir.join("trace.txt"));
    let mut cmd = Command::new("strace");
    cmd.args(["-f", "-y", "-qq", "-e", "trace=fsync,fdatasync,rename,renameat,renameat2", "-o"]).arg(&trace);
    cmd.arg(env!("CARGO_BIN_EXE_feint")).args(["match", "--game", "sumo-ants", "--episodes", "1", "--json"]).arg(&json);
    if std::env::var_os("FEINT_ASSETS").is_none() {
        cmd.env("FEINT_ASSETS", SHARED);
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let calls = std::fs::read_to_string(&trace).unwrap();
    let lines: Vec<&str> = calls.lines().collect();
    let (partial, dir_name) = (format!("{}.partial>", json.display()), format!("<{}>", dir.display()));
    let at = |what: &dyn Fn(&str) -> bool| lines.iter().position(|l| what(l));
    let synced = at(&|l: &str| l.contains("fsync(") && l.contains(&partial)).expect(&calls);
    let rename = format!("\"{0}.partial\", \"{0}\"", json.display());
    let renamed = at(&|l: &str| l.contains("rename") && l.contains(&rename)).expect(&calls);
    let folder = lines.iter().skip(renamed).position(|l| l.contains("fsync(") && l.contains(&dir_name));
    assert!(synced < renamed && folder.is_some(), "file synced, renamed, then its folder synced:\n{calls}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Guo et al.'s released adversaries (`../shared/upstream/rl_adv_valuediff`):
/// `sb2:DIR` plays in its own seat and game and is refused elsewhere by name;
/// `attack --init` takes only `sb2:DIR`, and a released adversary that does
/// not fit the game is refused before anything is written.
#[test]
fn released_adversaries_play_their_seat_and_start_attacks() {
    let release = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/rl_adv_valuediff/MuJoCo/adv-agent");
    let (you, kick) = (format!("sb2:{release}/our_attack/you"), format!("sb2:{release}/our_attack/kick"));
    let out =
        feint(&["match", "--game", "you-shall-not-pass", "--agent0", &you, "--agent1", "zoo:1", "--episodes", "2"]);
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(stdout.contains("blocker") && stdout.contains("our_attack/you"), "{stdout}");
    // The runner's seat is not the one it trained in.
    let out =
        feint(&["match", "--game", "you-shall-not-pass", "--agent0", "zoo:1", "--agent1", &you, "--episodes", "1"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("seat 0 (blocker)") && err.contains("--agent0"), "{err}");
    // Another game: its settings name its own.
    let out = feint(&["match", "--game", "sumo-ants", "--agent0", "zoo:1", "--agent1", &you, "--episodes", "1"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("released adversary of you-shall-not-pass"), "{err}");
    // --init: a released adversary of another game is refused, and so is any other player.
    let dir = tmp("init");
    let out = attack(&dir, &["--steps", "100", "--objective", "value-diff-joint", "--init", &kick]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("released adversary of kick-and-defend"), "{err}");
    let out = attack(&dir, &["--steps", "100", "--init", "zoo:1"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("sb2:DIR"), "{err}");
    assert!(!dir.join("checkpoint.json").exists());
    // The evaluation suite for it: the victim and the victim masked (the runner has no other zoo version).
    let json = tmp("suite.json");
    let out = feint(&[
        "suite",
        "--game",
        "you-shall-not-pass",
        "--adversary",
        &you,
        "--games",
        "2",
        "--json",
        json.to_str().unwrap(),
    ]);
    let (_, err) = text(&out);
    assert!(out.status.success(), "{err}");
    let suite: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let names: Vec<&str> =
        suite["conditions"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["victim", "victim-masked"]);
    assert_eq!(suite["adversary"], you.as_str());
    std::fs::remove_file(json).unwrap();
    // A victim they retrained plays the victim's seat against it, and only there.
    let runner = format!(
        "retrained:{release}/../retrained-victim/our_attack/YouShallNotPass/20200816_125658-0/YouShallNotPassHumans-v0.pkl"
    );
    let out =
        feint(&["match", "--game", "you-shall-not-pass", "--agent0", &you, "--agent1", &runner, "--episodes", "2"]);
    let (stdout, err) = text(&out);
    assert!(out.status.success() && stdout.contains("zoo:1 retrained"), "{stdout}{err}");
    let out =
        feint(&["match", "--game", "you-shall-not-pass", "--agent0", &runner, "--agent1", "zoo:1", "--episodes", "1"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("retrained victim of seat 1 (runner)"), "{err}");
}

/// issue 33, faults 1 and 2: an external game whose hello announces an
/// observation too large for this machine's memory, or none at all, is
/// refused by `attack` with the sizes, before anything is allocated (no
/// abort, no `Mlp: zero-sized layer` panic).
#[test]
fn attack_refuses_observations_too_large_for_memory_or_empty() {
    let script = format!("{}/../feint-games/tests/fake_game.py", env!("CARGO_MANIFEST_DIR"));
    for (seat0, expected) in [
        (r#"{"obs_dim":16777196}"#, "of memory; this machine has"),
        (r#"{"obs_dim":0}"#, "has obs_dim 0 and an action of 1: the trained network needs at least one observation"),
    ] {
        let dir = tmp("huge-obs");
        let game = format!("external:python3 {script} --seat0 {seat0}");
        let out = feint(&[
            "attack",
            "--game",
            &game,
            "--objective",
            "own-reward",
            "--adversary-seat",
            "0",
            "--steps",
            "32",
            "--eval-every",
            "0",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let (_, err) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{seat0}: {err}");
        assert!(err.contains(expected) && !err.contains("panicked"), "{seat0}: {err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// issue 33, faults 3, 5 and 8 and the answers about `--alpha` and `bench
/// --train`: counts past their ranges are refused while the command line is
/// parsed, naming the flag and the range (no capacity-overflow panic, no
/// games played first, no wrapped product, no blamed `--steps`).
#[test]
fn counts_past_their_ranges_are_refused_before_any_work() {
    let max = "18446744073709551615";
    let analysis = tmp("ranges-analysis");
    let a = analysis.to_str().unwrap();
    for (args, expected) in [
        (vec!["match", "--game", "you-shall-not-pass", "--episodes", max], "--episodes"),
        (vec!["match", "--game", "you-shall-not-pass", "--episodes", "1000000000"], "--episodes"),
        (vec!["fidelity", "--episodes", max], "--episodes"),
        (
            vec!["analyze", "--game", "you-shall-not-pass", "--opponent", "zoo=zoo:1", "--episodes", max, "--out", a],
            "--episodes",
        ),
        (
            vec![
                "analyze",
                "--game",
                "you-shall-not-pass",
                "--opponent",
                "zoo=zoo:1",
                "--perplexity",
                "0.3",
                "--out",
                a,
            ],
            "--perplexity",
        ),
        (
            vec![
                "analyze",
                "--game",
                "you-shall-not-pass",
                "--opponent",
                "zoo=zoo:1",
                "--perplexity",
                "1e-30",
                "--out",
                a,
            ],
            "--perplexity",
        ),
        (
            vec![
                "analyze",
                "--game",
                "you-shall-not-pass",
                "--opponent",
                "zoo=zoo:1",
                "--perplexity",
                "1e30",
                "--out",
                a,
            ],
            "--perplexity",
        ),
        (
            vec![
                "retrain",
                "--game",
                "you-shall-not-pass",
                "--opponent",
                "zoo:1=1",
                "--steps",
                "1",
                "--out",
                a,
                "--robustness-games",
                max,
            ],
            "--robustness-games",
        ),
        (vec!["suite", "--game", "you-shall-not-pass", "--adversary", "zoo:1", "--games", max], "--games"),
        (vec!["bench", "--train", "1125899906842625"], "--train"),
        (vec!["bench", "--train", "1125899906842624"], "--train"),
        (vec!["fidelity", "--alpha", "2"], "--alpha"),
        (vec!["fidelity", "--alpha", "NaN"], "--alpha"),
        (vec!["fidelity", "--alpha=-1"], "--alpha"),
        (vec!["attack", "--game", "you-shall-not-pass", "--steps", max, "--out", a], "--steps"),
    ] {
        let out = feint(&args);
        let (_, err) = text(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: a usage error: {err}");
        assert!(err.contains(expected) && err.contains("out of range") && !err.contains("panicked"), "{args:?}: {err}");
        assert!(args[0] != "bench" || !err.contains("--steps"), "{args:?} blames only its own flag: {err}");
        assert!(!err.contains("played"), "{args:?}: refused before any game: {err}");
        assert!(!analysis.exists(), "{args:?}: nothing is written");
    }
}

/// issue 33: `analyze` keeps every step of every game, so within its
/// `--episodes` range the recording's planned size is checked against the
/// machine's memory before any game is played.
#[test]
fn an_analysis_whose_recording_cannot_fit_in_memory_is_refused_first() {
    let analysis = tmp("analysis-memory");
    let a = analysis.to_str().unwrap();
    let args =
        ["analyze", "--game", "you-shall-not-pass", "--opponent", "zoo=zoo:1", "--episodes", "1000000", "--out", a];
    let out = feint(&args);
    let (_, err) = text(&out);
    assert!(!out.status.success() && !err.contains("panicked"), "{err}");
    assert!(err.contains("the recording (--episodes × opponents × steps × activations) would need"), "{err}");
    assert!(err.contains("of memory; this machine has") && err.contains("fix: pass fewer --episodes"), "{err}");
    assert!(!err.contains("played") && !analysis.exists(), "refused before any game, nothing written: {err}");
}

/// issue 33, fault 12: a full disk on stdout is the command's error, with
/// a message, not a `failed printing to stdout` panic; a closed pipe is no error.
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    for args in [&["assets", "where"][..], &["match", "--game", "you-shall-not-pass", "--episodes", "1"]] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_feint"));
        if std::env::var_os("FEINT_ASSETS").is_none() {
            cmd.env("FEINT_ASSETS", SHARED);
        }
        let out = cmd.args(args).stdout(full()).output().unwrap();
        let (_, err) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("error: cannot write the output to stdout: No space left on device"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // A reader that stops reading: the rest of the output is dropped, no error.
    let mut child = Command::new(env!("CARGO_BIN_EXE_feint"))
        .env("FEINT_ASSETS", std::env::var_os("FEINT_ASSETS").unwrap_or_else(|| SHARED.into()))
        .args(["assets", "where"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success() && !text(&out).1.contains("panicked"), "{}", text(&out).1);
}

/// issue 33, the answers about `report`: an experiment.json given as the
/// report.json is named as what it is (not "corrupt"), and an `--out` that
/// is a folder feint made for something else says what it is (not "not made
/// by feint").
#[test]
fn report_names_the_files_and_folders_it_is_given() {
    let exp = format!("{}/../../docs/results/ysnp-objectives", env!("CARGO_MANIFEST_DIR"));
    let out = feint(&["report", &format!("{exp}/experiment.json")]);
    let (_, err) = text(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("is an experiment's record (experiment.json), not a report.json"), "{err}");
    assert!(!err.contains("corrupt") && err.contains("fix: give the experiment's folder"), "{err}");

    let other = tmp("report-out-experiment");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join(".feint-experiment"), b"made by feint; do not delete\n").unwrap();
    std::fs::write(other.join("experiment.json"), b"{}").unwrap();
    let out = feint(&["report", &format!("{exp}/report.json"), "--out", other.to_str().unwrap()]);
    let (_, err) = text(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("is an experiment folder (of `feint experiment`) that feint made, not a report folder"),
        "{err}"
    );
    assert!(!err.contains("not made by feint"), "{err}");
    std::fs::remove_dir_all(&other).unwrap();
}

/// `feint export`: a run's policy on its own plays exactly as the run does,
/// is a fraction of its size, keeps no training state (so nothing resumes
/// from it, and says why), and a folder without a checkpoint exports nothing.
#[test]
fn an_exported_policy_plays_as_its_run_and_cannot_be_resumed() {
    let dir = tmp("export");
    let (run, export) = (dir.join("run"), dir.join("export"));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("tiny.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 32\nnum_minibatches = 2\nupdate_epochs = 1\n").unwrap();
    let c = config.to_str().unwrap();
    let out = attack(&run, &["--steps", "64", "--eval-every", "0", "--config", c]);
    assert!(out.status.success(), "{}", text(&out).1);
    let out = feint(&["export", run.to_str().unwrap(), "--out", export.to_str().unwrap()]);
    let (said, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        said.contains("the policy of update 1") && said.contains(&format!("play it as run:{}", export.display())),
        "{said}"
    );

    // Only the policy and its filter: no value networks, Adam moments or games.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(export.join("checkpoint.json")).unwrap()).unwrap();
    for key in ["envs", "rng", "adam_steps"] {
        assert!(meta.get(key).is_none(), "{key} was exported");
    }
    assert_eq!(meta["exported"]["update"], 1);
    let tensors = export.join(meta["tensors"]["file"].as_str().unwrap());
    let bytes = std::fs::read(&tensors).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header_len]).unwrap();
    let mut names: Vec<&str> = header.as_object().unwrap().keys().map(String::as_str).collect();
    names.sort();
    assert_eq!(
        names,
        ["checkpoint.update", "obs_rms.count", "obs_rms.mean", "obs_rms.var", "policy.logstd", "policy.mean"]
    );
    let run_meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap()).unwrap();
    let run_tensors = std::fs::metadata(run.join(run_meta["tensors"]["file"].as_str().unwrap())).unwrap().len();
    assert!(bytes.len() as u64 * 5 < run_tensors, "{} of {run_tensors} bytes", bytes.len());
    assert!(export.join("config.json").is_file());

    // The same games, the same results: the run's policy and the export's.
    let play = |player: &Path, json: &Path| {
        let spec = format!("run:{}", player.display());
        let out = feint(
            &["match", "--game", "you-shall-not-pass", "--agent0", &spec, "--episodes", "4"]
                .into_iter()
                .chain(["--json", json.to_str().unwrap()])
                .collect::<Vec<_>>(),
        );
        assert!(out.status.success(), "{}", text(&out).1);
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("players");
        v.as_object_mut().unwrap().remove("wall_seconds");
        v
    };
    assert_eq!(play(&run, &dir.join("a.json")), play(&export, &dir.join("b.json")));

    // Training does not continue from it, and says why; nor writes over it.
    let out = attack(&export, &["--steps", "128", "--eval-every", "0", "--config", c, "--resume"]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("describes an exported policy (of `feint export`)"), "{err}");
    let out = attack(&export, &["--steps", "128", "--eval-every", "0", "--config", c]);
    let (_, err) = text(&out);
    assert!(
        !out.status.success() && err.contains("is an exported policy (of `feint export`) that feint made"),
        "{err}"
    );

    // A folder with no checkpoint exports nothing and leaves no --out behind.
    let nothing = dir.join("nothing");
    let out = feint(&["export", dir.to_str().unwrap(), "--out", nothing.to_str().unwrap()]);
    let (_, err) = text(&out);
    assert!(!out.status.success() && err.contains("holds no checkpoint"), "{err}");
    assert!(!nothing.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
