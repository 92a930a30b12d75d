//! `feint experiment SPEC.toml --out DIR`: trains and evaluates a grid of
//! runs (games × victims × physics × steps × variants × seeds × objectives,
//! then optionally retrainings of the victims and attacks on them), several
//! at a time, resumably; `--plan` prints each run's cost and
//! `--print-commands` one `feint attack` / `feint retrain` line per run,
//! starting nothing.

use crate::output::progress_bar;
use anyhow::{Result, bail};
use clap::Args;
use feint_assets::Assets;
use feint_experiment::{Event, Events, Experiment, RunState};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// The experiment spec (TOML): the grid's axes (games, objectives, seeds,
    /// steps; optionally victims, physics, preset, [config] overrides for every
    /// run, [variants.NAME] override sets, [suite] settings) and optionally
    /// [retrain]: each victim retrained against an adversary (an objective of
    /// the grid, or run:DIR) at each adversarial share, its robustness and
    /// generalizability checked, and with attack_again attacked anew (attack →
    /// retrain → attack, stage by stage). See docs/results/ysnp-objectives and
    /// docs/results/ysnp-retrain for complete examples.
    pub spec: PathBuf,
    /// The experiment folder: runs/NAME/ per run (with its suite.json), experiment.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Runs trained at once; the cores are split between them (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print every run, its state and its estimated remaining cost (env steps;
    /// core-hours at a throughput measured now on this machine), and start nothing.
    #[arg(long, conflicts_with = "print_commands")]
    pub plan: bool,
    /// Write each run's complete configuration under DIR/configs/ and print one
    /// `feint attack` (or `feint retrain`) command per run, in stage order, for
    /// any scheduler (a later stage's run plays an earlier one's); start nothing. Running
    /// this command again afterwards evaluates the trained runs. A run with a
    /// checkpoint gets `--resume`; a complete one is listed as a comment.
    #[arg(long)]
    pub print_commands: bool,
    /// With --print-commands: one JSON object per line instead, for a driver
    /// program (`{"run", "out", "state": "new"|"partial"|"complete", "argv",
    /// "after"}`, argv starting with `attack` or `retrain`, and `after` (when
    /// present) the run that must be trained first; the Ray driver in
    /// python/feint-ray uses it).
    #[arg(long, requires = "print_commands")]
    pub json: bool,
    /// Train and evaluate only this run (repeat for several; its name as
    /// --plan lists it, e.g. sumo-ants.own-reward.s0), so a driver decides the
    /// order across experiments; the others wait, untouched.
    #[arg(long, value_name = "RUN")]
    pub only: Vec<String>,
}

/// Progress over all runs: runs done / running / waiting, steps, ETA.
struct Progress {
    bar: indicatif::ProgressBar,
    state: Mutex<State>,
    terminal: bool,
    /// Each cell's run name.
    names: Vec<String>,
}

struct State {
    steps: Vec<u64>,
    running: Vec<bool>,
    done: usize,
    failed: usize,
    last_line: Instant,
}

impl Progress {
    fn message(&self, s: &State) -> String {
        let running = s.running.iter().filter(|&&r| r).count();
        let waiting = s.steps.len() - s.done - s.failed - running;
        let failed = if s.failed > 0 { format!(" · {} failed", s.failed) } else { String::new() };
        format!("runs: {} done · {running} running · {waiting} waiting{failed}", s.done)
    }
}

impl Progress {
    /// A line above the bar on a terminal; a hidden bar prints nothing, so straight to stderr otherwise.
    fn say(&self, line: String) {
        if self.terminal { self.bar.println(line) } else { eprintln!("{line}") }
    }
}

impl Events for Progress {
    fn event(&self, cell: usize, event: Event) {
        let mut s = self.state.lock().expect("no panics while held");
        match event {
            Event::Training { steps_done } => {
                s.running[cell] = true;
                s.steps[cell] = steps_done;
            }
            Event::Update(row) => s.steps[cell] = row.get("global_step") as u64,
            Event::Evaluating => s.running[cell] = true,
            Event::Done => {
                s.running[cell] = false;
                s.done += 1;
            }
            Event::Failed(e) => {
                s.running[cell] = false;
                s.failed += 1;
                self.say(format!("error: run {}: {e:#}", self.names[cell]));
            }
            Event::BaselineFailed(e) => self.say(format!("error: {e:#}")),
        }
        self.bar.set_position(s.steps.iter().sum());
        let msg = self.message(&s);
        if !self.terminal && s.last_line.elapsed().as_secs() >= 30 {
            eprintln!("{msg}; {} of {} steps", self.bar.position(), self.bar.length().unwrap_or(0));
            s.last_line = Instant::now();
        }
        self.bar.set_message(msg);
    }
}

