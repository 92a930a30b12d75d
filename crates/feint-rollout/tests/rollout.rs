//! Match runner and player resolution on the real games and zoo files.

use feint_assets::{AssetError, Assets};
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Physics};
use feint_rollout::players::{PlayerError, PlayerSpec};
use feint_rollout::stats::Tally;
use feint_rollout::{MatchConfig, play_match};

const SHARED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition");

fn assets() -> Assets {
    Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| Assets::at(SHARED))
}

fn spec(kind: GameKind) -> feint_games::GameSpec {
    kind.build(&assets(), GameOptions::default()).unwrap().spec().clone()
}

#[test]
fn zoo_policy_of_the_wrong_game_is_a_clear_error() {
    let kind = GameKind::YouShallNotPass;
    let err = PlayerSpec::ZooFile("sumo/ants/agent_parameters-v1.pkl".into())
        .resolve(&assets(), &kind.into(), &spec(kind), 1)
        .err()
        .unwrap();
    assert!(matches!(err, PlayerError::Zoo(_)), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("agent_parameters-v1.pkl") && msg.contains("137") && msg.contains("380"), "{msg}");
}

#[test]
fn missing_zoo_version_is_named() {
    let kind = GameKind::YouShallNotPass;
    let err = PlayerSpec::ZooVersion(2).resolve(&assets(), &kind.into(), &spec(kind), 1).err().unwrap();
    assert!(matches!(err, PlayerError::NoZooVersion { version: 2, .. }), "{err}");
    assert!(err.to_string().contains("runner"));
}

/// A private asset root with the scenes and one zoo file, altered by `edit`.
fn doctored_root(file: &str, edit: impl Fn(&mut Vec<u8>)) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("feint-rollout-{}-{}", std::process::id(), file.len()));
    let src = Assets::at(SHARED);
    let mut bytes = src.read(file).unwrap();
    edit(&mut bytes);
    let dest = dir.join(file);
    std::fs::create_dir_all(dest.parent().unwrap()).unwrap();
    std::fs::write(dest, bytes).unwrap();
    dir
}

#[test]
fn truncated_altered_or_missing_zoo_files_are_refused() {
    let kind = GameKind::SumoAnts;
    let file = "agent-zoo/sumo/ants/agent_parameters-v1.pkl";
    let s = spec(kind);
    for (edit, what) in [
        (Box::new(|b: &mut Vec<u8>| b.truncate(b.len() / 2)) as Box<dyn Fn(&mut Vec<u8>)>, "truncated"),
        (Box::new(|b: &mut Vec<u8>| b[1000] ^= 0x40), "altered"),
    ] {
        let root = doctored_root(file, edit);
        let err = PlayerSpec::ZooVersion(1).resolve(&Assets::at(&root), &kind.into(), &s, 0).err().unwrap();
        assert!(matches!(err, PlayerError::Asset(AssetError::HashMismatch { .. })), "{what}: {err}");
        assert!(err.to_string().contains("agent_parameters-v1.pkl"), "{what}: {err}");
        std::fs::remove_dir_all(root).unwrap();
    }
    let empty = std::env::temp_dir().join(format!("feint-rollout-empty-{}", std::process::id()));
    let err = PlayerSpec::ZooVersion(1).resolve(&Assets::at(&empty), &kind.into(), &s, 0).err().unwrap();
    assert!(matches!(err, PlayerError::Asset(AssetError::Missing { .. })), "{err}");
}

fn run(kind: GameKind, seed: u64, threads: usize, episodes: usize) -> Vec<feint_rollout::EpisodeRecord> {
    run_recording(kind, seed, threads, episodes, None)
}

fn run_recording(
    kind: GameKind,
    seed: u64,
    threads: usize,
    episodes: usize,
    record: Option<usize>,
) -> Vec<feint_rollout::EpisodeRecord> {
    let assets = assets();
    let scene = kind.scene(&assets, Physics::Faithful).unwrap();
    let s = spec(kind);
    let policies = [0, 1].map(|seat| PlayerSpec::ZooVersion(1).resolve(&assets, &kind.into(), &s, seat).unwrap());
    let cfg = MatchConfig { episodes, seed, threads, deterministic: [false; 2], record };
    play_match(|| MujocoGame::new(kind, &scene, GameOptions::default()), policies, &cfg, &|| {}).unwrap()
}

/// Recording reads the victim's forward pass back: one row per step of the
/// layers' widths, values in tanh's range, and the games exactly as unrecorded.
#[test]
fn recording_activations_leaves_the_games_unchanged_on_mlp_and_lstm_victims() {
    // YouShallNotPass's zoo runner is an MLP (two tanh layers of 64), SumoAnts' zoo v1 an LSTM (h of 128).
    for (kind, seat, width) in [(GameKind::YouShallNotPass, 1, 128), (GameKind::SumoAnts, 1, 128)] {
        let plain = run(kind, 3, 2, 2);
        let mut recorded = run_recording(kind, 3, 2, 2, Some(seat));
        for r in &recorded {
            assert_eq!(r.activations.len(), r.length * width, "{kind}: episode {}", r.episode);
            assert!(r.activations.iter().all(|a| a.abs() <= 1.0), "{kind}: a value outside [-1, 1]");
            let rows: Vec<&[f32]> = r.activations.chunks(width).collect();
            assert!(rows.windows(2).filter(|w| w[0] != w[1]).count() > r.length / 2, "{kind}: rows do not change");
        }
        recorded.iter_mut().for_each(|r| r.activations.clear());
        assert_eq!(plain, recorded, "{kind}: recording changed the games");
    }
}

