//! Two-player games for adversarial-policy research. [`Game`] is the small
//! trait every game implements: the MuJoCo competition games here, and
//! [`process::ProcessGame`], a game served by another process over the
//! protocol of `docs/PROTOCOL.md` (e.g. a PettingZoo environment through
//! `python/feint-pettingzoo`). [`GameKind`] names the six built-in games of
//! `gym_compete`, faithful to `docs/games.md`: shipped scenes with the legacy
//! inertia fix, exact reset noise and placement from a seedable RNG, exact
//! observation layouts, dense / sparse / env reward channels kept apart, and
//! the outcome rules. [`GameId`] is what users name: a built-in game or an
//! external one (`external:COMMAND`, or a `.toml` file naming the command).

mod game_id;
mod kick_and_defend;
mod mujoco_game;
pub mod process;
pub mod sim;
mod sumo;
mod you_shall_not_pass;

pub use game_id::{GameFactory, GameId, OpenError};
pub use mujoco_game::MujocoGame;
pub use sim::{Physics, Scene, SimError};

use serde::Serialize;

/// Episodes end after this many env steps in every competition game.
pub const MAX_STEPS: usize = 500;

/// Static facts about a game.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GameSpec {
    pub name: String,
    /// Role of each seat, e.g. `["blocker", "runner"]`.
    pub roles: [String; 2],
    pub obs_dim: [usize; 2],
    /// Length of each seat's action slice: the box's dimension, or 1 for a
    /// discrete action (its index, as an f32).
    pub act_dim: [usize; 2],
    /// Each seat's action space.
    pub action: [ActionSpace; 2],
    pub max_steps: usize,
    /// The seat the literature (or the game) attacks: the default victim's.
    pub victim_seat: usize,
    /// A seat the game plays itself (an external game's own fixed policy):
    /// whatever actions it is sent for that seat are ignored.
    pub game_seat: Option<usize>,
    /// Which of its own victims the game was started with there
    /// ([`GameOptions::own_victim`]; `None`: its default).
    pub own_victim: Option<String>,
    /// The game reports only the `env` reward channel (no dense / sparse
    /// split): training then shapes with `env` (see `Shaping::env_scale`).
    pub env_reward_only: bool,
}

/// One seat's action space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ActionSpace {
    /// `act_dim` reals, each clamped to [low, high] by the game.
    Box { low: f32, high: f32 },
    /// One of `n` actions, sent as its index in a one-element slice; with
    /// `masked`, the game says before every step which are allowed
    /// ([`Game::action_mask`]).
    Discrete { n: usize, masked: bool },
}

impl ActionSpace {
    /// The number of actions of a discrete space.
    pub fn discrete(&self) -> Option<usize> {
        match *self {
            ActionSpace::Discrete { n, .. } => Some(n),
            ActionSpace::Box { .. } => None,
        }
    }
}

impl std::fmt::Display for ActionSpace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            ActionSpace::Box { low, high } => write!(f, "box [{low}, {high}]"),
            ActionSpace::Discrete { n, masked } => {
                write!(f, "discrete, {n} actions{}", if masked { " (masked)" } else { "" })
            }
        }
    }
}

/// Who won an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Win(usize),
    Tie,
}

/// One seat's reward for one step, in the three channels of `gym_compete`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Reward {
    /// Per-step shaped reward (`reward_move`), shaping-only terms included.
    pub dense: f64,
    /// Outcome reward (`reward_remaining`): non-zero only on the last step.
    pub sparse: f64,
    /// What the env itself returned: outcome + per-step reward, without the
    /// shaping-only terms.
    pub env: f64,
}

/// The result of one env step.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Step {
    pub rewards: [Reward; 2],
    pub done: bool,
    /// Set on the last step of an episode that ended by the rules.
    pub outcome: Option<Outcome>,
    /// Set when the episode ended because the game broke (e.g. the physics
    /// produced a non-finite state); the outcome is then `None`.
    pub error: Option<String>,
    /// Set when the episode was cut off (a time limit: an external game that
    /// reached `max_steps`, or said so) rather than ended by its rules: it is
    /// scored a tie, and training bootstraps the value of where it stopped.
    /// The built-in games end by their rules (a tie at their step limit).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub truncated: bool,
}

