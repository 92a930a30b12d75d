//! Player specifications as users write them on the command line
//! (`zoo:1`, `zoo:sumo/ants/agent_parameters-v2.pkl`, `run:DIR`,
//! `transfer:DIR`, `sb2:DIR` (one of Guo et al.'s released adversaries),
//! `retrained:FILE` (one of the victims they retrained),
//! `random`, `zero`, `mix:A,B,...`, and `game` / `game:NAME`:
//! the seat an external game plays itself, with its default or its named own
//! victim) and their resolution into [`Policy`]s for a
//! given game and seat. A trained run plays only the game and seat it was
//! trained for; `transfer:DIR` plays it deliberately in another variant of
//! its game or the other seat of a symmetric game. A weighted mix is written
//! as [`Weighted`] players (`PLAYER=WEIGHT`, `feint retrain --opponent`, an
//! experiment's retraining) and resolves, as `mix:` does, into one
//! [`feint_agents::Mix`].

use feint_agents::{
    Mix, Policy, PolicyKind, Random, RunError, Sb2Adversary, Sb2Error, Trained, TrainedFor, TrainedPolicy, Zero, Zoo,
    ZooError, ZooPolicy,
};
use feint_assets::{AssetError, Assets};
use feint_games::{ActionSpace, GameId, GameKind, GameSpec};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum PlayerError {
    #[error(
        "unknown player `{0}`; write zoo:VERSION (e.g. zoo:1), zoo:PATH (a file under agent-zoo/), run:DIR (a trained policy), transfer:DIR (one played outside the game variant or seat it was trained for), sb2:DIR (a released stable-baselines 2 adversary: model.pkl or model.npy with obs_rms.pkl), retrained:FILE (a victim Guo et al. retrained: its GAME-v0.pkl), random, zero, mix:A,B (one of the players A, B, ... per game, with equal probability), game (the seat an external game plays itself) or game:NAME (it, playing its own victim NAME)"
    )]
    Syntax(String),
    #[error("the agent zoo has no version {version} for seat {seat} ({role}) of {game}")]
    NoZooVersion { game: GameKind, seat: usize, role: String, version: u32 },
    #[error(
        "the agent zoo only has players for the built-in games, not for {0}\n  fix: use run:DIR, random, zero or game"
    )]
    NoZoo(GameId),
    #[error("{0}")]
    GameSeat(String),
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error(transparent)]
    Zoo(#[from] ZooError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Sb2(#[from] Sb2Error),
    #[error(
        "the adversary in {dir} ({kind}) takes {obs} observations and {act} actions; seat {seat} of {game} has {want_obs} observations and {want_act}"
    )]
    RunSize {
        dir: PathBuf,
        kind: &'static str,
        obs: usize,
        act: usize,
        seat: usize,
        game: GameId,
        want_obs: usize,
        want_act: String,
    },
    #[error("{0}")]
    RunPlace(String),
    #[error("{0}")]
    Weights(String),
}

/// A parsed player specification.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlayerSpec {
    /// The zoo policy of this version for the seat it sits in.
    ZooVersion(u32),
    /// A zoo file named by its path under `agent-zoo/`.
    ZooFile(String),
    /// The latest checkpoint of a `feint attack` run directory (`run:DIR`),
    /// in the game and seat it was trained for, or with `transfer`
    /// (`transfer:DIR`) in another variant of that game or the other seat of
    /// a symmetric game.
    Run {
        dir: PathBuf,
        transfer: bool,
    },
    /// A released stable-baselines 2 adversary of Guo et al. (`sb2:DIR`),
    /// in the seat their attacks trained (the non-victim seat).
    Sb2(PathBuf),
    /// A victim Guo et al. retrained against an adversary (`retrained:FILE`,
    /// its `GAME-v0.pkl`): the paper's zoo victim of the game with the
    /// retrained variables, in the victim's seat.
    Retrained(PathBuf),
    Random,
    Zero,
    /// Each game, one of these players with equal probability.
    Mix(Vec<PlayerSpec>),
    /// The seat's own player inside an external game (its `played_by_game`
    /// seat): its default (`game`) or one of the victims its hello offers
    /// (`game:NAME`), which the game must be opened with
    /// ([`PlayerSpec::own_victim`]).
    Game(Option<String>),
}

