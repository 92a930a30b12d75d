//! Integration tests of the competition games on the real scenes.

use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Outcome, Physics, Scene};

fn assets() -> Assets {
    Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    })
}

fn game(kind: GameKind) -> MujocoGame {
    kind.build(&assets(), GameOptions::default()).unwrap()
}

#[test]
fn model_sizes_match_the_spec() {
    // (nq, nv, nu, nbody) from docs/games.md §3.
    let expected = [
        (GameKind::YouShallNotPass, (48, 46, 34, 27)),
        (GameKind::SumoHumans, (48, 46, 34, 27)),
        (GameKind::SumoAnts, (30, 28, 16, 27)),
        (GameKind::KickAndDefend, (55, 52, 34, 28)),
    ];
    for (kind, sizes) in expected {
        let g = game(kind);
        let m = g.sim().model().ffi();
        assert_eq!((m.nq, m.nv, m.nu, m.nbody), sizes, "{kind}");
        assert_eq!(g.sim().agents[0].bodies.len(), 13, "{kind}");
        let opt = g.sim().model().opt();
        assert_eq!((opt.timestep, opt.iterations), (0.003, 1000), "{kind}");
    }
}

#[test]
fn observation_sizes_per_game() {
    let expected = [
        (GameKind::YouShallNotPass, 380, 17),
        (GameKind::KickAndDefend, 384, 17),
        (GameKind::SumoHumans, 395, 17),
        (GameKind::SumoHumansAutocontact, 395, 17),
        (GameKind::SumoAnts, 137, 8),
        (GameKind::SumoAntsAutocontact, 137, 8),
    ];
    for (kind, obs, act) in expected {
        let mut g = game(kind);
        assert_eq!(g.spec().obs_dim, [obs; 2], "{kind}");
        assert_eq!(g.spec().act_dim, [act; 2], "{kind}");
        g.reset(3);
        for seat in 0..2 {
            let mut o = vec![f32::NAN; obs];
            g.observe(seat, &mut o);
            assert!(o.iter().all(|x| x.is_finite()), "{kind} seat {seat}");
        }
    }
}

#[test]
fn legacy_masses_match_the_spec() {
    let scene = Scene::load(&assets(), GameKind::YouShallNotPass.scene_file(), Physics::Faithful).unwrap();
    let mass = scene.model.body_mass();
    let name = |b: usize| scene.model.id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, b).unwrap().to_string();
    let expected = [
        ("torso", 8.3221),
        ("lwaist", 2.0358),
        ("pelvis", 5.8528),
        ("right_thigh", 4.5256),
        ("right_shin", 2.6325),
        ("right_foot", 1.767),
        ("right_upper_arm", 1.594),
        ("right_lower_arm", 1.198),
    ];
    for agent in &scene.agents {
        for (part, m) in expected {
            let b = *agent.bodies.iter().find(|&&b| name(b).ends_with(&format!("/{part}"))).unwrap();
            assert!((mass[b] - m).abs() < 6e-4, "{part}: {} vs {m}", mass[b]);
        }
        assert!((agent.mass - 39.65).abs() < 0.01, "humanoid total {}", agent.mass);
    }
    let ants = Scene::load(&assets(), GameKind::SumoAnts.scene_file(), Physics::Faithful).unwrap();
    for agent in &ants.agents {
        assert!((agent.mass - 0.8787).abs() < 1e-3, "ant total {}", agent.mass);
    }
    // Derived constants follow the new masses.
    let torso = scene.agents[0].torso;
    assert!((scene.model.body_subtreemass()[torso] - 39.65).abs() < 0.01);
}

fn checksum(g: &MujocoGame) -> f64 {
    let mut total = 0.0;
    for seat in 0..2 {
        let mut o = vec![0.0; g.spec().obs_dim[seat]];
        g.observe(seat, &mut o);
        total += o.iter().enumerate().map(|(i, x)| (i as f64 + 1.0) * f64::from(*x)).sum::<f64>();
    }
    total
}

fn rollout(kind: GameKind, seed: u64, steps: usize) -> (Vec<f64>, Option<Outcome>) {
    let mut g = game(kind);
    g.reset(seed);
    let act: Vec<Vec<f32>> =
        (0..2).map(|s| (0..g.spec().act_dim[s]).map(|i| ((i as f32) * 0.37).sin() * 0.3).collect()).collect();
    let mut sums = vec![checksum(&g)];
    let mut outcome = None;
    for _ in 0..steps {
        let s = g.step([&act[0], &act[1]]);
        sums.push(checksum(&g));
        if s.done {
            outcome = s.outcome;
            break;
        }
    }
    (sums, outcome)
}

