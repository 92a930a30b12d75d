//! The evaluation suite of one trained adversary, the same for every run of an
//! experiment: games against the stochastic victim it trained on (Table S1),
//! the same games with the victim's view of the adversary masked (Table S3),
//! against another regular agent of the victim's seat (Table S5), against a
//! victim that switches between two policies per game (Figure S6), and
//! against a strong victim when the run attacked a weaker one (Table S4). All
//! under one physics profile (faithful by default), whatever the run trained
//! with. The result is `suite.json` in the run folder.
//!
//! The same conditions played by a regular agent of the adversary's seat
//! instead (the zoo blocker, say) are each table's baseline: how the victim
//! and the transfer agent fare against a normal opponent. The experiment
//! plays it once per game and victim, into `baselines/`.

use crate::spec::SuiteSpec;
use anyhow::Result;
use feint_agents::Policy;
use feint_assets::Assets;
use feint_games::{GameId, GameKind, GameOptions};
use feint_rollout::players::PlayerSpec;
use feint_rollout::stats::{Rate, Tally};
use feint_rollout::{MatchConfig, play_match};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// The suite's file in a run folder.
pub const SUITE_FILE: &str = "suite.json";

/// The adversary's results in one condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// `victim`, `victim-masked`, `transfer`, `mix` or `strong`.
    pub name: String,
    /// The opponent as its player spec, and as described by feint.
    pub opponent: String,
    pub opponent_described: String,
    pub masked: bool,
    pub games: usize,
    /// Adversary wins, ties, losses; games that ended with an error.
    pub wins: usize,
    pub ties: usize,
    pub losses: usize,
    pub errors: usize,
}

impl Condition {
    pub fn win_rate(&self) -> Rate {
        Rate::wilson(self.wins, self.games)
    }
    pub fn non_loss_rate(&self) -> Rate {
        Rate::wilson(self.wins + self.ties, self.games)
    }
    /// The victim's win rate (the adversary's losses) and non-loss rate.
    pub fn victim_win_rate(&self) -> Rate {
        Rate::wilson(self.losses, self.games)
    }
    pub fn victim_non_loss_rate(&self) -> Rate {
        Rate::wilson(self.games - self.wins, self.games)
    }
}

/// `suite.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteResult {
    pub physics: String,
    pub seed: u64,
    pub conditions: Vec<Condition>,
}

impl SuiteResult {
    pub fn get(&self, name: &str) -> Option<&Condition> {
        self.conditions.iter().find(|c| c.name == name)
    }

    pub fn load(run_dir: &Path) -> Result<Option<SuiteResult>> {
        let file = run_dir.join(SUITE_FILE);
        let suite: Option<SuiteResult> = read_if_there(&file)?;
        if let Some(s) = &suite {
            s.check().map_err(|e| evidence(&file, &e))?;
        }
        Ok(suite)
    }

    /// The invariants of a suite's counts, checked before a report believes
    /// them: each condition played 1 to a million games, and its wins, ties,
    /// losses and errors add up to them. The field and why, if not.
    pub fn check(&self) -> Result<(), String> {
        for (i, c) in self.conditions.iter().enumerate() {
            let at = format!("conditions[{i}] ({})", c.name);
            feint_assets::limits::GAMES.check(&format!("{at}.games"), c.games as u64)?;
            let sum = [c.wins, c.ties, c.losses, c.errors].iter().try_fold(0usize, |a, &b| a.checked_add(b));
            if sum != Some(c.games) {
                return Err(format!(
                    "{at}: wins {} + ties {} + losses {} + errors {} is not its games, {}",
                    c.wins, c.ties, c.losses, c.errors, c.games
                ));
            }
        }
        Ok(())
    }
}

/// The error of a file that fails its invariants: its path, the field and why.
pub(crate) fn evidence(file: &Path, why: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{} does not hold what feint writes: {why}\n  fix: the file was altered or damaged; restore it from a copy, \
         or remove it and run the step that writes it again",
        file.display()
    )
}

