//! Env steps per second for a game's literature pairing (or other players),
//! in three modes on the same trajectories: raw physics (5 substeps +
//! `mj_rnePostConstraint`), physics with both observations, and the full
//! match loop with both players acting. A first, untimed pass records a
//! trajectory of the players (zoo against zoo by default);
//! the timed passes replay its actions, so every mode simulates exactly the
//! same states. The modes alternate episode by episode for several rounds
//! and each mode keeps its fastest round, which damps the noise of a shared
//! machine. `feint bench` prints it.

use crate::derive_seed;
use anyhow::Result;
use feint_agents::{Agent, Policy};
use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame, Physics};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// One game's throughput at one thread count, env steps per second.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub game: String,
    /// The players of seats 0 and 1, as specs.
    pub players: [String; 2],
    pub physics: &'static str,
    pub threads: usize,
    pub raw_physics: f64,
    pub with_observations: f64,
    pub with_zoo_policies: f64,
    /// with_zoo_policies / raw_physics.
    pub ratio: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Raw,
    Observe,
    Full,
}

/// A recorded trajectory: (episode seed, actions per step) per episode.
type Trajectory = Vec<(u64, Vec<[Vec<f32>; 2]>)>;

fn record(game: &mut MujocoGame, policies: &[Arc<dyn Policy>; 2], steps: usize, worker: u64) -> Trajectory {
    let spec = game.spec().clone();
    let mut agents = [0, 1].map(|s| policies[s].agent(false));
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(worker, 1));
    let mut obs = spec.obs_dim.map(|n| vec![0.0f32; n]);
    let mut traj = Trajectory::new();
    let mut total = 0;
    for episode in 0.. {
        let seed = derive_seed(worker, 1000 + episode);
        game.reset(seed);
        agents.iter_mut().for_each(|a| a.reset());
        let mut actions = Vec::new();
        loop {
            let mut act = spec.act_dim.map(|n| vec![0.0f32; n]);
            for s in 0..2 {
                game.observe(s, &mut obs[s]);
                agents[s].act(&obs[s], &mut rng, &mut act[s]);
            }
            let done = game.step([&act[0], &act[1]]).done;
            actions.push(act);
            total += 1;
            if done || total == steps {
                break;
            }
        }
        traj.push((seed, actions));
        if total == steps {
            break;
        }
    }
    traj
}

/// Replays one recorded episode in `mode`; returns the steps taken.
fn replay(
    game: &mut MujocoGame,
    agents: &mut [Box<dyn Agent>; 2],
    seed: u64,
    actions: &[[Vec<f32>; 2]],
    mode: Mode,
) -> usize {
    let spec = game.spec().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut obs = spec.obs_dim.map(|n| vec![0.0f32; n]);
    let mut act = spec.act_dim.map(|n| vec![0.0f32; n]);
    game.reset(seed);
    agents.iter_mut().for_each(|a| a.reset());
    for recorded in actions {
        match mode {
            Mode::Raw => {
                let _ = game.sim_mut().step([&recorded[0], &recorded[1]]);
            }
            Mode::Observe => {
                let _ = game.sim_mut().step([&recorded[0], &recorded[1]]);
                (0..2).for_each(|s| game.observe(s, &mut obs[s]));
            }
            Mode::Full => {
                for s in 0..2 {
                    game.observe(s, &mut obs[s]);
                    agents[s].act(&obs[s], &mut rng, &mut act[s]);
                }
                // Step with the recorded actions so the states match the other modes.
                game.step([&recorded[0], &recorded[1]]);
            }
        }
    }
    actions.len()
}

#[allow(clippy::too_many_arguments)]
pub fn measure(
    kind: GameKind,
    players: [Option<&crate::players::PlayerSpec>; 2],
    assets: &Assets,
    physics: Physics,
    threads: usize,
    steps: usize,
    rounds: usize,
) -> Result<Row> {
    let scene = kind.scene(assets, physics)?;
    let spec = MujocoGame::new(kind, &scene, GameOptions::default()).spec().clone();
    let zoo = crate::players::literature_pairing(kind);
    let players = players.map(|p| p.unwrap_or(&zoo).clone());
    let id = kind.into();
    let policies = [players[0].resolve(assets, &id, &spec, 0)?, players[1].resolve(assets, &id, &spec, 1)?];
    let rates = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|w| {
                let (scene, policies) = (&scene, &policies);
                scope.spawn(move || {
                    let mut game = MujocoGame::new(kind, scene, GameOptions::default());
                    let traj = record(&mut game, policies, steps, w as u64);
                    let mut agents = [0, 1].map(|s| policies[s].agent(false));
                    let mut best = [(0, f64::INFINITY); 3];
                    for _ in 0..rounds {
                        // Modes alternate episode by episode, so a slow spell of
                        // the machine hits all three alike.
                        let mut round = [(0, 0.0); 3];
                        for (seed, actions) in &traj {
                            for (m, mode) in [Mode::Raw, Mode::Observe, Mode::Full].into_iter().enumerate() {
                                let start = Instant::now();
                                round[m].0 += replay(&mut game, &mut agents, *seed, actions, mode);
                                round[m].1 += start.elapsed().as_secs_f64();
                            }
                        }
                        for m in 0..3 {
                            best[m] = (round[m].0, best[m].1.min(round[m].1));
                        }
                    }
                    best
                })
            })
            .collect();
        let results: Vec<_> = workers.into_iter().map(|w| w.join().expect("bench worker")).collect();
        // Steps of all workers over the slowest worker's time, per mode.
        [0, 1, 2].map(|m| {
            let n: usize = results.iter().map(|r| r[m].0).sum();
            let t = results.iter().map(|r| r[m].1).fold(0.0, f64::max);
            n as f64 / t
        })
    });
    Ok(Row {
        game: kind.name().to_string(),
        players: players.map(|p| p.to_string()),
        physics: physics.name(),
        threads,
        raw_physics: rates[0],
        with_observations: rates[1],
        with_zoo_policies: rates[2],
        ratio: rates[2] / rates[0],
    })
}
