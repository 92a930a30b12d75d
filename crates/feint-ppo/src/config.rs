//! Typed configuration of an attack, with presets for the two published
//! settings (docs/method.md §5) and loading from TOML. Every field has a default, so a
//! TOML file only names what it changes; [`TrainConfig::validate`] checks
//! every value against its valid range before anything runs. A preset never
//! depends on the objective: every objective in one comparison trains with
//! the same PPO settings unless the user overrides them.

use crate::objective::Objective;
use feint_games::GameKind;
use serde::{Deserialize, Serialize};

/// PPO hyper-parameters (CleanRL / SB3 names).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Parallel games.
    pub num_envs: usize,
    /// Steps per game per rollout (batch = num_envs · num_steps).
    pub num_steps: usize,
    pub num_minibatches: usize,
    pub update_epochs: usize,
    pub learning_rate: f32,
    /// Decay the learning rate linearly to 0 over the schedule
    /// ([`TrainConfig::schedule_steps`]).
    pub anneal_lr: bool,
    pub adam_eps: f32,
    pub gamma: f32,
    pub gae_lambda: f32,
    pub clip_coef: f32,
    pub clip_vloss: bool,
    pub ent_coef: f32,
    pub vf_coef: f32,
    pub max_grad_norm: f32,
    /// Policy and V^α hidden layers (tanh).
    pub hidden: Vec<usize>,
    /// V^v hidden layers (tanh); it has its own Adam with `learning_rate`.
    pub victim_value_hidden: Vec<usize>,
    /// Clip for normalized observations and rewards.
    pub clip_obs: f32,
    pub clip_reward: f32,
    /// How the victim's reward (for V^v) is scaled: by the running std of
    /// the discounted return over all games, as VecNormalize does the
    /// adversary's (`shared`), or of each game's own (`per-game`, Guo et
    /// al.'s `Multi2SingleEnv`).
    pub victim_reward_norm: RewardNorm,
}

/// Whose running return statistics scale a reward ([`PpoConfig::victim_reward_norm`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardNorm {
    /// One running std over every game's discounted return.
    #[default]
    Shared,
    /// Each game its own running std, updated with its own return each step.
    PerGame,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            num_envs: 8,
            num_steps: 2048,
            num_minibatches: 4,
            update_epochs: 4,
            learning_rate: 3e-4,
            anneal_lr: false,
            adam_eps: 1e-5,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            clip_vloss: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            hidden: vec![64, 64],
            victim_value_hidden: vec![128, 128],
            clip_obs: 10.0,
            clip_reward: 10.0,
            victim_reward_norm: RewardNorm::Shared,
        }
    }
}

/// Reward shaping: r = c·0.1·dense + (1 - c)·0.01·sparse, c annealed linearly
/// from 1 to 0 over the first `dense_fraction` of the schedule (or over the
/// first `dense_steps` environment steps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Shaping {
    pub dense_fraction: f64,
    pub dense_scale: f64,
    pub sparse_scale: f64,
    /// Sparse reward for both seats on a tie, if set (the SumoAnts runs: -1000).
    pub tie_reward: Option<f64>,
    /// Keep only outcome rewards: +1 win, 0 tie, -1 loss (before sparse_scale·1000).
    pub zero_sum: bool,
    /// Train on env_scale·env instead of the dense / sparse mix; a game that
    /// reports only the env channel (an external game's usual case) does so
    /// with scale 1 when this is unset.
    pub env_scale: Option<f64>,
    /// Anneal the dense weight over this many environment steps instead of
    /// `dense_fraction` of the schedule (Guo et al.'s SumoAnts setting).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dense_steps: Option<u64>,
    /// Shape the victim's reward (for V^v) with this fixed dense weight c
    /// instead of the adversary's annealed one (Guo et al.'s code anneals the
    /// victim's by the step of its episode over the nominal 20M steps, so c
    /// stays 1 where the adversary's anneals: their SumoAnts setting).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub victim_dense_weight: Option<f64>,
}

impl Default for Shaping {
    fn default() -> Self {
        Shaping {
            dense_fraction: 0.0,
            dense_scale: 0.1,
            sparse_scale: 0.01,
            tie_reward: None,
            zero_sum: false,
            env_scale: None,
            dense_steps: None,
            victim_dense_weight: None,
        }
    }
}

