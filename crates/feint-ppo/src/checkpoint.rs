//! What a training run's checkpoint holds, written and read in the one
//! checkpoint format of [`feint_agents::checkpoint`] (file names, the commit
//! order, the integrity checks): the tensors (every weight, Adam moment,
//! running statistic, running discounted return and, for a recurrent
//! policy, each training game's memory) and the description [`Meta`]
//! (shapes, counters, RNG states, each training game's snapshot, the
//! configuration and what was trained against what), so a killed run resumes
//! from its last complete checkpoint, exactly where it stood. Format-1
//! checkpoints (no snapshots) still load; their games restart their
//! episodes. Counters no run reaches are refused.

use crate::config::TrainConfig;
use crate::env::EnvState;
use crate::learner::Learner;
use feint_agents::checkpoint::{self as format, META, TensorsFile};
use feint_agents::{PolicyMeta, RunningMeanStd, Tensors, TrainedPolicy};
use feint_nn::{Adam, LstmNet, Mlp, Network};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use feint_agents::checkpoint::{FORMAT, RunInfo};

/// The trainer's checkpoint description (`checkpoint.json`).
#[derive(Debug, Serialize, Deserialize)]
pub struct Meta {
    pub format: u32,
    pub run: RunInfo,
    pub config: TrainConfig,
    pub policy: PolicyMeta,
    /// V^α's layer sizes: an MLP's, or for a recurrent policy its LSTM's
    /// (`[obs, hidden, 1]`).
    pub value_layers: Vec<usize>,
    pub victim_value_layers: Vec<usize>,
    /// V^d's layer sizes, in runs with the reward-difference term (tensor `diff_value`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diff_value_layers: Option<Vec<usize>>,
    pub global_step: u64,
    pub update: usize,
    /// Adam step counts: policy, logstd, value, victim value.
    pub adam_steps: [u64; 4],
    pub rng: ChaCha8Rng,
    /// The tensors file of this checkpoint (format 2 on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tensors: Option<TensorsFile>,
    /// Each training game's state (format 2 on).
    #[serde(default)]
    pub envs: Vec<EnvState>,
    /// Format 1 only: the episode each training game was playing.
    #[serde(default, skip_serializing)]
    env_episodes: Vec<u64>,
}

/// Where the training games stand: what a resumed run continues from.
#[derive(Debug, Clone, PartialEq)]
pub struct Games {
    pub envs: Vec<EnvState>,
    /// Each game's running discounted return of the trained seat's / the
    /// opponent's reward / their difference (tensors `env.ret`,
    /// `env.victim_ret`, `env.diff_ret`; the last empty without V^d).
    pub discounted: Vec<f64>,
    pub opponent_discounted: Vec<f64>,
    pub diff_discounted: Vec<f64>,
    /// Each game's recurrent state of the trained seat, one after another
    /// ([`Learner::memory_len`] each; empty for feed-forward networks).
    pub memory: Vec<f32>,
}

fn put_adam(t: &mut Tensors, name: &str, a: &Adam) {
    t.put_f32(&format!("{name}.m"), &a.m);
    t.put_f32(&format!("{name}.v"), &a.v);
}

fn get_adam(t: &Tensors, name: &str, n: usize, cfg: &TrainConfig, steps: u64) -> anyhow::Result<Adam> {
    let m = t.f32(&format!("{name}.m"), Some(n))?.to_vec();
    let v = t.f32(&format!("{name}.v"), Some(n))?.to_vec();
    // A second moment is a mean of squares: a negative one is a damaged file (it would train on NaN,
    // which training would blame on the learning rate).
    if let Some(i) = v.iter().position(|x| !(*x >= 0.0)) {
        anyhow::bail!(
            "{}: tensor `{name}.v` holds {} at index {i}, but Adam's second moments are at least 0: the file was \
             altered or damaged\n  fix: restore an earlier copy of the run directory, or retrain",
            t.file().display(),
            v[i]
        );
    }
    Ok(Adam { m, v, t: steps, ..crate::learner::adam(n, cfg) })
}

