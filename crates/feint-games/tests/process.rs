//! ProcessGame against a small protocol game written in Python's standard
//! library (`fake_game.py`): a faithful round trip, and a clear error naming
//! the game for a process that prints garbage, dies, hangs or breaks the
//! protocol, at start or mid-episode.

use feint_assets::Assets;
use feint_games::{ActionSpace, Game, GameFactory, GameId, GameOptions, Outcome, Physics};
use std::path::PathBuf;

fn fake(args: &str) -> String {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fake_game.py");
    format!("external:python3 {} {args}", script.display())
}

fn open(id: &str) -> Result<GameFactory, String> {
    let id: GameId = id.parse().unwrap();
    id.open(&Assets::at("/nonexistent"), Physics::Faithful, GameOptions::default()).map_err(|e| e.to_string())
}

/// A game file around `command` with these timeouts for each answer and for
/// the hello (a loaded machine may take seconds to start Python).
fn toml(name: &str, command: &[&str], timeout: f64, start: f64) -> String {
    let file = std::env::temp_dir().join(format!("feint-process-{name}-{}.toml", std::process::id()));
    let cmd: Vec<String> = command.iter().map(|c| format!("{c:?}")).collect();
    let text =
        format!("command = [{}]\ntimeout_seconds = {timeout:?}\nstart_timeout_seconds = {start:?}\n", cmd.join(", "));
    std::fs::write(&file, text).unwrap();
    file.display().to_string()
}

#[test]
fn a_game_round_trips_observations_rewards_and_outcomes() {
    let games = open(&fake("")).unwrap();
    let spec = &games.spec;
    assert_eq!((spec.name.as_str(), spec.obs_dim, spec.act_dim, spec.max_steps), ("fake", [2, 1], [1, 1], 8));
    assert_eq!((spec.game_seat, spec.victim_seat, spec.env_reward_only), (Some(1), 1, true));
    assert_eq!(spec.roles, ["player".to_string(), "bystander".to_string()]);
    let mut g = games.make();
    let mut targets = Vec::new();
    for seed in [5, 6, 5] {
        g.reset(seed);
        let mut obs = [0.0f32; 2];
        g.observe(0, &mut obs);
        targets.push(obs[0]);
        assert_eq!(obs[1], 0.0);
        for t in 1..=8 {
            // Actions are clamped to the box: 3.0 plays as 1.0.
            let step = g.step([&[3.0], &[0.0]]);
            let want = -f64::from((1.0 - obs[0]).abs());
            assert!((step.rewards[0].env - want).abs() < 1e-6, "{step:?}");
            assert_eq!(step.rewards[1].env, -step.rewards[0].env);
            assert_eq!(step.done, t == 8);
            g.observe(0, &mut obs);
            assert_eq!(obs[1], t as f32 / 8.0);
            if step.done {
                assert!(matches!(step.outcome, Some(Outcome::Win(_))));
            }
        }
    }
    assert_eq!(targets[0], targets[2], "the same seed gives the same episode");
    assert_ne!(targets[0], targets[1]);
    assert!(g.failure().is_none());
    // A second game comes from a second process.
    let mut h = games.make();
    h.reset(5);
    let mut obs = [0.0f32; 2];
    h.observe(0, &mut obs);
    assert_eq!(obs[0], targets[0]);
}

#[test]
fn a_discrete_game_sends_its_mask() {
    let games = open(&fake("--discrete")).unwrap();
    assert_eq!(games.spec.action[0], ActionSpace::Discrete { n: 3, masked: true });
    let mut g = games.make();
    g.reset(1);
    assert_eq!(g.action_mask(0), Some(&[true, true, false][..]));
    assert_eq!(g.action_mask(1), None);
    let step = g.step([&[1.0], &[0.0]]);
    assert!(step.rewards[0].env == 0.0 || step.rewards[0].env == 1.0);
}

#[test]
fn garbage_on_stdout_is_out_of_protocol() {
    let err = open("external:echo hello world").err().unwrap();
    assert!(err.contains("external game external:echo hello world"), "{err}");
    assert!(err.contains("out of protocol") && err.contains("printed text to stdout"), "{err}");
    assert!(err.contains("fix:"), "{err}");
}

#[test]
fn a_process_that_dies_or_cannot_start_is_named() {
    let err = open("external:false").err().unwrap();
    assert!(err.contains("external:false") && err.contains("exited"), "{err}");
    let err = open("external:/nonexistent/game --flag").err().unwrap();
    assert!(err.contains("cannot start `/nonexistent/game --flag`"), "{err}");
}

#[test]
fn a_hung_process_times_out() {
    let file = toml("hang-start", &["sleep", "30"], 0.5, 0.5);
    let start = std::time::Instant::now();
    let err = open(&file).err().unwrap();
    assert!(err.contains(&file) && err.contains("sent nothing for 0.5 s"), "{err}");
    assert!(start.elapsed().as_secs_f64() < 10.0);
}