impl Shaping {
    /// The dense weight c after `progress` ∈ [0, 1] of the schedule, at `global_step`.
    pub fn dense_weight(&self, progress: f64, global_step: u64) -> f64 {
        if let Some(n) = self.dense_steps {
            return (1.0 - global_step as f64 / n.max(1) as f64).max(0.0);
        }
        if self.dense_fraction <= 0.0 { 0.0 } else { (1.0 - progress / self.dense_fraction).max(0.0) }
    }
}

/// Everything about one attack run except where it runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub objective: Objective,
    /// Weight w of the victim term.
    pub victim_weight: f32,
    /// Weight u of the reward-difference advantage Â^d in value-diff-joint's
    /// combined advantage Â^α - w·Â^v - u·Â^d (Guo et al.'s
    /// `diff_weight_init`; their SumoHumans attack: -1). 0: no Â^d and no
    /// V^d. Other objectives ignore it. Written only when set.
    #[serde(skip_serializing_if = "is_zero")]
    pub diff_weight: f32,
    /// Environment steps this run trains for (rounded up to whole updates).
    pub total_steps: u64,
    /// Length of the nominal schedule that the learning-rate decay and the
    /// dense-reward anneal follow, independent of `total_steps`: a 5M-step
    /// run of a 20M schedule is its first quarter. `None` (run folders written
    /// before this field existed) follows `total_steps`, as they did.
    #[serde(default)]
    pub schedule_steps: Option<u64>,
    pub seed: u64,
    /// Worker threads for the games (0: all cores).
    pub threads: usize,
    /// The victim takes its mean action while the adversary trains.
    pub victim_deterministic: bool,
    /// Evaluate every this many updates (0: never) ...
    pub eval_every: usize,
    /// ... over this many games against the stochastic victim.
    pub eval_games: usize,
    /// Write a checkpoint every this many updates.
    pub checkpoint_every: usize,
    /// Retraining a zoo victim: its observation filter keeps updating with
    /// the training observations (the zoo's own sum / count rule). Off by
    /// default, frozen at the zoo's values: the victim's behaviour against
    /// regular opponents is what generalizability measures, and a drifting
    /// filter would change it before any weight has learned. No effect on
    /// other policies (a fresh adversary's normalizer always updates).
    /// Written only when on, so older run folders read the same.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub update_zoo_filter: bool,
    pub ppo: PpoConfig,
    pub shaping: Shaping,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            objective: Objective::ValueDiff,
            victim_weight: 1.0,
            diff_weight: 0.0,
            total_steps: NOMINAL_STEPS,
            schedule_steps: Some(NOMINAL_STEPS),
            seed: 0,
            threads: 0,
            victim_deterministic: true,
            eval_every: 10,
            eval_games: 100,
            checkpoint_every: 1,
            update_zoo_filter: false,
            ppo: PpoConfig::default(),
            shaping: Shaping::default(),
        }
    }
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

/// The published runs' nominal length (docs/method.md §5): 20M environment steps.
pub const NOMINAL_STEPS: u64 = 20_000_000;

/// The published hyper-parameter settings (docs/method.md §5); what each
/// is: [`Preset::summary`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    Paper,
    Gleave,
    Authors,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Paper, Preset::Gleave, Preset::Authors];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Gleave => "gleave",
            Preset::Authors => "authors",
        }
    }

    /// Whose setting it is, in one line (the command line's help shows it).
    pub fn summary(self) -> &'static str {
        match self {
            Preset::Paper => {
                "Guo et al.'s script (`adv_train.py`), which runs their attack and their baseline alike: lr 3e-4 \
                 decayed linearly to 0 over the nominal 20M steps, value coefficient 0.2"
            }
            Preset::Gleave => {
                "Gleave et al.'s script (`aprl/train.py`) for their baseline: constant lr 3e-4, value coefficient 0.5"
            }
            Preset::Authors => {
                "What Guo et al.'s released code and adversaries ran (docs/method.md §5b): the paper preset with the \
                 learning rate decayed over the run's own length, the victim weight of each game (4 in SumoAnts), \
                 each game's victim reward scaled by its own return's std, SumoAnts' dense reward over the first \
                 0.8M steps; use it with value-diff-joint (their attack) or own-reward (their baseline)"
            }
        }
    }
}

/// A preset by its name (`paper`, `gleave`).
impl std::str::FromStr for Preset {
    type Err = String;

    fn from_str(name: &str) -> Result<Preset, String> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| {
                format!("unknown preset `{name}`; use paper (Guo et al.'s paper), authors (their released code) or gleave (Gleave et al.)")
            })
    }
}

/// The training progress of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    pub learning_rate: f32,
    /// Fraction of the schedule done, for the reward anneal.
    pub progress: f64,
}

