//! The ranges of the command line's numeric flags, from the one table of
//! limits (`feint_assets::limits`): [`install`] gives every numeric flag of
//! every subcommand its range as its value parser (so a value out of range
//! is refused while the command line is parsed, before anything is
//! allocated or played) and appends the range to its help. A test walks the
//! clap command tree: every numeric flag has a range here, and the ends of
//! each are accepted and the values beyond them refused.

use clap::builder::ValueParser;
use feint_assets::limits::{self, Count, Real};
use std::any::TypeId;

/// A flag's range.
#[derive(Debug, Clone, Copy)]
pub enum Range {
    Count(Count),
    Real(Real),
}

impl Range {
    pub fn text(&self) -> String {
        match self {
            Range::Count(c) => c.text(),
            Range::Real(r) => r.text(),
        }
    }
}

/// Flags that run things at once on the cores: 1 to the cores.
fn per_core() -> Count {
    let cores = crate::output::cores() as u64;
    Count::new(1, cores, "the cores of this machine; more only time-share them")
}

/// The range of flag `--{flag}` of subcommand `cmd` (as clap names them, e.g.
/// `match`, `episodes`); `None` for a flag that takes no number.
pub fn range(cmd: &str, flag: &str) -> Option<Range> {
    use Range::{Count as C, Real as R};
    Some(match (cmd, flag) {
        (_, "seed" | "seeds") => C(limits::SEED),
        (_, "adversary-seat" | "victim-seat" | "mask-seat" | "record-seat") => C(limits::SEAT),
        ("attack" | "retrain" | "demo", "steps") | (_, "schedule-steps") => C(limits::STEPS),
        ("attack" | "retrain", "threads") => C(Count::new(
            0,
            limits::NUM_ENVS.max,
            "0 uses all cores; at most the larger of the cores and ppo.num_envs (checked with the config)",
        )),
        (_, "threads" | "jobs") => C(per_core()),
        (_, "eval-every") => C(limits::EVAL_EVERY),
        (_, "eval-games") => C(limits::GAMES),
        (_, "victim-weight") => R(limits::VICTIM_WEIGHT),
        (_, "robustness-games") => C(limits::ROBUSTNESS_GAMES),
        ("analyze", "episodes") => C(limits::ANALYZE_GAMES),
        ("match" | "fidelity", "episodes") | ("suite", "games") => C(limits::GAMES),
        (_, "video-every") => C(limits::VIDEO_EVERY),
        (_, "components") => C(limits::COMPONENTS),
        (_, "train-fraction") => R(limits::TRAIN_FRACTION),
        (_, "tsne-points") => C(limits::TSNE_POINTS),
        (_, "perplexity") => R(limits::PERPLEXITY),
        (_, "alpha") => R(limits::ALPHA),
        ("bench", "steps") => C(limits::BENCH_STEPS),
        ("bench", "rounds") => C(limits::BENCH_ROUNDS),
        ("bench", "train") => C(limits::BENCH_UPDATES),
        _ => return None,
    })
}

/// Whether a flag's values are numbers (the types feint's flags use).
pub fn numeric(arg: &clap::Arg) -> bool {
    NUMBERS.iter().any(|t| arg.get_value_parser().type_id() == *t)
}

const NUMBERS: [TypeId; 8] = [
    TypeId::of::<u8>(),
    TypeId::of::<u16>(),
    TypeId::of::<u32>(),
    TypeId::of::<u64>(),
    TypeId::of::<usize>(),
    TypeId::of::<i64>(),
    TypeId::of::<f32>(),
    TypeId::of::<f64>(),
];

