//! The one place for limits: the documented range of every count or size
//! feint takes from a person or a file (a flag, an experiment spec, a
//! `--config` TOML file, an external game's hello, a run folder, the Python
//! package's arguments), checked where it is parsed, before anything is
//! allocated. Where the real limit is memory, [`check_memory`] compares the
//! planned allocation with this machine's memory and names both.
//!
//! Each range is a [`Count`] (integers) or a [`Real`] (floating point); its
//! `why` says what the bound protects, so the refusal can say it too. The
//! command line installs these ranges on its flags (`crates/feint/src/limits.rs`),
//! and a test walks every numeric flag of every subcommand against them.

/// An integer range, both ends included.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Count {
    pub min: u64,
    pub max: u64,
    /// What the range protects, for the refusal (e.g. "a million games take days").
    pub why: &'static str,
}

/// A floating-point range; NaN and infinities are always refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Real {
    pub min: f64,
    pub min_included: bool,
    pub max: f64,
    pub max_included: bool,
    pub why: &'static str,
}

impl Count {
    pub const fn new(min: u64, max: u64, why: &'static str) -> Count {
        Count { min, max, why }
    }

    /// The range as the help and the refusals write it: "1 to 1000000".
    pub fn text(&self) -> String {
        if self.max == u64::MAX {
            format!("{} to {} (2^64 - 1)", self.min, self.max)
        } else {
            format!("{} to {}", self.min, self.max)
        }
    }

    pub fn contains(&self, value: u64) -> bool {
        (self.min..=self.max).contains(&value)
    }

    /// `value` of the setting `name` (e.g. `--episodes`, `ppo.num_envs`,
    /// `[suite] games`), or why it is refused.
    pub fn check(&self, name: &str, value: u64) -> Result<u64, String> {
        if self.contains(value) {
            Ok(value)
        } else {
            Err(format!("{name} = {value} is out of range: {} ({})", self.text(), self.why))
        }
    }

    /// A count written as text (a flag's value), checked: a number that does
    /// not even fit in 64 bits is out of range too, not "invalid digit".
    pub fn parse(&self, text: &str) -> Result<u64, String> {
        let t = text.trim();
        match t.parse::<u64>() {
            Ok(v) if self.contains(v) => Ok(v),
            Ok(_) => Err(format!("{t} is out of range: {} ({})", self.text(), self.why)),
            Err(_) if !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) => {
                Err(format!("{t} is out of range: {} ({})", self.text(), self.why))
            }
            Err(_) => Err(format!("`{t}` is not a whole number; give one in {}", self.text())),
        }
    }
}

impl Real {
    /// A closed range.
    pub const fn closed(min: f64, max: f64, why: &'static str) -> Real {
        Real { min, min_included: true, max, max_included: true, why }
    }

    /// A range without its ends.
    pub const fn open(min: f64, max: f64, why: &'static str) -> Real {
        Real { min, min_included: false, max, max_included: false, why }
    }

    pub fn text(&self) -> String {
        // A third (the least perplexity) reads as one.
        let num = |v: f64| if v == 1.0 / 3.0 { "1/3".to_string() } else { v.to_string() };
        let (lo, hi) = (num(self.min), num(self.max));
        let lo = if self.min_included { format!("at least {lo}") } else { format!("above {lo}") };
        let hi = if self.max_included { format!("at most {hi}") } else { format!("below {hi}") };
        format!("{lo} and {hi}")
    }

    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && (if self.min_included { v >= self.min } else { v > self.min })
            && (if self.max_included { v <= self.max } else { v < self.max })
    }

    pub fn check(&self, name: &str, value: f64) -> Result<f64, String> {
        if self.contains(value) {
            Ok(value)
        } else {
            Err(format!("{name} = {value} is out of range: {} ({})", self.text(), self.why))
        }
    }

    pub fn parse(&self, text: &str) -> Result<f64, String> {
        let t = text.trim();
        let v: f64 = t.parse().map_err(|_| format!("`{t}` is not a number; give one {}", self.text()))?;
        if self.contains(v) { Ok(v) } else { Err(format!("{t} is out of range: {} ({})", self.text(), self.why)) }
    }
}