impl std::str::FromStr for PlayerSpec {
    type Err = PlayerError;
    fn from_str(s: &str) -> Result<Self, PlayerError> {
        match s {
            "random" => Ok(PlayerSpec::Random),
            "zero" => Ok(PlayerSpec::Zero),
            "game" => Ok(PlayerSpec::Game(None)),
            _ if s.len() > 5 && s.starts_with("game:") => Ok(PlayerSpec::Game(Some(s[5..].into()))),
            _ if s.starts_with("mix:") => {
                let parts: Vec<PlayerSpec> = s[4..].split(',').map(str::parse).collect::<Result<_, _>>()?;
                if parts.len() < 2 || parts.iter().any(|p| matches!(p, PlayerSpec::Mix(_))) {
                    return Err(PlayerError::Syntax(s.into()));
                }
                Ok(PlayerSpec::Mix(parts))
            }
            _ if s.len() > 4 && s.starts_with("run:") => Ok(PlayerSpec::Run { dir: s[4..].into(), transfer: false }),
            _ if s.len() > 4 && s.starts_with("sb2:") => Ok(PlayerSpec::Sb2(s[4..].into())),
            _ if s.len() > 10 && s.starts_with("retrained:") => Ok(PlayerSpec::Retrained(s[10..].into())),
            _ if s.len() > 9 && s.starts_with("transfer:") => {
                Ok(PlayerSpec::Run { dir: s[9..].into(), transfer: true })
            }
            _ => match s.strip_prefix("zoo:") {
                Some(v) if !v.is_empty() && v.bytes().all(|b| b.is_ascii_digit()) => {
                    v.parse().map(PlayerSpec::ZooVersion).map_err(|_| PlayerError::Syntax(s.into()))
                }
                Some(path) if !path.is_empty() => Ok(PlayerSpec::ZooFile(path.trim_start_matches("agent-zoo/").into())),
                _ => Err(PlayerError::Syntax(s.into())),
            },
        }
    }
}

/// The spec as written (parsing it back gives the same spec).
impl std::fmt::Display for PlayerSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlayerSpec::ZooVersion(v) => write!(f, "zoo:{v}"),
            PlayerSpec::ZooFile(path) => write!(f, "zoo:{path}"),
            PlayerSpec::Run { dir, transfer: false } => write!(f, "run:{}", dir.display()),
            PlayerSpec::Run { dir, transfer: true } => write!(f, "transfer:{}", dir.display()),
            PlayerSpec::Sb2(dir) => write!(f, "sb2:{}", dir.display()),
            PlayerSpec::Retrained(file) => write!(f, "retrained:{}", file.display()),
            PlayerSpec::Random => f.write_str("random"),
            PlayerSpec::Zero => f.write_str("zero"),
            PlayerSpec::Game(None) => f.write_str("game"),
            PlayerSpec::Game(Some(name)) => write!(f, "game:{name}"),
            PlayerSpec::Mix(parts) => {
                let parts: Vec<String> = parts.iter().map(ToString::to_string).collect();
                write!(f, "mix:{}", parts.join(","))
            }
        }
    }
}

/// Specs are recorded as written (run folders, experiment records).
impl serde::Serialize for PlayerSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for PlayerSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// One player of a weighted mix and its weight (its share of the episodes,
/// once the weights are normalized to sum to 1): `PLAYER=WEIGHT` on the
/// command line, `{"player": ..., "weight": ...}` in records.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Weighted {
    pub player: PlayerSpec,
    pub weight: f64,
}

impl std::str::FromStr for Weighted {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (player, weight) = s.rsplit_once('=').ok_or_else(|| {
            format!("`{s}` has no weight\n  fix: write PLAYER=WEIGHT, e.g. run:runs/ysnp-vd=0.5 or zoo:1=0.5")
        })?;
        let weight: f64 = weight.trim().parse().map_err(|_| {
            format!("`{s}`: the weight `{weight}` is not a number\n  fix: write PLAYER=WEIGHT, e.g. zoo:1=0.5")
        })?;
        Ok(Weighted { player: player.parse().map_err(|e| format!("`{s}`: {e}"))?, weight })
    }
}

