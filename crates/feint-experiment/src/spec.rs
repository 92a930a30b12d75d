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
//! victims = ["zoo:1"]          # optional (default zoo:1); or per game, as a table:
//!                              # [victims] sumo-humans = ["zoo:3"], one key per game
//! physics = ["fast"]           # optional: training physics (default faithful)
//! preset = "paper"             # optional: paper or gleave
//! [config]                     # optional: overrides for every run, as `feint attack --config`
//! eval_every = 20
//! [variants.w4]                # optional: another grid axis of named overrides
//! victim_weight = 4.0
//! [suite]                      # optional: the evaluation suite (see suite.rs)
//! games = 200
//! [retrain]                    # optional: adversarial retraining (Figure S4), see RetrainSpec
//! adversary = "value-diff"     # this grid's run of that objective (same game, victim, seed), or run:DIR
//! shares = [0.0, 0.5, 1.0]     # the adversary's share of the episodes; the rest: `regular`
//! steps = 2000000
//! attack_again = ["value-diff"]  # optional: attack each retrained victim (attack → retrain → attack)
//! ```
//!
//! An experiment has up to three stages, each waiting for the one before:
//! the attacks of the grid; the retraining of each victim against the
//! adversary at each share; and the attacks on each retrained victim. With a
//! `run:DIR` adversary, `objectives` may be left out (no first stage).

use anyhow::{Result, bail};
use feint_games::{GameId, Physics};
use feint_ppo::{Objective, Preset, TrainConfig};
use feint_rollout::players::{PlayerSpec, Weighted};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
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
    /// The regular agent of the adversary's seat that plays the baseline
    /// (see suite.rs); default: that seat's zoo agent of the victim's
    /// version, else zoo:1.
    pub regular: Option<String>,
    /// The victim takes its mean action, as while the adversary trained
    /// (Guo et al.'s training curves); by default it samples, as their
    /// `eval.py` and Table S1 play it. Written only when on.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub victim_deterministic: bool,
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
            regular: None,
            victim_deterministic: false,
        }
    }
}

/// Adversarial retraining (Guo et al. §4.2, Figure S4): every victim of the
/// grid fine-tuned (own-reward PPO, `feint retrain`) against a mix of the
/// adversary, with share p, and a regular agent, with 1 − p, for each share
/// and seed; then its non-loss rate before and after against the adversary
/// (robustness) and a regular agent (generalizability), in `robustness.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetrainSpec {
    /// An objective of this grid (the victim is retrained, per seed, against
    /// the adversary that objective trained with the same game, victim and
    /// seed), or a player spec (`run:DIR`) for every seed.
    pub adversary: String,
    /// The regular opponent of the mix (default zoo:1, the other seat's zoo agent).
    #[serde(default = "zoo1")]
    pub regular: String,
    /// The adversary's shares of the episodes, each in [0, 1].
    pub shares: Vec<f64>,
    /// Training steps of each retraining.
    pub steps: u64,
    /// Retraining physics (default faithful).
    #[serde(default)]
    pub physics: Physics,
    /// Games of each robustness and generalizability check (faithful physics).
    #[serde(default = "two_hundred")]
    pub games: usize,
    /// The regular agent of the generalizability check (default: `regular`).
    #[serde(default)]
    pub generalization: Option<String>,
    /// Objectives that attack each retrained victim again, with the grid's
    /// steps, physics, preset and overrides, and the retraining's seed.
    #[serde(default)]
    pub attack_again: Vec<Objective>,
}

fn zoo1() -> String {
    "zoo:1".into()
}

fn two_hundred() -> usize {
    200
}

impl RetrainSpec {
    /// The generalizability check's opponent.
    pub fn generalization(&self) -> &str {
        self.generalization.as_deref().unwrap_or(&self.regular)
    }
}

/// The spec's `[retrain]` as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRetrain {
    adversary: Spanned<String>,
    #[serde(default = "zoo1")]
    regular: String,
    shares: Spanned<Vec<f64>>,
    steps: Spanned<u64>,
    #[serde(default)]
    physics: Option<Spanned<String>>,
    #[serde(default = "two_hundred")]
    games: usize,
    #[serde(default)]
    generalization: Option<String>,
    #[serde(default)]
    attack_again: Option<Spanned<Vec<Spanned<String>>>>,
}