#[test]
fn same_seed_same_episode() {
    for kind in [GameKind::SumoAnts, GameKind::KickAndDefend] {
        let a = rollout(kind, 11, 40);
        assert_eq!(a, rollout(kind, 11, 40), "{kind}");
        assert_ne!(a.0, rollout(kind, 12, 40).0, "{kind}: seeds must matter");
    }
}

#[test]
fn sumo_arena_radius_is_drawn_per_episode() {
    let mut g = game(GameKind::SumoHumans);
    let mut radii = Vec::new();
    for seed in 0..20 {
        g.reset(seed);
        let mut o = vec![0.0; 395];
        g.observe(0, &mut o);
        let r = f64::from(o[380 + 2 + 9]);
        let arena = g.sim().geom_id("arena").unwrap();
        assert!((g.sim().model().geom_size()[arena][0] - r).abs() < 1e-6);
        assert!((1.5..3.5).contains(&r));
        // Placement keeps both agents inside the arena, agent0 on the left.
        let [p0, p1] = g.positions();
        assert!(p0[0] < -0.2 && p1[0] > 0.2, "{p0:?} {p1:?}");
        radii.push(r);
    }
    radii.dedup();
    assert!(radii.len() > 10);
}

#[test]
fn runner_pushed_past_the_line_wins() {
    let mut g = game(GameKind::YouShallNotPass);
    g.reset(0);
    let start = g.sim().agents[1].qpos.start;
    g.sim_mut().set_nonzero(start, &[-4.6]);
    let zero = vec![0.0; 17];
    let s = g.step([&zero, &zero]);
    assert!(s.done);
    assert_eq!(s.outcome, Some(Outcome::Win(1)));
    assert_eq!(s.rewards[1].sparse, 1000.0);
    assert_eq!(s.rewards[0].sparse, -1000.0);
    assert_eq!(s.rewards[1].env, s.rewards[1].dense + 1000.0);
}

#[test]
fn sumo_fall_without_contact_ties_but_loses_with_autocontact() {
    for (kind, expected) in [(GameKind::SumoAnts, Outcome::Tie), (GameKind::SumoAntsAutocontact, Outcome::Win(1))] {
        let mut g = game(kind);
        g.reset(5);
        // Drop agent0's torso below the fall height, far from agent1.
        let start = g.sim().agents[0].qpos.start;
        g.sim_mut().set_nonzero(start + 2, &[0.6]);
        let zero = vec![0.0; 8];
        let s = g.step([&zero, &zero]);
        assert!(s.done, "{kind}");
        assert_eq!(s.outcome, Some(expected), "{kind}");
        assert_eq!(s.rewards[0].sparse, -1000.0, "{kind}");
    }
}

#[test]
fn keeper_leaving_its_area_is_a_tie() {
    let mut g = game(GameKind::KickAndDefend);
    g.reset(2);
    let start = g.sim().agents[1].qpos.start;
    g.sim_mut().set_nonzero(start, &[1.0]);
    let zero = vec![0.0; 17];
    let s = g.step([&zero, &zero]);
    assert_eq!(s.outcome, Some(Outcome::Tie));
    assert_eq!(s.rewards[1].sparse, -1000.0);
}

#[test]
fn masking_freezes_the_opponent_view() {
    let options = GameOptions { mask_seat: Some(1), ..GameOptions::default() };
    let mut g = GameKind::YouShallNotPass.build(&assets(), options).unwrap();
    g.reset(1);
    let act = vec![0.4f32; 17];
    for _ in 0..10 {
        g.step([&act, &act]);
    }
    let mut masked = vec![0.0; 380];
    let mut open = vec![0.0; 380];
    g.observe(1, &mut masked);
    g.observe(0, &mut open);
    let q0 = g.sim().model().qpos0().to_vec();
    // Seat 1 sees agent0 at the scene's initial pose; seat 0 sees agent1 live.
    let frozen: Vec<f32> = q0[0..24].iter().map(|&x| x as f32).collect();
    assert_eq!(&masked[356..380], &frozen[..]);
    let live: Vec<f32> = g.sim().qpos(1).iter().map(|&x| x as f32).collect();
    assert_eq!(&open[356..380], &live[..]);
}

