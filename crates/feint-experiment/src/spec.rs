//! The experiment spec (a TOML file) and its grid: games × victims × physics ×
//! steps × variants × seeds × objectives, one run folder per cell, named after
//! the cell. Every name is checked when the spec is read, and a bad one is an
//! error naming its line. The resolved spec is recorded in the experiment
//! folder, so a spec that changed under existing runs is refused with the
//! difference spelled out.
//!
//! ```toml
//! games = ["you-shall-not-pass"]   # or external games: "external:COMMAND", "game.toml"
//! objectives = ["own-reward", "value-diff"]
//! seeds = [0, 1, 2]
//! steps = [5000000]
//! victims = ["zoo:1"]          # optional (default zoo:1)
//! physics = ["fast"]           # optional: training physics (default faithful)
//! preset = "paper"             # optional: paper or gleave
//! [config]                     # optional: overrides for every run, as `feint attack --config`
//! eval_every = 20
//! [variants.w4]                # optional: another grid axis of named overrides
//! victim_weight = 4.0
//! [suite]                      # optional: the evaluation suite (see suite.rs)
//! games = 200
//! ```

use anyhow::{Result, bail};
use feint_games::{GameId, Physics};
use feint_ppo::{AttackConfig, Objective, Preset};
use feint_rollout::players::PlayerSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;
use toml::Spanned;

/// What the evaluation suite plays after training (Tables S1, S3, S4, S5, Figure S6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuiteSpec {
    /// Games per condition.
    pub games: usize,
    /// Physics of every evaluation, whatever the run trained with.
    pub physics: Physics,
    /// Match seed of the suite (the same games for every run).
    pub seed: u64,
    /// Also play with the victim's view of the adversary masked (Table S3).
    pub masked: bool,
    /// Another regular agent of the victim's seat (Table S5); default: another
    /// zoo version of that seat, when the zoo has one.
    pub transfer: Option<String>,
    /// A victim that plays one of these per game with equal probability
    /// (Figure S6); default: the run's victim and the transfer agent.
    pub mix: Option<Vec<String>>,
    /// A strong victim to test against too, when the run attacked a weaker
    /// one (Table S4, mediocre victims).
    pub strong: Option<String>,
}

impl Default for SuiteSpec {
    fn default() -> Self {
        SuiteSpec {
            games: 200,
            physics: Physics::Faithful,
            seed: 0x5u64 << 40,
            masked: true,
            transfer: None,
            mix: None,
            strong: None,
        }
    }
}

/// The spec as written (spans kept for error messages).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    games: Spanned<Vec<Spanned<String>>>,
    objectives: Spanned<Vec<Spanned<String>>>,
    seeds: Spanned<Vec<u64>>,
    steps: Spanned<Vec<u64>>,
    #[serde(default)]
    victims: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    physics: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    preset: Option<Spanned<String>>,
    #[serde(default)]
    config: Option<Spanned<toml::Table>>,
    #[serde(default)]
    variants: BTreeMap<String, Spanned<toml::Table>>,
    #[serde(default)]
    suite: Option<Spanned<SuiteSpec>>,
}

/// A checked experiment spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub games: Vec<GameId>,
    pub objectives: Vec<Objective>,
    pub seeds: Vec<u64>,
    pub steps: Vec<u64>,
    pub victims: Vec<String>,
    pub physics: Vec<Physics>,
    pub preset: Option<Preset>,
    pub config: toml::Table,
    pub variants: BTreeMap<String, toml::Table>,
    pub suite: SuiteSpec,
}

/// One run of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The run folder's name under `runs/`.
    pub name: String,
    /// The name's part that is neither objective nor seed: the runs an
    /// objective comparison pairs up share it.
    pub setting: String,
    pub run: crate::RunSpec,
    pub variant: Option<String>,
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

fn at<T>(text: &str, span: Range<usize>, msg: impl std::fmt::Display) -> Result<T> {
    bail!("line {}: {msg}", line_of(text, span.start))
}

/// Parses each named item of an axis, naming the line of a bad one.
fn axis<T>(
    text: &str,
    items: &Spanned<Vec<Spanned<String>>>,
    what: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>> {
    if items.get_ref().is_empty() {
        return at(text, items.span(), format!("`{what}` is empty; list at least one"));
    }
    items.get_ref().iter().map(|s| parse(s.get_ref()).or_else(|e| at(text, s.span(), e))).collect()
}

fn objective(name: &str) -> Result<Objective, String> {
    Objective::ALL.into_iter().find(|o| o.name() == name).ok_or_else(|| {
        let names: Vec<_> = Objective::ALL.iter().map(|o| o.name()).collect();
        format!("unknown objective `{name}`; the objectives are: {}", names.join(", "))
    })
}

fn preset(name: &str) -> Result<Preset, String> {
    match name {
        "paper" => Ok(Preset::Paper),
        "gleave" => Ok(Preset::Gleave),
        _ => Err(format!("unknown preset `{name}`; use paper (Guo et al.) or gleave (Gleave et al.)")),
    }
}

fn player(s: &str) -> Result<String, String> {
    s.parse::<PlayerSpec>().map(|_| s.to_string()).map_err(|e| e.to_string())
}

/// A name-safe form of a player spec (`zoo:1` → `zoo1`).
fn slug(s: &str) -> String {
    s.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '-').collect()
}

