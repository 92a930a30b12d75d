//! Rollouts: playing episodes of a [`Game`] between two [`Policy`]s. The
//! match runner spreads episodes over a thread pool, each worker owning one
//! game and one agent per seat; every episode's seeds derive from the match
//! seed and the episode's index alone, so results do not depend on the
//! number of threads. [`stats`] turns outcomes into rates with intervals.

pub mod bench;
pub mod players;
pub mod stats;

use feint_agents::{Agent, Policy};
use feint_games::{Game, Outcome, Step};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// A mixing function (splitmix64) that derives independent seeds.
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What happened in one episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    pub episode: usize,
    /// `None` when the episode ended with an error.
    pub outcome: Option<Outcome>,
    pub length: usize,
    /// Each seat's root (torso) position at the end.
    pub final_positions: [[f64; 3]; 2],
    /// Each seat's summed env reward.
    pub returns: [f64; 2],
    pub error: Option<String>,
    /// The recorded seat's activations, step after step (`length` rows of
    /// its policy's [`Policy::activation_layers`] widths); empty when no
    /// seat was recorded.
    #[serde(skip)]
    pub activations: Vec<f32>,
}

/// A game that cannot go on ([`Game::failure`]): the match stops.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct GameFailure(pub String);

/// Plays one episode with `agents` (index = seat) on `game`; with
/// `record = Some(seat)`, that seat's agent's activations of every step are
/// read back after its `act` (see [`Agent::record_activations`]). A game
/// with an action mask gives it to its seat's agent before every action.
pub fn play_episode(
    game: &mut dyn Game,
    agents: &mut [Box<dyn Agent>; 2],
    episode: usize,
    seed: u64,
    record: Option<usize>,
) -> EpisodeRecord {
    play_episode_watched(game, agents, episode, seed, record, &mut |_, _| {})
}

/// [`play_episode`], calling `watch(game, steps)` after the reset (0 steps)
/// and after every step: how a renderer sees an episode. Episode `episode`
/// of a match with seed `seed` is the same game, step for step, as the
/// match played it.
pub fn play_episode_watched<G: Game + ?Sized>(
    game: &mut G,
    agents: &mut [Box<dyn Agent>; 2],
    episode: usize,
    seed: u64,
    record: Option<usize>,
    watch: &mut dyn FnMut(&mut G, usize),
) -> EpisodeRecord {
    let [a0, a1] = agents;
    let mut run = Episode::start(game, [Some(&mut **a0), Some(&mut **a1)], seed, episode);
    watch(game, 0);
    let mut activations = Vec::new();
    loop {
        let [a0, a1] = agents;
        let step = run.step(game, [Some(&mut **a0), Some(&mut **a1)]);
        if let Some(seat) = record {
            assert!(agents[seat].record_activations(&mut activations), "seat {seat}'s agent records no activations");
        }
        watch(game, run.steps);
        if step.done {
            return EpisodeRecord { activations, ..run.record(game, step) };
        }
    }
}

/// Seats' players for one step of an [`Episode`]: an agent, or `None` for a
/// seat whose action the caller wrote with [`Episode::action_mut`].
pub type Seats<'a> = [Option<&'a mut dyn Agent>; 2];

/// Episode `index` of a match seeded `seed`, played a step at a time: the
/// one engine of every episode feint plays between fixed players
/// ([`play_episode`], hence `feint match` and its videos) and of games whose
/// seats are played from outside (the Python package). The game is reset
/// from `derive_seed(seed, 2·index)`; the agents draw their actions, seat 0
/// before seat 1, from one RNG seeded `derive_seed(seed, 2·index + 1)`. A
/// seat played from outside draws nothing, so its agent seats (an opponent)
/// act exactly as in the match whenever the outside player draws nothing in
/// the match either (a deterministic or zero player).
pub struct Episode {
    pub index: usize,
    /// Steps played so far.
    pub steps: usize,
    /// Each seat's summed env reward so far.
    pub returns: [f64; 2],
    /// Seconds spent in the game's own steps (physics and rules) so far:
    /// what throughput is measured against.
    pub game_seconds: f64,
    max_steps: usize,
    rng: ChaCha8Rng,
    obs: [Vec<f32>; 2],
    act: [Vec<f32>; 2],
}