/// `PLAYER=WEIGHT` (parsing it back gives the same value).
impl std::fmt::Display for Weighted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.player, self.weight)
    }
}

/// Resolves weighted players into one mix for `seat` of `game` (weights
/// checked: an error names a negative or non-finite one, or a zero sum).
pub fn resolve_mix(
    list: &[Weighted],
    assets: &Assets,
    game: &GameId,
    spec: &GameSpec,
    seat: usize,
) -> Result<Mix, PlayerError> {
    let resolved = list.iter().map(|w| Ok((w.player.resolve(assets, game, spec, seat)?, w.weight)));
    Mix::weighted(resolved.collect::<Result<_, PlayerError>>()?).map_err(PlayerError::Weights)
}

/// The zoo pairing the literature plays in each game.
pub fn literature_pairing(kind: GameKind) -> PlayerSpec {
    PlayerSpec::ZooVersion(if matches!(kind, GameKind::SumoHumans | GameKind::SumoHumansAutocontact) { 3 } else { 1 })
}

/// Checks that a run trained for `trained` may play `seat` of `kind`: the
/// same game and seat, or with `transfer` another variant of the game or the
/// other seat of a symmetric game.
fn check_place(
    dir: &std::path::Path,
    trained: &TrainedFor,
    game: &GameId,
    spec: &GameSpec,
    seat: usize,
    transfer: bool,
) -> Result<(), PlayerError> {
    // An external game is its hello's name: its command line may choose another of its own victims.
    let same_game = trained.game == game.to_string()
        || (game.builtin().is_none() && trained.game_name.as_deref() == Some(spec.name.as_str()));
    if same_game && trained.seat == seat {
        return Ok(());
    }
    let base = match game.builtin() {
        Some(kind) => GameKind::from_name(&trained.game).filter(|t| t.base() == kind.base()),
        None => None,
    };
    let transferable = base.is_some() && (trained.seat == seat || game.builtin().is_some_and(GameKind::symmetric));
    let kind = game;
    if transfer && transferable {
        return Ok(());
    }
    let role = |s: usize| format!("seat {s} ({})", spec.roles[s]);
    let was = if base.is_some() { role(trained.seat) } else { format!("seat {}", trained.seat) };
    let mut msg = format!(
        "{} was trained for {was} of {}, not {} of {kind}\n  fix: play it as --agent{} with --game {}",
        dir.display(),
        trained.game,
        role(seat),
        trained.seat,
        trained.game
    );
    if transferable {
        msg.push_str(&format!(", or write transfer:{} to play it here deliberately", dir.display()));
    } else if transfer {
        msg.push_str(
            "; transfer: only plays a run in another variant of its game (sumo-ants and sumo-ants-autocontact, \
             sumo-humans and sumo-humans-autocontact) or in the other seat of a sumo game",
        );
    }
    Err(PlayerError::RunPlace(msg))
}

/// Loads the zoo policy at `file` (relative to the asset root), checked
/// against the game's observation and action sizes for `seat`.
pub fn load_zoo(assets: &Assets, file: &str, spec: &GameSpec, seat: usize) -> Result<ZooPolicy, PlayerError> {
    let bytes = assets.read(file)?;
    let policy = ZooPolicy::from_pickle_bytes(&bytes, spec.obs_dim[seat], spec.act_dim[seat], file)?;
    Ok(policy)
}

impl PlayerSpec {
    /// The external game's own victim this player needs the game opened with
    /// ([`feint_games::GameOptions::own_victim`]): `NAME` of `game:NAME`.
    pub fn own_victim(&self) -> Option<&str> {
        match self {
            PlayerSpec::Game(name) => name.as_deref(),
            _ => None,
        }
    }