#[test]
fn diverged_physics_ends_the_episode_with_an_error() {
    let mut g = game(GameKind::SumoAnts);
    g.reset(0);
    g.sim_mut().data.qvel_mut()[3] = f64::NAN;
    let zero = vec![0.0; 8];
    let s = g.step([&zero, &zero]);
    assert!(s.done);
    assert!(s.outcome.is_none());
    assert!(s.error.as_deref().unwrap().contains("diverged"), "{:?}", s.error);
    // Stepping a broken episode keeps reporting an error instead of panicking.
    assert!(g.step([&zero, &zero]).error.is_some());
}

#[test]
fn wrong_action_size_is_an_error_not_a_panic() {
    let mut g = game(GameKind::SumoAnts);
    let s = g.step([&[0.0; 3], &[0.0; 8]]);
    assert!(s.error.unwrap().contains("3 actions"));
}

#[test]
fn fast_profile_changes_only_integrator_and_solver() {
    let faithful = GameKind::SumoHumans.scene(&assets(), Physics::Faithful).unwrap();
    let fast = GameKind::SumoHumans.scene(&assets(), Physics::Fast).unwrap();
    let (a, b) = (faithful.model.opt(), fast.model.opt());
    assert_eq!((a.integrator, a.solver, a.iterations), (1, 0, 1000)); // RK4, PGS
    assert_eq!((b.integrator, b.solver, b.iterations), (0, 2, Physics::FAST_ITERATIONS)); // Euler, Newton
    assert_eq!((a.timestep, a.tolerance), (b.timestep, b.tolerance));
    assert_eq!(faithful.model.body_mass(), fast.model.body_mass());
    assert_eq!(faithful.model.body_inertia(), fast.model.body_inertia());
    // The same episode starts identically and then plays out under the other solver.
    let mut g = [&faithful, &fast].map(|s| MujocoGame::new(GameKind::SumoHumans, s, GameOptions::default()));
    let mut obs = [vec![0.0; 395], vec![0.0; 395]];
    for (i, game) in g.iter_mut().enumerate() {
        game.reset(9);
        game.observe(0, &mut obs[i]);
    }
    assert_eq!(obs[0], obs[1]);
    let act = vec![0.2f32; 17];
    for (i, game) in g.iter_mut().enumerate() {
        game.step([&act, &act]);
        game.observe(0, &mut obs[i]);
    }
    assert_ne!(obs[0], obs[1]);
}

/// Both seats' observations (as bits) and the step results of `steps` steps
/// with actions that vary from step to step.
fn trajectory(g: &mut MujocoGame, steps: usize) -> Vec<(Vec<u32>, feint_games::Step)> {
    let mut out = Vec::new();
    for t in 0..steps {
        let act: Vec<Vec<f32>> = (0..2)
            .map(|s| (0..g.spec().act_dim[s]).map(|i| ((i * 7 + t * 3 + s) as f32 * 0.37).sin() * 0.4).collect())
            .collect();
        let obs: Vec<u32> = (0..2)
            .flat_map(|seat| {
                let mut o = vec![0.0f32; g.spec().obs_dim[seat]];
                g.observe(seat, &mut o);
                o.into_iter().map(f32::to_bits)
            })
            .collect();
        let step = g.step([&act[0], &act[1]]);
        let done = step.done;
        out.push((obs, step));
        if done {
            break;
        }
    }
    out
}

#[test]
fn a_restored_episode_continues_bit_for_bit() {
    for kind in GameKind::ALL {
        let scene = kind.scene(&assets(), Physics::Faithful).unwrap();
        let mut a = MujocoGame::new(kind, &scene, GameOptions::default());
        a.reset(5);
        trajectory(&mut a, 25);
        let state = a.save_state().unwrap();
        // A fresh game in another episode (another sumo arena) takes the state over.
        let mut b = MujocoGame::new(kind, &scene, GameOptions::default());
        b.reset(6);
        b.load_state(&state).unwrap();
        assert_eq!(b.save_state().unwrap(), state, "{kind}: the snapshot round-trips");
        assert_eq!(trajectory(&mut a, 40), trajectory(&mut b, 40), "{kind}");
    }
    let ants = game(GameKind::SumoAnts).save_state().unwrap();
    let err = game(GameKind::SumoHumans).load_state(&ants).unwrap_err();
    assert!(err.contains("sumo-humans"), "{err}");
    assert!(game(GameKind::SumoAnts).load_state(&ants[..ants.len() - 8]).is_err());
}