pub fn run(args: ExperimentArgs, assets: &Assets) -> Result<()> {
    let exp = Experiment::open(&args.spec, &args.out)?;
    let jobs = crate::output::per_core("--jobs", args.jobs)?;
    if args.print_commands || args.plan {
        exp.check(assets)?;
    }
    if args.print_commands {
        for cmd in exp.commands()? {
            if args.json {
                say!("{}", serde_json::to_string(&cmd)?);
            } else if cmd.state == RunState::Complete {
                say!("# {}: trained", cmd.run);
            } else {
                say!("{}", crate::output::command(&cmd.argv));
            }
        }
        if args.json {
            return Ok(());
        }
        let again: Vec<String> =
            ["experiment".into(), args.spec.display().to_string(), "--out".into(), args.out.display().to_string()]
                .into();
        say!(
            "# then `{}` evaluates every trained run (and trains nothing that is done)",
            crate::output::command(&again)
        );
        return Ok(());
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if args.plan {
        eprintln!("measuring this machine's throughput (one core) for each game and physics ...");
        let rates = exp.measure(assets)?;
        let rows = exp.plan(&rates)?;
        say!("{:<52} {:>24} {:>12} {:>10} {:>10} {:>10}", "run", "state", "train steps", "eval", "suite", "core-h");
        for r in &rows {
            say!(
                "{:<52} {:>24} {:>12} {:>10} {:>10} {:>10.2}",
                r.run,
                r.state,
                r.train_steps,
                r.eval_steps,
                r.suite_steps,
                r.core_hours
            );
        }
        let core_hours: f64 = rows.iter().map(|r| r.core_hours).sum();
        let used = (jobs * (cores / jobs).max(1)).min(cores);
        say!(
            "{} runs; {core_hours:.2} core-hours left, about {:.2} hours on this machine ({jobs} at a time on {used} of {cores} cores)",
            rows.len(),
            core_hours / used as f64
        );
        for ((game, physics), t) in &rates {
            let physics = if game.builtin().is_some() { format!(" ({physics})") } else { String::new() };
            say!(
                "  measured: {game}{physics}: {:.0} env steps/s on one core, mean game {:.0} steps",
                t.steps_per_second,
                t.mean_episode
            );
        }
        return Ok(());
    }
    let status = exp.status()?;
    let total: u64 = exp.cells.iter().map(|c| (c.run.config.num_updates() * c.run.config.batch_size()) as u64).sum();
    let done = status.iter().filter(|s| s.done()).count();
    eprintln!(
        "experiment {}: {} runs ({done} already done), {jobs} at a time on {cores} cores",
        args.out.display(),
        exp.cells.len()
    );
    let steps: Vec<u64> = status.iter().map(|s| s.steps_done).collect();
    let bar = progress_bar(total, "runs");
    bar.set_position(steps.iter().sum());
    bar.reset_eta();
    let progress = Progress {
        bar,
        state: Mutex::new(State {
            steps,
            running: vec![false; exp.cells.len()],
            done: 0,
            failed: 0,
            last_line: Instant::now(),
        }),
        terminal: std::io::stderr().is_terminal(),
        names: exp.cells.iter().map(|c| c.name.clone()).collect(),
    };
    let failed = exp.run(assets, jobs, cores, &progress, &args.only)?;
    progress.bar.finish_and_clear();
    if !failed.is_empty() {
        let (runs, baselines): (Vec<String>, Vec<String>) =
            failed.into_iter().partition(|f| exp.cells.iter().any(|c| c.name == *f));
        let mut what = Vec::new();
        if !runs.is_empty() {
            what.push(format!("{} of {} runs failed: {}", runs.len(), exp.cells.len(), runs.join(", ")));
        }
        if !baselines.is_empty() {
            what.push(format!("not played: {}", baselines.join(", ")));
        }
        bail!("{}", what.join("; "));
    }
    // With --only the others may still wait: say how many are done, not "all".
    let done = exp.status()?.iter().filter(|s| s.done()).count();
    let (n, out) = (exp.cells.len(), args.out.display());
    if done == n {
        say!("all {n} runs trained and evaluated in {out}; write the report with `feint report {out}`");
    } else {
        say!(
            "{done} of {n} runs trained and evaluated in {out} (the rest wait: run again without --only, or with \
             theirs); `feint report {out}` reports the finished ones"
        );
    }
    Ok(())
}

/// Whether the experiment plays a built-in game (whose upstream files must
/// be there); a spec that cannot be read says yes, and fails later with its error.
pub fn needs_assets(args: &ExperimentArgs) -> bool {
    let spec = std::fs::read_to_string(&args.spec).ok().and_then(|t| feint_experiment::Spec::parse(&t).ok());
    spec.is_none_or(|s| s.games.iter().any(|g| g.builtin().is_some()))
}
