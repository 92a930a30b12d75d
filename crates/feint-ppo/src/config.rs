//! Typed configuration of an attack, with presets for the published
//! hyper-parameters (METHOD.md) and loading from TOML. Every field has a
//! default, so a TOML file only names what it changes.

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
    /// Decay the learning rate linearly to 0 over training.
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
/// from 1 to 0 over the first `dense_fraction` of training.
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
    /// The dense weight c after `progress` ∈ [0, 1] of training.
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
    pub total_steps: u64,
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
            total_steps: 20_000_000,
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

impl AttackConfig {
    /// The published settings (METHOD.md) for `game` and `objective`: 8 × 2048
    /// steps, 4 minibatches, 4 epochs, Adam 3e-4 (decayed linearly by the
    /// attack's code), value coefficient 0.5 (baseline) / 0.2 (attack), pure
    /// sparse reward in the humanoid games, SumoAnts dense over the first 10%
    /// with ties at -1000 for both.
    pub fn paper(game: GameKind, objective: Objective) -> AttackConfig {
        let attack = objective != Objective::OwnReward;
        let mut cfg = AttackConfig { objective, ..AttackConfig::default() };
        cfg.ppo.anneal_lr = attack;
        cfg.ppo.vf_coef = if attack { 0.2 } else { 0.5 };
        if matches!(game, GameKind::SumoAnts | GameKind::SumoAntsAutocontact) {
            cfg.shaping.dense_fraction = 0.1;
            cfg.shaping.tie_reward = Some(-1000.0);
        }
        cfg
    }

    /// Applies a TOML file's settings over `self`.
    pub fn merge_toml(&self, text: &str) -> Result<AttackConfig, String> {
        let mut base = toml::Table::try_from(self).map_err(|e| e.to_string())?;
        let over: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
        merge(&mut base, over);
        toml::Value::Table(base).try_into().map_err(|e: toml::de::Error| e.to_string())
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
    fn paper_presets() {
        let base = AttackConfig::paper(GameKind::YouShallNotPass, Objective::OwnReward);
        assert_eq!((base.ppo.vf_coef, base.ppo.anneal_lr, base.batch_size()), (0.5, false, 16384));
        let ours = AttackConfig::paper(GameKind::YouShallNotPass, Objective::ValueDiff);
        assert_eq!((ours.ppo.vf_coef, ours.ppo.anneal_lr), (0.2, true));
        assert_eq!(ours.shaping.dense_weight(0.0), 0.0);
        let ants = AttackConfig::paper(GameKind::SumoAnts, Objective::ValueDiff);
        assert_eq!(ants.shaping.tie_reward, Some(-1000.0));
        assert!((ants.shaping.dense_weight(0.05) - 0.5).abs() < 1e-12);
        assert_eq!(ants.shaping.dense_weight(0.2), 0.0);
    }

    #[test]
    fn toml_overrides_only_what_it_names() {
        let base = AttackConfig::paper(GameKind::SumoAnts, Objective::ValueDiff);
        let cfg = base.merge_toml("total_steps = 1000\n[ppo]\nnum_envs = 2\n").unwrap();
        assert_eq!((cfg.total_steps, cfg.ppo.num_envs, cfg.ppo.num_steps), (1000, 2, 2048));
        assert_eq!(cfg.shaping, base.shaping);
        let err = base.merge_toml("[ppo]\nnum_env = 2\n").unwrap_err();
        assert!(err.contains("num_env"), "{err}");
    }
}
