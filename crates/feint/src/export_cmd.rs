//! `feint export`: a run's final policy on its own, to ship or commit. The
//! policy network and its observation filter with a checkpoint description
//! that names them (`feint_agents::checkpoint::Export`), and the run's
//! `config.json` and evaluation files beside them; no training state, so it
//! is a tenth of the run's checkpoint and plays as `run:DIR` exactly as the
//! run does.

use anyhow::{Context, Result};
use clap::Args;
use feint_agents::checkpoint;
use feint_assets::dirs;
use std::path::PathBuf;

/// The export folder's marker ([`dirs::KINDS`]).
const MARKER: &str = ".feint-policy";
/// The run's files that describe the policy and travel with it, where it has them.
const EVIDENCE: [&str; 3] = ["config.json", "suite.json", "robustness.json"];

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// A run folder (of `feint attack`, `feint retrain` or an experiment's runs/).
    run: PathBuf,
    /// The folder to write the policy into (new, empty, or an earlier export).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: ExportArgs) -> Result<()> {
    // Read before claiming: a run that cannot be read leaves no folder behind.
    let export = checkpoint::Export::of(&args.run)?;
    let (update, run_bytes) = (export.update, export.run_bytes);
    let out = dirs::claim(&args.out, MARKER)?;
    let bytes = export.write(out.path(), &mut feint_assets::write_atomic)?;
    let mut copied = Vec::new();
    for name in EVIDENCE {
        let from = args.run.join(name);
        if from.is_file() {
            let bytes = std::fs::read(&from).with_context(|| format!("cannot read {}", from.display()))?;
            let to = out.path().join(name);
            feint_assets::write_atomic(&to, &bytes).with_context(|| format!("cannot write {}", to.display()))?;
            copied.push(name);
        }
    }
    let kb = |b: u64| b.div_ceil(1024);
    say!(
        "wrote {}: the policy of update {} ({} kB; the run's checkpoint is {} kB){}",
        args.out.display(),
        update,
        kb(bytes),
        kb(run_bytes),
        if copied.is_empty() { String::new() } else { format!(", with {}", copied.join(", ")) }
    );
    say!("  play it as run:{}", args.out.display());
    Ok(())
}