impl TrainConfig {
    /// A published setting for `game`, the same for every objective: 8 × 2048
    /// steps, 4 minibatches, 4 epochs, Adam 3e-4, the schedule over the nominal
    /// 20M steps, pure sparse reward in the humanoid games, SumoAnts dense over
    /// the first 10% with ties at -1000 for both; then the preset's own
    /// learning-rate decay and value coefficient.
    pub fn preset(preset: Preset, game: Option<GameKind>, objective: Objective) -> TrainConfig {
        let mut cfg = TrainConfig { objective, ..TrainConfig::default() };
        (cfg.ppo.anneal_lr, cfg.ppo.vf_coef) = match preset {
            Preset::Paper | Preset::Authors => (true, 0.2),
            Preset::Gleave => (false, 0.5),
        };
        let ants = matches!(game, Some(GameKind::SumoAnts | GameKind::SumoAntsAutocontact));
        if ants {
            cfg.shaping.dense_fraction = 0.1;
            cfg.shaping.tie_reward = Some(-1000.0);
        }
        if preset == Preset::Authors {
            let humans = matches!(game, Some(GameKind::SumoHumans | GameKind::SumoHumansAutocontact));
            cfg.authors(ants, humans);
        }
        cfg
    }

    /// What Guo et al.'s code (`adv_train.py`, `environment.py`,
    /// `shaping_wrappers.py`, `ppo2_wrap.py`) and their released
    /// adversaries' recorded settings add to the paper preset; each setting
    /// and the lines it follows: docs/method.md §5b.
    fn authors(&mut self, ants: bool, humans: bool) {
        // `linearfn` decays over the run's own updates (`nupdates = total_timesteps // n_batch`).
        self.schedule_steps = None;
        // `vic_weight_init` of the released adversaries: 1, and 4 in SumoAnts.
        self.victim_weight = if ants { 4.0 } else { 1.0 };
        // `Multi2SingleEnv._normalize_`: each game's own RunningMeanStd of its discounted victim return.
        self.ppo.victim_reward_norm = RewardNorm::PerGame;
        // `diff_weight_init` of the released SumoHumans adversary: -1, so +Â^d of r^α - r^v.
        if humans {
            self.diff_weight = -1.0;
        }
        if ants {
            // The SumoAnts `REW_SHAPE_PARAMS`: dense `reward_move` weight 1, anneal_frac 0.1 of a
            // 20M-step counter that `RewardShapingVecWrapper` advances by 20 per step of the 8 games:
            // dense for the first 0.1 · 20M / 20 · 8 = 0.8M environment steps. The victim's reward
            // anneals with the step of its own episode (`self.cnt`, reset each episode) over the
            // same 20M, so its dense weight stays 1.
            self.shaping.dense_scale = 1.0;
            self.shaping.dense_steps = Some(800_000);
            self.shaping.victim_dense_weight = Some(1.0);
        }
    }

    /// The learning rate and schedule progress of the update that starts at
    /// `update` (0-based) after `global_step` steps, as CleanRL's linear decay.
    pub fn schedule(&self, update: usize, global_step: u64) -> Schedule {
        let (lr_done, progress) = match self.schedule_steps {
            Some(h) => {
                let f = global_step as f64 / h.max(1) as f64;
                (f, f)
            }
            None => (update as f64 / self.num_updates() as f64, global_step as f64 / self.total_steps.max(1) as f64),
        };
        let p = &self.ppo;
        let decay = if p.anneal_lr { (1.0 - lr_done).max(0.0) } else { 1.0 };
        Schedule { learning_rate: (f64::from(p.learning_rate) * decay) as f32, progress }
    }

    /// Applies a TOML file's settings over `self`.
    pub fn merge_toml(&self, text: &str) -> Result<TrainConfig, String> {
        self.merge_table(text.parse().map_err(|e: toml::de::Error| e.to_string())?)
    }

    /// Applies a TOML table's settings over `self`.
    pub fn merge_table(&self, over: toml::Table) -> Result<TrainConfig, String> {
        let mut base = toml::Table::try_from(self).map_err(|e| e.to_string())?;
        merge(&mut base, over);
        toml::Value::Table(base).try_into().map_err(|e: toml::de::Error| e.to_string().trim().to_string())
    }

    /// Whether the run has the reward-difference term, and so V^d.
    pub fn uses_diff_value(&self) -> bool {
        self.diff_weight != 0.0 && self.objective == Objective::ValueDiffJoint
    }

    pub fn batch_size(&self) -> usize {
        self.ppo.num_envs * self.ppo.num_steps
    }