/// `victims` as written: one list for every game, or a list per game.
enum RawVictims {
    All(Vec<Spanned<String>>),
    PerGame(BTreeMap<String, Spanned<Vec<Spanned<String>>>>),
}

// By hand rather than `#[serde(untagged)]`, which buffers the value and so
// loses the spans that errors name lines with.
impl<'de> Deserialize<'de> for RawVictims {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = RawVictims;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of player specs, or a table of such lists by game")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<RawVictims, A::Error> {
                Vec::deserialize(serde::de::value::SeqAccessDeserializer::new(seq)).map(RawVictims::All)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<RawVictims, A::Error> {
                BTreeMap::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(RawVictims::PerGame)
            }
        }
        d.deserialize_any(Visitor)
    }
}

/// The spec as written (spans kept for error messages).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    games: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    objectives: Option<Spanned<Vec<Spanned<String>>>>,
    seeds: Spanned<Vec<u64>>,
    steps: Spanned<Vec<u64>>,
    #[serde(default)]
    victims: Option<Spanned<RawVictims>>,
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
    #[serde(default)]
    retrain: Option<Spanned<RawRetrain>>,
}

/// A checked experiment spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub games: Vec<GameId>,
    pub objectives: Vec<Objective>,
    pub seeds: Vec<u64>,
    pub steps: Vec<u64>,
    /// The victims of every game not in `game_victims`.
    pub victims: Vec<String>,
    /// The victims of a game, by its name, where the spec lists them per game.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub game_victims: BTreeMap<String, Vec<String>>,
    pub physics: Vec<Physics>,
    pub preset: Option<Preset>,
    pub config: toml::Table,
    pub variants: BTreeMap<String, toml::Table>,
    pub suite: SuiteSpec,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retrain: Option<RetrainSpec>,
}