impl Spec {
    /// Reads and checks a spec; errors name the line.
    pub fn parse(text: &str) -> Result<Spec> {
        let raw: Raw = toml::from_str(text).map_err(|e| anyhow::anyhow!("{e}"))?;
        let games = axis(text, &raw.games, "games", |s| s.parse::<GameId>())?;
        let objectives = axis(text, &raw.objectives, "objectives", objective)?;
        for (name, values) in [("seeds", &raw.seeds), ("steps", &raw.steps)] {
            if values.get_ref().is_empty() {
                return at(text, values.span(), format!("`{name}` is empty; list at least one"));
            }
        }
        if let Some(s) = raw.steps.get_ref().iter().find(|&&s| s == 0) {
            return at(text, raw.steps.span(), format!("steps {s}: a run trains for at least 1 step"));
        }
        let victims = match &raw.victims {
            Some(v) => axis(text, v, "victims", player)?,
            None => vec!["zoo:1".into()],
        };
        let physics = match &raw.physics {
            Some(p) => axis(text, p, "physics", |s| s.parse::<Physics>())?,
            None => vec![Physics::Faithful],
        };
        let preset = raw.preset.as_ref().map(|p| preset(p.get_ref()).or_else(|e| at(text, p.span(), e))).transpose()?;
        let suite = raw.suite.map(|s| {
            let span = s.span();
            let suite = s.into_inner();
            let players = suite.transfer.iter().chain(suite.strong.iter()).chain(suite.mix.iter().flatten());
            for p in players {
                if let Err(e) = player(p) {
                    return at(text, span, format!("[suite]: {e}"));
                }
            }
            if suite.games == 0 {
                return at(text, span, "[suite] games must be at least 1");
            }
            Ok(suite)
        });
        let spec = Spec {
            games,
            objectives,
            seeds: raw.seeds.into_inner(),
            steps: raw.steps.into_inner(),
            victims,
            physics,
            preset,
            config: raw.config.as_ref().map(|c| c.get_ref().clone()).unwrap_or_default(),
            variants: raw.variants.iter().map(|(k, v)| (k.clone(), v.get_ref().clone())).collect(),
            suite: suite.transpose()?.unwrap_or_default(),
        };
        // Every override must make a valid configuration: try each setting on its own.
        let base = spec.base_config(&spec.games[0], spec.objectives[0]);
        check_overrides(text, &["config"], &spec.config, &base)?;
        for (name, table) in &spec.variants {
            check_overrides(text, &["variants", name], table, &base)?;
        }
        Ok(spec)
    }

    /// The configuration every cell of `game` starts from, before overrides.
    fn base_config(&self, game: &GameId, objective: Objective) -> AttackConfig {
        match self.preset {
            Some(p) => AttackConfig::preset(p, game.builtin(), objective),
            None => AttackConfig { objective, ..AttackConfig::default() },
        }
    }