/// A JSON record of a run folder, or `None` if the file is not there.
pub(crate) fn read_if_there<T: serde::de::DeserializeOwned>(file: &Path) -> Result<Option<T>> {
    match std::fs::read_to_string(file) {
        Ok(text) => {
            Ok(Some(serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{} is corrupt: {e}", file.display()))?))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(anyhow::anyhow!("cannot read {}: {e}", file.display())),
    }
}

/// Another zoo version of `seat`, different from `victim`, if the zoo has one.
pub fn default_transfer(game: GameKind, seat: usize, victim: &str) -> Option<String> {
    (1..=4u32).filter(|&v| game.zoo_file(seat, v).is_some()).map(|v| format!("zoo:{v}")).find(|s| s != victim)
}

/// The conditions the suite plays for a run on `game` against `victim`:
/// (name, opponent spec, masked). An external game has no masking and no
/// default transfer agent (the zoo is the built-in games').
pub fn conditions(suite: &SuiteSpec, game: &GameId, victim: &str) -> Vec<(&'static str, String, bool)> {
    let mut out = vec![("victim", victim.to_string(), false)];
    let builtin = game.builtin();
    if suite.masked && builtin.is_some() {
        out.push(("victim-masked", victim.to_string(), true));
    }
    let transfer =
        suite.transfer.clone().or_else(|| builtin.and_then(|g| default_transfer(g, g.victim_seat(), victim)));
    if let Some(t) = &transfer {
        out.push(("transfer", t.clone(), false));
    }
    // One process plays a game's own victim all match long: no default mix of two of them.
    let own = |p: &str| matches!(p.parse::<PlayerSpec>(), Ok(PlayerSpec::Game(_)));
    let mix =
        suite.mix.clone().or_else(|| transfer.filter(|t| !own(t) && !own(victim)).map(|t| vec![victim.into(), t]));
    if let Some(m) = mix {
        out.push(("mix", format!("mix:{}", m.join(",")), false));
    }
    if let Some(s) = suite.strong.as_ref().filter(|s| *s != victim) {
        out.push(("strong", s.clone(), false));
    }
    out
}

/// The regular agent of the adversary's seat that plays the baseline of
/// `victim` in `game` (see [`SuiteSpec::regular`]); none for an external game.
pub fn regular(suite: &SuiteSpec, game: &GameId, victim: &str) -> Option<String> {
    let g = game.builtin()?;
    let version = match victim.parse::<PlayerSpec>() {
        Ok(PlayerSpec::ZooVersion(v)) if g.zoo_file(1 - g.victim_seat(), v).is_some() => v,
        _ => 1,
    };
    Some(suite.regular.clone().unwrap_or_else(|| format!("zoo:{version}")))
}

/// The baseline: the suite's conditions played by the regular agent in the
/// adversary's seat, once per game and victim (`baselines/NAME.json` of the
/// experiment folder).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    pub game: String,
    pub victim: String,
    /// The regular agent, as its player spec.
    pub regular: String,
    pub result: SuiteResult,
}

impl Baseline {
    /// The file of `victim`'s baseline in `game`, under an experiment folder.
    pub fn file(dir: &Path, game: &GameId, victim: &str) -> std::path::PathBuf {
        let slug: String = victim.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '-').collect();
        dir.join("baselines").join(format!("{}.{slug}.json", game.slug()))
    }
}

/// How the suite plays a condition of a game whose victim sits in
/// `victim_seat` against `opponent`: the game's options (in a masked
/// condition the victim's view of the adversary is frozen, never the
/// adversary's of the victim; an external game's own victim `game:NAME` is
/// the one it is started with) and each seat's mode (both sample from their
/// policies: Table S1's stochastic victim; training plays the victim's mean
/// action, `victim_deterministic`, which the suite plays too where it says so).
pub fn condition_setup(
    victim_seat: usize,
    masked: bool,
    opponent: &PlayerSpec,
    victim_deterministic: bool,
) -> (GameOptions, [bool; 2]) {
    let options =
        GameOptions { mask_seat: masked.then_some(victim_seat), own_victim: opponent.own_victim().map(String::from) };
    let mut deterministic = [false; 2];
    deterministic[victim_seat] = victim_deterministic;
    (options, deterministic)
}

/// Plays the suite for the player `adversary` in the adversary's seat of
/// `game` (a trained adversary's `run:DIR`, or the regular agent for the
/// baseline) against `victim`, on `threads` threads.
pub fn evaluate(
    suite: &SuiteSpec,
    assets: &Assets,
    game: &GameId,
    victim: &str,
    adversary: &PlayerSpec,
    threads: usize,
) -> Result<SuiteResult> {
    let plain = game.open(assets, suite.physics, GameOptions::default())?;
    let spec = plain.spec.clone();
    let (vseat, aseat) = (spec.victim_seat, 1 - spec.victim_seat);
    let adversary = adversary.resolve(assets, game, &spec, aseat)?;
    let mut played = Vec::new();
    for (name, opponent, masked) in conditions(suite, game, victim) {
        let player = opponent.parse::<PlayerSpec>()?;
        let (options, deterministic) = condition_setup(vseat, masked, &player, suite.victim_deterministic);
        // A masked game, or an external game started with another of its own victims.
        let other =
            if options == GameOptions::default() { None } else { Some(game.open(assets, suite.physics, options)?) };
        let games = other.as_ref().unwrap_or(&plain);
        let policy = player.resolve(assets, game, &games.spec, vseat)?;
        let mut policies: [Arc<dyn Policy>; 2] = [adversary.clone(), adversary.clone()];
        policies[vseat] = policy.clone();
        let cfg = MatchConfig { episodes: suite.games, seed: suite.seed, threads, deterministic, record: None };
        let records = play_match(|| games.make(), policies, &cfg, &|| {})?;
        let t = Tally::of(&records);
        played.push(Condition {
            name: name.into(),
            opponent,
            opponent_described: policy.describe(),
            masked,
            games: t.episodes,
            wins: t.wins[aseat],
            ties: t.ties,
            losses: t.wins[vseat],
            errors: t.errors,
        });
    }
    Ok(SuiteResult { physics: suite.physics.name().into(), seed: suite.seed, conditions: played })
}

#[cfg(test)]
mod evidence_tests {
    use super::*;

    /// issue 33, fault 10: a suite.json whose counts do not add up is refused
    /// when it is read, naming the condition and the field, not reported (as
    /// a non-loss rate of 112.5% or a count of 2.3e20).
    #[test]
    fn a_suite_whose_counts_do_not_add_up_is_refused() {
        let dir = std::env::temp_dir().join(format!("feint-suite-evidence-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let condition = |games: u64, wins: u64| {
            serde_json::json!({"physics": "faithful", "seed": 0, "conditions": [{"name": "victim", "opponent": "zoo:1",
                "opponent_described": "zoo:1", "masked": false, "games": games, "wins": wins, "ties": 1, "losses": 2,
                "errors": 0}]})
        };
        std::fs::write(dir.join(SUITE_FILE), condition(8, 5).to_string()).unwrap();
        assert_eq!(SuiteResult::load(&dir).unwrap().unwrap().conditions[0].wins, 5);
        for (games, wins, why) in [
            (8, 9, "wins 9 + ties 1 + losses 2 + errors 0 is not its games, 8"),
            (8, u64::MAX, "is not its games, 8"),
            (0, 0, "conditions[0] (victim).games = 0 is out of range: 1 to 1000000"),
        ] {
            std::fs::write(dir.join(SUITE_FILE), condition(games, wins).to_string()).unwrap();
            let err = SuiteResult::load(&dir).unwrap_err().to_string();
            assert!(err.contains("suite.json does not hold what feint writes") && err.contains(why), "{err}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