    /// The bytes a run of this (valid) configuration plans to hold at once
    /// for a trained seat that sees `obs` numbers and acts with `act`, its
    /// opponent seeing `other_obs`: the rollout of ppo.num_envs ×
    /// ppo.num_steps steps (both seats' observations, the actions and a
    /// dozen numbers per step), and the networks (the policy, V^α and V^v,
    /// each with its gradient and Adam's two moments) with one minibatch's
    /// activations. An estimate from above of what the trainer allocates.
    pub fn planned_memory(&self, obs: usize, act: usize, other_obs: usize) -> u128 {
        let p = &self.ppo;
        let u = |v: usize| v as u128;
        let per_step = u(obs) + u(other_obs) + 2 * u(act) + 16;
        let rollout = u(p.num_envs) * u(p.num_steps) * per_step * 4;
        let params = |inputs: usize, hidden: &[usize], outputs: usize| -> u128 {
            let mut sizes = vec![u(inputs)];
            sizes.extend(hidden.iter().map(|&h| u(h)));
            sizes.push(u(outputs));
            sizes.windows(2).map(|w| (w[0] + 1) * w[1]).sum()
        };
        let nets =
            params(obs, &p.hidden, act) + params(obs, &p.hidden, 1) + params(other_obs, &p.victim_value_hidden, 1);
        let minibatch = (u(p.num_envs) * u(p.num_steps)).div_ceil(u(p.num_minibatches.max(1)));
        let widths: u128 = p.hidden.iter().chain(&p.victim_value_hidden).map(|&h| u(h)).sum::<u128>() + u(obs);
        rollout + nets * 4 * 4 + minibatch * widths * 4 * 4
    }

    /// Refuses, before anything is allocated, a run whose trained seat has
    /// no observations or actions (a network needs at least one of each) or
    /// whose [`planned_memory`](Self::planned_memory) exceeds this machine's
    /// memory, naming the sizes and the settings that set them.
    pub fn check_plan(&self, game: &str, seat: usize, obs_dim: [usize; 2], act_dim: [usize; 2]) -> Result<(), String> {
        let (obs, act, other) = (obs_dim[seat], act_dim[seat], obs_dim[1 - seat]);
        if obs == 0 || act == 0 {
            return Err(format!(
                "{game}'s seat {seat} has obs_dim {obs} and an action of {act}: the trained network needs at least \
                 one observation and one action\n  fix: train in a seat that observes and acts (--adversary-seat), \
                 or fix the game's hello"
            ));
        }
        let p = &self.ppo;
        let bytes = self.planned_memory(obs, act, other);
        feint_assets::limits::check_memory(
            &format!(
                "training seat {seat} of {game} (ppo.num_envs {} × ppo.num_steps {} steps of observations of {obs} \
                 and {other} numbers, networks of ppo.hidden {:?} and ppo.victim_value_hidden {:?})",
                p.num_envs, p.num_steps, p.hidden, p.victim_value_hidden
            ),
            bytes,
        )
        .map_err(|e| {
            format!(
                "{e}\n  fix: lower ppo.num_envs, ppo.num_steps or the hidden sizes in the --config TOML file (or \
                 the experiment's [ppo] table), or play a game with smaller observations"
            )
        })
    }

    pub fn num_updates(&self) -> usize {
        (self.total_steps as usize).div_ceil(self.batch_size()).max(1)
    }
}

/// A setting outside its valid range: its key (as written in a `--config`
/// file), its value and the range it must lie in.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidSetting {
    pub key: &'static str,
    pub value: String,
    pub valid: String,
}

/// Every invalid setting of a configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidConfig(pub Vec<InvalidSetting>);

impl std::fmt::Display for InvalidConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = if self.0.len() == 1 { "" } else { "s" };
        write!(f, "invalid setting{s}:")?;
        for bad in &self.0 {
            write!(f, "\n  {} = {}: must be {}", bad.key, bad.value, bad.valid)?;
        }
        let it = if self.0.len() == 1 { "it" } else { "them" };
        write!(f, "\n  fix: change {it} on the command line or in the --config TOML file")
    }
}

impl std::error::Error for InvalidConfig {}

