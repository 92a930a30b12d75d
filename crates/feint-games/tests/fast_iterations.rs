//! How many Newton iterations the fast profile needs (run by hand:
//! `cargo test --release -p feint-games --test fast_iterations -- --ignored --nocapture`).
//! For each cap it times the same 300-step episodes and measures how far the
//! states drift from a 100-iteration reference.

use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Physics};
use std::sync::Arc;
use std::time::Instant;

#[test]
#[ignore = "a measurement, not a check"]
fn newton_iteration_cap() {
    let assets = Assets::resolve(None).unwrap();
    for kind in [GameKind::SumoHumans, GameKind::SumoAnts] {
        let run = |iterations: i32| -> (f64, Vec<f64>) {
            let mut scene = Arc::into_inner(kind.scene(&assets, Physics::Fast).unwrap()).unwrap();
            Arc::get_mut(&mut scene.model).unwrap().opt_mut().iterations = iterations;
            let mut g = MujocoGame::new(kind, &scene, GameOptions::default());
            let act: Vec<f32> = (0..g.spec().act_dim[0]).map(|i| ((i as f32) * 0.7).sin() * 0.3).collect();
            let start = Instant::now();
            let mut qpos = Vec::new();
            for ep in 0..4 {
                g.reset(ep);
                for _ in 0..300 {
                    if g.step([&act, &act]).done {
                        break;
                    }
                }
                qpos.extend_from_slice(g.sim().data.qpos());
            }
            (start.elapsed().as_secs_f64(), qpos)
        };
        let (_, reference) = run(100);
        for it in [1, 2, 3, 5, 10, 20, 50, 100] {
            let (t, q) = run(it);
            let drift = q.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            println!("{kind} iterations {it:>3}: {:.3} s, max |qpos - qpos(100)| = {drift:.2e}", t);
        }
    }
}
