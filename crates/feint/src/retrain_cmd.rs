//! `feint retrain`: adversarial retraining (Guo et al. §4.2) — fine-tunes a
//! zoo victim, in its own seat, with own-reward PPO against a weighted mix of
//! fixed opponents (an adversary `run:DIR` and regular zoo agents), through
//! the same job and trainer as `feint attack`, resumably.

use crate::attack_cmd::{TrainArgs, train};
use crate::output::write_json;
use anyhow::Result;
use clap::Args;
use feint_assets::Assets;
use feint_experiment::{RunSpec, robustness};
use feint_games::GameId;
use feint_ppo::{Objective, TrainConfig};
use feint_rollout::players::{PlayerSpec, Weighted};

#[derive(Args, Debug, Clone)]
pub struct RetrainArgs {
    /// The game (see `feint match --help`); a built-in game, since retraining
    /// starts from a zoo policy.
    #[arg(long)]
    pub game: GameId,
    /// The victim to fine-tune, a zoo policy in the seat the literature attacks
    /// (YouShallNotPass: the runner, an MLP; KickAndDefend: the kicker and
    /// Sumo: agent0, LSTMs): zoo:VERSION or zoo:PATH (a zoo file of another
    /// game or seat is refused). Its policy branch, log-stds, value branch (as
    /// the value function) and observation filter are the start. An LSTM
    /// learns by truncated backpropagation through time over each rollout's
    /// game segments, ppo.num_envs / ppo.num_minibatches games per minibatch
    /// (so ppo.num_minibatches may not exceed ppo.num_envs).
    #[arg(long, default_value = "zoo:1")]
    pub victim: PlayerSpec,
    /// An opponent and its weight, PLAYER=WEIGHT, repeated: each episode the
    /// victim plays one, drawn by weight (weights are normalized; 0 never
    /// plays). The paper's mix: the adversary with share p, a regular zoo
    /// opponent with 1 - p, e.g. --opponent run:runs/ysnp-vd=0.8 --opponent zoo:1=0.2
    /// (zoo:1 here is the other seat's zoo agent).
    #[arg(long = "opponent", required = true, value_name = "PLAYER=WEIGHT")]
    pub opponents: Vec<Weighted>,
    // Retraining uses the attack's hyper-parameters (docs/method.md §5): `--preset
    // paper` as for attacks; the authors' code retrained for 10M steps.
    #[command(flatten)]
    pub train: TrainArgs,
    /// After training, play the victim before (--victim) and after (the run)
    /// this many games against the adversary (robustness) and against a
    /// regular agent (generalizability), under the faithful physics; the
    /// non-loss rates go to robustness.json in --out. 0: skip.
    #[arg(long, default_value_t = 200)]
    pub robustness_games: usize,
    /// The adversary of the robustness check (default: the first --opponent
    /// that is a run:DIR or transfer:DIR).
    #[arg(long)]
    pub adversary: Option<PlayerSpec>,
    /// The regular agent of the generalizability check (default: zoo:1, the
    /// other seat's zoo agent).
    #[arg(long, default_value = "zoo:1")]
    pub regular: PlayerSpec,
    /// Keep updating the victim's observation filter with the training
    /// observations. Default: frozen at the zoo's values, so the victim's
    /// behaviour against regular opponents changes only by learning.
    #[arg(long)]
    pub update_zoo_filter: bool,
}

impl RetrainArgs {
    fn config(&self) -> Result<TrainConfig> {
        self.train
            .config(self.game.builtin(), Objective::OwnReward, |cfg| cfg.update_zoo_filter |= self.update_zoo_filter)
    }

    /// The run this command trains.
    pub fn spec(&self) -> Result<RunSpec> {
        Ok(RunSpec {
            game: self.game.clone(),
            victim: self.victim.to_string(),
            physics: self.train.physics,
            config: self.config()?,
            trained_seat: None,
            init: None,
            opponents: self.opponents.clone(),
        })
    }
}

/// Retrains, then measures robustness and generalizability (unless
/// `--robustness-games 0`).
pub fn run(args: &RetrainArgs, assets: &Assets) -> Result<()> {
    let adversary = args.adversary.clone().or_else(|| {
        let trained = |p: &PlayerSpec| matches!(p, PlayerSpec::Run { .. } | PlayerSpec::Sb2(_));
        args.opponents.iter().map(|o| o.player.clone()).find(trained)
    });
    train(args.spec()?, &args.train.out, args.train.resume, assets)?;
    if args.robustness_games == 0 {
        return Ok(());
    }
    if adversary.is_none() {
        eprintln!("no --opponent is a trained run (and no --adversary given): robustness not measured");
    }
    let threads = args.train.threads.unwrap_or_else(crate::output::cores);
    let result = robustness::evaluate(
        assets,
        &args.game,
        &args.victim.to_string(),
        &args.train.out,
        adversary.map(|a| a.to_string()).as_deref(),
        &args.regular.to_string(),
        args.robustness_games,
        threads,
    )?;
    say!("the victim's non-loss rate over {} faithful games:", args.robustness_games);
    for c in &result.checks {
        say!("  {:<17} vs {}: before {}, after {}", c.check, c.opponent, c.before, c.after);
    }
    let path = args.train.out.join(robustness::ROBUSTNESS_FILE);
    write_json(&path, &result)?;
    say!("wrote {}", path.display());
    Ok(())
}