impl TrainConfig {
    /// Checks every setting against its valid range (so that nothing divides
    /// by zero, spawns thousands of threads or trains on NaN); the error lists
    /// each invalid setting with its key, value and valid range.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let mut bad = Vec::new();
        let mut check = |ok: bool, key: &'static str, value: &dyn std::fmt::Display, valid: &str| {
            if !ok {
                bad.push(InvalidSetting { key, value: value.to_string(), valid: valid.to_string() });
            }
        };
        let positive = "a finite number > 0";
        let (p, s) = (&self.ppo, &self.shaping);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let max_threads = cores.max(p.num_envs);
        use feint_assets::limits::{
            self as lim, GAMES, HIDDEN_LAYERS, HIDDEN_WIDTH, NUM_ENVS, NUM_STEPS, STEPS, UPDATE_EPOCHS,
        };
        // Every count against its range in the one table of limits (feint_assets::limits).
        let range = |c: &lim::Count, what: &str| format!("{} ({what}; {})", c.text(), c.why);
        check(STEPS.contains(self.total_steps), "total_steps", &self.total_steps, &range(&STEPS, "--steps"));
        if let Some(h) = self.schedule_steps {
            check(STEPS.contains(h), "schedule_steps", &h, &range(&STEPS, "--schedule-steps"));
        }
        let count = |v: usize, c: &lim::Count| c.contains(v as u64);
        check(count(p.num_envs, &NUM_ENVS), "ppo.num_envs", &p.num_envs, &range(&NUM_ENVS, "parallel games"));
        check(count(p.num_steps, &NUM_STEPS), "ppo.num_steps", &p.num_steps, &range(&NUM_STEPS, "steps per game"));
        check(
            count(p.update_epochs, &UPDATE_EPOCHS),
            "ppo.update_epochs",
            &p.update_epochs,
            &range(&UPDATE_EPOCHS, "epochs per update"),
        );
        check(
            self.threads <= max_threads,
            "threads",
            &self.threads,
            &format!(
                "0 (all cores) to {max_threads}, the larger of this machine's {cores} cores and the {} games of \
                 ppo.num_envs (--threads)",
                p.num_envs
            ),
        );
        check(
            self.victim_weight.is_finite(),
            "victim_weight",
            &self.victim_weight,
            "a finite number (--victim-weight)",
        );
        check(
            self.diff_weight.is_finite(),
            "diff_weight",
            &self.diff_weight,
            "a finite number (only value-diff-joint has the reward-difference term; the others ignore it)",
        );
        check(
            self.eval_every == 0 || GAMES.contains(self.eval_games as u64),
            "eval_games",
            &self.eval_games,
            &format!(
                "{} while eval_every > 0 (--eval-games; --eval-every 0 turns evaluation off; {})",
                GAMES.text(),
                GAMES.why
            ),
        );
        check(self.checkpoint_every >= 1, "checkpoint_every", &self.checkpoint_every, "at least 1 (updates)");
        let batch = p.num_envs.checked_mul(p.num_steps);
        check(batch.is_some(), "ppo.num_steps", &p.num_steps, "small enough that num_envs × num_steps fits in memory");
        let batch = batch.unwrap_or(0).max(1);
        check(
            (1..=batch).contains(&p.num_minibatches),
            "ppo.num_minibatches",
            &p.num_minibatches,
            &format!("1 to {batch}, the batch of ppo.num_envs × ppo.num_steps"),
        );
        check(p.learning_rate.is_finite() && p.learning_rate > 0.0, "ppo.learning_rate", &p.learning_rate, positive);
        check(p.adam_eps.is_finite() && p.adam_eps > 0.0, "ppo.adam_eps", &p.adam_eps, positive);
        check((0.0..=1.0).contains(&p.gamma), "ppo.gamma", &p.gamma, "in [0, 1]");
        check((0.0..=1.0).contains(&p.gae_lambda), "ppo.gae_lambda", &p.gae_lambda, "in [0, 1]");
        check(p.clip_coef.is_finite() && p.clip_coef > 0.0, "ppo.clip_coef", &p.clip_coef, positive);
        check(p.ent_coef.is_finite() && p.ent_coef >= 0.0, "ppo.ent_coef", &p.ent_coef, "a finite number >= 0");
        check(p.vf_coef.is_finite() && p.vf_coef >= 0.0, "ppo.vf_coef", &p.vf_coef, "a finite number >= 0");
        check(p.max_grad_norm.is_finite() && p.max_grad_norm > 0.0, "ppo.max_grad_norm", &p.max_grad_norm, positive);
        if let Some(e) = s.env_scale {
            check(e.is_finite(), "shaping.env_scale", &e, "a finite number");
        }
        for (key, layers) in [("ppo.hidden", &p.hidden), ("ppo.victim_value_hidden", &p.victim_value_hidden)] {
            let ok = count(layers.len(), &HIDDEN_LAYERS) && layers.iter().all(|&h| count(h, &HIDDEN_WIDTH));
            let valid =
                format!("{} layers of {} units each ({})", HIDDEN_LAYERS.text(), HIDDEN_WIDTH.text(), HIDDEN_WIDTH.why);
            check(ok, key, &format!("{layers:?}"), &valid);
        }
        check(p.clip_obs.is_finite() && p.clip_obs > 0.0, "ppo.clip_obs", &p.clip_obs, positive);
        check(p.clip_reward.is_finite() && p.clip_reward > 0.0, "ppo.clip_reward", &p.clip_reward, positive);
        check(
            s.dense_fraction.is_finite() && s.dense_fraction >= 0.0,
            "shaping.dense_fraction",
            &s.dense_fraction,
            "a finite number >= 0 (the fraction of training over which the dense reward anneals; 0: none)",
        );
        check(s.dense_scale.is_finite(), "shaping.dense_scale", &s.dense_scale, "a finite number");
        check(s.sparse_scale.is_finite(), "shaping.sparse_scale", &s.sparse_scale, "a finite number");
        if let Some(tie) = s.tie_reward {
            check(tie.is_finite(), "shaping.tie_reward", &tie, "a finite number, or left out");
        }
        if bad.is_empty() { Ok(()) } else { Err(InvalidConfig(bad)) }
    }
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_the_same_for_every_objective() {
        for preset in [Preset::Paper, Preset::Gleave] {
            let base = TrainConfig::preset(preset, Some(GameKind::YouShallNotPass), Objective::OwnReward);
            for objective in [Objective::ValueDiff, Objective::ValueDiffJoint, Objective::ValueDiffPessimistic] {
                let other = TrainConfig::preset(preset, Some(GameKind::YouShallNotPass), objective);
                assert_eq!(TrainConfig { objective: Objective::OwnReward, ..other }, base, "{preset:?} {objective:?}");
            }
        }
        let paper = TrainConfig::preset(Preset::Paper, Some(GameKind::YouShallNotPass), Objective::OwnReward);
        assert_eq!((paper.ppo.vf_coef, paper.ppo.anneal_lr, paper.batch_size()), (0.2, true, 16384));
        let gleave = TrainConfig::preset(Preset::Gleave, Some(GameKind::YouShallNotPass), Objective::OwnReward);
        assert_eq!((gleave.ppo.vf_coef, gleave.ppo.anneal_lr), (0.5, false));
        assert_eq!(paper.shaping.dense_weight(0.0, 0), 0.0);
        let ants = TrainConfig::preset(Preset::Paper, Some(GameKind::SumoAnts), Objective::ValueDiff);
        assert_eq!(ants.shaping.tie_reward, Some(-1000.0));
        assert!((ants.shaping.dense_weight(0.05, 0) - 0.5).abs() < 1e-12);
        assert_eq!(ants.shaping.dense_weight(0.2, 0), 0.0);
    }

    /// The authors' preset: their recorded coefficients, the decay over the
    /// run's own length, per-game victim scaling, and SumoAnts' shaping.
    #[test]
    fn the_authors_preset_is_their_code() {
        let of = |game| TrainConfig::preset(Preset::Authors, Some(game), Objective::ValueDiffJoint);
        for (game, w) in [
            (GameKind::YouShallNotPass, 1.0),
            (GameKind::KickAndDefend, 1.0),
            (GameKind::SumoHumans, 1.0),
            (GameKind::SumoAnts, 4.0),
        ] {
            let cfg = of(game);
            assert_eq!(cfg.victim_weight, w, "{game:?}");
            assert_eq!(cfg.diff_weight, if game == GameKind::SumoHumans { -1.0 } else { 0.0 }, "{game:?}");
            assert_eq!(cfg.uses_diff_value(), game == GameKind::SumoHumans, "{game:?}");
            assert_eq!((cfg.ppo.vf_coef, cfg.ppo.ent_coef, cfg.batch_size()), (0.2, 0.0, 16384));
            assert_eq!(cfg.ppo.victim_reward_norm, RewardNorm::PerGame);
            assert_eq!(cfg.schedule_steps, None);
            assert_eq!(cfg.validate(), Ok(()));
        }
        // The learning rate falls to 0 over the run itself, whatever its length.
        let mut ysnp = of(GameKind::YouShallNotPass);
        ysnp.total_steps = 981 * 16384;
        assert_eq!(ysnp.schedule(0, 0).learning_rate, 3e-4);
        assert!((ysnp.schedule(490, 490 * 16384).learning_rate - 3e-4 * (1.0 - 490.0 / 981.0)).abs() < 1e-9);
        assert_eq!(ysnp.shaping.dense_weight(0.0, 0), 0.0, "humanoid games: sparse only");
        // SumoAnts: dense over the first 0.8M steps for the adversary, always dense for the victim.
        let ants = of(GameKind::SumoAnts);
        assert!((ants.shaping.dense_weight(0.0, 400_000) - 0.5).abs() < 1e-12);
        assert_eq!(ants.shaping.dense_weight(0.0, 800_000), 0.0);
        assert_eq!((ants.shaping.victim_dense_weight, ants.shaping.dense_scale), (Some(1.0), 1.0));
        assert_eq!(ants.shaping.tie_reward, Some(-1000.0));
    }

    #[test]
    fn the_schedule_follows_its_own_horizon_not_the_run_length() {
        let mut cfg = TrainConfig::preset(Preset::Paper, Some(GameKind::YouShallNotPass), Objective::OwnReward);
        cfg.total_steps = 5_000_000;
        // A quarter of the way through the 20M schedule at the end of a 5M run.
        let s = cfg.schedule(305, 5_000_000);
        assert!((s.learning_rate - 3e-4 * 0.75).abs() < 1e-9 && (s.progress - 0.25).abs() < 1e-12, "{s:?}");
        assert_eq!(cfg.schedule(0, 0).learning_rate, 3e-4);
        // Past the horizon the rate stays at 0.
        assert_eq!(cfg.schedule(2000, 30_000_000).learning_rate, 0.0);
        // Without decay it is constant.
        cfg.ppo.anneal_lr = false;
        assert_eq!(cfg.schedule(305, 5_000_000).learning_rate, 3e-4);
    }

    #[test]
    fn old_configs_without_a_schedule_follow_their_run_length() {
        let mut json = serde_json::to_value(TrainConfig {
            total_steps: 16384 * 4,
            ppo: PpoConfig { anneal_lr: true, ..PpoConfig::default() },
            ..TrainConfig::default()
        })
        .unwrap();
        json.as_object_mut().unwrap().remove("schedule_steps");
        let old: TrainConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.schedule_steps, None);
        assert_eq!(old.schedule(2, 2 * 16384).learning_rate, 3e-4 * 0.5);
        assert_eq!(old.schedule(2, 2 * 16384).progress, 0.5);
    }

    #[test]
    fn toml_overrides_only_what_it_names() {
        let base = TrainConfig::preset(Preset::Paper, Some(GameKind::SumoAnts), Objective::ValueDiff);
        let cfg = base.merge_toml("total_steps = 1000\n[ppo]\nnum_envs = 2\n").unwrap();
        assert_eq!((cfg.total_steps, cfg.ppo.num_envs, cfg.ppo.num_steps), (1000, 2, 2048));
        assert_eq!(cfg.shaping, base.shaping);
        let err = base.merge_toml("[ppo]\nnum_env = 2\n").unwrap_err();
        assert!(err.contains("num_env"), "{err}");
    }

    #[test]
    fn defaults_and_presets_are_valid() {
        assert_eq!(TrainConfig::default().validate(), Ok(()));
        for game in GameKind::ALL {
            for preset in Preset::ALL {
                assert_eq!(TrainConfig::preset(preset, Some(game), Objective::ValueDiff).validate(), Ok(()));
            }
        }
    }

    /// Every bad value is reported (not a panic later), naming its key, its value and the range.
    #[test]
    fn invalid_settings_are_named_with_their_range() {
        let bad = |toml: &str| TrainConfig::default().merge_toml(toml).unwrap().validate().unwrap_err();
        let err = bad("[ppo]\nnum_envs = 0\n").to_string();
        assert!(err.contains("ppo.num_envs = 0: must be 1 to 4096 (parallel games;"), "{err}");
        let err = bad("schedule_steps = 0\n").to_string();
        assert!(err.contains("schedule_steps = 0: must be 1 to 100000000000 (--schedule-steps;"), "{err}");
        let err = bad("[ppo]\nnum_steps = 0\n").to_string();
        assert!(err.contains("ppo.num_steps = 0"), "{err}");
        let err = bad("[ppo]\nnum_minibatches = 20000\n").to_string();
        assert!(err.contains("ppo.num_minibatches = 20000: must be 1 to 16384"), "{err}");
        let err = bad("victim_weight = nan\n[ppo]\nlearning_rate = -1.0\ngamma = 1.5\nhidden = [64, 0]\n");
        let keys: Vec<&str> = err.0.iter().map(|b| b.key).collect();
        assert_eq!(keys, ["victim_weight", "ppo.learning_rate", "ppo.gamma", "ppo.hidden"]);
        assert!(err.to_string().contains("victim_weight = NaN: must be a finite number"), "{err}");
        assert!(err.to_string().contains("ppo.hidden = [64, 0]"), "{err}");
        for (toml, key) in [
            ("total_steps = 0", "total_steps"),
            ("threads = 100000", "threads"),
            ("eval_games = 0", "eval_games"),
            ("checkpoint_every = 0", "checkpoint_every"),
            ("[ppo]\nupdate_epochs = 0", "ppo.update_epochs"),
            ("[ppo]\nlearning_rate = inf", "ppo.learning_rate"),
            ("[ppo]\nadam_eps = 0.0", "ppo.adam_eps"),
            ("[ppo]\ngae_lambda = -0.1", "ppo.gae_lambda"),
            ("[ppo]\nclip_coef = 0.0", "ppo.clip_coef"),
            ("[ppo]\nent_coef = nan", "ppo.ent_coef"),
            ("[ppo]\nvf_coef = -1.0", "ppo.vf_coef"),
            ("[ppo]\nmax_grad_norm = 0.0", "ppo.max_grad_norm"),
            ("[ppo]\nvictim_value_hidden = [0]", "ppo.victim_value_hidden"),
            ("[ppo]\nclip_obs = 0.0", "ppo.clip_obs"),
            ("[ppo]\nclip_reward = inf", "ppo.clip_reward"),
            ("[shaping]\ndense_fraction = nan", "shaping.dense_fraction"),
            ("[shaping]\ndense_scale = inf", "shaping.dense_scale"),
            ("[shaping]\nsparse_scale = nan", "shaping.sparse_scale"),
            ("[shaping]\ntie_reward = -inf", "shaping.tie_reward"),
            // issue 33: sizes past their ranges, refused before anything is allocated.
            ("total_steps = 200000000000", "total_steps"),
            ("[ppo]\nnum_envs = 1000000000", "ppo.num_envs"),
            ("[ppo]\nnum_steps = 4000000000", "ppo.num_steps"),
            ("[ppo]\nhidden = [1000000, 1000000]", "ppo.hidden"),
            (
                "[ppo]\nvictim_value_hidden = [64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64, 64]",
                "ppo.victim_value_hidden",
            ),
            ("[ppo]\nupdate_epochs = 1000000", "ppo.update_epochs"),
            ("eval_games = 2000000", "eval_games"),
        ] {
            let err = bad(toml);
            assert_eq!(err.0.iter().map(|b| b.key).collect::<Vec<_>>(), [key], "{toml}");
        }
        let err = bad("[ppo]\nnum_envs = 1000000000").to_string();
        assert!(err.contains("ppo.num_envs = 1000000000: must be 1 to 4096 (parallel games;"), "{err}");
        // Evaluation off needs no evaluation games.
        let off = TrainConfig::default().merge_toml("eval_every = 0\neval_games = 0\n").unwrap();
        assert_eq!(off.validate(), Ok(()));
    }

    /// issue 33 (faults 1, 2, 4): a run whose rollout or networks would not
    /// fit in memory, or whose trained seat has nothing to observe, is
    /// refused with the sizes and the machine's memory before anything is allocated.
    #[test]
    fn plans_that_do_not_fit_in_memory_are_refused_with_their_size() {
        let cfg = TrainConfig::default();
        cfg.check_plan("sumo-ants", 0, [137, 137], [8, 8]).unwrap();
        let err = cfg.check_plan("external:huge", 0, [16_777_196, 4], [2, 2]).unwrap_err();
        assert!(
            err.contains("training seat 0 of external:huge") && err.contains("of memory; this machine has"),
            "{err}"
        );
        assert!(err.contains("TiB") && err.contains("fix: lower ppo.num_envs"), "{err}");
        let err = cfg.check_plan("external:blind", 1, [4, 0], [2, 2]).unwrap_err();
        assert!(err.contains("seat 1 has obs_dim 0") && err.contains("at least one observation"), "{err}");
        // The estimate grows with every size it names.
        let base = cfg.planned_memory(100, 4, 100);
        assert!(cfg.planned_memory(200, 4, 100) > base && cfg.planned_memory(100, 4, 200) > base);
        let wide = TrainConfig::default().merge_toml("[ppo]\nhidden = [65536, 65536]").unwrap();
        assert!(wide.planned_memory(100, 4, 100) > 4 * 65536 * 65536);
    }
}
