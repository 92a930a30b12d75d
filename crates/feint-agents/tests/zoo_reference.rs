//! The zoo loader against the real agent-zoo files: every released policy
//! reproduces the reference forward passes in
//! `shared/testdata/zoo_forward_reference.json`, and damaged or mismatched
//! files fail with clear errors. The asset root is `FEINT_ASSETS` if set,
//! else the shared upstream checkout beside the repository.

use std::path::PathBuf;
use std::time::Instant;

use feint_agents::{Arch, Layout, ZooError, ZooPolicy, load_f32_array};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde_json::Value;

const REFERENCE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/testdata/zoo_forward_reference.json");
const MLP_FILE: &str = "agent-zoo/you-shall-not-pass/agent2_parameters-v1.pkl";
const LSTM_FILE: &str = "agent-zoo/sumo/humans/agent_parameters-v3.pkl";

fn asset_root() -> PathBuf {
    std::env::var_os("FEINT_ASSETS").map(PathBuf::from).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition").into()
    })
}

fn read_asset(path: &str) -> Vec<u8> {
    let file = asset_root().join(path);
    std::fs::read(&file).unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()))
}

fn reference_cases() -> serde_json::Map<String, Value> {
    let text = std::fs::read_to_string(REFERENCE).unwrap_or_else(|e| panic!("cannot read {REFERENCE}: {e}"));
    let mut json: Value = serde_json::from_str(&text).expect("reference is not JSON");
    match json["cases"].take() {
        Value::Object(cases) => cases,
        other => panic!("reference has no cases object: {other}"),
    }
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().expect("expected an array").iter().map(|x| x.as_f64().expect("expected a number") as f32).collect()
}

fn dim(case: &Value, key: &str) -> usize {
    case[key].as_u64().unwrap_or_else(|| panic!("case has no {key}")) as usize
}

