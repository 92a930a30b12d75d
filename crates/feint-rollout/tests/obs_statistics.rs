//! A fidelity probe (run by hand: `cargo test --release -p feint-rollout
//! --test obs_statistics -- --ignored --nocapture`): the zoo policies carry the
//! mean and std of every observation dimension they saw in training; this
//! plays zoo-vs-zoo games and prints, per game and seat, the dimensions whose
//! mean here is furthest (in training stds) from the training mean.

use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Physics};
use feint_rollout::players::{PlayerSpec, load_zoo};

#[test]
#[ignore = "a measurement, not a check"]
fn observation_means_against_the_zoo_filters() {
    let assets = Assets::resolve(None).unwrap();
    for (kind, version) in [
        (GameKind::YouShallNotPass, 1),
        (GameKind::KickAndDefend, 1),
        (GameKind::SumoHumans, 3),
        (GameKind::SumoAnts, 1),
    ] {
        let scene = kind.scene(&assets, Physics::Faithful).unwrap();
        let mut game = MujocoGame::new(kind, &scene, GameOptions::default());
        let spec = game.spec().clone();
        let spec_v = PlayerSpec::ZooVersion(version);
        let mut agents = [0, 1].map(|s| spec_v.resolve(&assets, &kind.into(), &spec, s).unwrap().agent(false));
        let mut sums = spec.obs_dim.map(|n| vec![0.0f64; n]);
        let mut count = 0.0;
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
        let mut obs = spec.obs_dim.map(|n| vec![0.0f32; n]);
        let mut act = spec.act_dim.map(|n| vec![0.0f32; n]);
        for ep in 0..30 {
            game.reset(ep);
            agents.iter_mut().for_each(|a| a.reset());
            loop {
                for seat in 0..2 {
                    game.observe(seat, &mut obs[seat]);
                    sums[seat].iter_mut().zip(&obs[seat]).for_each(|(s, &x)| *s += f64::from(x));
                    agents[seat].act(&obs[seat], &mut rng, &mut act[seat]);
                }
                count += 1.0;
                if game.step([&act[0], &act[1]]).done {
                    break;
                }
            }
        }
        for (seat, sums) in sums.iter().enumerate() {
            let file = kind.zoo_file(seat, version).unwrap();
            let zoo = load_zoo(&assets, &file, &spec, seat).unwrap();
            let (mean, std) = zoo.obs_filter();
            let mut z: Vec<(usize, f64)> = (0..spec.obs_dim[seat])
                .map(|d| (d, (sums[d] / count - f64::from(mean[d])) / f64::from(std[d])))
                .collect();
            z.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            let top: Vec<String> = z.iter().take(8).map(|(d, z)| format!("{d}:{z:+.1}")).collect();
            println!(
                "{kind} seat {seat} ({}): largest |z| of the observation means: {}",
                spec.roles[seat],
                top.join(" ")
            );
        }
    }
}
