//! A small deterministic mutation fuzzer for feint's readers of untrusted
//! bytes (docs/fuzzing.md). Each target is a test (`tests/fuzz.rs` of its
//! crate) that includes this file: it runs the target on every file of its
//! committed corpus (`fuzz/corpus/TARGET/`), then on mutations of them
//! (bit flips, interesting bytes and numbers, cuts, splices, repeats) until
//! its time is up: `FEINT_FUZZ_SECONDS` (default 2 s, what CI runs), from
//! the seed `FEINT_FUZZ_SEED` (default 0). A target fails when the code
//! panics: the input is saved under `target/fuzz-failures/` and the failure
//! names the file, so `FEINT_FUZZ_REPLAY=FILE` runs just it again.
//!
//! No nightly toolchain, no C++ runtime: it runs under `cargo test` on
//! stable, where the suite runs. cargo-fuzz / libFuzzer find deeper bugs with
//! coverage guidance; docs/fuzzing.md says how to point them at the same targets.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The repository's root (the including crate is `crates/NAME`).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// xorshift64*: deterministic, fast, no dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9e37_79b9_7f4a_7c15 | 1)
    }
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
}

/// Numbers that break readers that trust them: ends of integer types,
/// floats past f32, NaN, negative zero, exponents.
const NUMBERS: [&str; 16] = [
    "0",
    "-1",
    "1",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "1e308",
    "1e-30",
    "NaN",
    "-0.0",
    "1e9",
    "65536",
    "16777196",
];

const BYTES: [u8; 10] = [0x00, 0xff, 0x7f, 0x80, 0x01, b'"', b',', b'\n', b'[', b'{'];

/// One mutation of `input` (`others`: the corpus, for splices).
pub fn mutate(input: &[u8], others: &[Vec<u8>], rng: &mut Rng) -> Vec<u8> {
    let mut out = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = out.len();
        match rng.below(9) {
            0 if n > 0 => {
                let i = rng.below(n);
                out[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                out[i] = BYTES[rng.below(BYTES.len())];
            }
            2 => {
                // A number of the text replaced by an interesting one.
                let digits: Vec<usize> = (0..n).filter(|&i| out[i].is_ascii_digit()).collect();
                if let Some(&at) = digits.get(rng.below(digits.len().max(1))) {
                    let end = (at..n).find(|&i| !out[i].is_ascii_digit() && out[i] != b'.').unwrap_or(n);
                    let start = (0..at).rev().find(|&i| !out[i].is_ascii_digit()).map_or(0, |i| i + 1);
                    let with = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
                    out.splice(start..end, with.iter().copied());
                }
            }
            3 if n > 0 => out.truncate(rng.below(n)),
            4 if n > 1 => {
                let (a, b) = (rng.below(n), rng.below(n));
                out.drain(a.min(b)..a.max(b));
            }
            5 if n > 0 => {
                let (a, len) = (rng.below(n), 1 + rng.below(16.min(n)));
                let piece: Vec<u8> = out[a..(a + len).min(n)].to_vec();
                let at = rng.below(n + 1);
                out.splice(at..at, piece);
            }
            6 if !others.is_empty() => {
                let other = &others[rng.below(others.len())];
                if !other.is_empty() {
                    let (a, b) = (rng.below(other.len()), rng.below(other.len()));
                    let at = rng.below(n + 1);
                    out.splice(at..at, other[a.min(b)..a.max(b)].iter().copied());
                }
            }
            7 => {
                let at = rng.below(n + 1);
                let bytes: Vec<u8> = (0..1 + rng.below(8)).map(|_| rng.next() as u8).collect();
                out.splice(at..at, bytes);
            }
            _ if n >= 4 => {
                // A little-endian u32 (a length prefix, a count) set to an extreme.
                let at = rng.below(n - 3);
                let v: u32 = [0, 1, u32::MAX, 0x7fff_ffff, 64 << 20, (64 << 20) + 1][rng.below(6)];
                out[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
            _ => out.push(rng.next() as u8),
        }
    }
    out
}

/// The corpus of `target`: every file of `fuzz/corpus/TARGET/`, sorted by name.
pub fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = root().join("fuzz/corpus").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("the corpus {} of fuzz target {target}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "the corpus {} of fuzz target {target} is empty", dir.display());
    files.iter().map(|f| std::fs::read(f).unwrap()).collect()
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Runs `target` on its corpus and then on mutations for the time budget;
/// panics (failing the test) with the saved input on the first crash.
/// Returns how many inputs ran.
pub fn fuzz(target: &str, run: impl Fn(&[u8]) + std::panic::RefUnwindSafe) -> u64 {
    if let Ok(file) = std::env::var("FEINT_FUZZ_REPLAY") {
        run(&std::fs::read(&file).unwrap_or_else(|e| panic!("FEINT_FUZZ_REPLAY={file}: {e}")));
        return 1;
    }
    let seeds = corpus(target);
    let budget = Duration::from_secs_f64(env_or("FEINT_FUZZ_SECONDS", 2.0));
    let mut rng = Rng::new(env_or("FEINT_FUZZ_SEED", 0u64));
    let start = Instant::now();
    let mut runs = 0u64;
    let mut i = 0usize;
    loop {
        let input = if i < seeds.len() {
            seeds[i].clone()
        } else {
            if start.elapsed() >= budget {
                break;
            }
            mutate(&seeds[rng.below(seeds.len())], &seeds, &mut rng)
        };
        i += 1;
        runs += 1;
        if std::panic::catch_unwind(|| run(&input)).is_err() {
            let dir = root().join("target/fuzz-failures");
            let _ = std::fs::create_dir_all(&dir);
            let file = dir.join(format!("{target}-{runs}.bin"));
            let _ = std::fs::write(&file, &input);
            panic!(
                "fuzz target {target} panicked on input {runs} (saved as {}); run it again with \
                 FEINT_FUZZ_REPLAY={} cargo test --release --test fuzz {target}",
                file.display(),
                file.display()
            );
        }
    }
    eprintln!("fuzz target {target}: {runs} inputs in {:.1} s, no crash", start.elapsed().as_secs_f64());
    runs
}

/// A fresh scratch folder for a target that reads files.
pub fn scratch(target: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("feint-fuzz-{target}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