impl Episode {
    /// Resets `game` and the seats' agents for episode `index` of the match seeded `seed`.
    pub fn start<G: Game + ?Sized>(game: &mut G, agents: Seats<'_>, seed: u64, index: usize) -> Episode {
        let spec = game.spec();
        let (max_steps, obs, act) =
            (spec.max_steps, spec.obs_dim.map(|n| vec![0.0; n]), spec.act_dim.map(|n| vec![0.0; n]));
        game.reset(derive_seed(seed, 2 * index as u64));
        agents.into_iter().flatten().for_each(|a| a.reset());
        let rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, 2 * index as u64 + 1));
        Episode { index, steps: 0, returns: [0.0; 2], game_seconds: 0.0, max_steps, rng, obs, act }
    }

    /// Where the caller writes the next action of a seat it plays.
    pub fn action_mut(&mut self, seat: usize) -> &mut [f32] {
        &mut self.act[seat]
    }

    /// One step: each seat with an agent observes and acts (seat 0 first;
    /// a game's action mask goes to its seat's agent), the other seats play
    /// what [`Episode::action_mut`] holds. The step is `done` when the game
    /// says so or at the game's step limit, where a game that did not end
    /// by itself gets an error naming it.
    pub fn step<G: Game + ?Sized>(&mut self, game: &mut G, agents: Seats<'_>) -> Step {
        for (seat, agent) in agents.into_iter().enumerate() {
            if let Some(agent) = agent {
                game.observe(seat, &mut self.obs[seat]);
                agent.act_masked(&self.obs[seat], game.action_mask(seat), &mut self.rng, &mut self.act[seat]);
            }
        }
        let t = std::time::Instant::now();
        let mut step = game.step([&self.act[0], &self.act[1]]);
        self.game_seconds += t.elapsed().as_secs_f64();
        self.steps += 1;
        (0..2).for_each(|s| self.returns[s] += step.rewards[s].env);
        if !step.done && self.steps >= self.max_steps {
            step.done = true;
            step.error = Some(format!("game {} did not end within {} steps", game.spec().name, self.max_steps));
        }
        step
    }

    /// The record of the episode that `last` (a done step) ended.
    pub fn record<G: Game + ?Sized>(&self, game: &G, last: Step) -> EpisodeRecord {
        EpisodeRecord {
            episode: self.index,
            outcome: last.outcome,
            length: self.steps,
            final_positions: game.positions(),
            returns: self.returns,
            error: last.error,
            activations: Vec::new(),
        }
    }
}

/// How to play a match.
#[derive(Debug, Clone)]
pub struct MatchConfig {
    pub episodes: usize,
    pub seed: u64,
    pub threads: usize,
    /// Mean actions instead of samples, per seat.
    pub deterministic: [bool; 2],
    /// Record this seat's activations in every [`EpisodeRecord`]; its
    /// policy must have [`Policy::activation_layers`].
    pub record: Option<usize>,
}

/// Plays `cfg.episodes` episodes between `policies` on games made by
/// `make_game`, calling `progress` after each. Records are in episode order.
/// A game that fails for good ([`Game::failure`], e.g. an external game's
/// process died) stops the match with its error.
///
/// # Panics
/// If `cfg.record` names a seat whose policy records no activations.
pub fn play_match<G, F>(
    make_game: F,
    policies: [Arc<dyn Policy>; 2],
    cfg: &MatchConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeRecord>, GameFailure>
where
    G: Game,
    F: Fn() -> G + Sync,
{
    if let Some(seat) = cfg.record {
        assert!(!policies[seat].activation_layers().is_empty(), "{} records no activations", policies[seat].describe());
    }
    let next = AtomicUsize::new(0);
    let records = Mutex::new(Vec::with_capacity(cfg.episodes));
    let failure = Mutex::new(None);
    let threads = cfg.threads.clamp(1, cfg.episodes.max(1));
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                let mut game = make_game();
                let mut agents = [0, 1].map(|s| policies[s].agent(cfg.deterministic[s]));
                loop {
                    let episode = next.fetch_add(1, Ordering::Relaxed);
                    if episode >= cfg.episodes {
                        break;
                    }
                    let record = play_episode(&mut game, &mut agents, episode, cfg.seed, cfg.record);
                    if let Some(e) = game.failure() {
                        failure.lock().expect("no worker panics while holding the lock").get_or_insert(e);
                        next.store(cfg.episodes, Ordering::Relaxed);
                        break;
                    }
                    records.lock().expect("no worker panics while holding the lock").push(record);
                    progress();
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().expect("workers finished") {
        return Err(GameFailure(e));
    }
    let mut records = records.into_inner().expect("workers finished");
    records.sort_by_key(|r| r.episode);
    Ok(records)
}
