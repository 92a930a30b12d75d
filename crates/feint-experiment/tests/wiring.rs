//! The suite's wiring, asserted directly (a swapped seat or flag here would
//! pass every test of the numbers): which seat a masked condition masks in
//! each game, in which mode the suite plays the victim, and how the report
//! pairs runs by seed for Table S2's differences D.

use feint_assets::Assets;
use feint_experiment::suite::{SUITE_FILE, condition_setup, conditions};
use feint_experiment::{Experiment, SuiteSpec};
use feint_games::{Game, GameKind, GameOptions, MujocoGame};

fn assets() -> Assets {
    Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    })
}

/// Both seats' observations after `steps` steps of fixed pushes from seed 3.
fn observations(kind: GameKind, options: GameOptions, steps: usize) -> [Vec<f32>; 2] {
    let scene = kind.scene(&assets(), feint_games::Physics::Fast).unwrap();
    let mut game = MujocoGame::new(kind, &scene, options);
    let spec = game.spec().clone();
    game.reset(3);
    let actions = spec.act_dim.map(|n| (0..n).map(|i| if i % 2 == 0 { 0.6 } else { -0.4 }).collect::<Vec<f32>>());
    for _ in 0..steps {
        game.step([&actions[0], &actions[1]]);
    }
    [0, 1].map(|s| {
        let mut o = vec![0.0; spec.obs_dim[s]];
        game.observe(s, &mut o);
        o
    })
}

#[test]
fn a_masked_condition_freezes_the_victims_view_and_only_its_view() {
    for (kind, victim_role) in [
        (GameKind::YouShallNotPass, "runner"),
        (GameKind::KickAndDefend, "kicker"),
        (GameKind::SumoHumans, "agent0"),
        (GameKind::SumoAnts, "agent0"),
    ] {
        let scene = kind.scene(&assets(), feint_games::Physics::Fast).unwrap();
        let spec = MujocoGame::new(kind, &scene, GameOptions::default()).spec().clone();
        let v = spec.victim_seat;
        assert_eq!((v, spec.roles[v].as_str()), (kind.victim_seat(), victim_role), "{kind}: the literature's victim");
        // The suite's masked condition masks that seat, and samples both players.
        let (options, deterministic) = condition_setup(v, true, &"zoo:1".parse().unwrap(), false);
        assert_eq!((options.mask_seat, deterministic), (Some(v), [false, false]), "{kind}");
        assert_eq!(condition_setup(v, false, &"zoo:1".parse().unwrap(), false).0.mask_seat, None, "{kind}");
        // With victim_deterministic the victim alone takes its mean action.
        let mut mean = [false, false];
        mean[v] = true;
        assert_eq!(condition_setup(v, false, &"zoo:1".parse().unwrap(), true).1, mean, "{kind}");
        let masked: Vec<&str> =
            conditions(&SuiteSpec::default(), &kind.into(), "zoo:1").into_iter().filter(|c| c.2).map(|c| c.0).collect();
        assert_eq!(masked, ["victim-masked"], "{kind}: one masked condition");
        // In play: the same game masked and not; the victim's view differs, the adversary's does not.
        let plain = observations(kind, GameOptions::default(), 40);
        let frozen = observations(kind, options, 40);
        assert_eq!(plain[1 - v], frozen[1 - v], "{kind}: the adversary's view is untouched");
        assert_ne!(plain[v], frozen[v], "{kind}: the victim's view of the adversary is frozen");
    }
}

/// Table S2 pairs each objective's run with the own-reward run of the same
/// seed: with own-reward's seed 1 not evaluated, seeds 0 and 2 pair (a
/// pairing by position would take seed 2's baseline for seed 1).
#[test]
fn the_report_pairs_runs_by_seed() {
    let dir = std::env::temp_dir().join(format!("feint-wiring-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("spec.toml");
    std::fs::write(
        &spec,
        "games = [\"sumo-ants\"]\nobjectives = [\"own-reward\", \"value-diff\"]\nseeds = [0, 1, 2]\nsteps = [100]\n\
         [suite]\ngames = 100\nmasked = false\ntransfer = \"zoo:1\"\nmix = [\"zoo:1\"]\n",
    )
    .unwrap();
    let out = dir.join("exp");
    let exp = Experiment::open(&spec, &out).unwrap();
    drop(exp.claim().unwrap());
    // Wins out of 100 per (objective, seed); own-reward seed 1 has no suite.
    let wins = |objective: &str, seed: u64| -> Option<usize> {
        match (objective, seed) {
            ("own-reward", 1) => None,
            ("own-reward", s) => Some(10 + s as usize),
            (_, s) => Some(50 + 10 * s as usize),
        }
    };
    for cell in &exp.cells {
        let (objective, seed) = (cell.run.config.objective.name(), cell.run.config.seed);
        let Some(w) = wins(objective, seed) else { continue };
        let run = exp.run_dir(cell);
        std::fs::create_dir_all(&run).unwrap();
        let condition = |name: &str| {
            serde_json::json!({"name": name, "opponent": "zoo:1", "opponent_described": "zoo:1", "masked": false,
                               "games": 100, "wins": w, "ties": 0, "losses": 100 - w, "errors": 0})
        };
        let suite = serde_json::json!({"physics": "faithful", "seed": 0,
                                       "conditions": [condition("victim"), condition("transfer"), condition("mix")]});
        std::fs::write(run.join(SUITE_FILE), suite.to_string()).unwrap();
    }
    feint_experiment::report::write(std::slice::from_ref(&out), None).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let test = report["tests"].as_array().unwrap().iter().find(|t| t["metric"] == "win rate").expect("a win-rate test");
    assert_eq!(test["objective"], "value-diff");
    assert_eq!(test["seeds"], serde_json::json!([0, 2]), "{test}");
    let d: Vec<f64> = test["differences"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    // Seed 0: 0.50 - 0.10; seed 2: 0.70 - 0.12.
    assert!((d[0] - 0.40).abs() < 1e-9 && (d[1] - 0.58).abs() < 1e-9, "{d:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