/// Games of a match, a suite condition, an evaluation or a robustness check.
pub const GAMES: Count = Count::new(1, 1_000_000, "a million games take days on one machine");
/// `retrain --robustness-games` (0 skips the check).
pub const ROBUSTNESS_GAMES: Count = Count::new(0, 1_000_000, "0 skips the check; a million games take days");
/// Games per opponent of `feint analyze`, whose every step is recorded.
/// Within it, the recording's planned size must fit in memory (checked once the victim's width is known).
pub const ANALYZE_GAMES: Count = Count::new(
    1,
    1_000_000,
    "every step of every game is recorded in memory, which is checked too; Gleave et al. use 40-1000",
);
/// Environment steps of a training run (`--steps`, a spec's `steps`, `--schedule-steps`).
pub const STEPS: Count = Count::new(1, 100_000_000_000, "10^11 steps are months of training; the papers use 2e7");
/// Steps of `feint bench` per thread, mode and round.
pub const BENCH_STEPS: Count = Count::new(1, 100_000_000, "a measurement of 10^8 steps per round takes hours");
/// Rounds of `feint bench`.
pub const BENCH_ROUNDS: Count = Count::new(1, 1000, "each round repeats every mode");
/// `feint bench --train`: updates of 16384 steps.
pub const BENCH_UPDATES: Count = Count::new(1, 100_000, "each update is 16384 steps; 10^5 updates are weeks");
/// Seeds: any 64-bit number.
pub const SEED: Count = Count::new(0, u64::MAX, "a seed is a 64-bit number");
/// A seat of a two-player game.
pub const SEAT: Count = Count::new(0, 1, "a game has seats 0 and 1");
/// `--eval-every` (updates; 0: never).
pub const EVAL_EVERY: Count = Count::new(0, 1_000_000, "updates between evaluations; 0 turns evaluation off");
/// `ppo.num_envs`: parallel games of a training run.
pub const NUM_ENVS: Count = Count::new(1, 4096, "each game holds its own physics and buffers; the papers use 8");
/// `ppo.num_steps`: steps per game per update.
pub const NUM_STEPS: Count = Count::new(1, 1_000_000, "steps held in memory per game per update; the papers use 2048");
/// `ppo.num_minibatches` (also at most the batch, num_envs × num_steps).
pub const MINIBATCHES: Count = Count::new(1, 1_000_000, "at most the batch of num_envs × num_steps");
/// `ppo.update_epochs`.
pub const UPDATE_EPOCHS: Count = Count::new(1, 1000, "passes over each batch; the papers use 4-10");
/// One hidden layer's width (`ppo.hidden`, `ppo.victim_value_hidden`).
pub const HIDDEN_WIDTH: Count = Count::new(1, 65_536, "a layer of 65536 units is a 4 × 65536² weight matrix");
/// How many hidden layers a network has.
pub const HIDDEN_LAYERS: Count = Count::new(0, 16, "the papers use 2");
/// Mixture components of `feint analyze`.
pub const COMPONENTS: Count = Count::new(1, 1000, "Gleave et al. use 10");
/// Points of the t-SNE picture.
pub const TSNE_POINTS: Count =
    Count::new(2, 100_000, "t-SNE's neighbour lists grow with the points; the default is 4000");
/// t-SNE perplexity. bhtsne takes ⌊3 × perplexity⌋ neighbours of each
/// point and panics with none, so the least it can use is 1/3; the most is
/// a third of the largest picture.
pub const PERPLEXITY: Real = Real {
    min: 1.0 / 3.0,
    min_included: true,
    max: (100_000.0 - 1.0) / 3.0,
    max_included: true,
    why: "t-SNE uses 3 × perplexity neighbours of each point: at least 1, and fewer than --tsne-points; \
          van der Maaten suggests 5 to 50",
};
/// `analyze --train-fraction`.
pub const TRAIN_FRACTION: Real =
    Real::open(0.0, 1.0, "the share of episodes the mixture trains on; the rest validate it");
/// `fidelity --alpha`: a significance level.
pub const ALPHA: Real = Real::open(0.0, 1.0, "a significance level is a probability; 0.05 is usual");
/// `--victim-weight`.
pub const VICTIM_WEIGHT: Real = Real::closed(-1e6, 1e6, "the weight of the victim term; the papers use 1");
/// `match --video-every`: draw every Nth step.
pub const VIDEO_EVERY: Count = Count::new(1, 10_000, "frames drawn every Nth env step");
/// Python `make_vec`'s `num_envs` (python/feint/feint/vector.py's
/// NUM_ENVS_MAX mirrors it), then checked against [`available_memory`].
pub const PY_NUM_ENVS: Count = Count::new(1, 1 << 32, "games that fit in memory");
/// Python thread counts (python/feint/feint/_checks.py's THREADS_MAX mirrors it).
pub const PY_THREADS: Count = Count::new(1, 4096, "more threads than this is a typo, not a machine");

