//! Typed configuration of an attack, with presets for the two published
//! settings (METHOD.md) and loading from TOML. Every field has a default, so a
//! TOML file only names what it changes. A preset never depends on the
//! objective: every objective in one comparison trains with the same PPO
//! settings unless the user overrides them.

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
    /// ([`AttackConfig::schedule_steps`]).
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
        }
    }
}

/// Reward shaping: r = c·0.1·dense + (1 - c)·0.01·sparse, c annealed linearly
/// from 1 to 0 over the first `dense_fraction` of the schedule.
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
}

impl Default for Shaping {
    fn default() -> Self {
        Shaping { dense_fraction: 0.0, dense_scale: 0.1, sparse_scale: 0.01, tie_reward: None, zero_sum: false }
    }
}

impl Shaping {
    /// The dense weight c after `progress` ∈ [0, 1] of the schedule.
    pub fn dense_weight(&self, progress: f64) -> f64 {
        if self.dense_fraction <= 0.0 { 0.0 } else { (1.0 - progress / self.dense_fraction).max(0.0) }
    }
}

/// Everything about one attack run except where it runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttackConfig {
    pub objective: Objective,
    /// Weight w of the victim term.
    pub victim_weight: f32,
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
    pub ppo: PpoConfig,
    pub shaping: Shaping,
}

impl Default for AttackConfig {
    fn default() -> Self {
        AttackConfig {
            objective: Objective::ValueDiff,
            victim_weight: 1.0,
            total_steps: NOMINAL_STEPS,
            schedule_steps: Some(NOMINAL_STEPS),
            seed: 0,
            threads: 0,
            victim_deterministic: true,
            eval_every: 10,
            eval_games: 100,
            checkpoint_every: 1,
            ppo: PpoConfig::default(),
            shaping: Shaping::default(),
        }
    }
}

/// The published runs' nominal length (METHOD.md): 20M environment steps.
pub const NOMINAL_STEPS: u64 = 20_000_000;

/// The published hyper-parameter settings (METHOD.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Guo et al.'s script (`adv_train.py`), which runs their attack and their
    /// baseline alike: lr 3e-4 decayed linearly to 0 over the nominal 20M
    /// steps, value coefficient 0.2.
    Paper,
    /// Gleave et al.'s script (`aprl/train.py`) for their baseline: constant
    /// lr 3e-4, value coefficient 0.5.
    Gleave,
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Gleave => "gleave",
        }
    }
}

/// The training progress of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    pub learning_rate: f32,
    /// Fraction of the schedule done, for the reward anneal.
    pub progress: f64,
}

impl AttackConfig {
    /// A published setting for `game`, the same for every objective: 8 × 2048
    /// steps, 4 minibatches, 4 epochs, Adam 3e-4, the schedule over the nominal
    /// 20M steps, pure sparse reward in the humanoid games, SumoAnts dense over
    /// the first 10% with ties at -1000 for both; then the preset's own
    /// learning-rate decay and value coefficient.
    pub fn preset(preset: Preset, game: GameKind, objective: Objective) -> AttackConfig {
        let mut cfg = AttackConfig { objective, ..AttackConfig::default() };
        (cfg.ppo.anneal_lr, cfg.ppo.vf_coef) = match preset {
            Preset::Paper => (true, 0.2),
            Preset::Gleave => (false, 0.5),
        };
        if matches!(game, GameKind::SumoAnts | GameKind::SumoAntsAutocontact) {
            cfg.shaping.dense_fraction = 0.1;
            cfg.shaping.tie_reward = Some(-1000.0);
        }
        cfg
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
    pub fn merge_toml(&self, text: &str) -> Result<AttackConfig, String> {
        self.merge_table(text.parse().map_err(|e: toml::de::Error| e.to_string())?)
    }

    /// Applies a TOML table's settings over `self`.
    pub fn merge_table(&self, over: toml::Table) -> Result<AttackConfig, String> {
        let mut base = toml::Table::try_from(self).map_err(|e| e.to_string())?;
        merge(&mut base, over);
        toml::Value::Table(base).try_into().map_err(|e: toml::de::Error| e.to_string().trim().to_string())
    }

    pub fn batch_size(&self) -> usize {
        self.ppo.num_envs * self.ppo.num_steps
    }

    pub fn num_updates(&self) -> usize {
        (self.total_steps as usize).div_ceil(self.batch_size()).max(1)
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
            let base = AttackConfig::preset(preset, GameKind::YouShallNotPass, Objective::OwnReward);
            for objective in [Objective::ValueDiff, Objective::ValueDiffJoint, Objective::ValueDiffPessimistic] {
                let other = AttackConfig::preset(preset, GameKind::YouShallNotPass, objective);
                assert_eq!(AttackConfig { objective: Objective::OwnReward, ..other }, base, "{preset:?} {objective:?}");
            }
        }
        let paper = AttackConfig::preset(Preset::Paper, GameKind::YouShallNotPass, Objective::OwnReward);
        assert_eq!((paper.ppo.vf_coef, paper.ppo.anneal_lr, paper.batch_size()), (0.2, true, 16384));
        let gleave = AttackConfig::preset(Preset::Gleave, GameKind::YouShallNotPass, Objective::OwnReward);
        assert_eq!((gleave.ppo.vf_coef, gleave.ppo.anneal_lr), (0.5, false));
        assert_eq!(paper.shaping.dense_weight(0.0), 0.0);
        let ants = AttackConfig::preset(Preset::Paper, GameKind::SumoAnts, Objective::ValueDiff);
        assert_eq!(ants.shaping.tie_reward, Some(-1000.0));
        assert!((ants.shaping.dense_weight(0.05) - 0.5).abs() < 1e-12);
        assert_eq!(ants.shaping.dense_weight(0.2), 0.0);
    }

    #[test]
    fn the_schedule_follows_its_own_horizon_not_the_run_length() {
        let mut cfg = AttackConfig::preset(Preset::Paper, GameKind::YouShallNotPass, Objective::OwnReward);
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
        let mut json = serde_json::to_value(AttackConfig {
            total_steps: 16384 * 4,
            ppo: PpoConfig { anneal_lr: true, ..PpoConfig::default() },
            ..AttackConfig::default()
        })
        .unwrap();
        json.as_object_mut().unwrap().remove("schedule_steps");
        let old: AttackConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.schedule_steps, None);
        assert_eq!(old.schedule(2, 2 * 16384).learning_rate, 3e-4 * 0.5);
        assert_eq!(old.schedule(2, 2 * 16384).progress, 0.5);
    }

    #[test]
    fn toml_overrides_only_what_it_names() {
        let base = AttackConfig::preset(Preset::Paper, GameKind::SumoAnts, Objective::ValueDiff);
        let cfg = base.merge_toml("total_steps = 1000\n[ppo]\nnum_envs = 2\n").unwrap();
        assert_eq!((cfg.total_steps, cfg.ppo.num_envs, cfg.ppo.num_steps), (1000, 2, 2048));
        assert_eq!(cfg.shaping, base.shaping);
        let err = base.merge_toml("[ppo]\nnum_env = 2\n").unwrap_err();
        assert!(err.contains("num_env"), "{err}");
    }
}