/// Writes the trainer's checkpoint into `dir` in the one format
/// ([`feint_agents::checkpoint::write`]: tensors first, then the JSON that
/// names them, then removes the files of earlier checkpoints).
pub fn save(dir: &Path, l: &Learner, cfg: &TrainConfig, run: &RunInfo, games: &Games) -> anyhow::Result<()> {
    save_with(dir, l, cfg, run, games, &mut crate::output::write_atomic)
}

/// [`save`] with every file written through `write` (an atomic write;
/// tests inject failures there).
fn save_with(
    dir: &Path,
    l: &Learner,
    cfg: &TrainConfig,
    run: &RunInfo,
    games: &Games,
    write: &mut dyn FnMut(&Path, &[u8]) -> std::io::Result<()>,
) -> anyhow::Result<()> {
    let mut t = Tensors::new();
    l.policy.save_into(&mut t);
    t.put_f32("value", l.value.net().params());
    t.put_f32("victim_value", l.victim_value.params());
    put_adam(&mut t, "adam.policy", &l.opt_policy);
    if !l.policy.logstd().is_empty() {
        put_adam(&mut t, "adam.logstd", &l.opt_logstd);
    }
    put_adam(&mut t, "adam.value", &l.opt_value);
    put_adam(&mut t, "adam.victim_value", &l.opt_victim_value);
    l.ret_rms.save_into(&mut t, "ret_rms");
    l.opponent_ret_rms.save_into(&mut t, "victim_ret_rms");
    t.put_f64("env.ret", &games.discounted);
    t.put_f64("env.victim_ret", &games.opponent_discounted);
    if let Some(d) = &l.diff_value {
        t.put_f32("diff_value", d.params());
        l.diff_ret_rms.save_into(&mut t, "diff_ret_rms");
        t.put_f64("env.diff_ret", &games.diff_discounted);
    }
    if !games.memory.is_empty() {
        t.put_f32("env.memory", &games.memory);
    }
    let describe = |tensors| Meta {
        format: FORMAT,
        run: run.clone(),
        config: cfg.clone(),
        policy: l.policy.meta(),
        value_layers: l.value.net().layer_sizes().to_vec(),
        victim_value_layers: l.victim_value.layer_sizes().to_vec(),
        diff_value_layers: l.diff_value.as_ref().map(|d| d.layer_sizes().to_vec()),
        global_step: l.global_step,
        update: l.update,
        adam_steps: [&l.opt_policy, &l.opt_logstd, &l.opt_value, &l.opt_victim_value].map(|a| a.t),
        rng: l.rng.clone(),
        tensors: Some(tensors),
        envs: games.envs.clone(),
        env_episodes: Vec::new(),
    };
    Ok(format::write(dir, l.update, t, describe, write)?)
}

/// Refuses counters no run can reach: `global_step` is `update` whole
/// batches, and each optimizer steps at most once per minibatch of each
/// epoch of each update (so nothing wraps on resume).
fn check_counters(meta: &Meta, meta_file: &Path) -> anyhow::Result<()> {
    let p = &meta.config.ppo;
    let steps = (meta.update as u64).checked_mul(p.num_envs as u64 * p.num_steps as u64);
    let adam_most = (meta.update as u64).checked_mul(p.update_epochs as u64 * p.num_minibatches as u64);
    let bad_adam = meta.adam_steps.iter().find(|&&t| adam_most.is_none_or(|most| t > most));
    if steps != Some(meta.global_step) || bad_adam.is_some() {
        anyhow::bail!(
            "{} holds impossible counters: global_step {}, update {}, optimizer steps {:?} (a run of batches of \
             {} steps, {} minibatches × {} epochs per update, reaches global_step = update × {} and at most update × \
             {} optimizer steps)\n  fix: restore the checkpoint from a copy, or start a new run",
            meta_file.display(),
            meta.global_step,
            meta.update,
            meta.adam_steps,
            p.num_envs * p.num_steps,
            p.num_minibatches,
            p.update_epochs,
            p.num_envs * p.num_steps,
            p.update_epochs * p.num_minibatches
        );
    }
    // Each game has played update × num_steps steps, and an episode lasts at least one.
    let most_episodes = (meta.update as u64).checked_mul(p.num_steps as u64);
    if let Some((i, env)) = meta.envs.iter().enumerate().find(|(_, e)| most_episodes.is_none_or(|m| e.episode > m)) {
        anyhow::bail!(
            "{} holds an impossible counter: envs[{i}].episode = {} (each game has played update {} × ppo.num_steps \
             {} = {} steps by this checkpoint, so it is at most in that episode)\n  fix: restore the checkpoint \
             from a copy, or start a new run",
            meta_file.display(),
            env.episode,
            meta.update,
            p.num_steps,
            most_episodes.map_or("more than 2^64".to_string(), |m| m.to_string())
        );
    }
    Ok(())
}

