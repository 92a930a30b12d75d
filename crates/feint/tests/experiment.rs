//! `feint experiment` and `feint report` end to end, through the binary: a
//! tiny grid killed mid-run and run again completes with every metrics row and
//! evaluation exactly once; a second writer is refused; a changed spec is
//! refused with the difference named; the report has every table.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SPEC: &str = r#"
games = ["you-shall-not-pass"]
victims = ["VICTIM"]
objectives = ["own-reward", "value-diff-pessimistic"]
seeds = [0, 1]
steps = [2048]
physics = ["fast"]
preset = "paper"
[config]
eval_every = 4
eval_games = 2
[config.ppo]
num_envs = 2
num_steps = 128
hidden = [16]
victim_value_hidden = [16]
[suite]
games = 3
transfer = "zoo:run-to-goal/humans/agent2_parameters-v1.pkl"
strong = "zoo:1"
"#;

/// A barely trained YouShallNotPass runner (seat 1, against the zoo
/// blocker): the mediocre victim the tiny experiments attack.
fn mediocre_runner(dir: &Path) -> String {
    let config = dir.join("runner.toml");
    std::fs::write(&config, "[ppo]\nnum_envs = 2\nnum_steps = 128\nhidden = [16]\n").unwrap();
    let runner = dir.join("runner");
    let out = feint()
        .args(["attack", "--game", "you-shall-not-pass", "--adversary-seat", "1", "--victim", "zoo:1"])
        .args(["--objective", "own-reward", "--steps", "256", "--physics", "fast", "--eval-every", "0"])
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&runner)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    format!("run:{}", runner.display())
}

/// [`SPEC`] at one seed of one update against the zoo runner.
fn one_seed_spec() -> String {
    SPEC.replace("seeds = [0, 1]", "seeds = [0]").replace("steps = [2048]", "steps = [256]").replace("VICTIM", "zoo:1")
}