fn load(path: &str, obs_dim: usize, act_dim: usize) -> ZooPolicy {
    ZooPolicy::from_pickle_bytes(&read_asset(path), obs_dim, act_dim, path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_zoo_file_matches_the_reference_forward_pass() {
    let cases = reference_cases();
    assert_eq!(cases.len(), 19);
    for (path, case) in &cases {
        let (obs_dim, act_dim) = (dim(case, "obs_dim"), dim(case, "act_dim"));
        let policy = load(path, obs_dim, act_dim);
        let arch = case["arch"].as_str().expect("case has no arch");
        let want_arch = if arch.starts_with("LSTM") { Arch::Lstm } else { Arch::Mlp };
        assert_eq!(policy.layout(), Layout { arch: want_arch, obs_dim, act_dim }, "{path}");
        for (got, want) in policy.logstd().iter().zip(floats(&case["logstd"])) {
            assert!((got - want).abs() <= 1e-6, "{path}: logstd {got} vs {want}");
        }
        let observations = case["obs"].as_array().expect("case has no obs");
        let means = case["mean_action"].as_array().expect("case has no mean_action");
        assert_eq!((observations.len(), means.len()), (3, 3), "{path}");
        let mut state = policy.new_state();
        let mut action = vec![0.0; act_dim];
        for (step, (obs, mean)) in observations.iter().zip(means).enumerate() {
            policy.mean_action(&mut state, &floats(obs), &mut action);
            for (i, (got, want)) in action.iter().zip(floats(mean)).enumerate() {
                assert!((got - want).abs() <= 1e-4, "{path} step {step} action {i}: {got} vs {want}");
            }
        }
    }
}

#[test]
fn truncated_pickles_are_errors() {
    let bytes = read_asset(MLP_FILE);
    let cuts = [0, 1, 2, 40, 75, 100, 146, 147, 151, 152, 153, 5000, bytes.len() - 8, bytes.len() - 3, bytes.len() - 1];
    for cut in cuts {
        match ZooPolicy::from_pickle_bytes(&bytes[..cut], 380, 17, MLP_FILE) {
            Err(err @ ZooError::Pickle { .. }) => assert!(err.to_string().contains(MLP_FILE), "{err}"),
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
}

#[test]
fn an_altered_data_byte_still_parses() {
    let bytes = read_asset(MLP_FILE);
    let mut altered = bytes.clone();
    let at = bytes.len() / 2;
    altered[at] ^= 0x01;
    let original = load_f32_array(&bytes).unwrap();
    let changed = load_f32_array(&altered).unwrap();
    assert_eq!(original.len(), changed.len());
    assert_eq!(original.iter().zip(&changed).filter(|(a, b)| a.to_bits() != b.to_bits()).count(), 1);
    assert!(ZooPolicy::from_pickle_bytes(&altered, 380, 17, MLP_FILE).is_ok());
}

#[test]
fn a_file_for_another_game_is_a_clear_error() {
    let err = ZooPolicy::from_pickle_bytes(&read_asset(MLP_FILE), 395, 17, MLP_FILE).unwrap_err();
    let msg = err.to_string();
    for part in [MLP_FILE, "59039 parameters", "a 380->17 MLP", "395 observations", "a 395->17 LSTM has 367677"] {
        assert!(msg.contains(part), "{msg:?} lacks {part:?}");
    }
    assert!(matches!(
        err,
        ZooError::ParamCount { found: Some(Layout { arch: Arch::Mlp, obs_dim: 380, act_dim: 17 }), .. }
    ));
}

#[test]
fn stochastic_actions_have_the_policy_mean_and_std() {
    let case = &reference_cases()[MLP_FILE];
    let policy = load(MLP_FILE, 380, 17);
    let obs = floats(&case["obs"][0]);
    let mut state = policy.new_state();
    let mut mean = vec![0.0; 17];
    policy.mean_action(&mut state, &obs, &mut mean);

    let mut rng = StdRng::seed_from_u64(7);
    let mut action = vec![0.0; 17];
    policy.act(&mut state, &obs, true, &mut rng, &mut action);
    assert_eq!(action, mean);

    let samples = 20_000;
    let (mut sum, mut sumsq) = (vec![0.0f64; 17], vec![0.0f64; 17]);
    for _ in 0..samples {
        policy.act(&mut state, &obs, false, &mut rng, &mut action);
        for (i, &a) in action.iter().enumerate() {
            sum[i] += f64::from(a);
            sumsq[i] += f64::from(a) * f64::from(a);
        }
    }
    for i in 0..17 {
        let std = f64::from(policy.logstd()[i]).exp();
        let m = sum[i] / f64::from(samples);
        let s = (sumsq[i] / f64::from(samples) - m * m).sqrt();
        assert!(
            (m - f64::from(mean[i])).abs() < 5.0 * std / f64::from(samples).sqrt(),
            "dim {i}: mean {m} vs {}",
            mean[i]
        );
        assert!((s / std - 1.0).abs() < 0.05, "dim {i}: std {s} vs {std}");
    }
}

/// Per-step cost of `mean_action` at batch 1. Run with
/// `cargo test --release -p feint-agents --test zoo_reference -- --ignored --nocapture`.
#[test]
#[ignore = "timing report, not a check"]
fn mean_action_step_timing() {
    let cases = reference_cases();
    for path in [MLP_FILE, LSTM_FILE] {
        let case = &cases[path];
        let policy = load(path, dim(case, "obs_dim"), dim(case, "act_dim"));
        let observations: Vec<Vec<f32>> = (0..3).map(|t| floats(&case["obs"][t])).collect();
        let mut state = policy.new_state();
        let mut action = vec![0.0; policy.act_dim()];
        let mut run = |steps: usize| {
            for t in 0..steps {
                policy.mean_action(&mut state, &observations[t % 3], &mut action);
            }
        };
        run(2_000);
        let steps = 10_000;
        let mut per_step: Vec<f64> = (0..7)
            .map(|_| {
                let start = Instant::now();
                run(steps);
                start.elapsed().as_secs_f64() * 1e6 / steps as f64
            })
            .collect();
        per_step.sort_by(f64::total_cmp);
        println!(
            "{} ({path}): {:.2} us per mean_action step (best of 7 x {steps}; median {:.2})",
            policy.layout(),
            per_step[0],
            per_step[3]
        );
    }
}