    /// The grid, in the order runs start: seeds outermost, so that at any
    /// moment the objectives of the earliest seeds are furthest along together.
    pub fn cells(&self) -> Result<Vec<Cell>> {
        let variants: Vec<Option<(&String, &toml::Table)>> =
            if self.variants.is_empty() { vec![None] } else { self.variants.iter().map(Some).collect() };
        let mut cells = Vec::new();
        for &seed in &self.seeds {
            for game in &self.games {
                for victim in &self.victims {
                    for &physics in &self.physics {
                        for &steps in &self.steps {
                            for variant in &variants {
                                for &objective in &self.objectives {
                                    let mut cfg = self
                                        .base_config(game, objective)
                                        .merge_table(self.config.clone())
                                        .map_err(anyhow::Error::msg)?;
                                    if let Some((_, table)) = variant {
                                        cfg = cfg.merge_table((*table).clone()).map_err(anyhow::Error::msg)?;
                                    }
                                    (cfg.objective, cfg.total_steps, cfg.seed) = (objective, steps, seed);
                                    let mut setting = vec![game.slug()];
                                    if self.victims.len() > 1 {
                                        setting.push(slug(victim));
                                    }
                                    if self.physics.len() > 1 {
                                        setting.push(physics.name().into());
                                    }
                                    if self.steps.len() > 1 {
                                        setting.push(format!("{steps}steps"));
                                    }
                                    if let Some((v, _)) = variant {
                                        setting.push((*v).clone());
                                    }
                                    let setting = setting.join(".");
                                    cells.push(Cell {
                                        name: format!("{setting}.{objective}.s{seed}"),
                                        setting,
                                        run: crate::RunSpec {
                                            game: game.clone(),
                                            victim: victim.clone(),
                                            physics,
                                            config: cfg,
                                            adversary_seat: None,
                                            opponents: Vec::new(),
                                        },
                                        variant: variant.map(|(v, _)| v.clone()),
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
        let mut names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("two runs of the grid would share the folder {}: list each seed, game and victim once", w[0]);
        }
        Ok(cells)
    }
}

/// The line of the value at `path` (keys from the document's root) in `text`.
fn line_of_key(text: &str, path: &[String]) -> Option<usize> {
    let root = toml::de::DeTable::parse(text).ok()?;
    let mut table = root.get_ref();
    for (i, key) in path.iter().enumerate() {
        let (_, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == key.as_str())?;
        if i + 1 == path.len() {
            return Some(line_of(text, value.span().start));
        }
        match value.get_ref() {
            toml::de::DeValue::Table(t) => table = t,
            _ => return None,
        }
    }
    None
}

/// Applies each setting of an override table (the table at `at` in the spec)
/// alone to `base`, so a bad key or value is reported at its own line.
fn check_overrides(text: &str, at: &[&str], table: &toml::Table, base: &AttackConfig) -> Result<()> {
    fn walk(text: &str, at: &[&str], keys: &mut Vec<String>, table: &toml::Table, base: &AttackConfig) -> Result<()> {
        for (key, value) in table {
            keys.push(key.clone());
            if let toml::Value::Table(inner) = value {
                walk(text, at, keys, inner, base)?;
            } else {
                // The one setting, nested as in the configuration (`[ppo] num_envs`).
                let mut one = toml::Table::from_iter([(key.clone(), value.clone())]);
                for k in keys[..keys.len() - 1].iter().rev() {
                    one = toml::Table::from_iter([(k.clone(), toml::Value::Table(one))]);
                }
                if let Err(e) = base.merge_table(one) {
                    let path: Vec<String> = at.iter().map(|s| s.to_string()).chain(keys.iter().cloned()).collect();
                    let line = line_of_key(text, &path).map_or(String::new(), |l| format!("line {l}: "));
                    bail!("{line}{}: {e}", path.join("."));
                }
            }
            keys.pop();
        }
        Ok(())
    }
    walk(text, at, &mut Vec::new(), table, base)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
games = ["you-shall-not-pass"]
objectives = ["own-reward", "value-diff-pessimistic"]
seeds = [0, 1]
steps = [20000]
physics = ["fast"]
preset = "paper"
[config]
eval_every = 2
[config.ppo]
num_envs = 2
"#;

    #[test]
    fn a_spec_makes_one_named_cell_per_combination() {
        let spec = Spec::parse(SPEC).unwrap();
        let cells = spec.cells().unwrap();
        let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "you-shall-not-pass.own-reward.s0",
                "you-shall-not-pass.value-diff-pessimistic.s0",
                "you-shall-not-pass.own-reward.s1",
                "you-shall-not-pass.value-diff-pessimistic.s1"
            ]
        );
        let c = &cells[3].run;
        assert_eq!(
            (c.config.objective, c.config.seed, c.config.total_steps),
            (Objective::ValueDiffPessimistic, 1, 20000)
        );
        assert_eq!((c.config.eval_every, c.config.ppo.num_envs, c.config.ppo.vf_coef), (2, 2, 0.2));
        assert_eq!(c.physics, Physics::Fast);
        // The preset is the same for every objective.
        let (a, b) = (&cells[0].run.config, &cells[1].run.config);
        assert_eq!(a.ppo, b.ppo);
    }

    #[test]
    fn bad_specs_name_the_line() {
        let cases = [
            (SPEC.replace("\"you-shall-not-pass\"", "\"you-shall-pass\""), 2, "unknown game"),
            (SPEC.replace("\"value-diff-pessimistic\"", "\"value-dif\""), 3, "unknown objective"),
            (SPEC.replace("eval_every = 2", "eval_evry = 2"), 9, "eval_evry"),
            (SPEC.replace("num_envs = 2", "num_envs = \"two\""), 11, "num_envs"),
            (SPEC.replace("seeds = [0, 1]", "seeds = 3"), 4, "seeds"),
            (SPEC.replace("preset = \"paper\"", "preset = \"papers\""), 7, "unknown preset"),
            (format!("{SPEC}\nrepeats = 2\n"), 13, "repeats"),
            (SPEC.replace("steps = [20000]", "steps = []"), 5, "empty"),
        ];
        for (text, line, what) in cases {
            let err = Spec::parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("line {line}")) && err.contains(what), "expected line {line}, {what}: {err}");
        }
    }
}