/// The memory this process can still be given: the smaller of Linux's
/// MemAvailable and what each memory cgroup it is in leaves (its limit less
/// its usage, for its own cgroup and every one above it, cgroup v1 or v2), so
/// a cap below the machine's memory counts; `None` where nothing is known.
pub fn available_memory() -> Option<u64> {
    let system = meminfo_field("MemAvailable:");
    let caps = memory_cgroups().into_iter().map(|c| c.limit.saturating_sub(c.usage));
    caps.chain(system).min()
}

/// This machine's memory in bytes, as far as this process may use it:
/// the smaller of the physical memory (`/proc/meminfo`'s MemTotal) and the
/// limits of the memory cgroups it is in; `None` where neither can be read.
pub fn machine_memory() -> Option<u64> {
    let total = meminfo_field("MemTotal:");
    memory_cgroups().into_iter().map(|c| c.limit).chain(total).min()
}

/// A field of `/proc/meminfo` in bytes.
fn meminfo_field(name: &str) -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find_map(|l| l.strip_prefix(name))?;
    line.split_whitespace().next()?.parse::<u64>().ok().map(|kb| kb * 1024)
}

/// One memory cgroup's limit and usage, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CgroupMemory {
    pub limit: u64,
    pub usage: u64,
}

/// The memory cgroups this process is in, with a limit: its own and those
/// above it up to the mount's root, from `/proc/self/cgroup` and
/// `/proc/self/mountinfo`.
fn memory_cgroups() -> Vec<CgroupMemory> {
    let read = |p: &str| std::fs::read_to_string(p).unwrap_or_default();
    let dirs = cgroup_dirs(&read("/proc/self/cgroup"), &read("/proc/self/mountinfo"));
    dirs.iter()
        .filter_map(|(dir, v2)| {
            let (limit, usage) =
                if *v2 { ("memory.max", "memory.current") } else { ("memory.limit_in_bytes", "memory.usage_in_bytes") };
            let number = |f: &str| std::fs::read_to_string(dir.join(f)).ok()?.trim().parse::<u64>().ok();
            // "max" (v2) or 2^63 rounded to a page (v1) is no limit.
            let limit = number(limit).filter(|&l| l < 1 << 62)?;
            Some(CgroupMemory { limit, usage: number(usage).unwrap_or(0) })
        })
        .collect()
}

/// The folders of the memory cgroups named in `cgroup` (the text of
/// `/proc/self/cgroup`) under the mounts of `mountinfo`, innermost first,
/// each with whether it is cgroup v2.
pub fn cgroup_dirs(cgroup: &str, mountinfo: &str) -> Vec<(std::path::PathBuf, bool)> {
    // Lines "ID:CONTROLLERS:PATH": v1's memory controller, or v2's "0::PATH".
    let paths = cgroup.lines().filter_map(|l| {
        let mut parts = l.splitn(3, ':');
        let (id, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        if controllers.split(',').any(|c| c == "memory") {
            Some((path, false))
        } else if id == "0" && controllers.is_empty() {
            Some((path, true))
        } else {
            None
        }
    });
    // mountinfo: "ID PARENT MAJ:MIN ROOT MOUNT_POINT OPTIONS... - FSTYPE SOURCE SUPER_OPTIONS".
    let mount = |v2: bool| {
        mountinfo.lines().find_map(|l| {
            let (left, right) = l.split_once(" - ")?;
            let left: Vec<&str> = left.split(' ').collect();
            let right: Vec<&str> = right.split(' ').collect();
            let fits = match (v2, right.first()) {
                (true, Some(&"cgroup2")) => true,
                (false, Some(&"cgroup")) => right.get(2).is_some_and(|o| o.split(',').any(|c| c == "memory")),
                _ => false,
            };
            if !fits {
                return None;
            }
            Some((*left.get(3)?, *left.get(4)?))
        })
    };
    let mut dirs = Vec::new();
    for (path, v2) in paths {
        let Some((root, point)) = mount(v2) else { continue };
        // The mount shows the hierarchy from ROOT down; a path outside it cannot be read.
        let Some(rel) = path.strip_prefix(root.trim_end_matches('/')) else { continue };
        if !(rel.is_empty() || rel.starts_with('/')) {
            continue;
        }
        let mut dir = std::path::Path::new(point).join(rel.trim_start_matches('/'));
        loop {
            dirs.push((dir.clone(), v2));
            if dir == std::path::Path::new(point) || !dir.pop() {
                break;
            }
        }
    }
    dirs
}

/// Bytes as a person reads them: "3.2 GiB".
pub fn bytes_text(bytes: u128) -> String {
    let units = ["bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{bytes} bytes") } else { format!("{v:.1} {}", units[u]) }
}

