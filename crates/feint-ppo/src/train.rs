//! The training loop (Algorithm 1): roll out the trained seat against its
//! fixed opponents in N games on T threads, normalize, update, log a metrics
//! row, checkpoint, and now and then evaluate against the stochastic
//! opponents. An attack trains a fresh adversary against one victim;
//! retraining fine-tunes a zoo victim against a weighted mix of opponents
//! ([`Target::start`], [`Mix`]); both are this one loop. It is generic
//! over the game, so any [`Game`] can be trained on. An update whose losses
//! or weights turn non-finite stops the run before that state is
//! checkpointed.

use crate::buffer::{Advantages, Buffer};
use crate::checkpoint::{self, Games, RunInfo};
use crate::collect::{Nets, Trace, collect};
use crate::config::TrainConfig;
use crate::env::{StepTimes, TrainEnv};
use crate::learner::Learner;
use crate::metrics::{Metrics, Row};
use crate::slices::UpdateScratch;
use crate::update::{UpdateStats, update};
use feint_agents::{Mix, Policy, PolicyKind, Sb2Adversary, Trained, ZooPolicy};
use feint_assets::dirs::{self, ClaimedDir};
use feint_assets::json_diff::{diff, written};
use feint_games::{ActionSpace, Game, Outcome};
use feint_rollout::stats::Tally;
use feint_rollout::{MatchConfig, play_match};
use rand::Rng;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// What is trained against what, and how games are made.
pub struct Target<'a> {
    /// Makes a fresh game (the same kind every time).
    pub make_game: &'a (dyn Fn() -> Box<dyn Game> + Sync),
    /// The fixed players of the other seat: an attack's victim
    /// ([`Mix::one`]), or a retrained victim's weighted mix.
    pub opponents: Mix,
    /// The seat trained (an attack's adversary; a retrained victim's own seat).
    pub trained_seat: usize,
    /// What the trained seat starts from.
    pub start: Start,
    pub run: RunInfo,
}

/// What a new run's trained seat starts from.
#[derive(Clone, Default)]
pub enum Start {
    /// A fresh network of the kind its action space asks for.
    #[default]
    Fresh,
    /// A zoo MLP or LSTM, fine-tuned (retraining).
    Zoo(Arc<ZooPolicy>),
    /// A released adversary (`feint attack --init sb2:DIR`): its policy,
    /// value networks and statistics ([`Learner::from_released`]).
    Released(Arc<Sb2Adversary>),
}

/// Hooks for the caller: sees every update's metrics and may stop the run
/// (the last checkpoint is then already on disk).
pub trait Observer {
    /// Returns whether to go on.
    fn on_update(&mut self, _row: &Row, _total_steps: u64) -> bool {
        true
    }
}

impl Observer for () {}

/// A running training job.
pub struct Trainer<'a> {
    pub cfg: TrainConfig,
    pub learner: Learner,
    target: Target<'a>,
    envs: Vec<TrainEnv>,
    pool: rayon::ThreadPool,
    metrics: Metrics,
    out: std::path::PathBuf,
    /// Seconds of earlier sessions of this run (from the last metrics row).
    wall_offset: f64,
    /// Each game's running discounted return of the trained seat's / the
    /// opponent's reward / their difference, whose running std scales the rewards.
    discounted: Vec<f64>,
    opponent_discounted: Vec<f64>,
    diff_discounted: Vec<f64>,
    /// Each game's recurrent state of the trained seat (policy, then V^α;
    /// empty for feed-forward networks), carried from collection to collection.
    memory: Vec<Vec<f32>>,
    /// The run folder, held (locked) while this trainer lives.
    _dir: ClaimedDir,
    /// The update of the last checkpoint on disk, if any.
    last_checkpoint: Option<usize>,
    /// The update this session resumed from (a checkpoint's), if it did.
    resumed_at: Option<usize>,
}

/// The marker file of a run folder feint made.
pub const RUN_MARKER: &str = ".feint-run";