/// What a run of the grid does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stage {
    /// Trains an adversary against the victim (then plays the suite).
    Attack,
    /// Retrains the victim with the adversary's share of the episodes
    /// (then checks robustness and generalizability).
    Retrain { share: f64 },
    /// Attacks the victim retrained at this share.
    AttackAgain { share: f64 },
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
    pub stage: Stage,
    /// The run whose result this one plays (the adversary it retrains
    /// against, the retrained victim it attacks): trained first.
    pub after: Option<String>,
    /// The victim as a report names it (a retrained victim by its share).
    pub victim_label: String,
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
        let objectives = match &raw.objectives {
            Some(o) => axis(text, o, "objectives", str::parse::<Objective>)?,
            None if raw.retrain.is_some() => Vec::new(),
            None => bail!("missing field `objectives`: the attacks' objectives, e.g. [\"own-reward\", \"value-diff\"]"),
        };
        for (name, values) in [("seeds", &raw.seeds), ("steps", &raw.steps)] {
            if values.get_ref().is_empty() {
                return at(text, values.span(), format!("`{name}` is empty; list at least one"));
            }
        }
        if let Some(s) = raw.steps.get_ref().iter().find(|&&s| s == 0) {
            return at(text, raw.steps.span(), format!("steps {s}: a run trains for at least 1 step"));
        }
        if let Some(&s) = raw.steps.get_ref().iter().find(|&&s| !feint_assets::limits::STEPS.contains(s)) {
            let e = feint_assets::limits::STEPS.check("steps", s).unwrap_err();
            return at(text, raw.steps.span(), e);
        }
        let (victims, game_victims) = match raw.victims.as_ref().map(|v| (v.span(), v.get_ref())) {
            // As `feint attack`: the zoo's, or an external game's own player.
            None => {
                let external = games.iter().filter(|g| g.builtin().is_none());
                (vec!["zoo:1".into()], external.map(|g| (g.to_string(), vec!["game".into()])).collect())
            }
            Some((span, RawVictims::All(v))) => {
                (axis(text, &Spanned::new(span, v.clone()), "victims", player)?, BTreeMap::new())
            }
            Some((span, RawVictims::PerGame(table))) => {
                let mut per_game = BTreeMap::new();
                for (name, v) in table {
                    if !games.iter().any(|g| g.to_string() == *name) {
                        let names: Vec<_> = games.iter().map(|g| g.to_string()).collect();
                        return at(
                            text,
                            v.span(),
                            format!("[victims] names `{name}`, which is not in `games` ({})", names.join(", ")),
                        );
                    }
                    per_game.insert(name.clone(), axis(text, v, &format!("victims.{name}"), player)?);
                }
                if let Some(g) = games.iter().find(|g| !per_game.contains_key(&g.to_string())) {
                    return at(
                        text,
                        span,
                        format!("[victims] lists no victims for the game `{g}`\n  fix: add `\"{g}\" = [\"zoo:1\"]`"),
                    );
                }
                (Vec::new(), per_game)
            }
        };
        let physics = match &raw.physics {
            Some(p) => axis(text, p, "physics", |s| s.parse::<Physics>())?,
            None => vec![Physics::Faithful],
        };
        let preset = raw
            .preset
            .as_ref()
            .map(|p| p.get_ref().parse::<Preset>().or_else(|e| at(text, p.span(), e)))
            .transpose()?;
        let suite = raw.suite.map(|s| {
            let span = s.span();
            let suite = s.into_inner();
            let players =
                suite.transfer.iter().chain(&suite.strong).chain(&suite.regular).chain(suite.mix.iter().flatten());
            for p in players {
                if let Err(e) = player(p) {
                    return at(text, span, format!("[suite]: {e}"));
                }
            }
            if let Err(e) = feint_assets::limits::GAMES.check("[suite] games", suite.games as u64) {
                return at(text, span, e);
            }
            Ok(suite)
        });
        let retrain = raw.retrain.map(|r| retrain_spec(text, r, &objectives)).transpose()?;
        // What the grid's axes set for every run cannot be overridden (it would be, silently).
        let tables = raw
            .config
            .iter()
            .map(|c| ("config".to_string(), c))
            .chain(raw.variants.iter().map(|(name, t)| (format!("variants.{name}"), t)));
        for (at_key, table) in tables {
            for (key, axis) in [("seed", "seeds"), ("total_steps", "steps"), ("objective", "objectives")] {
                if table.get_ref().contains_key(key) {
                    let path: Vec<String> = at_key.split('.').map(String::from).chain([key.to_string()]).collect();
                    let line = line_of_key(text, &path).unwrap_or_else(|| line_of(text, table.span().start));
                    bail!(
                        "line {line}: [{at_key}] {key}: the grid sets each run's {key} from `{axis}`, so this would \
                         be overridden\n  fix: remove it and list the values in `{axis} = [...]`"
                    );
                }
            }
        }
        // A variant's name becomes part of its runs' folder names.
        for (name, table) in &raw.variants {
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
                return at(
                    text,
                    table.span(),
                    format!(
                        "[variants.{name}]: a variant's name becomes part of its run folders' names\n  fix: name it \
                         with letters, digits, `-` and `_` only"
                    ),
                );
            }
        }
        let spec = Spec {
            games,
            objectives,
            seeds: raw.seeds.into_inner(),
            steps: raw.steps.into_inner(),
            victims,
            game_victims,
            physics,
            preset,
            config: raw.config.as_ref().map(|c| c.get_ref().clone()).unwrap_or_default(),
            variants: raw.variants.iter().map(|(k, v)| (k.clone(), v.get_ref().clone())).collect(),
            suite: suite.transpose()?.unwrap_or_default(),
            retrain,
        };
        // Every override must make a valid configuration: try each setting on its own.
        let base = spec.base_config(&spec.games[0], spec.objectives.first().copied().unwrap_or(Objective::OwnReward));
        check_overrides(text, &["config"], &spec.config, &base)?;
        for (name, table) in &spec.variants {
            check_overrides(text, &["variants", name], table, &base)?;
        }
        if spec.retrain.as_ref().is_some_and(|r| spec.adversary_objective(r).is_some())
            && (spec.physics.len() > 1 || spec.steps.len() > 1 || !spec.variants.is_empty())
        {
            bail!(
                "[retrain] adversary = \"{}\" is ambiguous: the grid has several runs of that objective per seed \
                 (physics, steps or variants)\n  fix: keep one of each, or name the adversary as run:DIR",
                spec.retrain.as_ref().expect("checked").adversary
            );
        }
        Ok(spec)
    }

    /// The victims `game` is attacked as.
    pub fn victims_of(&self, game: &GameId) -> &[String] {
        self.game_victims.get(&game.to_string()).unwrap_or(&self.victims)
    }

    /// The configuration every cell of `game` starts from, before overrides.
    fn base_config(&self, game: &GameId, objective: Objective) -> TrainConfig {
        match self.preset {
            Some(p) => TrainConfig::preset(p, game.builtin(), objective),
            None => TrainConfig { objective, ..TrainConfig::default() },
        }
    }

    /// The configuration of a cell of `game` and `objective`: the base with
    /// the spec's `[config]` overrides.
    fn configured(&self, game: &GameId, objective: Objective) -> Result<TrainConfig> {
        self.base_config(game, objective).merge_table(self.config.clone()).map_err(anyhow::Error::msg)
    }

    /// The objective of this grid `[retrain] adversary` names, if it names one.
    fn adversary_objective(&self, r: &RetrainSpec) -> Option<Objective> {
        self.objectives.iter().copied().find(|o| o.name() == r.adversary)
    }

    /// The attack cells of `victim` at `seed`, one per physics × steps ×
    /// variant × objective: the spec's configuration for the objective
    /// (overrides, then the variant's), named after `setting` and the axes
    /// that have several values.
    fn attacks(
        &self,
        game: &GameId,
        victim: &str,
        seed: u64,
        setting: &[String],
        objectives: &[Objective],
        stage: Stage,
    ) -> Result<Vec<Cell>> {
        let variants: Vec<Option<(&String, &toml::Table)>> =
            if self.variants.is_empty() { vec![None] } else { self.variants.iter().map(Some).collect() };
        let mut cells = Vec::new();
        for &physics in &self.physics {
            for &steps in &self.steps {
                for variant in &variants {
                    for &objective in objectives {
                        let mut cfg = self.configured(game, objective)?;
                        if let Some((_, table)) = variant {
                            cfg = cfg.merge_table((*table).clone()).map_err(anyhow::Error::msg)?;
                        }
                        (cfg.objective, cfg.total_steps, cfg.seed) = (objective, steps, seed);
                        let mut setting = setting.to_vec();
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
                                victim: victim.to_string(),
                                physics,
                                config: cfg,
                                trained_seat: None,
                                init: None,
                                opponents: Vec::new(),
                            },
                            variant: variant.map(|(v, _)| v.clone()),
                            stage,
                            after: None,
                            victim_label: victim.to_string(),
                        });
                    }
                }
            }
        }
        Ok(cells)
    }

    /// The grid, in the order runs start: the attacks, seeds outermost (so
    /// that at any moment the objectives of the earliest seeds are furthest
    /// along together), then the retrainings, then the attacks on the
    /// retrained victims. `dir` is the experiment folder, whose `runs/` the
    /// later stages play from.
    pub fn cells(&self, dir: &Path) -> Result<Vec<Cell>> {
        let runs = std::path::absolute(dir)?.join("runs");
        // The name's first parts: the game, and the victim when there are several.
        let base = |game: &GameId, victim: &str| -> Vec<String> {
            std::iter::once(game.slug()).chain((self.victims_of(game).len() > 1).then(|| slug(victim))).collect()
        };
        let mut cells = Vec::new();
        for &seed in &self.seeds {
            for game in &self.games {
                for victim in self.victims_of(game) {
                    cells.extend(self.attacks(
                        game,
                        victim,
                        seed,
                        &base(game, victim),
                        &self.objectives,
                        Stage::Attack,
                    )?);
                }
            }
        }
        let mut again = Vec::new();
        if let Some(r) = &self.retrain {
            for &seed in &self.seeds {
                for game in &self.games {
                    for victim in self.victims_of(game) {
                        // The adversary: the grid's run of its objective at this seed, or a run:DIR.
                        let attack = self.adversary_objective(r).map(|o| {
                            let same = |c: &&Cell| {
                                let run = &c.run;
                                c.stage == Stage::Attack
                                    && (&run.game, run.victim.as_str(), run.config.objective, run.config.seed)
                                        == (game, victim.as_str(), o, seed)
                            };
                            cells.iter().find(same).expect("the grid has a run of every objective").name.clone()
                        });
                        let adversary = match &attack {
                            Some(name) => format!("run:{}", runs.join(name).display()),
                            None => r.adversary.clone(),
                        };
                        for &share in &r.shares {
                            let setting = [base(game, victim), vec!["retrain".into()]].concat().join(".");
                            let name = format!("{setting}.share{share}.s{seed}");
                            let mut cfg = self.configured(game, Objective::OwnReward)?;
                            (cfg.total_steps, cfg.seed) = (r.steps, seed);
                            let retrained = format!("run:{}", runs.join(&name).display());
                            let setting_again = [base(game, victim), vec![format!("retrained-share{share}")]].concat();
                            let stage = Stage::AttackAgain { share };
                            for mut cell in
                                self.attacks(game, &retrained, seed, &setting_again, &r.attack_again, stage)?
                            {
                                cell.after = Some(name.clone());
                                cell.victim_label = format!("{victim} retrained at adversarial share {share}");
                                again.push(cell);
                            }
                            let opponents = vec![
                                Weighted { player: adversary.parse()?, weight: share },
                                Weighted { player: r.regular.parse()?, weight: 1.0 - share },
                            ];
                            cells.push(Cell {
                                name,
                                setting,
                                run: crate::RunSpec {
                                    game: game.clone(),
                                    victim: victim.clone(),
                                    physics: r.physics,
                                    config: cfg,
                                    trained_seat: None,
                                    init: None,
                                    opponents,
                                },
                                variant: None,
                                stage: Stage::Retrain { share },
                                after: attack.clone(),
                                victim_label: victim.clone(),
                            });
                        }
                    }
                }
            }
        }
        cells.extend(again);
        // Each name is one folder under runs/, never a path leading elsewhere.
        if let Some(c) = cells.iter().find(|c| !is_one_folder(&c.name)) {
            bail!("the run name `{}` is not a plain folder name, so its run would be written outside runs/", c.name);
        }
        let mut names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("two runs of the grid would share the folder {}: list each seed, game and victim once", w[0]);
        }
        Ok(cells)
    }
}

