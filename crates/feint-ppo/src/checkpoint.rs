//! Checkpoints of a training run: `checkpoint.safetensors` (every weight,
//! Adam moment and running statistic) and `checkpoint.json` (shapes,
//! counters, RNG state, the configuration and what was attacked), both
//! written atomically, so a killed run resumes from its last checkpoint.

use crate::config::AttackConfig;
use crate::learner::Learner;
use feint_agents::gaussian::{CHECKPOINT_META, CHECKPOINT_TENSORS, PolicyMeta};
use feint_agents::{GaussianPolicy, RunningMeanStd, Tensors};
use feint_nn::{Adam, Mlp};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Bumped when the layout changes.
pub const FORMAT: u32 = 1;

/// What is attacked, recorded so a checkpoint is self-describing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub game: String,
    pub victim: String,
    pub adversary_seat: usize,
    pub physics: String,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Meta {
    pub format: u32,
    pub run: RunInfo,
    pub config: AttackConfig,
    pub policy: PolicyMeta,
    pub value_layers: Vec<usize>,
    pub victim_value_layers: Vec<usize>,
    pub global_step: u64,
    pub update: usize,
    /// Adam step counts: policy, logstd, value, victim value.
    pub adam_steps: [u64; 4],
    pub rng: ChaCha8Rng,
    /// The episode each training game is playing; a resumed run restarts it.
    pub env_episodes: Vec<u64>,
}

fn put_adam(t: &mut Tensors, name: &str, a: &Adam) {
    t.put_f32(&format!("{name}.m"), &a.m);
    t.put_f32(&format!("{name}.v"), &a.v);
}

fn get_adam(t: &Tensors, name: &str, n: usize, cfg: &AttackConfig, steps: u64) -> anyhow::Result<Adam> {
    let m = t.f32(&format!("{name}.m"), Some(n))?.to_vec();
    let v = t.f32(&format!("{name}.v"), Some(n))?.to_vec();
    Ok(Adam { m, v, t: steps, ..crate::learner::adam(n, cfg) })
}

fn put_rms(t: &mut Tensors, name: &str, r: &RunningMeanStd) {
    t.put_f64(&format!("{name}.mean"), &r.mean);
    t.put_f64(&format!("{name}.var"), &r.var);
    t.put_f64(&format!("{name}.count"), &[r.count]);
}

fn get_rms(t: &Tensors, name: &str, dim: usize) -> anyhow::Result<RunningMeanStd> {
    Ok(RunningMeanStd {
        mean: t.f64(&format!("{name}.mean"), Some(dim))?.to_vec(),
        var: t.f64(&format!("{name}.var"), Some(dim))?.to_vec(),
        count: t.f64(&format!("{name}.count"), Some(1))?[0],
    })
}

/// Writes the checkpoint into `dir` (tensors first, then the JSON that names them).
pub fn save(dir: &Path, l: &Learner, cfg: &AttackConfig, run: &RunInfo, env_episodes: Vec<u64>) -> anyhow::Result<()> {
    let mut t = Tensors::new();
    l.policy.save_into(&mut t);
    t.put_f32("value", l.value.params());
    t.put_f32("victim_value", l.victim_value.params());
    put_adam(&mut t, "adam.policy", &l.opt_policy);
    put_adam(&mut t, "adam.logstd", &l.opt_logstd);
    put_adam(&mut t, "adam.value", &l.opt_value);
    put_adam(&mut t, "adam.victim_value", &l.opt_victim_value);
    put_rms(&mut t, "ret_rms", &l.ret_rms);
    put_rms(&mut t, "victim_ret_rms", &l.victim_ret_rms);
    let meta = Meta {
        format: FORMAT,
        run: run.clone(),
        config: cfg.clone(),
        policy: l.policy.meta(),
        value_layers: l.value.layer_sizes().to_vec(),
        victim_value_layers: l.victim_value.layer_sizes().to_vec(),
        global_step: l.global_step,
        update: l.update,
        adam_steps: [&l.opt_policy, &l.opt_logstd, &l.opt_value, &l.opt_victim_value].map(|a| a.t),
        rng: l.rng.clone(),
        env_episodes,
    };
    crate::output::write_atomic(&dir.join(CHECKPOINT_TENSORS), &t.to_bytes())?;
    Ok(crate::output::write_json(&dir.join(CHECKPOINT_META), &meta)?)
}

/// The metadata of the checkpoint in `dir`, without its weights; `None` if
/// there is none.
pub fn peek(dir: &Path) -> anyhow::Result<Option<Meta>> {
    let meta_file = dir.join(CHECKPOINT_META);
    match std::fs::read_to_string(&meta_file) {
        Ok(text) => Ok(Some(serde_json::from_str(&text).map_err(|e| {
            anyhow::anyhow!("{} is corrupt: {e}\n  fix: restore it or start a new run", meta_file.display())
        })?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(anyhow::anyhow!("cannot read {}: {e}", meta_file.display())),
    }
}

/// Reads a checkpoint back: the learner and its metadata.
pub fn load(dir: &Path) -> anyhow::Result<(Learner, Meta)> {
    let meta_file = dir.join(CHECKPOINT_META);
    let text = std::fs::read_to_string(&meta_file).map_err(|e| {
        anyhow::anyhow!(
            "cannot read {}: {e}\n  fix: resume needs a run directory with a checkpoint",
            meta_file.display()
        )
    })?;
    let meta: Meta = serde_json::from_str(&text).map_err(|e| {
        anyhow::anyhow!("{} is corrupt: {e}\n  fix: restore it or start a new run", meta_file.display())
    })?;
    anyhow::ensure!(
        meta.format == FORMAT,
        "{} has checkpoint format {}, this feint reads {FORMAT}",
        meta_file.display(),
        meta.format
    );
    let t = Tensors::load(&dir.join(CHECKPOINT_TENSORS))?;
    let policy = GaussianPolicy::load_from(&t, &meta.policy)?;
    let cfg = &meta.config;
    let value_n = Mlp::param_count(&meta.value_layers);
    let victim_n = Mlp::param_count(&meta.victim_value_layers);
    let [s_p, s_l, s_v, s_vv] = meta.adam_steps;
    let learner = Learner {
        opt_policy: get_adam(&t, "adam.policy", policy.mean.num_params(), cfg, s_p)?,
        opt_logstd: get_adam(&t, "adam.logstd", policy.act_dim(), cfg, s_l)?,
        opt_value: get_adam(&t, "adam.value", value_n, cfg, s_v)?,
        opt_victim_value: get_adam(&t, "adam.victim_value", victim_n, cfg, s_vv)?,
        value: Mlp::from_params(&meta.value_layers, t.f32("value", Some(value_n))?.to_vec()),
        victim_value: Mlp::from_params(&meta.victim_value_layers, t.f32("victim_value", Some(victim_n))?.to_vec()),
        ret_rms: get_rms(&t, "ret_rms", 1)?,
        victim_ret_rms: get_rms(&t, "victim_ret_rms", 1)?,
        policy,
        rng: meta.rng.clone(),
        global_step: meta.global_step,
        update: meta.update,
    };
    Ok((learner, meta))
}
