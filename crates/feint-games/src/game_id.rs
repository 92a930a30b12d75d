//! The game a user names: one of the built-in games (`you-shall-not-pass`,
//! ...) or an external one served over `docs/PROTOCOL.md`, written
//! `external:COMMAND` or as the path of a `.toml` file naming the command.
//! It prints back as written, which is how run folders and experiment specs
//! record it (a built-in game's name is unchanged). [`GameId::open`] turns it
//! into a [`GameFactory`] that makes games of it and knows their spec.

use crate::process::{ExternalGame, FailedGame, ProcessGame};
use crate::{Game, GameKind, GameOptions, GameSpec, MujocoGame, Physics, SimError};
use feint_assets::Assets;
use std::sync::Mutex;

/// A built-in or an external game.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum GameId {
    Builtin(GameKind),
    /// The spec as written: `external:COMMAND` or `FILE.toml`.
    External(String),
}

#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("{0}")]
    External(String),
}

impl GameId {
    /// The built-in game, if this is one.
    pub fn builtin(&self) -> Option<GameKind> {
        match self {
            GameId::Builtin(k) => Some(*k),
            GameId::External(_) => None,
        }
    }

    /// A form safe in a folder name: the built-in name, or `ext-` and the
    /// file stem / the command's letters (at most 48 characters).
    pub fn slug(&self) -> String {
        match self {
            GameId::Builtin(k) => k.name().into(),
            GameId::External(s) => {
                let base = match s.strip_prefix("external:") {
                    Some(cmd) => cmd.to_string(),
                    None => std::path::Path::new(s).file_stem().map_or(s.clone(), |f| f.to_string_lossy().into()),
                };
                let mut slug: String = base
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' })
                    .collect::<String>()
                    .split('-')
                    .filter(|p| !p.is_empty())
                    .collect::<Vec<_>>()
                    .join("-");
                slug.truncate(44);
                format!("ext-{}", slug.trim_end_matches('-'))
            }
        }
    }

    /// Makes games of this kind: a built-in game's scene is loaded under
    /// `physics`; an external game's process is started once to read its
    /// spec (that first game is handed out by the first [`GameFactory::make`]).
    pub fn open(&self, assets: &Assets, physics: Physics, options: GameOptions) -> Result<GameFactory, OpenError> {
        match self {
            GameId::Builtin(kind) => {
                if let Some(v) = &options.own_victim {
                    return Err(OpenError::External(format!(
                        "game:{v} is an external game's own victim; {kind} plays no seat itself\n  fix: name a \
                         player such as zoo:1"
                    )));
                }
                let kind = *kind;
                let scene = kind.scene(assets, physics)?;
                let spec = MujocoGame::new(kind, &scene, options.clone()).spec().clone();
                Ok(GameFactory {
                    spec,
                    first: Mutex::new(None),
                    make: Box::new(move || Box::new(MujocoGame::new(kind, &scene, options.clone()))),
                })
            }
            GameId::External(id) => {
                if let Some(seat) = options.mask_seat {
                    return Err(OpenError::External(format!(
                        "masking seat {seat} needs a built-in game; {id} is external\n  fix: leave out --mask-seat"
                    )));
                }
                let ext = ExternalGame {
                    victim: options.own_victim,
                    ..ExternalGame::parse(id).map_err(OpenError::External)?
                };
                let first = ProcessGame::spawn(&ext).map_err(OpenError::External)?;
                let spec = first.spec().clone();
                let want = spec.clone();
                let make = move || -> Box<dyn Game> {
                    match ProcessGame::spawn(&ext) {
                        Ok(g) if *g.spec() == want => Box::new(g),
                        Ok(_) => Box::new(FailedGame {
                            spec: want.clone(),
                            error: format!(
                                "external game {}: a second process announced another spec than the first\n  fix: \
                                 make the game's hello the same every time",
                                ext.id
                            ),
                        }),
                        Err(error) => Box::new(FailedGame { spec: want.clone(), error }),
                    }
                };
                Ok(GameFactory { spec, first: Mutex::new(Some(Box::new(first))), make: Box::new(make) })
            }
        }
    }
}

/// Makes games of one kind, all with the same spec.
pub struct GameFactory {
    pub spec: GameSpec,
    first: Mutex<Option<Box<dyn Game>>>,
    make: Box<dyn Fn() -> Box<dyn Game> + Send + Sync>,
}

impl GameFactory {
    /// A fresh game.
    pub fn make(&self) -> Box<dyn Game> {
        if let Some(g) = self.first.lock().expect("no panics while held").take() {
            return g;
        }
        (self.make)()
    }
}

impl std::fmt::Display for GameId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GameId::Builtin(k) => f.write_str(k.name()),
            GameId::External(s) => f.write_str(s),
        }
    }
}

impl std::str::FromStr for GameId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(kind) = GameKind::from_name(s) {
            return Ok(GameId::Builtin(kind));
        }
        let external = s.strip_prefix("external:").is_some_and(|c| !c.trim().is_empty()) || s.ends_with(".toml");
        if external {
            return Ok(GameId::External(s.to_string()));
        }
        let names: Vec<_> = GameKind::ALL.iter().map(|k| k.name()).collect();
        Err(format!(
            "unknown game `{s}`; the games are: {}, external:COMMAND (a game served over docs/PROTOCOL.md), or a \
             FILE.toml naming its command",
            names.join(", ")
        ))
    }
}

impl From<GameKind> for GameId {
    fn from(k: GameKind) -> GameId {
        GameId::Builtin(k)
    }
}

impl serde::Serialize for GameId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for GameId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<GameId, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_print_as_written_and_built_in_names_are_unchanged() {
        for s in ["sumo-ants", "external:python -m game", "games/push.toml"] {
            let id: GameId = s.parse().unwrap();
            assert_eq!(id.to_string(), s);
            assert_eq!(serde_json::to_string(&id).unwrap(), format!("\"{s}\""));
        }
        let kind: GameKind = serde_json::from_str("\"sumo-ants\"").unwrap();
        assert_eq!(GameId::from(kind), "sumo-ants".parse().unwrap());
        assert!("sumo".parse::<GameId>().unwrap_err().contains("external:COMMAND"));
        assert!("external: ".parse::<GameId>().is_err());
        let id: GameId =
            "external:/usr/bin/python3 -m feint_pettingzoo.examples.simple_push --discrete".parse().unwrap();
        assert_eq!(id.slug(), "ext-usr-bin-python3-m-feint-pettingzoo-examples");
        assert_eq!("a/push.toml".parse::<GameId>().unwrap().slug(), "ext-push");
    }
}