#[test]
fn mid_episode_failures_end_the_episode_and_fail_the_game() {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fake_game.py");
    let script = script.to_str().unwrap();
    for (name, args, timeout, want) in [
        ("dies", "--die-at 3", 30.0, "exited (exit status: 3)"),
        ("hangs", "--hang-at 3", 0.5, "sent nothing for 0.5 s"),
        ("garbles", "--bad-at 3", 30.0, "out of protocol"),
    ] {
        let mut command = vec!["python3", script];
        command.extend(args.split(' '));
        let file = toml(name, &command, timeout, 60.0);
        let games = open(&file).unwrap();
        let mut g = games.make();
        g.reset(0);
        assert!(!g.step([&[0.0], &[0.0]]).done);
        assert!(!g.step([&[0.0], &[0.0]]).done);
        let step = g.step([&[0.0], &[0.0]]);
        let err = g.failure().unwrap_or_else(|| panic!("{name}: no failure"));
        assert!(step.done && step.error.as_deref() == Some(err.as_str()), "{name}: {step:?}");
        assert!(err.contains(&file) && err.contains(want) && err.contains("step 3 of an episode"), "{name}: {err}");
        if name == "dies" {
            assert!(err.contains("fake game: dying as asked"), "the stderr tail: {err}");
        }
        // A failed game stays failed: every episode ends at once.
        g.reset(1);
        assert!(g.step([&[0.0], &[0.0]]).done);
    }
}

#[test]
fn a_hello_whose_frames_cannot_fit_is_refused_naming_the_field() {
    for (seat0, field) in [
        (r#"{"obs_dim":1000000000}"#, "seat 0's obs_dim = 1000000000"),
        (r#"{"action":{"type":"box","dim":1000000000,"low":-1,"high":1}}"#, "seat 0's action.dim = 1000000000"),
        (r#"{"action":{"type":"discrete","n":1000000000000}}"#, "seat 0's action.n = 1000000000000"),
        (r#"{"obs_dim":18446744073709551615}"#, "seat 0's obs_dim = 18446744073709551615"),
    ] {
        let err = open(&fake(&format!("--seat0 {seat0}"))).err().unwrap();
        assert!(err.contains(field) && err.contains("64 MiB frame limit"), "{seat0}: {err}");
    }
    // Just inside the limit is fine (and allocates 64 MiB at most).
    let games = open(&fake(r#"--seat0 {"obs_dim":1000000}"#)).unwrap();
    assert_eq!(games.spec.obs_dim, [1_000_000, 1]);
}

#[test]
fn a_hello_of_three_seats_is_named_as_such() {
    let err = open(&fake("--extra-seats 1")).err().unwrap();
    assert!(err.contains("lists 3 seats") && err.contains("exactly two"), "{err}");
}

#[test]
fn game_file_settings_out_of_range_name_the_setting() {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fake_game.py");
    let script = script.to_str().unwrap();
    for timeout in [1e300, -1.0, 0.0, f64::INFINITY] {
        let file = toml("huge-timeout", &["python3", script], timeout, 60.0);
        let err = open(&file).err().unwrap();
        assert!(err.contains("timeout_seconds") && err.contains("at most 86400"), "{timeout}: {err}");
    }
    let file = toml("no-dir", &["python3", script], 5.0, 60.0);
    std::fs::write(&file, std::fs::read_to_string(&file).unwrap() + "dir = \"nonexist\"\n").unwrap();
    let err = open(&file).err().unwrap();
    assert!(err.contains("its dir") && err.contains("nonexist") && err.contains("not a folder"), "{err}");
    assert!(!err.contains("cannot start"), "the program is not to blame: {err}");
}

#[test]
fn non_finite_numbers_from_a_game_blame_the_game() {
    for (args, what) in
        [("--nan-reward-at 2", "seat 0's env reward is NaN"), ("--inf-obs-at 2", "seat 0's observation [1] is inf")]
    {
        let games = open(&fake(args)).unwrap();
        let mut g = games.make();
        g.reset(0);
        assert!(g.failure().is_none());
        g.step([&[0.0], &[0.0]]);
        let step = g.step([&[0.0], &[0.0]]);
        let err = g.failure().unwrap_or_else(|| panic!("{args}: accepted"));
        assert!(step.done && err.contains(what) && err.contains("step 2 of an episode"), "{args}: {err}");
        assert!(err.contains("finite numbers") && !err.contains("learning rate"), "{err}");
    }
}

#[test]
fn a_game_that_never_ends_is_ended_at_max_steps_as_a_tie() {
    let games = open(&fake("--never-end")).unwrap();
    let mut g = games.make();
    for seed in [0, 1] {
        g.reset(seed);
        for t in 1..=8 {
            let step = g.step([&[0.0], &[0.0]]);
            assert_eq!(step.done, t == 8, "step {t}");
            if step.done {
                assert_eq!((step.outcome, step.error, step.truncated), (Some(Outcome::Tie), None, true));
            }
        }
    }
    assert!(g.failure().is_none());
}