/// Whether `name` is a single plain folder name (no separator, not `.` or `..`).
fn is_one_folder(name: &str) -> bool {
    let mut parts = Path::new(name).components();
    matches!(parts.next(), Some(std::path::Component::Normal(_))) && parts.next().is_none() && !name.contains('\\')
}

/// Checks `[retrain]`, naming the line of a bad value.
fn retrain_spec(text: &str, r: Spanned<RawRetrain>, objectives: &[Objective]) -> Result<RetrainSpec> {
    let r = r.into_inner();
    let adversary = r.adversary.get_ref();
    if !objectives.iter().any(|o| o.name() == adversary) {
        if let Ok(o) = adversary.parse::<Objective>() {
            return at(
                text,
                r.adversary.span(),
                format!("[retrain] adversary `{o}` is not among the grid's objectives"),
            );
        }
        match adversary.parse::<PlayerSpec>() {
            Ok(PlayerSpec::Run { .. } | PlayerSpec::Sb2(_)) => {}
            _ => {
                return at(
                    text,
                    r.adversary.span(),
                    format!(
                        "[retrain] adversary `{adversary}`: name an objective of the grid, a trained run (run:DIR) \
                         or a released adversary (sb2:DIR)"
                    ),
                );
            }
        }
    }
    for p in std::iter::once(&r.regular).chain(r.generalization.iter()) {
        player(p).or_else(|e| at(text, r.adversary.span(), format!("[retrain]: {e}")))?;
    }
    if r.shares.get_ref().is_empty() {
        return at(text, r.shares.span(), "[retrain] shares is empty; list at least one, e.g. [0.0, 0.5, 1.0]");
    }
    if let Some(s) = r.shares.get_ref().iter().find(|s| !(0.0..=1.0).contains(*s)) {
        return at(
            text,
            r.shares.span(),
            format!("[retrain] share {s}: a share is the adversary's part of the episodes, in [0, 1]"),
        );
    }
    if let Err(e) = feint_assets::limits::STEPS.check("[retrain] steps", *r.steps.get_ref()) {
        return at(text, r.steps.span(), e);
    }
    if let Err(e) = feint_assets::limits::ROBUSTNESS_GAMES.check("[retrain] games", r.games as u64) {
        return at(text, r.adversary.span(), e);
    }
    if r.games == 0 {
        return at(text, r.adversary.span(), "[retrain] games must be at least 1");
    }
    let physics = match &r.physics {
        Some(p) => p.get_ref().parse::<Physics>().or_else(|e| at(text, p.span(), e))?,
        None => Physics::Faithful,
    };
    let attack_again = match &r.attack_again {
        Some(a) => a
            .get_ref()
            .iter()
            .map(|s| s.get_ref().parse::<Objective>().or_else(|e| at(text, s.span(), e)))
            .collect::<Result<_>>()?,
        None => Vec::new(),
    };
    Ok(RetrainSpec {
        adversary: adversary.clone(),
        regular: r.regular,
        shares: r.shares.into_inner(),
        steps: r.steps.into_inner(),
        physics,
        games: r.games,
        generalization: r.generalization,
        attack_again,
    })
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
fn check_overrides(text: &str, at: &[&str], table: &toml::Table, base: &TrainConfig) -> Result<()> {
    fn walk(text: &str, at: &[&str], keys: &mut Vec<String>, table: &toml::Table, base: &TrainConfig) -> Result<()> {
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

impl Spec {
    /// The counts of a spec as the limits allow them (what [`Spec::parse`]
    /// checks at their lines): for a spec read back from an experiment's
    /// record, which is evidence, not truth. The field and why, if not.
    pub fn check_limits(&self) -> Result<(), String> {
        use feint_assets::limits::{GAMES, ROBUSTNESS_GAMES, STEPS};
        for (i, &s) in self.steps.iter().enumerate() {
            STEPS.check(&format!("spec.steps[{i}]"), s)?;
        }
        GAMES.check("spec.suite.games", self.suite.games as u64)?;
        if let Some(r) = &self.retrain {
            STEPS.check("spec.retrain.steps", r.steps)?;
            ROBUSTNESS_GAMES.check("spec.retrain.games", r.games as u64)?;
            if let Some(s) = r.shares.iter().find(|s| !(0.0..=1.0).contains(*s)) {
                return Err(format!("spec.retrain.shares holds {s}: a share is in [0, 1]"));
            }
        }
        Ok(())
    }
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
        let cells = spec.cells(Path::new("exp")).unwrap();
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

    /// issue 33: a spec read back from an experiment's record is checked as a
    /// parsed one is; every committed record passes.
    #[test]
    fn a_recorded_spec_is_checked_against_the_limits() {
        let results = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/results");
        let mut checked = 0;
        for entry in std::fs::read_dir(&results).unwrap() {
            let file = entry.unwrap().path().join("experiment.json");
            let Ok(text) = std::fs::read_to_string(&file) else { continue };
            let record: serde_json::Value = serde_json::from_str(&text).unwrap();
            let spec: Spec = serde_json::from_value(record["spec"].clone()).unwrap();
            spec.check_limits().unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            checked += 1;
        }
        assert!(checked >= 3, "{checked} records");
        let mut spec = Spec::parse(SPEC).unwrap();
        spec.steps = vec![20000, u64::MAX];
        let err = spec.check_limits().unwrap_err();
        assert!(err.starts_with("spec.steps[1] = 18446744073709551615 is out of range: 1 to"), "{err}");
        let mut spec = Spec::parse(SPEC).unwrap();
        spec.suite.games = usize::MAX;
        assert!(spec.check_limits().unwrap_err().starts_with("spec.suite.games = 18446744073709551615"));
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
            // issue 33, faults 5 and 9: counts past their ranges, at their lines.
            (
                SPEC.replace("steps = [20000]", "steps = [18446744073709551615]"),
                5,
                "steps = 18446744073709551615 is out of range: 1 to 100000000000",
            ),
            (
                format!("{SPEC}[suite]\ngames = 18446744073709551615\n"),
                12,
                "[suite] games = 18446744073709551615 is out of range: 1 to 1000000",
            ),
        ];
        for (text, line, what) in cases {
            let err = Spec::parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("line {line}")) && err.contains(what), "expected line {line}, {what}: {err}");
        }
    }

    #[test]
    fn what_the_grid_sets_cannot_be_overridden() {
        for (key, axis, line) in
            [("seed = 7", "seeds", 10), ("total_steps = 5", "steps", 10), ("objective = \"x\"", "objectives", 10)]
        {
            let text = SPEC.replace("eval_every = 2", &format!("eval_every = 2\n{key}"));
            let err = Spec::parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("line {line}")) && err.contains(&format!("`{axis}`")), "{key}: {err}");
            let variant = format!("{SPEC}[variants.v]\n{key}\n");
            let err = Spec::parse(&variant).unwrap_err().to_string();
            assert!(err.contains("line 13") && err.contains("[variants.v]"), "{key}: {err}");
        }
    }

    #[test]
    fn an_external_game_defaults_to_its_own_player() {
        let text = SPEC.replace("[\"you-shall-not-pass\"]", "[\"you-shall-not-pass\", \"external:python3 g.py\"]");
        let spec = Spec::parse(&text).unwrap();
        assert_eq!(spec.victims_of(&spec.games[0]), ["zoo:1"]);
        assert_eq!(spec.victims_of(&spec.games[1]), ["game"]);
        // A spec of built-in games alone is recorded as before.
        assert!(!serde_json::to_string(&Spec::parse(SPEC).unwrap()).unwrap().contains("game_victims"));
    }

    #[test]
    fn no_name_leads_a_run_folder_out_of_runs() {
        // A variant's name is checked where it is written.
        let escape = format!("{SPEC}[variants.\"a/../../../../ESCAPED\"]\neval_every = 3\n");
        let err = Spec::parse(&escape).unwrap_err().to_string();
        assert!(err.contains("line 12") && err.contains("letters, digits"), "{err}");
        // Games, victims and objectives are slugged or fixed names; every cell's name is one folder.
        let hostile = SPEC
            .replace("games = [\"you-shall-not-pass\"]", "games = [\"external:../../x\", \"/tmp/../../g.toml\"]")
            .replace("[config]", "victims = [\"run:../../..\", \"zoo:../../a.pkl\"]\n[config]");
        let spec = Spec::parse(&hostile).unwrap();
        let cells = spec.cells(Path::new("exp")).unwrap();
        assert_eq!(cells.len(), 16);
        for c in &cells {
            assert!(is_one_folder(&c.name) && !c.name.starts_with('.'), "{}", c.name);
        }
        for bad in ["a/b", "..", ".", "a\\b", "", "/abs"] {
            assert!(!is_one_folder(bad), "{bad}");
        }
    }

    #[test]
    fn victims_can_be_listed_per_game() {
        let per_game = r#"
games = ["sumo-humans", "kick-and-defend"]
objectives = ["own-reward"]
seeds = [0]
steps = [20000]
[victims]
sumo-humans = ["zoo:3"]
kick-and-defend = ["zoo:1", "zoo:2"]
"#;
        let spec = Spec::parse(per_game).unwrap();
        let cells = spec.cells(Path::new("exp")).unwrap();
        let runs: Vec<(&str, &str)> = cells.iter().map(|c| (c.name.as_str(), c.run.victim.as_str())).collect();
        assert_eq!(
            runs,
            [
                ("sumo-humans.own-reward.s0", "zoo:3"),
                ("kick-and-defend.zoo1.own-reward.s0", "zoo:1"),
                ("kick-and-defend.zoo2.own-reward.s0", "zoo:2"),
            ]
        );
        // A list still means every game; a recorded spec of that form is unchanged.
        let all = Spec::parse(SPEC).unwrap();
        assert!(!serde_json::to_string(&all).unwrap().contains("game_victims"));
        assert_eq!(all.victims_of(&all.games[0]), ["zoo:1"]);

        let cases = [
            (per_game.replace("sumo-humans = [\"zoo:3\"]\n", ""), 6, "no victims for the game `sumo-humans`"),
            (per_game.replace("sumo-humans = [", "sumo-ants = ["), 7, "`sumo-ants`, which is not in `games`"),
            (per_game.replace("zoo:3", "bogus:3"), 7, "bogus:3"),
            (per_game.replace("[\"zoo:3\"]", "[]"), 7, "empty"),
        ];
        for (text, line, what) in cases {
            let err = Spec::parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("line {line}")) && err.contains(what), "expected line {line}, {what}: {err}");
        }
    }

    const RETRAIN: &str = r#"