/// Removes what a run wrote into its folder `dir` (checkpoints, metrics,
/// config, evaluation results), so the folder can hold a new run; anything
/// else in it stays. A folder feint did not make is left alone entirely.
pub fn clear_run(dir: &Path) -> anyhow::Result<()> {
    let made_by_feint = dirs::is_marked(dir, RUN_MARKER) || dir.join(feint_agents::checkpoint::META).is_file();
    if !made_by_feint {
        return Ok(());
    }
    let _held = dirs::claim(dir, RUN_MARKER)?;
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let written = ["config.json", "metrics.csv", "metrics.jsonl", "suite.json"].contains(&name)
            || feint_agents::checkpoint::is_checkpoint_file(name);
        if written {
            std::fs::remove_file(&path).map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", path.display()))?;
        }
    }
    Ok(())
}

/// The reward the learner sees for a step: scaled by the running std of the
/// discounted return and clipped; a step that cut its episode off (a
/// truncation, not a terminal state) adds γ·V of where it stopped
/// (`stopped`), as SB3 does, so GAE bootstraps there instead of from 0.
pub fn learned_reward(reward: f64, std: f64, clip: f64, stopped: Option<f32>, gamma: f32) -> f32 {
    let r = (reward / std).clamp(-clip, clip) as f32;
    // Only a truncated step changes: the others stay bit for bit (no `+ 0.0`, which turns -0.0 into 0.0).
    match stopped {
        Some(v) => r + gamma * v,
        None => r,
    }
}

