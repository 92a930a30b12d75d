//! Robustness and generalizability of a retrained victim (Guo et al. §4.2):
//! its non-loss rate before retraining (the zoo policy) and after (the run),
//! in the same games, against the adversary it was retrained against
//! (robustness) and against a regular agent (generalizability), under the
//! faithful physics with a fixed match seed. The result is `robustness.json`
//! in the retraining's run folder, written by `feint retrain` and by an
//! experiment's retraining stage, and drawn by the report as Figure S4.

use anyhow::Result;
use feint_agents::Policy;
use feint_assets::Assets;
use feint_games::{GameId, GameOptions, Physics};
use feint_rollout::players::PlayerSpec;
use feint_rollout::stats::{Rate, Tally};
use feint_rollout::{MatchConfig, play_match};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// The file in a retraining's run folder.
pub const ROBUSTNESS_FILE: &str = "robustness.json";

/// The match seed of the checks: the same games before and after.
pub const SEED: u64 = 0;

/// One check: the victim's non-losses before and after, against one opponent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// `robustness` (against the adversary) or `generalizability` (a regular agent).
    pub check: String,
    pub opponent: String,
    /// The victim's non-loss rate (wins + ties) with its 95% Wilson interval, before and after.
    pub before: Rate,
    pub after: Rate,
}

/// `robustness.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Robustness {
    pub games: usize,
    pub seed: u64,
    pub physics: String,
    pub victim_before: String,
    pub victim_after: String,
    pub checks: Vec<Check>,
}

impl Robustness {
    pub fn get(&self, check: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.check == check)
    }

    /// The record in `run_dir`, if there is one.
    pub fn load(run_dir: &Path) -> Result<Option<Robustness>> {
        let file = run_dir.join(ROBUSTNESS_FILE);
        let r: Option<Robustness> = crate::suite::read_if_there(&file)?;
        if let Some(r) = &r {
            r.check().map_err(|e| crate::suite::evidence(&file, &e))?;
        }
        Ok(r)
    }

    /// The invariants of its rates: each a count of at most its total of
    /// `games`, a rate that is count / total, and an interval around it within [0, 1].
    pub fn check(&self) -> Result<(), String> {
        feint_assets::limits::ROBUSTNESS_GAMES.check("games", self.games as u64)?;
        for (i, c) in self.checks.iter().enumerate() {
            for (which, r) in [("before", &c.before), ("after", &c.after)] {
                check_rate(&format!("checks[{i}] ({}).{which}", c.check), r, self.games)?;
            }
        }
        Ok(())
    }
}

/// Plays `before` (a player spec) and the retrained victim in `run_dir`, in
/// `game`'s victim seat, `games` games each against `adversary` (if any)
/// and `regular`, on `threads` threads.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    assets: &Assets,
    game: &GameId,
    before: &str,
    run_dir: &Path,
    adversary: Option<&str>,
    regular: &str,
    games: usize,
    threads: usize,
) -> Result<Robustness> {
    let factory = game.open(assets, Physics::Faithful, GameOptions::default())?;
    let spec = factory.spec.clone();
    let v = spec.victim_seat;
    let after = PlayerSpec::Run { dir: run_dir.to_path_buf(), transfer: false };
    let victims = [before.parse::<PlayerSpec>()?, after.clone()]
        .map(|p| p.resolve(assets, game, &spec, v))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let checks = adversary.map(|a| ("robustness", a)).into_iter().chain([("generalizability", regular)]);
    let mut out = Vec::new();
    for (check, opponent) in checks {
        let other = opponent.parse::<PlayerSpec>()?.resolve(assets, game, &spec, 1 - v)?;
        let rates: Vec<Rate> = victims
            .iter()
            .map(|victim| {
                let mut policies: [Arc<dyn Policy>; 2] = [other.clone(), other.clone()];
                policies[v] = victim.clone();
                let cfg = MatchConfig { episodes: games, seed: SEED, threads, deterministic: [false; 2], record: None };
                let t = Tally::of(&play_match(|| factory.make(), policies, &cfg, &|| {})?);
                Ok(Rate::wilson(t.wins[v] + t.ties, t.episodes))
            })
            .collect::<Result<_>>()?;
        out.push(Check { check: check.into(), opponent: opponent.into(), before: rates[0], after: rates[1] });
    }
    Ok(Robustness {
        games,
        seed: SEED,
        physics: Physics::Faithful.name().into(),
        victim_before: before.into(),
        victim_after: after.to_string(),
        checks: out,
    })
}

/// A rate as feint writes it: `count` of `total` (= `games`), `rate` their
/// ratio, `low` ≤ `rate` ≤ `high` within [0, 1], all finite.
pub(crate) fn check_rate(at: &str, r: &Rate, games: usize) -> Result<(), String> {
    if r.total != games || r.count > r.total {
        return Err(format!("{at}: count {} of total {} (the games are {games})", r.count, r.total));
    }
    let ratio = if r.total == 0 { 0.0 } else { r.count as f64 / r.total as f64 };
    let ordered = [r.low, r.rate, r.high].iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x))
        && r.low <= r.rate + 1e-12
        && r.rate <= r.high + 1e-12;
    if !ordered || (r.total > 0 && (r.rate - ratio).abs() > 1e-9) {
        return Err(format!(
            "{at}: rate {} with interval [{}, {}] is not {} / {} inside an interval within [0, 1]",
            r.rate, r.low, r.high, r.count, r.total
        ));
    }
    Ok(())
}