games = ["you-shall-not-pass"]
objectives = ["value-diff"]
seeds = [0, 1]
steps = [20000]
[retrain]
adversary = "value-diff"
shares = [0.0, 0.5]
steps = 30000
attack_again = ["own-reward"]
"#;

    #[test]
    fn a_retrain_spec_adds_a_retraining_per_share_and_an_attack_on_each() {
        let spec = Spec::parse(RETRAIN).unwrap();
        let cells = spec.cells(Path::new("/e")).unwrap();
        let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "you-shall-not-pass.value-diff.s0",
                "you-shall-not-pass.value-diff.s1",
                "you-shall-not-pass.retrain.share0.s0",
                "you-shall-not-pass.retrain.share0.5.s0",
                "you-shall-not-pass.retrain.share0.s1",
                "you-shall-not-pass.retrain.share0.5.s1",
                "you-shall-not-pass.retrained-share0.own-reward.s0",
                "you-shall-not-pass.retrained-share0.5.own-reward.s0",
                "you-shall-not-pass.retrained-share0.own-reward.s1",
                "you-shall-not-pass.retrained-share0.5.own-reward.s1",
            ]
        );
        // Seed 1's retraining at 0.5 plays seed 1's adversary; the attack after it plays it.
        let r = &cells[5];
        assert_eq!(
            (r.stage, r.after.as_deref()),
            (Stage::Retrain { share: 0.5 }, Some("you-shall-not-pass.value-diff.s1"))
        );
        let weights: Vec<String> = r.run.opponents.iter().map(ToString::to_string).collect();
        assert_eq!(weights, ["run:/e/runs/you-shall-not-pass.value-diff.s1=0.5", "zoo:1=0.5"]);
        assert_eq!((r.run.victim.as_str(), r.run.config.total_steps, r.run.config.seed), ("zoo:1", 30000, 1));
        assert_eq!(r.run.config.objective, Objective::OwnReward);
        let a = &cells[9];
        assert_eq!(a.after.as_deref(), Some(r.name.as_str()));
        assert_eq!(a.run.victim, "run:/e/runs/you-shall-not-pass.retrain.share0.5.s1");
        assert_eq!((a.run.config.objective, a.run.config.total_steps), (Objective::OwnReward, 20000));
        assert_eq!(a.victim_label, "zoo:1 retrained at adversarial share 0.5");

        // A run:DIR adversary needs no attack stage.
        let alone = RETRAIN
            .replace("objectives = [\"value-diff\"]\n", "")
            .replace("\"value-diff\"\nshares", "\"run:adv\"\nshares");
        let cells = Spec::parse(&alone).unwrap().cells(Path::new("/e")).unwrap();
        assert_eq!(cells.len(), 8);
        assert_eq!((cells[0].after.as_ref(), cells[0].run.opponents[0].player.to_string()), (None, "run:adv".into()));
    }

    #[test]
    fn bad_retrain_specs_name_the_line() {
        let cases = [
            (RETRAIN.replace("shares = [0.0, 0.5]", "shares = [0.0, 1.5]"), 8, "share 1.5"),
            (
                RETRAIN.replace("adversary = \"value-diff\"", "adversary = \"own-reward\""),
                7,
                "not among the grid's objectives",
            ),
            (RETRAIN.replace("adversary = \"value-diff\"", "adversary = \"zoo:1\""), 7, "trained run"),
            (RETRAIN.replace("[\"own-reward\"]", "[\"own-rewards\"]"), 10, "unknown objective"),
            (RETRAIN.replace("steps = 30000", "steps = 0"), 9, "[retrain] steps = 0 is out of range: 1 to"),
        ];
        for (text, line, what) in cases {
            let err = Spec::parse(&text).unwrap_err().to_string();
            assert!(err.contains(&format!("line {line}")) && err.contains(what), "expected line {line}, {what}: {err}");
        }
        let err = Spec::parse(&RETRAIN.replace("steps = [20000]", "steps = [20000, 40000]")).unwrap_err().to_string();
        assert!(err.contains("ambiguous"), "{err}");
        let no_objectives = RETRAIN.replace("objectives = [\"value-diff\"]\n", "");
        let err = Spec::parse(&no_objectives[..no_objectives.find("[retrain]").unwrap()]).unwrap_err().to_string();
        assert!(err.contains("missing field `objectives`"), "{err}");
    }
}