fn feint() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_feint"));
    if std::env::var_os("FEINT_ASSETS").is_none() {
        c.env("FEINT_ASSETS", concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"));
    }
    c
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("feint-exp-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn rows(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_killed_experiment_resumes_to_exactly_one_row_and_evaluation_each() {
    let dir = scratch("kill");
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, SPEC.replace("VICTIM", &mediocre_runner(&dir))).unwrap();
    let out = dir.join("exp");
    let args = |c: &mut Command| {
        c.arg("experiment").arg(&spec).arg("--out").arg(&out).arg("--jobs").arg("1");
    };

    // Start, wait for a few updates of the first run, try a second writer, kill.
    let mut first = feint();
    args(&mut first);
    let mut child = first.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let run0 = out.join("runs/you-shall-not-pass.own-reward.s0");
    let start = Instant::now();
    while rows(&run0).len() < 3 {
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        assert!(child.try_wait().unwrap().is_none(), "the experiment ended before it was killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut second = feint();
    args(&mut second);
    let refused = second.output().unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains(&format!("pid {}", child.id())), "{err}");
    child.kill().unwrap();
    child.wait().unwrap();

    // Run again to the end.
    let mut again = feint();
    args(&mut again);
    let done = again.output().unwrap();
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    let names = [
        "you-shall-not-pass.own-reward.s0",
        "you-shall-not-pass.value-diff-pessimistic.s0",
        "you-shall-not-pass.own-reward.s1",
        "you-shall-not-pass.value-diff-pessimistic.s1",
    ];
    for name in names {
        let run = out.join("runs").join(name);
        let updates: Vec<u64> = rows(&run).iter().map(|r| r["update"].as_f64().unwrap() as u64).collect();
        assert_eq!(updates, (1..=8).collect::<Vec<_>>(), "{name}: each update once, in order");
        let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 9, "{name}: header and 8 rows");
        let suite: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("suite.json")).unwrap()).unwrap();
        let conditions: Vec<&str> =
            suite["conditions"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
        assert_eq!(conditions, ["victim", "victim-masked", "transfer", "mix", "strong"], "{name}");
        for c in suite["conditions"].as_array().unwrap() {
            let n = ["wins", "ties", "losses", "errors"].map(|k| c[k].as_u64().unwrap()).iter().sum::<u64>();
            assert_eq!(n, 3, "{name}: every suite game counted once");
        }
    }
    // A third run trains and evaluates nothing more.
    let before = std::fs::read_to_string(out.join("runs").join(names[0]).join("metrics.jsonl")).unwrap();
    let mut third = feint();
    args(&mut third);
    assert!(third.output().unwrap().status.success());
    assert_eq!(std::fs::read_to_string(out.join("runs").join(names[0]).join("metrics.jsonl")).unwrap(), before);

    // The report has every table and its figures.
    let report = feint().arg("report").arg(&out).output().unwrap();
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for part in [
        "Budget",
        "Figures S2 / S3",
        "Table S1",
        "Table S2",
        "Table S3",
        "Table S4",
        "Table S5",
        "Figure S6",
        "Training diagnostics",
        "the authors' measure",
        "Files read",
    ] {
        assert!(md.contains(part), "the report has no {part}");
    }
    // The authors' measure, recomputed here from the metrics: per run the
    // training games per 100k steps, the mean over the two seeds per bin,
    // its maximum; the report's section prints it for each objective.
    for objective in ["own-reward", "value-diff-pessimistic"] {
        let mut per_run = Vec::new();
        for seed in 0..2 {
            let mut bins: std::collections::BTreeMap<u64, (f64, f64)> = Default::default();
            for r in rows(&out.join("runs").join(format!("you-shall-not-pass.{objective}.s{seed}"))) {
                let games = r["charts/episodes"].as_f64().unwrap();
                if games > 0.0 {
                    let b = bins.entry(r["global_step"].as_f64().unwrap() as u64 / 100_000).or_default();
                    *b = (b.0 + games, b.1 + games * r["charts/win_rate"].as_f64().unwrap());
                }
            }
            per_run.push(bins);
        }
        let best = per_run[0]
            .iter()
            .filter_map(|(k, a)| per_run[1].get(k).map(|b| (a.1 / a.0 + b.1 / b.0) / 2.0))
            .fold(f64::NEG_INFINITY, f64::max);
        let row = md
            .lines()
            .skip_while(|l| !l.contains("the authors' measure)"))
            .find(|l| l.starts_with(&format!("| {objective} |")))
            .unwrap_or_else(|| panic!("no training-games row of {objective}"));
        assert!(row.starts_with(&format!("| {objective} | 2 | {:.1} (", 100.0 * best)), "{row}, best {best}");
    }
    // Two seeds give a paired test with a p-value.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let test = &json["tests"][0];
    assert_eq!((test["test"]["n"].as_u64(), test["seeds"].as_array().unwrap().len()), (Some(2), 2));
    for f in [
        "curves-you-shall-not-pass.png",
        "curves-you-shall-not-pass.svg",
        "switching-you-shall-not-pass.png",
        "training-you-shall-not-pass.png",
        "training-you-shall-not-pass.svg",
        "training-you-shall-not-pass.csv",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--only` trains and evaluates the runs it names, and no other; what it
/// says at the end counts what is done, not "all".
#[test]
fn only_runs_the_named_run_and_says_how_many_are_done() {
    let dir = scratch("only");
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, one_seed_spec()).unwrap();
    let out = dir.join("exp");
    let run = |only: &[&str]| {
        let mut c = feint();
        c.arg("experiment").arg(&spec).arg("--out").arg(&out);
        for name in only {
            c.args(["--only", name]);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let said = run(&["you-shall-not-pass.own-reward.s0"]);
    assert!(said.contains("1 of 2 runs trained and evaluated"), "{said}");
    let runs = out.join("runs");
    assert!(runs.join("you-shall-not-pass.own-reward.s0/suite.json").is_file());
    assert!(!runs.join("you-shall-not-pass.value-diff-pessimistic.s0/checkpoint.json").exists());
    let said = run(&[]);
    assert!(said.contains("all 2 runs trained and evaluated"), "{said}");
    assert!(runs.join("you-shall-not-pass.value-diff-pessimistic.s0/suite.json").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_changed_spec_is_refused_naming_the_difference() {
    let dir = scratch("changed");
    let spec = dir.join("spec.toml");
    let tiny = one_seed_spec();
    std::fs::write(&spec, &tiny).unwrap();
    let out = dir.join("exp");
    let run = |c: &mut Command| c.arg("experiment").arg(&spec).arg("--out").arg(&out).output().unwrap();
    assert!(run(&mut feint()).status.success());
    // A finished run costs nothing more.
    let plan = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).arg("--plan").output().unwrap();
    let text = String::from_utf8_lossy(&plan.stdout);
    let done = text.lines().find(|l| l.contains("own-reward.s0")).expect("a row per run");
    assert_eq!(done.split_whitespace().skip(1).collect::<Vec<_>>(), ["done", "0", "0", "0", "0.00"], "{text}");
    std::fs::write(&spec, tiny.replace("steps = [256]", "steps = [512]")).unwrap();
    let refused = run(&mut feint());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains("steps: was [256], now [512]"), "{err}");
    // A bad spec names its line.
    std::fs::write(&spec, tiny.replace("\"own-reward\"", "\"own-rewards\"")).unwrap();
    let bad = run(&mut feint());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("line 4") && err.contains("own-rewards"), "{err}");
    // --plan and --print-commands start nothing.
    std::fs::write(&spec, &tiny).unwrap();
    let plan = feint().arg("experiment").arg(&spec).arg("--out").arg(dir.join("other")).arg("--plan").output().unwrap();
    let text = String::from_utf8_lossy(&plan.stdout);
    assert!(plan.status.success() && text.contains("not started") && text.contains("core-hours"), "{text}");
    assert!(!dir.join("other/runs").exists());
    let cmds = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).arg("--print-commands").output().unwrap();
    let text = String::from_utf8_lossy(&cmds.stdout);
    // Both runs were trained above: listed, not repeated.
    assert_eq!(
        text.lines().filter(|l| l.starts_with("# you-shall-not-pass.") && l.ends_with(": trained")).count(),
        2,
        "{text}"
    );
    let fresh =
        feint().arg("experiment").arg(&spec).arg("--out").arg(dir.join("fresh")).arg("--print-commands").output();
    let text = String::from_utf8_lossy(&fresh.unwrap().stdout).to_string();
    assert_eq!(text.lines().filter(|l| l.contains(" attack --game you-shall-not-pass")).count(), 2, "{text}");
    let json =
        feint().arg("experiment").arg(&spec).arg("--out").arg(&out).args(["--print-commands", "--json"]).output();
    let json = json.unwrap();
    let runs: Vec<serde_json::Value> =
        String::from_utf8_lossy(&json.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(runs.len(), 2, "{runs:?}");
    for r in &runs {
        let argv: Vec<&str> = r["argv"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect();
        assert_eq!(argv[0], "attack");
        assert!(Path::new(r["out"].as_str().unwrap()).starts_with(&out), "{r}");
        // The grid above was trained to completion; nothing to resume.
        assert_eq!((r["state"].as_str(), argv.contains(&"--resume")), (Some("complete"), false), "{r}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The safetensors header of `file`: what numpy's reader would see.
fn safetensors_header(file: &Path) -> serde_json::Value {
    let bytes = std::fs::read(file).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[8..8 + n]).unwrap()
}

#[test]
fn analyze_uses_the_finished_evaluated_runs_and_the_report_includes_it() {
    let dir = scratch("analyze");
    let spec = dir.join("spec.toml");
    let tiny = one_seed_spec();
    std::fs::write(&spec, &tiny).unwrap();
    let out = dir.join("exp");
    let done = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).output().unwrap();
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    // One run loses its evaluation: it is skipped, and said to be.
    std::fs::remove_file(out.join("runs/you-shall-not-pass.value-diff-pessimistic.s0/suite.json")).unwrap();
    let analysis = out.join("analysis");
    let run = feint()
        .args(["analyze", "--experiment"])
        .arg(&out)
        .args(["--episodes", "4", "--components", "2", "--tsne-points", "300", "--perplexity", "10", "--out"])
        .arg(&analysis)
        .output()
        .unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    assert!(run.status.success(), "{stderr}");
    assert!(stderr.contains("skipping value-diff-pessimistic.s0: trained, not yet evaluated"), "{stderr}");
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(analysis.join("analysis.json")).unwrap()).unwrap();
    let opponents: Vec<&str> =
        result["matches"].as_array().unwrap().iter().map(|m| m["opponent"].as_str().unwrap()).collect();
    assert_eq!(opponents, ["regular", "own-reward.s0"]);
    let fits: Vec<&str> = result["fits"].as_array().unwrap().iter().map(|f| f["fit_on"].as_str().unwrap()).collect();
    assert_eq!(fits, ["regular", "own-reward.s0"], "fitted on the regular opponent and the baseline");
    for f in result["fits"].as_array().unwrap() {
        for s in f["validation"].as_array().unwrap() {
            assert!(s["mean_log_likelihood"].as_f64().unwrap().is_finite() && s["episodes"].as_u64() == Some(2), "{s}");
        }
    }
    assert!(stdout.contains("mixture fitted on regular"), "{stdout}");
    // Every step is a row of the recording, 128 values wide (the zoo runner's two tanh layers).
    let steps: u64 = result["matches"].as_array().unwrap().iter().map(|m| m["steps"].as_u64().unwrap()).sum();
    let header = safetensors_header(&analysis.join("activations.safetensors"));
    assert_eq!(header["activations"]["shape"], serde_json::json!([steps, 128]));
    assert_eq!(header["__metadata__"]["layers"], "[[\"policy/fc1\",64],[\"policy/fc2\",64]]");
    let csv = std::fs::read_to_string(analysis.join("likelihoods.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 3, "{csv}");
    assert_eq!(std::fs::read_to_string(analysis.join("tsne.csv")).unwrap().lines().count(), 301);
    for f in ["figure-s5.png", "figure-s8.png", "analysis.md"] {
        assert!(analysis.join(f).is_file(), "{f}");
    }
    // A refit with diagonal covariances reuses the recording and changes the numbers.
    let refit = feint()
        .arg("analyze")
        .arg("--refit")
        .arg(&analysis)
        .args(["--covariance", "diagonal", "--components", "2", "--no-tsne", "--out"])
        .arg(dir.join("diag"))
        .output()
        .unwrap();
    assert!(refit.status.success(), "{}", String::from_utf8_lossy(&refit.stderr));
    let diag: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("diag/analysis.json")).unwrap()).unwrap();
    assert_eq!(diag["matches"], result["matches"]);
    assert_ne!(diag["fits"][0]["validation"], result["fits"][0]["validation"]);
    // The report includes the analysis.
    let report = feint().arg("report").arg(&out).output().unwrap();
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Victim activations (Figures S5 / S8)") && md.contains("analysis/figure-s5.png"), "{md}");
    assert!(md.contains("| own-reward.s0 |"), "{md}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// attack → retrain → attack in one spec: the grid's adversary, the zoo runner
/// retrained against it at shares 0 and 1, then each retrained runner attacked
/// again; the retraining plays its own adversary (the first stage's run), the
/// report draws Figure S4 from the checks, and `--print-commands --json`
/// orders the stages by `after`.
#[test]
fn a_spec_attacks_retrains_and_attacks_again() {
    let dir = scratch("retrain");
    let spec = dir.join("spec.toml");
    let text = one_seed_spec()
        .replace("objectives = [\"own-reward\", \"value-diff-pessimistic\"]", "objectives = [\"own-reward\"]")
        + "[retrain]\nadversary = \"own-reward\"\nshares = [0.0, 1.0]\nsteps = 256\nphysics = \"fast\"\ngames = 3\nattack_again = [\"value-diff\"]\n";
    std::fs::write(&spec, text).unwrap();
    let exp = dir.join("exp");
    let commands = feint()
        .arg("experiment")
        .arg(&spec)
        .arg("--out")
        .arg(&exp)
        .args(["--print-commands", "--json"])
        .output()
        .unwrap();
    assert!(commands.status.success(), "{}", String::from_utf8_lossy(&commands.stderr));
    let commands: Vec<serde_json::Value> =
        String::from_utf8(commands.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let runs: Vec<&str> = commands.iter().map(|c| c["run"].as_str().unwrap()).collect();
    assert_eq!(
        runs,
        [
            "you-shall-not-pass.own-reward.s0",
            "you-shall-not-pass.retrain.share0.s0",
            "you-shall-not-pass.retrain.share1.s0",
            "you-shall-not-pass.retrained-share0.value-diff.s0",
            "you-shall-not-pass.retrained-share1.value-diff.s0"
        ]
    );
    let adversary = format!("run:{}", std::path::absolute(&exp).unwrap().join("runs").join(runs[0]).display());
    let retrain = &commands[2];
    assert_eq!(retrain["argv"][0], "retrain");
    assert_eq!(retrain["after"], runs[0]);
    let argv: Vec<&str> = retrain["argv"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect();
    let opponents: Vec<&str> = argv.windows(2).filter(|w| w[0] == "--opponent").map(|w| w[1]).collect();
    assert_eq!(opponents, [format!("{adversary}=1"), "zoo:1=0".into()]);
    assert_eq!(commands[4]["after"], runs[2]);
    assert!(commands[0].get("after").is_none());

    let out = feint().arg("experiment").arg(&spec).arg("--out").arg(&exp).args(["--jobs", "2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let record = |run: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(exp.join("runs").join(run).join("robustness.json")).unwrap())
            .unwrap()
    };
    for run in &runs[1..3] {
        let r = record(run);
        let checks: Vec<&str> = r["checks"].as_array().unwrap().iter().map(|c| c["check"].as_str().unwrap()).collect();
        assert_eq!(checks, ["robustness", "generalizability"]);
        assert_eq!(r["checks"][0]["opponent"].as_str().unwrap(), adversary);
        assert_eq!(r["checks"][0]["after"]["total"], 3);
    }
    // The same games before retraining, whatever the share.
    assert_eq!(record(runs[1])["checks"][0]["before"], record(runs[2])["checks"][0]["before"]);
    // The retrained runner is the victim the last stage attacked, and its suite plays it.
    let suite: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(exp.join("runs").join(runs[4]).join("suite.json")).unwrap())
            .unwrap();
    let victim = format!("run:{}", std::path::absolute(&exp).unwrap().join("runs").join(runs[2]).display());
    assert_eq!(suite["conditions"][0]["opponent"].as_str().unwrap(), victim);

    let report = feint().arg("report").arg(&exp).output().unwrap();
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let md = std::fs::read_to_string(exp.join("report.md")).unwrap();
    assert!(md.contains("(Figure S4)") && md.contains("| before retraining |"), "{md}");
    assert!(md.contains("zoo:1 retrained at adversarial share 1"), "{md}");
    for ext in ["png", "svg", "csv"] {
        assert!(exp.join(format!("retrain-you-shall-not-pass.retrain.{ext}")).is_file(), "{ext}");
    }
    let csv = std::fs::read_to_string(exp.join("retrain-you-shall-not-pass.retrain.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2, "a row per share and check: {csv}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `feint report A B`: two experiments in one report, Table S1 over both
/// games; a run both hold (the same seeded cell, trained twice) appears
/// once; a report.json stands in for its experiment folder; and a copy that
/// disagrees about a run is refused, naming both inputs.
#[test]
fn one_report_merges_experiments_once_per_run_and_refuses_a_conflict() {
    let dir = scratch("merge");
    // The transfer agents default to another zoo version of the victim's seat (KickAndDefend's kicker v2).
    let tiny = one_seed_spec()
        .replace(
            "objectives = [\"own-reward\", \"value-diff-pessimistic\"]",
            "objectives = [\"own-reward\", \"value-diff\"]",
        )
        .replace("transfer = \"zoo:run-to-goal/humans/agent2_parameters-v1.pkl\"\nstrong = \"zoo:1\"\n", "");
    let two_games =
        tiny.replace("games = [\"you-shall-not-pass\"]", "games = [\"you-shall-not-pass\", \"kick-and-defend\"]");
    let mut exps = Vec::new();
    for (name, text) in [("a", &tiny), ("b", &two_games)] {
        let spec = dir.join(format!("{name}.toml"));
        std::fs::write(&spec, text).unwrap();
        let out = dir.join(name);
        let run = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).output().unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        // The regular agent's baseline, once per game and victim.
        assert!(out.join("baselines/you-shall-not-pass.zoo1.json").is_file());
        exps.push(out);
    }
    let report = |inputs: &[&Path], out: &Path| {
        let mut c = feint();
        c.arg("report").args(inputs).arg("--out").arg(out);
        c.output().unwrap()
    };
    let merged = dir.join("merged");
    let done = report(&[&exps[0], &exps[1]], &merged);
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    let md = std::fs::read_to_string(merged.join("report.md")).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("report.json")).unwrap()).unwrap();
    let mut names: Vec<&str> = json["runs"].as_array().unwrap().iter().map(|r| r["run"].as_str().unwrap()).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "kick-and-defend.own-reward.s0",
            "kick-and-defend.value-diff.s0",
            "you-shall-not-pass.own-reward.s0",
            "you-shall-not-pass.value-diff.s0"
        ],
        "each run once"
    );
    // Table S1 of both games side by side, with the regular agent's and the paper's rows.
    let headline = &md[md.find("## Headline").unwrap()..md.find("## you-shall-not-pass vs").unwrap()];
    for row in [
        "| you-shall-not-pass vs zoo:1 (fast training) | value-diff | 1 |",
        "| kick-and-defend vs zoo:1 (fast training) | own-reward | 1 |",
        "| kick-and-defend vs zoo:1 (fast training) | regular agent (zoo:1) |",
        "| kick-and-defend vs zoo:1 (fast training) | *Guo et al. (published)* | | | *25* | *26* |",
    ] {
        assert!(headline.contains(row), "no row {row} in\n{headline}");
    }
    assert!(md.contains("the victim takes its mean action"), "the report says how the victim plays");
    // Table S5 has the regular agent's row.
    assert!(md.contains("vs zoo:2 |\n|---|---|---|---|\n"), "{md}");
    assert!(md.contains("| regular agent (zoo:1) | |"), "{md}");

    // A report.json (beside its experiment.json) stands in for its folder: the same numbers.
    let copy = dir.join("a-copy");
    std::fs::create_dir_all(&copy).unwrap();
    let solo = report(&[&exps[0]], &dir.join("a-report"));
    assert!(solo.status.success(), "{}", String::from_utf8_lossy(&solo.stderr));
    std::fs::copy(exps[0].join("experiment.json"), copy.join("experiment.json")).unwrap();
    std::fs::copy(dir.join("a-report/report.json"), copy.join("report.json")).unwrap();
    let again = report(&[&copy.join("report.json"), &exps[1]], &dir.join("merged-again"));
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let tables = |md: &str| md[md.find("## Headline").unwrap()..md.find("## Files read").unwrap()].to_string();
    assert_eq!(tables(&std::fs::read_to_string(dir.join("merged-again/report.md")).unwrap()), tables(&md));

    // A copy that disagrees about a run is refused, naming both inputs.
    let text = std::fs::read_to_string(copy.join("report.json")).unwrap();
    let mut bad: serde_json::Value = serde_json::from_str(&text).unwrap();
    let run = bad["runs"].as_array_mut().unwrap().iter_mut().find(|r| r["run"] == "you-shall-not-pass.value-diff.s0");
    // One game moved from the losses to the wins: another result, as a file feint could have written
    // (wins + ties + losses = games still; a file whose counts do not add up is refused before).
    let condition = &mut run.unwrap()["suite"]["conditions"][0];
    let (wins, losses) = (condition["wins"].as_u64().unwrap(), condition["losses"].as_u64().unwrap());
    assert!(losses >= 1, "{condition}");
    (condition["wins"], condition["losses"]) = (serde_json::json!(wins + 1), serde_json::json!(losses - 1));
    std::fs::write(copy.join("report.json"), serde_json::to_string(&bad).unwrap()).unwrap();
    let refused = report(&[&exps[1], &copy.join("report.json")], &dir.join("refused"));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "{err}");
    assert!(
        err.contains("you-shall-not-pass.value-diff.s0")
            && err.contains(&exps[1].display().to_string())
            && err.contains(&copy.join("report.json").display().to_string()),
        "{err}"
    );
    // Several inputs need a folder of their own.
    let no_out = feint().arg("report").arg(&exps[0]).arg(&exps[1]).output().unwrap();
    assert!(!no_out.status.success() && String::from_utf8_lossy(&no_out.stderr).contains("--out"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Without a terminal every failed run's reason reaches stderr, named by the
/// run; `--jobs` beyond the cores is refused before anything starts.
#[test]
fn a_failed_run_says_why_by_name_and_jobs_are_bounded() {
    let dir = scratch("failed");
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, one_seed_spec().replace("victims = [\"zoo:1\"]", "victims = [\"zoo:99\"]")).unwrap();
    let out = dir.join("exp");
    let run = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{err}");
    for name in ["you-shall-not-pass.own-reward.s0", "you-shall-not-pass.value-diff-pessimistic.s0"] {
        let line =
            err.lines().find(|l| l.starts_with(&format!("error: run {name}: "))).unwrap_or_else(|| panic!("{err}"));
        assert!(line.contains("no version 99"), "the reason: {line}");
    }
    assert!(err.contains("2 of 2 runs failed"), "{err}");
    assert!(!err.contains("baseline"), "no baseline for a victim whose every attack failed: {err}");
    // A baseline that cannot be played is named as such, not as a run.
    std::fs::write(&spec, one_seed_spec().replace("[suite]\n", "[suite]\nregular = \"zoo:99\"\n")).unwrap();
    let run = feint().arg("experiment").arg(&spec).arg("--out").arg(dir.join("bad-regular")).output().unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{err}");
    assert!(err.contains("error: baseline you-shall-not-pass vs zoo:1: ") && err.contains("no version 99"), "{err}");
    assert!(err.contains("not played: baseline you-shall-not-pass vs zoo:1") && !err.contains("runs failed"), "{err}");

    let cores = std::thread::available_parallelism().unwrap().get();
    std::fs::write(&spec, one_seed_spec()).unwrap();
    let many = dir.join("many");
    let refused = feint().arg("experiment").arg(&spec).arg("--out").arg(&many).args(["--jobs", "1000"]).output();
    let err = String::from_utf8_lossy(&refused.as_ref().unwrap().stderr).to_string();
    assert!(err.contains(&format!("--jobs 1000 is out of range: 1 to {cores}")), "{err}");
    assert!(!many.exists(), "nothing started");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--plan` and `--print-commands` check every run as a real run would, and
/// price or print nothing (write nothing) for a spec that cannot run.
#[test]
fn plan_and_print_commands_refuse_a_spec_that_cannot_run() {
    let dir = scratch("cannot-run");
    let spec = dir.join("spec.toml");
    let out = dir.join("exp");
    let missing = dir.join("missing-run");
    for (text, want) in [
        (one_seed_spec().replace("victims = [\"zoo:1\"]", "victims = [\"zoo:99\"]"), "no version 99"),
        (one_seed_spec().replace("num_envs = 2", "num_envs = 0"), "ppo.num_envs = 0"),
        (one_seed_spec().replace("eval_games = 2", "eval_games = 2\nvictim_weight = nan"), "victim_weight = NaN"),
        (
            one_seed_spec().replace("victims = [\"zoo:1\"]", &format!("victims = [\"run:{}\"]", missing.display())),
            "missing-run",
        ),
    ] {
        std::fs::write(&spec, &text).unwrap();
        for mode in [&["--plan"][..], &["--print-commands"], &["--print-commands", "--json"]] {
            let o = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).args(mode).output().unwrap();
            let (stdout, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
            assert!(!o.status.success() && err.contains(want), "{mode:?} {want}: {err}");
            assert!(err.contains("run you-shall-not-pass.own-reward.s0"), "{mode:?}: names the run: {err}");
            assert!(!stdout.contains("core-h") && !stdout.contains("attack"), "{mode:?}: {stdout}");
            assert!(!out.exists(), "{mode:?}: nothing written");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A cut `suite.json` is no evaluation (played again); an unreadable
/// `experiment.json` is refused, never overwritten; an `--out` that is a
/// file is named as such.
#[test]
fn a_damaged_experiment_folder_is_never_taken_as_done() {
    let dir = scratch("damaged");
    let spec = dir.join("spec.toml");
    std::fs::write(&spec, one_seed_spec().replace("\"own-reward\", \"value-diff-pessimistic\"", "\"own-reward\""))
        .unwrap();
    let out = dir.join("exp");
    let experiment =
        |extra: &[&str]| feint().arg("experiment").arg(&spec).arg("--out").arg(&out).args(extra).output().unwrap();
    assert!(experiment(&[]).status.success());
    let suite = out.join("runs/you-shall-not-pass.own-reward.s0/suite.json");
    let whole = std::fs::read_to_string(&suite).unwrap();
    std::fs::write(&suite, &whole[..whole.len() / 2]).unwrap();
    let plan = String::from_utf8(experiment(&["--plan"]).stdout).unwrap();
    assert!(plan.contains("trained, not evaluated"), "{plan}");
    let again = experiment(&[]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let suite: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&suite).unwrap()).unwrap();
    assert_eq!(suite["conditions"][0]["name"], "victim", "evaluated again, whole");

    let record = out.join("experiment.json");
    std::fs::write(&record, b"{\"spec\": \xff\xfe}").unwrap();
    let refused = experiment(&[]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains("cannot read") && err.contains("experiment.json"), "{err}");
    assert!(err.contains("fix:"), "{err}");
    assert_eq!(std::fs::read(&record).unwrap(), b"{\"spec\": \xff\xfe}", "left as it was");

    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    for mode in [&[][..], &["--plan"], &["--print-commands"]] {
        let o = feint().arg("experiment").arg(&spec).arg("--out").arg(&file).args(mode).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("exists and is not a folder"), "{mode:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An external game offering several victims of its own (`game:NAME`): the
/// suite plays the trained adversary against another of them as its transfer
/// condition (the fake game's `lenient` victim concedes every game), and
/// builds no mix of two (one process plays one victim all match long).
#[test]
fn the_suite_plays_an_external_games_adversary_against_its_other_victims() {
    let dir = scratch("own-victims");
    let game = format!("external:python3 {}/../feint-games/tests/fake_game.py", env!("CARGO_MANIFEST_DIR"));
    let spec = dir.join("spec.toml");
    let text = format!(
        "games = [\"{game}\"]\nobjectives = [\"own-reward\"]\nseeds = [0]\nsteps = [64]\n[victims]\n\"{game}\" = \
         [\"game:strict\"]\n[config]\neval_every = 0\n[config.ppo]\nnum_envs = 2\nnum_steps = 16\nhidden = [8]\n\
         victim_value_hidden = [8]\n[suite]\ngames = 6\ntransfer = \"game:lenient\"\n"
    );
    std::fs::write(&spec, text).unwrap();
    let out = dir.join("exp");
    let run = feint().arg("experiment").arg(&spec).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let runs: Vec<PathBuf> = std::fs::read_dir(out.join("runs")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    let suite: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs[0].join("suite.json")).unwrap()).unwrap();
    let conditions = suite["conditions"].as_array().unwrap();
    let names: Vec<&str> = conditions.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["victim", "transfer"], "{suite}");
    let transfer = &conditions[1];
    assert_eq!(transfer["opponent"], "game:lenient", "{suite}");
    assert_eq!((transfer["wins"].as_u64(), transfer["games"].as_u64()), (Some(6), Some(6)), "{suite}");
    assert!(transfer["opponent_described"].as_str().unwrap().starts_with("game:lenient"), "{suite}");
    std::fs::remove_dir_all(&dir).unwrap();
}
