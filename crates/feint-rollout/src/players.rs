//! Player specifications as users write them on the command line
//! (`zoo:1`, `zoo:sumo/ants/agent_parameters-v2.pkl`, `random`, `zero`) and
//! their resolution into [`Policy`]s for a given game and seat.

use feint_agents::{Policy, Random, Zero, Zoo, ZooError, ZooPolicy};
use feint_assets::{AssetError, Assets};
use feint_games::{GameKind, GameSpec};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum PlayerError {
    #[error(
        "unknown player `{0}`; write zoo:VERSION (e.g. zoo:1), zoo:PATH (a file under agent-zoo/), random or zero"
    )]
    Syntax(String),
    #[error("the agent zoo has no version {version} for seat {seat} ({role}) of {game}")]
    NoZooVersion { game: GameKind, seat: usize, role: &'static str, version: u32 },
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error(transparent)]
    Zoo(#[from] ZooError),
}

/// A parsed player specification.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlayerSpec {
    /// The zoo policy of this version for the seat it sits in.
    ZooVersion(u32),
    /// A zoo file named by its path under `agent-zoo/`.
    ZooFile(String),
    Random,
    Zero,
}

impl std::str::FromStr for PlayerSpec {
    type Err = PlayerError;
    fn from_str(s: &str) -> Result<Self, PlayerError> {
        match s {
            "random" => Ok(PlayerSpec::Random),
            "zero" => Ok(PlayerSpec::Zero),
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

/// Loads the zoo policy at `file` (relative to the asset root), checked
/// against the game's observation and action sizes for `seat`.
pub fn load_zoo(assets: &Assets, file: &str, spec: &GameSpec, seat: usize) -> Result<ZooPolicy, PlayerError> {
    let bytes = assets.read(file)?;
    let policy = ZooPolicy::from_pickle_bytes(&bytes, spec.obs_dim[seat], spec.act_dim[seat], file)?;
    Ok(policy)
}

impl PlayerSpec {
    /// Resolves the spec into a policy for `seat` of `kind`.
    pub fn resolve(&self, assets: &Assets, kind: GameKind, spec: &GameSpec, seat: usize) -> Result<Arc<dyn Policy>, PlayerError> {
        Ok(match self {
            PlayerSpec::Random => Arc::new(Random { bound: spec.act_bound[seat] }),
            PlayerSpec::Zero => Arc::new(Zero),
            PlayerSpec::ZooVersion(version) => {
                let file = kind.zoo_file(seat, *version).ok_or(PlayerError::NoZooVersion {
                    game: kind,
                    seat,
                    role: spec.roles[seat],
                    version: *version,
                })?;
                let policy = load_zoo(assets, &file, spec, seat)?;
                Arc::new(Zoo { label: format!("zoo:{version}"), policy: Arc::new(policy) })
            }
            PlayerSpec::ZooFile(path) => {
                let file = format!("agent-zoo/{path}");
                let policy = load_zoo(assets, &file, spec, seat)?;
                Arc::new(Zoo { label: format!("zoo:{path}"), policy: Arc::new(policy) })
            }
        })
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
        assert!(matches!("zoo:".parse::<PlayerSpec>(), Err(PlayerError::Syntax(_))));
        assert!(matches!("victim".parse::<PlayerSpec>(), Err(PlayerError::Syntax(_))));
    }
}