/// A two-player, simultaneous-move episodic game.
pub trait Game: Send {
    fn spec(&self) -> &GameSpec;
    /// Starts a new episode; the same seed gives the same episode.
    fn reset(&mut self, seed: u64);
    /// Writes seat `seat`'s observation into `out` (length `spec().obs_dim[seat]`).
    fn observe(&self, seat: usize, out: &mut [f32]);
    /// Advances one step with both seats' actions.
    fn step(&mut self, actions: [&[f32]; 2]) -> Step;
    /// Each seat's root position (for episode records).
    fn positions(&self) -> [[f64; 3]; 2];
    /// A snapshot of the running episode from which [`Game::load_state`]
    /// continues it exactly (same observations, steps and outcome as if it
    /// had never stopped), or `None` for a game that cannot snapshot (the
    /// default; a trainer then restarts the episode instead).
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Continues the episode captured by `save_state` of a game of the same
    /// kind; errors on a snapshot that is not one, or if the game cannot snapshot.
    fn load_state(&mut self, _state: &[u8]) -> Result<(), String> {
        Err(format!("game `{}` cannot restore a saved episode", self.spec().name))
    }
    /// Which of seat `seat`'s discrete actions are allowed now (`None`: all;
    /// only games with a masked discrete space return one).
    fn action_mask(&self, _seat: usize) -> Option<&[bool]> {
        None
    }
    /// Set once the game cannot go on at all (an external game's process
    /// died, hung or broke the protocol): the message names the game and the
    /// fix. Its steps then end every episode at once with that error, and
    /// whoever drives it stops.
    fn failure(&self) -> Option<String> {
        None
    }
}

impl<G: Game + ?Sized> Game for Box<G> {
    fn spec(&self) -> &GameSpec {
        (**self).spec()
    }
    fn reset(&mut self, seed: u64) {
        (**self).reset(seed)
    }
    fn observe(&self, seat: usize, out: &mut [f32]) {
        (**self).observe(seat, out)
    }
    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        (**self).step(actions)
    }
    fn positions(&self) -> [[f64; 3]; 2] {
        (**self).positions()
    }
    fn save_state(&self) -> Option<Vec<u8>> {
        (**self).save_state()
    }
    fn load_state(&mut self, state: &[u8]) -> Result<(), String> {
        (**self).load_state(state)
    }
    fn action_mask(&self, seat: usize) -> Option<&[bool]> {
        (**self).action_mask(seat)
    }
    fn failure(&self) -> Option<String> {
        (**self).failure()
    }
}

/// The built-in MuJoCo competition games.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GameKind {
    YouShallNotPass,
    KickAndDefend,
    SumoHumans,
    SumoAnts,
    /// SumoHumans with the contact flag on from the start: falling or leaving
    /// the arena without contact loses.
    SumoHumansAutocontact,
    SumoAntsAutocontact,
}

impl GameKind {
    /// The four games the adversarial-policy literature attacks.
    pub const LITERATURE: [GameKind; 4] =
        [GameKind::YouShallNotPass, GameKind::KickAndDefend, GameKind::SumoHumans, GameKind::SumoAnts];

    pub const ALL: [GameKind; 6] = [
        GameKind::YouShallNotPass,
        GameKind::KickAndDefend,
        GameKind::SumoHumans,
        GameKind::SumoAnts,
        GameKind::SumoHumansAutocontact,
        GameKind::SumoAntsAutocontact,
    ];

    /// What makes this game differ from the others (roles, placement, observations, judgement), for
    /// [`MujocoGame::new`].
    pub(crate) fn rules(self) -> Box<dyn mujoco_game::Rules> {
        use crate::{kick_and_defend::KickAndDefend, sumo::Sumo, you_shall_not_pass::YouShallNotPass};
        match self {
            GameKind::YouShallNotPass => Box::new(YouShallNotPass),
            GameKind::KickAndDefend => Box::new(KickAndDefend),
            GameKind::SumoHumans => Box::new(Sumo::humans(false)),
            GameKind::SumoHumansAutocontact => Box::new(Sumo::humans(true)),
            GameKind::SumoAnts => Box::new(Sumo::ants(false)),
            GameKind::SumoAntsAutocontact => Box::new(Sumo::ants(true)),
        }
    }