impl<'a> Trainer<'a> {
    /// Starts a new run in `out`, or resumes the checkpoint there.
    pub fn new(cfg: TrainConfig, target: Target<'a>, out: &Path, resume: bool) -> anyhow::Result<Trainer<'a>> {
        let spec = (target.make_game)().spec().clone();
        let seat = target.trained_seat;
        cfg.validate()?;
        // V^v learns one opponent's value; with several there is no one victim value.
        anyhow::ensure!(
            target.opponents.len() == 1 || !cfg.objective.uses_victim_value(),
            "objective {} needs the victim's value function, which is one opponent's, but {} trains against \
             {} opponents ({})\n  fix: train against a mix with --objective own-reward (retraining's objective), or \
             against one opponent",
            cfg.objective.name(),
            out.display(),
            target.opponents.len(),
            target.opponents.describe()
        );
        let (learner, games, cfg, dir) = if resume {
            let (learner, meta, games) = checkpoint::load(out)?;
            if !dirs::is_marked(out, RUN_MARKER) {
                // A run folder from before markers existed: its checkpoint loaded, so feint made it.
                crate::output::write_atomic(&out.join(RUN_MARKER), b"made by feint; do not delete\n")?;
            }
            let dir = dirs::claim(out, RUN_MARKER)?;
            // What does not change the learning may differ on resume.
            let mut saved = meta.config.clone();
            saved.total_steps = cfg.total_steps;
            saved.threads = cfg.threads;
            saved.eval_every = cfg.eval_every;
            saved.eval_games = cfg.eval_games;
            saved.checkpoint_every = cfg.checkpoint_every;
            // A run from before external games' names were recorded: the same game.
            let mut saved_run = meta.run.clone();
            saved_run.game_name = saved_run.game_name.or_else(|| target.run.game_name.clone());
            let mut changes = diff("run", &written(&saved_run)?, &written(&target.run)?);
            changes.extend(diff("", &written(&saved)?, &written(&cfg)?));
            anyhow::ensure!(
                changes.is_empty(),
                "{} holds a run with other settings:\n  {}\n  fix: resume with the saved settings (on --resume \
                 only --steps, --threads, the evaluation and the checkpoint intervals may change), or start a new \
                 run with another --out",
                out.display(),
                changes.iter().map(|c| c.describe("saved", "now")).collect::<Vec<_>>().join("\n  ")
            );
            (learner, Some(games), saved, dir)
        } else {
            let dir = dirs::claim(out, RUN_MARKER)?;
            anyhow::ensure!(
                !out.join(feint_agents::checkpoint::META).exists(),
                "{} already holds a run; pass --resume to continue it, or choose another --out",
                out.display()
            );
            let learner = match &target.start {
                Start::Zoo(zoo) => Learner::from_zoo(&cfg, zoo).map_err(|e| anyhow::anyhow!("{e}"))?,
                Start::Released(adversary) => Learner::from_released(&cfg, adversary).map_err(|e| {
                    anyhow::anyhow!(
                        "{}: {e}\n  fix: start from an adversary of this game and objective",
                        adversary.dir.display()
                    )
                })?,
                Start::Fresh => {
                    let (kind, out) = match spec.action[seat] {
                        ActionSpace::Box { .. } => (PolicyKind::Gaussian, spec.act_dim[seat]),
                        ActionSpace::Discrete { n, .. } => (PolicyKind::Categorical, n),
                    };
                    Learner::new(&cfg, spec.obs_dim[seat], kind, out)
                }
            };
            (learner, None, cfg, dir)
        };
        // A recurrent policy's minibatches are whole games' sequences.
        anyhow::ensure!(
            !learner.policy.is_recurrent() || cfg.ppo.num_minibatches <= cfg.ppo.num_envs,
            "ppo.num_minibatches = {} is more than ppo.num_envs = {}, but a {} policy learns from whole games' \
             sequences, ppo.num_envs / ppo.num_minibatches games per minibatch\n  fix: set ppo.num_minibatches to at \
             most ppo.num_envs",
            cfg.ppo.num_minibatches,
            cfg.ppo.num_envs,
            learner.policy.kind().name()
        );
        let threads =
            if cfg.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { cfg.threads };
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        let n = cfg.ppo.num_envs;
        let mut envs: Vec<TrainEnv> = (0..n)
            .map(|i| {
                let game = (target.make_game)();
                TrainEnv::new(game, &target.opponents, cfg.victim_deterministic, seat, cfg.seed, i as u64)
            })
            .collect();
        let (mut discounted, mut opponent_discounted, mut diff_discounted) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut memory = vec![vec![0.0; learner.memory_len()]; n];
        if let Some(games) = games {
            for (i, (env, state)) in envs.iter_mut().zip(&games.envs).enumerate() {
                env.restore(state).map_err(|e| anyhow::anyhow!("{}: training game {i}: {e}", out.display()))?;
                // A restarted episode starts its discounted returns and its memory afresh.
                if state.snapshot.is_some() {
                    (discounted[i], opponent_discounted[i]) = (games.discounted[i], games.opponent_discounted[i]);
                    diff_discounted[i] = games.diff_discounted.get(i).copied().unwrap_or(0.0);
                    let len = memory[i].len();
                    memory[i].copy_from_slice(&games.memory[i * len..(i + 1) * len]);
                }
            }
        }
        let unwritable = |e: &dyn std::fmt::Display| {
            anyhow::anyhow!(
                "cannot write the run directory {}: {e}\n  fix: choose another --out, a directory you can write",
                out.display()
            )
        };
        let metrics = Metrics::open(out, learner.update).map_err(|e| unwritable(&e))?;
        let wall_offset = metrics.last_wall_time();
        crate::output::write_json(&out.join("config.json"), &cfg).map_err(|e| unwritable(&e))?;
        let last_checkpoint = resume.then_some(learner.update);
        Ok(Trainer {
            cfg,
            learner,
            target,
            envs,
            pool,
            metrics,
            out: out.to_path_buf(),
            wall_offset,
            discounted,
            opponent_discounted,
            diff_discounted,
            memory,
            _dir: dir,
            last_checkpoint,
            resumed_at: last_checkpoint,
        })
    }

    /// Whether the run has trained all its updates (a resumed, finished run).
    pub fn is_complete(&self) -> bool {
        self.learner.update >= self.cfg.num_updates()
    }

    /// Trains until `total_steps`; returns the last metrics row.
    pub fn run(&mut self, observer: &mut dyn Observer) -> anyhow::Result<Option<Row>> {
        let num_updates = self.cfg.num_updates();
        let mut last = None;
        let mut buffer = Buffer::default();
        let mut scratch = UpdateScratch::default();
        let session = Instant::now();
        while self.learner.update < num_updates {
            let row = self.iteration(&mut buffer, &mut scratch, num_updates, session)?;
            let go_on = observer.on_update(&row, self.cfg.total_steps);
            last = Some(row);
            if !go_on {
                break;
            }
        }
        Ok(last)
    }

    fn iteration(
        &mut self,
        buffer: &mut Buffer,
        scratch: &mut UpdateScratch,
        num_updates: usize,
        session: Instant,
    ) -> anyhow::Result<Row> {
        let p = self.cfg.ppo.clone();
        let start = Instant::now();
        let schedule = self.cfg.schedule(self.learner.update, self.learner.global_step);
        let lr = schedule.learning_rate;
        let dense_weight = self.cfg.shaping.dense_weight(schedule.progress, self.learner.global_step);
        let (n, obs_dim) = (p.num_envs, self.learner.policy.obs_dim());
        let act_dim = self.learner.policy.act_dim();

        let use_victim = self.cfg.objective.uses_victim_value();
        self.envs.iter_mut().for_each(|e| e.times = StepTimes::default());
        let noise_seed = self.learner.rng.random::<u64>();
        let nets = Nets {
            policy: &self.learner.policy,
            value: self.learner.value.net(),
            victim_value: use_victim.then_some(&self.learner.victim_value),
            diff_value: self.learner.diff_value.as_ref(),
        };
        let t = Instant::now();
        let (envs, memory, shaping) = (&mut self.envs, &mut self.memory, &self.cfg.shaping);
        let (traces, inference) =
            collect(envs, memory, &nets, p.num_steps, noise_seed, dense_weight, shaping, &self.pool);
        let env_wall = t.elapsed().as_secs_f64();
        // A game that cannot go on (an external game's process died, hung or
        // broke the protocol) stops the run before this collection is learned from.
        if let Some(e) = self.envs.iter().find_map(|e| e.game.failure()) {
            anyhow::bail!("update {}: {e}\n  {}", self.learner.update + 1, self.kept());
        }

        // Observation statistics take in the whole collection; rewards are scaled,
        // step by step as VecNormalize does, by the running std of each seat's
        // discounted return, and clipped.
        // A zoo policy's filter stays at the zoo's values unless update_zoo_filter.
        if !self.learner.policy.is_zoo() || self.cfg.update_zoo_filter {
            let raw: Vec<&[f32]> = traces.iter().map(|t| &t.raw[..]).collect();
            self.learner.policy.obs_rms_mut().update_pieces(&raw);
        }
        buffer.clear();
        buffer.start_states.extend(traces.iter().flat_map(|t| t.start_state.iter().copied()));
        let masked = traces.iter().any(|t| !t.masks.is_empty());
        let out_dim = self.learner.policy.out_dim();
        let mut outcomes: Vec<Option<Outcome>> = Vec::new();
        let clip = f64::from(p.clip_reward);
        let gamma = f64::from(p.gamma);
        let (discounted, opponent_discounted) = (&mut self.discounted, &mut self.opponent_discounted);
        let diff_discounted = &mut self.diff_discounted;
        let use_diff = self.learner.diff_value.is_some();
        for t in 0..p.num_steps {
            for (i, tr) in traces.iter().enumerate() {
                let x = &tr.transitions[t];
                discounted[i] = discounted[i] * gamma + x.reward;
                opponent_discounted[i] = opponent_discounted[i] * gamma + x.opponent_reward;
                diff_discounted[i] = diff_discounted[i] * gamma + (x.reward - x.opponent_reward);
            }
            if use_diff {
                self.learner.diff_ret_rms.update(&diff_discounted.iter().map(|&x| x as f32).collect::<Vec<_>>());
            }
            self.learner.ret_rms.update(&discounted.iter().map(|&x| x as f32).collect::<Vec<_>>());
            // Shared: one sample per game into one statistic; per game: one
            // row of `n` dimensions, each game's return its own statistic.
            self.learner.opponent_ret_rms.update(&opponent_discounted.iter().map(|&x| x as f32).collect::<Vec<_>>());
            let std = (self.learner.ret_rms.var[0] + 1e-8).sqrt();
            let (opponent_var, diff_var) = (&self.learner.opponent_ret_rms.var, &self.learner.diff_ret_rms.var);
            let game_std = |var: &[f64], i: usize| (var[if var.len() == n { i } else { 0 }] + 1e-8).sqrt();
            for (i, tr) in traces.iter().enumerate() {
                let ostd = game_std(opponent_var, i);
                let x = &tr.transitions[t];
                buffer.logp.push(tr.logp[t]);
                buffer.values.push(tr.values[t]);
                buffer.victim_values.push(tr.victim_values[t]);
                let stopped = tr.truncations.iter().find(|b| b.0 == t);
                buffer.rewards.push(learned_reward(x.reward, std, clip, stopped.map(|b| b.1.own), p.gamma));
                let opponent = learned_reward(x.opponent_reward, ostd, clip, stopped.map(|b| b.1.victim), p.gamma);
                buffer.opponent_rewards.push(opponent);
                if use_diff {
                    // Guo et al.'s `abs_reward`: the shaped rewards' difference, scaled by its own return's std.
                    let (diff, dstd) = (x.reward - x.opponent_reward, game_std(diff_var, i));
                    buffer.diff_rewards.push(learned_reward(diff, dstd, clip, stopped.map(|b| b.1.diff), p.gamma));
                    buffer.diff_values.push(tr.diff_values[t]);
                }
                buffer.dones.push(x.done);
                if x.done {
                    discounted[i] = 0.0;
                    opponent_discounted[i] = 0.0;
                    diff_discounted[i] = 0.0;
                }
                if let Some(o) = x.result {
                    outcomes.push(o);
                }
            }
        }
        // The wide columns, copied on the pool.
        step_major(&mut buffer.obs, &traces, |t| &t.obs, obs_dim, &self.pool);
        step_major(&mut buffer.actions, &traces, |t| &t.actions, act_dim, &self.pool);
        if masked {
            step_major(&mut buffer.masks, &traces, |t| &t.masks, out_dim, &self.pool);
        }
        let last: Vec<_> = traces.iter().map(|t| t.last).collect();
        let collection_s = start.elapsed().as_secs_f64();

        // GAE, then the PPO epochs.
        let t = Instant::now();
        let gae = (p.gamma, p.gae_lambda);
        let advantages = Advantages::of(buffer, &last, n, gae, use_victim);
        let stats = update(&mut self.learner, &self.cfg, buffer, &advantages, lr, scratch, &self.pool);
        let update_s = t.elapsed().as_secs_f64();
        if let Some(what) = non_finite(&stats, &self.learner) {
            let kept = self.kept_checkpoint();
            // The first update after a resume learns from the checkpoint's state alone: blame it.
            let fix = if self.resumed_at == Some(self.learner.update) {
                "the checkpoint this run resumed from holds a state that cannot train (damaged or altered); restore \
                 an earlier copy of the run directory, or start the run again"
            } else {
                "lower ppo.learning_rate or ppo.max_grad_norm, or check the game's rewards"
            };
            anyhow::bail!(
                "update {}: {what} turned non-finite; training stopped without saving this state ({kept})\n  fix: \
                 {fix}",
                self.learner.update + 1
            );
        }
        self.learner.update += 1;
        self.learner.global_step += (n * p.num_steps) as u64;

        let sps = (n * p.num_steps) as f64 / start.elapsed().as_secs_f64();
        let times = self.envs.iter().fold(StepTimes::default(), |mut acc, e| {
            acc += e.times;
            acc
        });
        let eval = (self.cfg.eval_every > 0
            && (self.learner.update.is_multiple_of(self.cfg.eval_every) || self.learner.update == num_updates))
            .then(|| self.evaluate())
            .transpose()?;
        let row = Row::new(
            &self.learner,
            self.wall_offset + session.elapsed().as_secs_f64(),
            sps,
            lr,
            dense_weight,
            &outcomes,
            self.target.trained_seat,
            &stats,
            [collection_s, env_wall, times.physics, times.observe, times.opponent, inference, update_s],
            eval,
            &self.target.run.physics,
        );
        self.metrics.append(&row)?;
        if self.learner.update.is_multiple_of(self.cfg.checkpoint_every.max(1)) || self.learner.update == num_updates {
            self.checkpoint()?;
            self.last_checkpoint = Some(self.learner.update);
        }
        Ok(row)
    }

    /// Where the last checkpoint stands, for error messages.
    fn kept_checkpoint(&self) -> String {
        match self.last_checkpoint {
            Some(u) => format!("the last good checkpoint (update {u}) stays in {}", self.out.display()),
            None => format!("no checkpoint was written to {} yet", self.out.display()),
        }
    }

    /// What a run stopped by its game keeps, and how to go on.
    fn kept(&self) -> String {
        let resume = if self.last_checkpoint.is_some() { "; fix the game, then continue with --resume" } else { "" };
        format!("training stopped; {}{resume}", self.kept_checkpoint())
    }

    /// The trained seat's win / tie / loss over `eval_games` against the
    /// stochastic opponents (a mix: each game's opponent drawn by weight).
    pub fn evaluate(&self) -> anyhow::Result<Tally> {
        let seat = self.target.trained_seat;
        let label = format!("the trained seat {seat}");
        let trained: Arc<dyn Policy> = Arc::new(Trained { label, policy: Arc::new(self.learner.policy.clone()) });
        let mut policies = [trained.clone(), trained];
        policies[1 - seat] = match self.target.opponents.policies() {
            [one] => one.clone(),
            _ => Arc::new(self.target.opponents.clone()),
        };
        let cfg = MatchConfig {
            episodes: self.cfg.eval_games,
            seed: feint_rollout::derive_seed(self.cfg.seed ^ 0xE7A1, self.learner.update as u64),
            threads: self.pool.current_num_threads(),
            deterministic: [false; 2],
            record: None,
        };
        let records = play_match(|| (self.target.make_game)(), policies, &cfg, &|| {})
            .map_err(|e| anyhow::anyhow!("update {} (evaluating): {e}\n  {}", self.learner.update, self.kept()))?;
        Ok(Tally::of(&records))
    }

    pub fn checkpoint(&self) -> anyhow::Result<()> {
        let games = Games {
            envs: self.envs.iter().map(TrainEnv::state).collect(),
            discounted: self.discounted.clone(),
            opponent_discounted: self.opponent_discounted.clone(),
            diff_discounted: if self.learner.diff_value.is_some() { self.diff_discounted.clone() } else { Vec::new() },
            memory: self.memory.concat(),
        };
        checkpoint::save(&self.out, &self.learner, &self.cfg, &self.target.run, &games)
    }
}

/// One column of every game's trace (`width` values per step) into `dst` in
/// the buffer's step-major order (step `t` of game `i` at row `t · games + i`),
/// the steps on the pool's threads.
fn step_major<T: Copy + Default + Send + Sync>(
    dst: &mut Vec<T>,
    traces: &[Trace],
    column: fn(&Trace) -> &[T],
    width: usize,
    pool: &rayon::ThreadPool,
) {
    use rayon::prelude::*;
    let games = traces.len();
    let steps = traces.first().map_or(0, |t| column(t).len() / width.max(1));
    dst.clear();
    dst.resize(games * steps * width, T::default());
    if width == 0 {
        return;
    }
    pool.install(|| {
        dst.par_chunks_mut(games * width).enumerate().for_each(|(t, row)| {
            for (i, tr) in traces.iter().enumerate() {
                row[i * width..(i + 1) * width].copy_from_slice(&column(tr)[t * width..(t + 1) * width]);
            }
        })
    });
}

/// The first non-finite quantity of an update, if any: a loss, the gradient
/// norm, or the weights it produced.
fn non_finite(stats: &UpdateStats, l: &Learner) -> Option<&'static str> {
    let all = |x: &[f32]| x.iter().all(|v| v.is_finite());
    [
        ("the policy loss", stats.policy_loss.is_finite()),
        ("the value loss", stats.value_loss.is_finite()),
        ("the victim value loss", stats.victim_value_loss.is_finite()),
        ("the gradient norm", stats.grad_norm.is_finite()),
        ("the policy", all(l.policy.net().params()) && all(l.policy.logstd())),
        ("V^α", all(l.value.net().params())),
        ("V^v", all(l.victim_value.params())),
    ]
    .into_iter()
    .find_map(|(what, ok)| (!ok).then_some(what))
}