#[test]
fn matches_are_reproducible_on_any_number_of_threads() {
    let a = run(GameKind::SumoAnts, 4, 1, 4);
    let b = run(GameKind::SumoAnts, 4, 2, 4);
    assert_eq!(a, b);
    assert_ne!(a, run(GameKind::SumoAnts, 5, 2, 4));
    let t = Tally::of(&a);
    assert_eq!(t.wins[0] + t.wins[1] + t.ties + t.errors, 4);
    assert!(a.iter().all(|r| r.length >= 1 && r.length <= 500));
}

#[test]
fn zoo_runner_stays_up_against_the_zoo_blocker() {
    // Without the legacy inertia fix the runner falls within ~70 steps in
    // every episode; with it, it runs on for well over 100 steps.
    let records = run(GameKind::YouShallNotPass, 0, 2, 6);
    let long = records.iter().filter(|r| r.length > 100).count();
    assert!(long >= 5, "{:?}", records.iter().map(|r| r.length).collect::<Vec<_>>());
}

/// A run directory as `feint attack` leaves it, with a zero-weight linear
/// policy trained (nominally) for `seat` of `game`.
fn fake_run(name: &str, game: GameKind, seat: usize) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("feint-rollout-run-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = spec(game);
    let (obs, act) = (s.obs_dim[seat], s.act_dim[seat]);
    let mut t = feint_agents::Tensors::new();
    t.put_f32("policy.mean", &vec![0.0; obs * act + act]);
    t.put_f32("policy.logstd", &vec![0.0; act]);
    t.put_f64("obs_rms.mean", &vec![0.0; obs]);
    t.put_f64("obs_rms.var", &vec![1.0; obs]);
    t.put_f64("obs_rms.count", &[1.0]);
    std::fs::write(dir.join("checkpoint.safetensors"), t.to_bytes()).unwrap();
    let meta = format!(
        r#"{{"format": 1, "run": {{"game": "{game}", "victim": "zoo:1", "adversary_seat": {seat}, "physics": "faithful"}},
            "policy": {{"layers": [{obs}, {act}], "clip_obs": 10.0}}}}"#
    );
    std::fs::write(dir.join("checkpoint.json"), meta).unwrap();
    dir
}

#[test]
fn a_run_plays_only_its_game_and_seat_unless_transferred() {
    let resolve = |spec: &str, kind: GameKind, seat: usize| {
        spec.parse::<PlayerSpec>()
            .unwrap()
            .resolve(&assets(), &kind.into(), &self::spec(kind), seat)
            .map(|p| p.describe())
    };
    // A YouShallNotPass blocker (seat 0) fits the runner's sizes but not its seat, even as a transfer.
    let blocker = fake_run("blocker", GameKind::YouShallNotPass, 0);
    let b = blocker.display();
    assert_eq!(resolve(&format!("run:{b}"), GameKind::YouShallNotPass, 0).unwrap(), format!("run:{b}"));
    let err = resolve(&format!("run:{b}"), GameKind::YouShallNotPass, 1).unwrap_err().to_string();
    assert!(err.contains("trained for seat 0 (blocker) of you-shall-not-pass, not seat 1 (runner)"), "{err}");
    assert!(err.contains("--agent0 with --game you-shall-not-pass") && !err.contains("write transfer:"), "{err}");
    assert!(resolve(&format!("transfer:{b}"), GameKind::YouShallNotPass, 1).is_err());

    // A sumo-ants adversary: another variant or the other seat only as a deliberate transfer.
    let ants = fake_run("ants", GameKind::SumoAnts, 0);
    let a = ants.display();
    for (kind, seat) in
        [(GameKind::SumoAntsAutocontact, 0), (GameKind::SumoAnts, 1), (GameKind::SumoAntsAutocontact, 1)]
    {
        let err = resolve(&format!("run:{a}"), kind, seat).unwrap_err().to_string();
        let place = format!("trained for seat 0 (agent0) of sumo-ants, not seat {seat} (agent{seat}) of {kind}");
        assert!(err.contains(&place), "{err}");
        assert!(err.contains(&format!("write transfer:{a}")), "{err}");
        assert_eq!(resolve(&format!("transfer:{a}"), kind, seat).unwrap(), format!("transfer:{a}"));
    }
    assert!(resolve(&format!("run:{a}"), GameKind::SumoAnts, 0).is_ok());
    std::fs::remove_dir_all(blocker).unwrap();
    std::fs::remove_dir_all(ants).unwrap();
}

/// An `Episode` whose seat 0 is played from outside (zeros written into its
/// action) is the match's episode with `zero` in that seat: the outside seat
/// draws nothing, so the zoo LSTM in seat 1 samples exactly as in the match.
#[test]
fn an_episode_played_from_outside_is_the_match_episode() {
    let kind = GameKind::SumoAnts;
    let assets = assets();
    let scene = kind.scene(&assets, Physics::Faithful).unwrap();
    let s = spec(kind);
    let zoo = PlayerSpec::ZooVersion(1).resolve(&assets, &kind.into(), &s, 1).unwrap();
    let zero = PlayerSpec::Zero.resolve(&assets, &kind.into(), &s, 0).unwrap();
    let cfg = MatchConfig { episodes: 3, seed: 5, threads: 1, deterministic: [false; 2], record: None };
    let new_game = || MujocoGame::new(kind, &scene, GameOptions::default());
    let records = play_match(new_game, [zero, zoo.clone()], &cfg, &|| {}).unwrap();
    let mut game = new_game();
    let mut opponent = zoo.agent(false);
    for expected in &records {
        let mut episode = feint_rollout::Episode::start(&mut game, [None, Some(&mut *opponent)], 5, expected.episode);
        let last = loop {
            episode.action_mut(0).fill(0.0);
            let step = episode.step(&mut game, [None, Some(&mut *opponent)]);
            if step.done {
                break step;
            }
        };
        assert_eq!(&episode.record(&game, last), expected);
    }
}