/// Refuses a planned allocation of `bytes` for `what` (naming the setting
/// that sizes it, e.g. "ppo.num_envs × ppo.num_steps × obs_dim") that would
/// not fit in `memory` bytes (this machine's: [`machine_memory`]); an
/// unknown machine memory refuses only what no machine has (1 PiB).
pub fn check_memory_of(what: &str, bytes: u128, memory: Option<u64>) -> Result<(), String> {
    let (limit, of) = match memory {
        Some(m) => (u128::from(m), format!("this machine has {}", bytes_text(u128::from(m)))),
        None => (1u128 << 50, "more than any machine has".to_string()),
    };
    if bytes > limit {
        return Err(format!("{what} would need {} of memory; {of}", bytes_text(bytes)));
    }
    Ok(())
}

/// [`check_memory_of`] against this machine's memory.
pub fn check_memory(what: &str, bytes: u128) -> Result<(), String> {
    check_memory_of(what, bytes, machine_memory())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_refuse_their_ends_outside_and_name_the_setting() {
        assert_eq!(GAMES.check("--episodes", 1), Ok(1));
        assert_eq!(GAMES.check("--episodes", 1_000_000), Ok(1_000_000));
        let e = GAMES.check("--episodes", 0).unwrap_err();
        assert!(e.starts_with("--episodes = 0 is out of range: 1 to 1000000"), "{e}");
        assert!(GAMES.parse("18446744073709551615").unwrap_err().contains("out of range"));
        assert!(GAMES.parse("99999999999999999999999").unwrap_err().contains("out of range"));
        assert!(GAMES.parse("1e9").unwrap_err().contains("not a whole number"));
        assert_eq!(SEED.parse("18446744073709551615"), Ok(u64::MAX));
        assert!(SEED.parse("18446744073709551616").unwrap_err().contains("out of range"));
    }

    #[test]
    fn reals_refuse_nan_infinities_and_their_open_ends() {
        for bad in ["NaN", "inf", "-1", "0", "1", "2"] {
            assert!(ALPHA.parse(bad).is_err(), "{bad}");
        }
        assert_eq!(ALPHA.parse("0.05"), Ok(0.05));
        assert!(PERPLEXITY.parse("0.3").is_err() && PERPLEXITY.parse("1e30").is_err());
        assert!(PERPLEXITY.parse("0.34").is_ok());
    }

    #[test]
    fn memory_refusals_name_the_size_and_the_machine() {
        let e = check_memory_of("ppo.num_envs × ppo.num_steps", 3 << 40, Some(16 << 30)).unwrap_err();
        assert!(e.contains("3.0 TiB") && e.contains("this machine has 16.0 GiB"), "{e}");
        assert!(check_memory_of("x", 1 << 30, Some(16 << 30)).is_ok());
        assert!(check_memory_of("x", 1 << 51, None).is_err());
        assert!(machine_memory().is_some_and(|m| m > 1 << 20), "Linux has /proc/meminfo");
        assert!(available_memory().is_some_and(|m| m <= machine_memory().unwrap()));
    }

    #[test]
    fn the_memory_cgroups_are_found_in_v1_and_v2_with_their_parents() {
        let mountinfo = "36 27 0:32 / /sys/fs/cgroup rw,relatime - tmpfs tmpfs rw,mode=755\n\
                         40 36 0:36 / /sys/fs/cgroup/memory rw,relatime - cgroup cgroup rw,memory\n\
                         41 36 0:37 / /sys/fs/cgroup/cpu rw,relatime - cgroup cgroup rw,cpu\n\
                         46 36 0:42 /box /sys/fs/cgroup/unified rw,relatime - cgroup2 cgroup2 rw\n";
        let cgroup = "9:cpu:/elsewhere\n4:memory:/api/job\n0::/box/inner\n";
        let dirs: Vec<(String, bool)> =
            cgroup_dirs(cgroup, mountinfo).into_iter().map(|(d, v2)| (d.display().to_string(), v2)).collect();
        let want = [
            ("/sys/fs/cgroup/memory/api/job", false),
            ("/sys/fs/cgroup/memory/api", false),
            ("/sys/fs/cgroup/memory", false),
            ("/sys/fs/cgroup/unified/inner", true),
            ("/sys/fs/cgroup/unified", true),
        ];
        assert_eq!(dirs, want.map(|(d, v2)| (d.to_string(), v2)));
        // A path outside the mount's root, or no mount, gives nothing.
        assert!(cgroup_dirs("0::/other\n", mountinfo).is_empty());
        assert!(cgroup_dirs("0::/boxer\n", mountinfo).is_empty());
        assert!(cgroup_dirs("4:memory:/api\n", "").is_empty());
    }
}