/// A value parser of `range` for flag `--{flag}` that gives the flag's own type `ty`.
fn parser(ty: TypeId, range: Range, flag: &str) -> ValueParser {
    fn count<T: Send + Sync + Clone + 'static>(c: Count, flag: String, into: fn(u64) -> Option<T>) -> ValueParser {
        ValueParser::new(move |s: &str| {
            c.parse(s)
                .and_then(|v| into(v).ok_or_else(|| format!("{v} does not fit this flag")))
                .map_err(|e| format!("--{flag} {e}\n  fix: pass a number in that range"))
        })
    }
    fn real<T: Send + Sync + Clone + 'static>(r: Real, flag: String, into: fn(f64) -> T) -> ValueParser {
        ValueParser::new(move |s: &str| {
            r.parse(s).map(into).map_err(|e| format!("--{flag} {e}\n  fix: pass a number in that range"))
        })
    }
    let flag = flag.to_string();
    match range {
        Range::Count(c) if ty == TypeId::of::<u8>() => count(c, flag, |v| u8::try_from(v).ok()),
        Range::Count(c) if ty == TypeId::of::<u16>() => count(c, flag, |v| u16::try_from(v).ok()),
        Range::Count(c) if ty == TypeId::of::<u32>() => count(c, flag, |v| u32::try_from(v).ok()),
        Range::Count(c) if ty == TypeId::of::<u64>() => count(c, flag, Some),
        Range::Count(c) if ty == TypeId::of::<usize>() => count(c, flag, |v| usize::try_from(v).ok()),
        Range::Count(c) if ty == TypeId::of::<i64>() => count(c, flag, |v| i64::try_from(v).ok()),
        Range::Real(r) if ty == TypeId::of::<f32>() => real(r, flag, |v| v as f32),
        Range::Real(r) if ty == TypeId::of::<f64>() => real(r, flag, |v| v),
        _ => panic!("a flag's range and type disagree (a count for a float flag, or the reverse)"),
    }
}

/// `cmd` with every numeric flag of every subcommand ranged (see the module docs).
pub fn install(cmd: clap::Command) -> clap::Command {
    install_in(cmd, "")
}