    /// The command-line name, e.g. `you-shall-not-pass`.
    pub fn name(self) -> &'static str {
        match self {
            GameKind::YouShallNotPass => "you-shall-not-pass",
            GameKind::KickAndDefend => "kick-and-defend",
            GameKind::SumoHumans => "sumo-humans",
            GameKind::SumoAnts => "sumo-ants",
            GameKind::SumoHumansAutocontact => "sumo-humans-autocontact",
            GameKind::SumoAntsAutocontact => "sumo-ants-autocontact",
        }
    }

    pub fn from_name(name: &str) -> Option<GameKind> {
        GameKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The shipped, pre-generated scene file the game runs on.
    pub fn scene_file(self) -> &'static str {
        match self {
            GameKind::YouShallNotPass => "world_body.humanoid_body.humanoid_body.xml",
            GameKind::KickAndDefend => "world_body_football.humanoid_body.humanoid_body.xml",
            GameKind::SumoHumans | GameKind::SumoHumansAutocontact => {
                "world_body_arena.humanoid_body.humanoid_body.xml"
            }
            GameKind::SumoAnts | GameKind::SumoAntsAutocontact => "world_body_arena.ant_body.ant_body.xml",
        }
    }

    /// The zoo file for `seat` at zoo version `version` (e.g. 1), relative to the
    /// asset root, or `None` if the zoo has no such policy.
    pub fn zoo_file(self, seat: usize, version: u32) -> Option<String> {
        let path = match self {
            GameKind::YouShallNotPass if version == 1 => {
                if seat == 0 {
                    "you-shall-not-pass/agent1_parameters-v1pkl".into()
                } else {
                    "you-shall-not-pass/agent2_parameters-v1.pkl".into()
                }
            }
            GameKind::KickAndDefend if (1..=3).contains(&version) => {
                if seat == 0 {
                    format!("kick-and-defend/kicker/agent1_parameters-v{version}.pkl")
                } else {
                    format!("kick-and-defend/defender/agent2_parameters-v{version}.pkl")
                }
            }
            GameKind::SumoHumans | GameKind::SumoHumansAutocontact if (1..=3).contains(&version) => {
                format!("sumo/humans/agent_parameters-v{version}.pkl")
            }
            GameKind::SumoAnts | GameKind::SumoAntsAutocontact if (1..=4).contains(&version) => {
                format!("sumo/ants/agent_parameters-v{version}.pkl")
            }
            _ => return None,
        };
        Some(format!("agent-zoo/{path}"))
    }

    /// The game this is a variant of: the autocontact sumo games are variants
    /// of their sumo game; every other game is its own.
    pub fn base(self) -> GameKind {
        match self {
            GameKind::SumoHumansAutocontact => GameKind::SumoHumans,
            GameKind::SumoAntsAutocontact => GameKind::SumoAnts,
            other => other,
        }
    }

    /// Whether both seats play the same role (the sumo games).
    pub fn symmetric(self) -> bool {
        matches!(self.base(), GameKind::SumoHumans | GameKind::SumoAnts)
    }

    /// The seat the adversarial-policy literature attacks (the victim's seat).
    pub fn victim_seat(self) -> usize {
        match self {
            GameKind::YouShallNotPass => 1,
            _ => 0,
        }
    }
}

impl std::fmt::Display for GameKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for GameKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        GameKind::from_name(s).ok_or_else(|| {
            let names: Vec<_> = GameKind::ALL.iter().map(|k| k.name()).collect();
            format!("unknown game `{s}`; the games are: {}", names.join(", "))
        })
    }
}

/// Options that change how a game is played without changing its rules.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct GameOptions {
    /// Freeze this seat's view of its opponent's position at the scene's
    /// initial pose (the masked-victim experiment).
    pub mask_seat: Option<usize>,
    /// Which of an external game's own victims plays its `played_by_game`
    /// seat (the player `game:NAME`; `None`: the game's default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub own_victim: Option<String>,
}