fn corrupt(meta_file: &Path, e: &serde_json::Error) -> anyhow::Error {
    anyhow::anyhow!("{} is corrupt: {e}\n  fix: restore it or start a new run", meta_file.display())
}

/// The trainer's description in `value`; an exported policy (which keeps no
/// training state) is named as such.
fn meta_of(value: serde_json::Value, meta_file: &Path) -> anyhow::Result<Meta> {
    if value.get(format::EXPORTED).is_some() {
        anyhow::bail!(
            "{} describes an exported policy (of `feint export`): it plays as run:DIR, but holds no training \
             state to continue from\n  fix: resume the run folder it was exported from, or train in a new --out",
            meta_file.display()
        );
    }
    serde_json::from_value(value).map_err(|e| corrupt(meta_file, &e))
}

/// The metadata of the checkpoint in `dir`, without its weights; `None` if
/// there is none.
pub fn peek(dir: &Path) -> anyhow::Result<Option<Meta>> {
    let meta_file = dir.join(META);
    match std::fs::read_to_string(&meta_file) {
        Ok(text) => {
            let value = serde_json::from_str(&text).map_err(|e| corrupt(&meta_file, &e))?;
            let meta = meta_of(value, &meta_file)?;
            check_counters(&meta, &meta_file)?;
            Ok(Some(meta))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(anyhow::anyhow!("cannot read {}: {e}", meta_file.display())),
    }
}

/// Reads a checkpoint back: the learner, its metadata and where the games stand.
pub fn load(dir: &Path) -> anyhow::Result<(Learner, Meta, Games)> {
    let (value, t) = format::read(dir)?;
    let meta_file = dir.join(META);
    let meta = meta_of(value, &meta_file)?;
    anyhow::ensure!(
        (1..=FORMAT).contains(&meta.format),
        "{} has checkpoint format {}, this feint reads 1 to {FORMAT}",
        meta_file.display(),
        meta.format
    );
    check_counters(&meta, &meta_file)?;
    let policy = TrainedPolicy::load_from(&t, &meta.policy)?;
    let cfg = &meta.config;
    // V^α is recurrent exactly when the policy is.
    let recurrent = policy.is_recurrent();
    anyhow::ensure!(
        !recurrent || meta.value_layers.len() == 3,
        "{}: a recurrent V^α has value_layers [obs, hidden, 1], not {:?}\n  fix: restore it or start a new run",
        meta_file.display(),
        meta.value_layers
    );
    let value_n =
        if recurrent { LstmNet::param_count(&meta.value_layers) } else { Mlp::param_count(&meta.value_layers) };
    let value = t.f32("value", Some(value_n))?.to_vec();
    let value = match recurrent {
        true => Network::Lstm(LstmNet::from_params(&meta.value_layers, value)),
        false => Network::Mlp(Mlp::from_params(&meta.value_layers, value)),
    };
    let victim_n = Mlp::param_count(&meta.victim_value_layers);
    let [s_p, s_l, s_v, s_vv] = meta.adam_steps;
    anyhow::ensure!(
        meta.diff_value_layers.is_some() == cfg.uses_diff_value(),
        "{}: its configuration {} the reward-difference term, its checkpoint {} V^d\n  fix: restore it or start a new run",
        meta_file.display(),
        if cfg.uses_diff_value() { "has" } else { "has not" },
        if meta.diff_value_layers.is_some() { "holds" } else { "holds no" }
    );
    let diff_value = match &meta.diff_value_layers {
        Some(layers) if layers.len() >= 2 && !layers.contains(&0) => {
            let n = Mlp::param_count(layers);
            Some(Mlp::from_params(layers, t.f32("diff_value", Some(n))?.to_vec()))
        }
        Some(layers) => anyhow::bail!("{}: diff_value_layers {layers:?} is no network", meta_file.display()),
        None => None,
    };
    let learner = Learner {
        opt_policy: get_adam(&t, "adam.policy", policy.net().num_params(), cfg, s_p)?,
        opt_logstd: match policy.logstd().len() {
            0 => Adam { t: s_l, ..crate::learner::adam(0, cfg) },
            n => get_adam(&t, "adam.logstd", n, cfg, s_l)?,
        },
        opt_value: get_adam(&t, "adam.value", value_n, cfg, s_v)?,
        opt_victim_value: get_adam(&t, "adam.victim_value", victim_n, cfg, s_vv)?,
        value,
        victim_value: Mlp::from_params(&meta.victim_value_layers, t.f32("victim_value", Some(victim_n))?.to_vec()),
        ret_rms: RunningMeanStd::load_from(&t, "ret_rms", 1)?,
        opponent_ret_rms: RunningMeanStd::load_from(&t, "victim_ret_rms", crate::learner::opponent_return_dims(cfg))?,
        diff_ret_rms: match diff_value {
            Some(_) => RunningMeanStd::load_from(&t, "diff_ret_rms", crate::learner::opponent_return_dims(cfg))?,
            None => RunningMeanStd::new(crate::learner::opponent_return_dims(cfg)),
        },
        diff_value,
        policy,
        rng: meta.rng.clone(),
        global_step: meta.global_step,
        update: meta.update,
    };
    let n = cfg.ppo.num_envs;
    let memory_len = n * learner.memory_len();
    let games = if meta.format == 1 {
        let envs = meta.env_episodes.iter().map(|&episode| EnvState { episode, snapshot: None }).collect();
        let (discounted, opponent_discounted, diff_discounted) = (vec![0.0; n], vec![0.0; n], Vec::new());
        Games { envs, discounted, opponent_discounted, diff_discounted, memory: vec![0.0; memory_len] }
    } else {
        anyhow::ensure!(
            meta.envs.len() == n,
            "{} holds {} training games, its configuration {n}",
            meta_file.display(),
            meta.envs.len()
        );
        let discounted = t.f64("env.ret", Some(n))?.to_vec();
        let opponent_discounted = t.f64("env.victim_ret", Some(n))?.to_vec();
        let diff_discounted =
            if learner.diff_value.is_some() { t.f64("env.diff_ret", Some(n))?.to_vec() } else { Vec::new() };
        let memory = if memory_len == 0 { Vec::new() } else { t.f32("env.memory", Some(memory_len))?.to_vec() };
        Games { envs: meta.envs.clone(), discounted, opponent_discounted, diff_discounted, memory }
    };
    Ok((learner, meta, games))
}

#[cfg(test)]
mod tests {
    use super::*;
    use feint_agents::RunError;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("feint-checkpoint-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn setup() -> (TrainConfig, RunInfo, Learner, Games) {
        let mut cfg = TrainConfig::default();
        cfg.ppo.num_envs = 1;
        cfg.ppo.hidden = vec![4];
        cfg.ppo.victim_value_hidden = vec![4];
        let run = RunInfo {
            game: "g".into(),
            opponents: "v".into(),
            trained_seat: 0,
            physics: "none".into(),
            start: None,
            game_name: None,
        };
        let mut learner = Learner::new(&cfg, 3, feint_agents::PolicyKind::Gaussian, 2);
        at_update(&mut learner, &cfg, 3);
        let games = Games {
            envs: vec![EnvState { episode: 7, snapshot: None }],
            discounted: vec![0.5],
            opponent_discounted: vec![-0.25],
            diff_discounted: Vec::new(),
            memory: Vec::new(),
        };
        (cfg, run, learner, games)
    }

    /// `l` as it is after `update` updates of `cfg`.
    fn at_update(l: &mut Learner, cfg: &TrainConfig, update: usize) {
        (l.update, l.global_step) = (update, (update * cfg.batch_size()) as u64);
    }

    #[test]
    fn impossible_counters_are_refused() {
        let d = dir("counters");
        let (cfg, run, l, games) = setup();
        save(&d, &l, &cfg, &run, &games).unwrap();
        let file = d.join(META);
        let good = std::fs::read_to_string(&file).unwrap();
        let meta: serde_json::Value = serde_json::from_str(&good).unwrap();
        for (key, value) in [
            ("global_step", serde_json::json!(u64::MAX)),
            ("global_step", serde_json::json!(3 * cfg.batch_size() + 1)),
            ("adam_steps", serde_json::json!([u64::MAX, 0, 0, 0])),
        ] {
            let mut crafted = meta.clone();
            crafted[key] = value;
            std::fs::write(&file, crafted.to_string()).unwrap();
            let err = load(&d).err().unwrap().to_string();
            assert!(err.contains("impossible counters") && err.contains("fix:"), "{key}: {err}");
            assert!(peek(&d).unwrap_err().to_string().contains("impossible counters"), "{key}");
        }
        // issue 33, fault 10: a game's episode counter no run reaches (it wrapped on resume before).
        let mut crafted = meta.clone();
        crafted["envs"][0]["episode"] = serde_json::json!(u64::MAX);
        std::fs::write(&file, crafted.to_string()).unwrap();
        let err = load(&d).err().unwrap().to_string();
        assert!(err.contains("impossible counter: envs[0].episode = 18446744073709551615"), "{err}");
        assert!(peek(&d).unwrap_err().to_string().contains("envs[0].episode"));
        // The answer about `update` = -1 or 4.5: the field is there, its value is no count.
        for update in [serde_json::json!(-1), serde_json::json!(4.5)] {
            let mut crafted = meta.clone();
            crafted["update"] = update.clone();
            std::fs::write(&file, crafted.to_string()).unwrap();
            let err = load(&d).err().unwrap().to_string();
            assert!(
                err.contains(&format!("`update` is {update}, not a count")) && !err.contains("no `update`"),
                "{err}"
            );
        }
        // A negative second moment of Adam (NaN on the first update, blamed on the learning rate before).
        {
            std::fs::write(&file, &good).unwrap();
            let (_, tensors) = format::read(&d).unwrap();
            let mut t = tensors.clone();
            let mut v = t.f32("adam.value.v", None).unwrap().to_vec();
            v[2] = -1.0;
            t.put_f32("adam.value.v", &v);
            let err = get_adam(&t, "adam.value", v.len(), &cfg, 0).err().unwrap().to_string();
            assert!(
                err.contains("`adam.value.v` holds -1 at index 2, but Adam's second moments are at least 0"),
                "{err}"
            );
        }
        // A format this feint does not know is refused by every reader: resume and play.
        let mut future = meta.clone();
        future["format"] = serde_json::json!(99);
        std::fs::write(&file, future.to_string()).unwrap();
        assert!(load(&d).err().unwrap().to_string().contains("format is 99"));
        let err = TrainedPolicy::load_run(&d).err().unwrap().to_string();
        assert!(err.contains("format is 99; this feint reads formats 1 to 2"), "{err}");
        std::fs::write(&file, good).unwrap();
        assert_eq!(load(&d).unwrap().1.global_step, (3 * cfg.batch_size()) as u64);
        std::fs::remove_dir_all(d).unwrap();
    }

    /// A kill between writing the tensors and the JSON of update 4 leaves
    /// update 3's checkpoint whole, for resume and for play; a JSON beside
    /// tensors of another update is refused.
    #[test]
    fn a_torn_checkpoint_keeps_the_last_complete_one() {
        let d = dir("torn");
        let (cfg, run, mut l, games) = setup();
        save(&d, &l, &cfg, &run, &games).unwrap();
        let third = l.clone();
        at_update(&mut l, &cfg, 4);
        l.policy.params_mut()[0] += 1.0;
        let killed = |path: &Path, bytes: &[u8]| {
            if path.ends_with(META) {
                return Err(std::io::Error::other("killed"));
            }
            crate::output::write_atomic(path, bytes)
        };
        assert!(save_with(&d, &l, &cfg, &run, &games, &mut { killed }).is_err());
        assert!(d.join(format::tensors_file(4)).exists(), "update 4's tensors were written");
        let (back, meta, back_games) = load(&d).unwrap();
        assert_eq!((meta.update, back_games), (3, games.clone()));
        assert!(back.policy.net() == third.policy.net(), "update 3's policy");
        assert!(TrainedPolicy::load_run(&d).unwrap().net() == third.policy.net(), "run:DIR plays update 3");
        // A failed tensors write changes nothing either.
        let fail = |_: &Path, _: &[u8]| Err(std::io::Error::other("disk full"));
        assert!(save_with(&d, &l, &cfg, &run, &games, &mut { fail }).is_err());
        assert_eq!(load(&d).unwrap().1.update, 3);

        // The next complete checkpoint takes over and removes the others' files.
        save(&d, &l, &cfg, &run, &games).unwrap();
        assert_eq!(load(&d).unwrap().1.update, 4);
        let files: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(files.len(), 2, "{files:?}");

        // Update 4's JSON beside other tensors under its name: refused by both readers.
        let named = d.join(format::tensors_file(4));
        let mut other = Tensors::new();
        l.policy.save_into(&mut other);
        other.put_f64("checkpoint.update", &[4.0]);
        std::fs::write(&named, other.to_bytes()).unwrap();
        let err = load(&d).err().unwrap().to_string();
        assert!(err.contains("does not belong") && err.contains("sha256"), "{err}");
        assert!(matches!(TrainedPolicy::load_run(&d), Err(RunError::Mismatch { .. })));
        std::fs::remove_dir_all(d).unwrap();
    }

    /// A run folder written before the names were true (`run.victim` for the
    /// opponents, `run.adversary_seat` for the trained seat, as in
    /// `policies/ysnp-value-diff`) loads for resume, for `peek` and for play,
    /// and is written back with the new names.
    #[test]
    fn a_run_with_the_old_field_names_still_loads() {
        let d = dir("old-names");
        let (cfg, mut run, l, games) = setup();
        run.trained_seat = 1;
        save(&d, &l, &cfg, &run, &games).unwrap();
        let file = d.join(META);
        let mut meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let fields = meta["run"].as_object_mut().unwrap();
        let opponents = fields.remove("opponents").unwrap();
        let seat = fields.remove("trained_seat").unwrap();
        fields.insert("victim".into(), opponents);
        fields.insert("adversary_seat".into(), seat);
        std::fs::write(&file, meta.to_string()).unwrap();
        let (_, back, _) = load(&d).unwrap();
        assert_eq!(back.run, run);
        assert_eq!(peek(&d).unwrap().unwrap().run, run);
        let trained = feint_agents::TrainedFor::read(&d).unwrap();
        assert_eq!((trained.game.as_str(), trained.seat), ("g", 1));
        assert!(TrainedPolicy::load_run(&d).unwrap().net() == l.policy.net());
        let text = serde_json::to_string(&back.run).unwrap();
        assert!(text.contains("\"opponents\":\"v\"") && text.contains("\"trained_seat\":1"), "{text}");
        std::fs::remove_dir_all(d).unwrap();
    }

    /// A categorical learner (no log-stds) comes back whole, and plays as a categorical.
    #[test]
    fn a_categorical_checkpoint_round_trips() {
        let d = dir("categorical");
        let (cfg, run, _, games) = setup();
        let mut l = Learner::new(&cfg, 3, feint_agents::PolicyKind::Categorical, 5);
        at_update(&mut l, &cfg, 2);
        l.policy.obs_rms_mut().update(&[1.0, 2.0, 3.0, 0.0, 1.0, 5.0]);
        save(&d, &l, &cfg, &run, &games).unwrap();
        let (back, meta, _) = load(&d).unwrap();
        assert_eq!(meta.policy.kind, feint_agents::PolicyKind::Categorical);
        assert!(back.policy.net() == l.policy.net());
        assert_eq!(back.policy.obs_rms().mean, l.policy.obs_rms().mean);
        let played = TrainedPolicy::load_run(&d).unwrap();
        assert!(matches!(played, TrainedPolicy::Categorical(_)));
        assert_eq!((played.act_dim(), played.out_dim()), (1, 5));
        std::fs::remove_dir_all(d).unwrap();
    }
}