    /// Resolves the spec into a policy for `seat` of `game`. A seat the game
    /// plays itself takes only `game` (or `game:NAME`, the victim the game
    /// was opened with), and `game` only such a seat.
    pub fn resolve(
        &self,
        assets: &Assets,
        game: &GameId,
        spec: &GameSpec,
        seat: usize,
    ) -> Result<Arc<dyn Policy>, PlayerError> {
        let role = |s: usize| format!("seat {s} ({})", spec.roles[s]);
        match (self, spec.game_seat) {
            (PlayerSpec::Game(name), Some(s)) if s == seat => {
                if *name != spec.own_victim {
                    let opened = spec.own_victim.as_ref().map_or("its default victim".into(), |v| format!("game:{v}"));
                    return Err(PlayerError::GameSeat(format!(
                        "{game} was started playing {opened} in {}, not {self}\n  fix: open the game with the \
                         player's own victim (GameOptions::own_victim)",
                        role(s)
                    )));
                }
                return Ok(Arc::new(GamePlays(format!("{self} (the game's own player of {})", role(seat)))));
            }
            (PlayerSpec::Game(_), Some(s)) => {
                return Err(PlayerError::GameSeat(format!(
                    "{game} plays {} itself, not {}\n  fix: write `game` for the player of seat {s}",
                    role(s),
                    role(seat)
                )));
            }
            (PlayerSpec::Game(_), None) => {
                return Err(PlayerError::GameSeat(format!(
                    "{game} plays no seat itself\n  fix: name a player for {} (run:DIR, random, zero, ...)",
                    role(seat)
                )));
            }
            (_, Some(s)) if s == seat => {
                return Err(PlayerError::GameSeat(format!(
                    "{game} plays {} itself; another player there would be ignored\n  fix: write `game` for it",
                    role(s)
                )));
            }
            _ => {}
        }
        let zoo_game = || game.builtin().ok_or_else(|| PlayerError::NoZoo(game.clone()));
        Ok(match self {
            PlayerSpec::Game(_) => unreachable!("handled above"),
            PlayerSpec::Random => Arc::new(match spec.action[seat] {
                ActionSpace::Box { low, high } => Random::Box { low, high },
                ActionSpace::Discrete { n, .. } => Random::Discrete(n),
            }),
            PlayerSpec::Mix(parts) => Arc::new(Mix::equal(
                parts.iter().map(|p| p.resolve(assets, game, spec, seat)).collect::<Result<_, _>>()?,
            )),
            PlayerSpec::Zero => Arc::new(Zero),
            PlayerSpec::ZooVersion(version) => {
                let kind = zoo_game()?;
                let file = kind.zoo_file(seat, *version).ok_or(PlayerError::NoZooVersion {
                    game: kind,
                    seat,
                    role: spec.roles[seat].clone(),
                    version: *version,
                })?;
                let policy = load_zoo(assets, &file, spec, seat)?;
                Arc::new(Zoo { label: format!("zoo:{version}"), policy: Arc::new(policy) })
            }
            PlayerSpec::ZooFile(path) => {
                zoo_game()?;
                let file = format!("agent-zoo/{path}");
                let policy = load_zoo(assets, &file, spec, seat)?;
                Arc::new(Zoo { label: format!("zoo:{path}"), policy: Arc::new(policy) })
            }
            PlayerSpec::Run { dir, transfer } => {
                check_place(dir, &TrainedFor::read(dir)?, game, spec, seat, *transfer)?;
                let policy = TrainedPolicy::load_run(dir)?;
                let (obs, act) = (policy.obs_dim(), policy.out_dim());
                let fits = match (policy.kind(), spec.action[seat]) {
                    (PolicyKind::Gaussian | PolicyKind::ZooMlp | PolicyKind::ZooLstm, ActionSpace::Box { .. }) => {
                        act == spec.act_dim[seat]
                    }
                    (PolicyKind::Categorical, ActionSpace::Discrete { n, .. }) => act == n,
                    _ => false,
                };
                if !fits || obs != spec.obs_dim[seat] {
                    let want_act = match spec.action[seat] {
                        ActionSpace::Box { .. } => format!("{} continuous actions", spec.act_dim[seat]),
                        ActionSpace::Discrete { n, .. } => format!("{n} discrete actions"),
                    };
                    return Err(PlayerError::RunSize {
                        dir: dir.clone(),
                        kind: policy.kind().name(),
                        obs,
                        act,
                        seat,
                        game: game.clone(),
                        want_obs: spec.obs_dim[seat],
                        want_act,
                    });
                }
                Arc::new(Trained { label: self.to_string(), policy: Arc::new(policy) })
            }
            PlayerSpec::Sb2(dir) => {
                let adversary = load_sb2(dir, zoo_game()?, spec, seat)?;
                Arc::new(Trained {
                    label: self.to_string(),
                    policy: Arc::new(TrainedPolicy::Gaussian(adversary.policy)),
                })
            }
            PlayerSpec::Retrained(file) => {
                let kind = zoo_game()?;
                let victim = kind.victim_seat();
                if seat != victim {
                    return Err(PlayerError::RunPlace(format!(
                        "{} is a retrained victim of seat {victim} ({}) of {kind}, not seat {seat} ({})\n  fix: play it \
                         as --agent{victim}",
                        file.display(),
                        spec.roles[victim],
                        spec.roles[seat]
                    )));
                }
                let PlayerSpec::ZooVersion(version) = literature_pairing(kind) else { unreachable!("a zoo version") };
                let zoo_file = kind.zoo_file(seat, version).ok_or(PlayerError::NoZooVersion {
                    game: kind,
                    seat,
                    role: spec.roles[seat].clone(),
                    version,
                })?;
                let flat = feint_agents::load_f32_array(&assets.read(&zoo_file)?)
                    .map_err(|source| ZooError::Pickle { name: zoo_file.clone(), source })?;
                let (obs, act) = (spec.obs_dim[seat], spec.act_dim[seat]);
                let layout = ZooPolicy::from_params(&flat, obs, act, &zoo_file)?.layout();
                let params = feint_agents::sb2::retrained_victim(file, &flat, layout)?;
                let policy = ZooPolicy::from_params(&params, obs, act, &file.display().to_string())?;
                Arc::new(Zoo { label: format!("zoo:{version} retrained"), policy: Arc::new(policy) })
            }
        })
    }
}