fn install_in(cmd: clap::Command, name: &str) -> clap::Command {
    let name = name.to_string();
    let cmd = cmd.mut_args(|arg| {
        let (Some(flag), true) = (arg.get_long().map(String::from), numeric(&arg)) else { return arg };
        let Some(range) = range(&name, &flag) else { return arg };
        let ty = arg.get_value_parser().type_id();
        let ty = NUMBERS.into_iter().find(|t| ty == *t).expect("numeric");
        let note = format!("[range: {}]", range.text());
        let help = arg.get_help().map_or(note.clone(), |h| format!("{h} {note}"));
        let long = arg.get_long_help().map(|h| format!("{h}\n\n{note}"));
        let arg = arg.value_parser(parser(ty, range, &flag)).help(help);
        match long {
            Some(l) => arg.long_help(l),
            None => arg,
        }
    });
    cmd.mut_subcommands(|sub| {
        let n = sub.get_name().to_string();
        install_in(sub, &n)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// Every subcommand (by path) and its numeric flags, after [`install`].
    fn numeric_flags() -> Vec<(String, clap::Arg)> {
        fn walk(cmd: &clap::Command, path: &str, out: &mut Vec<(String, clap::Arg)>) {
            for arg in cmd.get_arguments() {
                if numeric(arg) {
                    out.push((path.to_string(), arg.clone()));
                }
            }
            for sub in cmd.get_subcommands() {
                walk(sub, sub.get_name(), out);
            }
        }
        let mut out = Vec::new();
        walk(&install(crate::Cli::command()), "", &mut out);
        out
    }

    /// Parses `value` with `arg`'s value parser alone.
    fn parses(arg: &clap::Arg, value: &str) -> Result<(), String> {
        let flag = arg.get_long().unwrap().to_string();
        let long: &'static str = Box::leak(flag.clone().into_boxed_str());
        let single = clap::Arg::new("x").long(long).value_parser(arg.get_value_parser().clone());
        clap::Command::new("t")
            .arg(single)
            .try_get_matches_from(["t", &format!("--{flag}={value}")])
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    /// issue 33: every numeric flag of every subcommand has a range, its help
    /// shows it, its ends are accepted, and the values past them (up to
    /// u64::MAX and beyond, NaN, infinity) refused while parsing.
    #[test]
    fn every_numeric_flag_has_a_range_whose_ends_hold() {
        let flags = numeric_flags();
        assert!(flags.len() >= 40, "the walk found only {} numeric flags", flags.len());
        let mut missing = Vec::new();
        for (cmd, arg) in &flags {
            let flag = arg.get_long().unwrap();
            let Some(range) = range(cmd, flag) else {
                missing.push(format!("{cmd} --{flag}"));
                continue;
            };
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            assert!(help.contains(&format!("[range: {}]", range.text())), "{cmd} --{flag}: help {help:?}");
            let ok = |v: &str| assert!(parses(arg, v).is_ok(), "{cmd} --{flag} {v}: {:?}", parses(arg, v));
            let refused = |v: &str| {
                let e = parses(arg, v).expect_err(&format!("{cmd} --{flag} {v} is accepted"));
                assert!(e.contains(&format!("--{flag}")) && (e.contains("out of range") || e.contains("not a")), "{e}");
            };
            match range {
                Range::Count(c) => {
                    ok(&c.min.to_string());
                    ok(&c.max.to_string());
                    if c.min > 0 {
                        refused(&(c.min - 1).to_string());
                    }
                    refused(&(u128::from(c.max) + 1).to_string());
                    refused("18446744073709551616");
                    refused("-1");
                    refused("1e9");
                    if c.max < u64::MAX {
                        refused("18446744073709551615");
                    }
                }
                Range::Real(r) => {
                    let (lo, hi) = (r.min, r.max);
                    let below = lo - lo.abs().max(1.0) * 1e-6;
                    let above = hi + hi.abs().max(1.0) * 1e-6;
                    if r.min_included {
                        ok(&lo.to_string())
                    } else {
                        refused(&lo.to_string())
                    }
                    if r.max_included {
                        ok(&hi.to_string())
                    } else {
                        refused(&hi.to_string())
                    }
                    refused(&below.to_string());
                    refused(&above.to_string());
                    ok(&((lo + hi) / 2.0).to_string());
                    for v in ["NaN", "inf", "-inf", "1e308", "-1e308"] {
                        refused(v);
                    }
                }
            }
        }
        assert!(missing.is_empty(), "numeric flags without a range in limits.rs: {missing:?}");
    }

    /// The ranged parsers give the flags' own types: a whole command line still parses.
    #[test]
    fn ranged_command_lines_parse_into_the_arguments() {
        use clap::FromArgMatches;
        let parse = |args: &[&str]| {
            let m = install(crate::Cli::command()).try_get_matches_from(args).map_err(|e| e.to_string())?;
            crate::Cli::from_arg_matches(&m).map_err(|e| e.to_string())
        };
        let cli =
            parse(&["feint", "match", "--game", "sumo-ants", "--episodes", "7", "--seed", "18446744073709551615"]);
        let crate::Command::Match(m) = cli.unwrap().command else { panic!("a match") };
        assert_eq!((m.episodes, m.seed), (7, u64::MAX));
        let e = parse(&["feint", "match", "--game", "sumo-ants", "--episodes", "18446744073709551615"]).unwrap_err();
        assert!(e.contains("--episodes") && e.contains("out of range: 1 to 1000000"), "{e}");
        let e = parse(&["feint", "bench", "--train", "1125899906842625"]).unwrap_err();
        assert!(e.contains("--train") && e.contains("out of range"), "{e}");
        let e = parse(&["feint", "fidelity", "--alpha", "2"]).unwrap_err();
        assert!(e.contains("--alpha") && e.contains("out of range"), "{e}");
        let e = parse(&["feint", "analyze", "--out", "a", "--perplexity", "0.3"]).unwrap_err();
        assert!(e.contains("--perplexity") && e.contains("out of range"), "{e}");
    }
}