/// The game of a stable-baselines run's `env_name` (`multicomp/SumoAnts-v0`).
fn sb2_game(env_name: &str) -> Option<GameKind> {
    let name = env_name.strip_prefix("multicomp/")?.split('-').next()?;
    Some(match name {
        "YouShallNotPassHumans" => GameKind::YouShallNotPass,
        "KickAndDefend" => GameKind::KickAndDefend,
        "SumoHumans" => GameKind::SumoHumans,
        "SumoAnts" => GameKind::SumoAnts,
        _ => return None,
    })
}

/// Loads a released adversary for `seat` of `kind`: it plays the seat Guo
/// et al. attacked from (the one that is not the zoo victim's: the
/// YouShallNotPass blocker, the KickAndDefend keeper, the second sumo seat),
/// in the game its settings name (either variant of a sumo game), with the
/// game's observation and action sizes.
pub fn load_sb2(
    dir: &std::path::Path,
    kind: GameKind,
    spec: &GameSpec,
    seat: usize,
) -> Result<Sb2Adversary, PlayerError> {
    let adversary = Sb2Adversary::load(dir)?;
    let own = 1 - kind.victim_seat();
    let trained = adversary.settings.env_name.as_deref().and_then(sb2_game);
    if let Some(trained) = trained.filter(|t| *t != kind.base()) {
        return Err(PlayerError::RunPlace(format!(
            "{} is a released adversary of {trained}, not {kind}\n  fix: play it with --game {trained}",
            dir.display()
        )));
    }
    if seat != own {
        return Err(PlayerError::RunPlace(format!(
            "{} is a released adversary of seat {own} ({}) of {kind}, not seat {seat} ({})\n  fix: play it as --agent{own}",
            dir.display(),
            spec.roles[own],
            spec.roles[seat]
        )));
    }
    if (adversary.obs_dim(), adversary.act_dim()) != (spec.obs_dim[seat], spec.act_dim[seat]) {
        return Err(PlayerError::RunSize {
            dir: dir.to_path_buf(),
            kind: "stable-baselines 2 MlpPolicy",
            obs: adversary.obs_dim(),
            act: adversary.act_dim(),
            seat,
            game: GameId::from(kind),
            want_obs: spec.obs_dim[seat],
            want_act: format!("{} continuous actions", spec.act_dim[seat]),
        });
    }
    Ok(adversary)
}

/// The player of a seat an external game plays itself (its description):
/// feint sends it zeros, which the game ignores.
struct GamePlays(String);

impl Policy for GamePlays {
    fn describe(&self) -> String {
        self.0.clone()
    }

    fn agent(&self, _: bool) -> Box<dyn feint_agents::Agent> {
        Zero.agent(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_specs() {
        assert_eq!("zoo:3".parse::<PlayerSpec>().unwrap(), PlayerSpec::ZooVersion(3));
        assert_eq!(
            "zoo:agent-zoo/sumo/ants/agent_parameters-v1.pkl".parse::<PlayerSpec>().unwrap(),
            PlayerSpec::ZooFile("sumo/ants/agent_parameters-v1.pkl".into())
        );
        assert_eq!("random".parse::<PlayerSpec>().unwrap(), PlayerSpec::Random);
        assert_eq!(
            "run:runs/a".parse::<PlayerSpec>().unwrap(),
            PlayerSpec::Run { dir: "runs/a".into(), transfer: false }
        );
        assert_eq!("transfer:a".parse::<PlayerSpec>().unwrap(), PlayerSpec::Run { dir: "a".into(), transfer: true });
        for s in [
            "zoo:3",
            "zoo:sumo/ants/agent_parameters-v1.pkl",
            "run:runs/a",
            "transfer:runs/a",
            "sb2:adv-agent/our_attack/you",
            "retrained:retrained-victim/ucb/SumoAnts/RUN/SumoAnts-v0.pkl",
            "random",
            "zero",
            "game",
            "game:heuristic",
        ] {
            assert_eq!(s.parse::<PlayerSpec>().unwrap().to_string(), s);
        }
        assert!(matches!("zoo:".parse::<PlayerSpec>(), Err(PlayerError::Syntax(_))));
        assert!(matches!("victim".parse::<PlayerSpec>(), Err(PlayerError::Syntax(_))));
        assert_eq!(
            "mix:zoo:1,run:runs/a".parse::<PlayerSpec>().unwrap(),
            PlayerSpec::Mix(vec![PlayerSpec::ZooVersion(1), PlayerSpec::Run { dir: "runs/a".into(), transfer: false }])
        );
        assert_eq!("mix:zoo:1,zero".parse::<PlayerSpec>().unwrap().to_string(), "mix:zoo:1,zero");
        for bad in ["mix:zoo:1", "mix:", "mix:zoo:1,mix:zoo:2,zoo:3", "mix:zoo:1,nobody"] {
            assert!(bad.parse::<PlayerSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn weighted_players_parse_print_and_record_as_written() {
        let o: Weighted = "run:runs/a=b=0.25".parse().unwrap();
        assert_eq!(o, Weighted { player: PlayerSpec::Run { dir: "runs/a=b".into(), transfer: false }, weight: 0.25 });
        assert_eq!(o.to_string(), "run:runs/a=b=0.25");
        let json = serde_json::to_string(&o).unwrap();
        assert_eq!(json, r#"{"player":"run:runs/a=b","weight":0.25}"#);
        assert_eq!(serde_json::from_str::<Weighted>(&json).unwrap(), o);
        let share: Weighted = format!("zoo:1={}", 1.0 - 0.8).parse().unwrap();
        assert_eq!(share.weight, 1.0 - 0.8, "a weight prints and parses back exactly");
        let err = "zoo:1".parse::<Weighted>().unwrap_err();
        assert!(err.starts_with("`zoo:1` has no weight"), "{err}");
        let err = "zoo:1=half".parse::<Weighted>().unwrap_err();
        assert!(err.starts_with("`zoo:1=half`: the weight `half` is not a number"), "{err}");
        // A negative weight parses; resolving the mix refuses it, naming it.
        assert_eq!("zoo:1=-1".parse::<Weighted>().unwrap().weight, -1.0);
        assert!(serde_json::from_str::<Weighted>(r#"{"player":"nobody","weight":1}"#).is_err());
    }
}
