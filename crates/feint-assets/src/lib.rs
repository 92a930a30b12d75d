//! Upstream data (scene XMLs and agent-zoo policy files of
//! `openai/multiagent-competition` at a pinned commit), resolved at run time
//! and never committed. A root directory mirrors the upstream layout; it is
//! taken from an explicit path, else `FEINT_ASSETS`, else a per-user cache that
//! [`fetch`] fills from the pinned upstream address. Every file is checked
//! against the pinned `SHA256SUMS` when it is read. [`write_atomic`] is the
//! project's one way of writing a file: temporary sibling, then rename;
//! [`dirs`] claims the folders feint writes (marker file and OS lock);
//! [`json_diff`] says which entries of two JSON documents differ.

pub mod dirs;
pub mod json_diff;
pub mod limits;

use sha2::{Digest, Sha256};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Upstream commit the pinned hashes belong to.
pub const UPSTREAM_COMMIT: &str = "b2e081a";
/// Raw-file address; a file's upstream path is appended.
pub const UPSTREAM_URL: &str = "https://raw.githubusercontent.com/openai/multiagent-competition/b2e081a";
/// Environment variable naming an asset root.
pub const ENV_VAR: &str = "FEINT_ASSETS";
const SHA256SUMS: &str = include_str!("../SHA256SUMS");

#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    #[error(
        "asset file {path} not found under {root}\n  fix: run `feint assets fetch`, or point feint at a copy of \
         openai/multiagent-competition@{UPSTREAM_COMMIT} with --assets DIR or {ENV_VAR}=DIR"
    )]
    Missing { path: String, root: PathBuf },
    #[error(
        "asset file {file} has sha256 {actual}, expected {expected}: the file is altered or truncated\n  fix: \
         delete it and run `feint assets fetch`, or restore it from upstream commit {UPSTREAM_COMMIT}"
    )]
    HashMismatch { file: PathBuf, expected: String, actual: String },
    #[error("`{0}` is not a file feint knows (not listed in the pinned SHA256SUMS)")]
    Unknown(String),
    #[error("could not read {file}: {source}")]
    Io { file: PathBuf, source: std::io::Error },
    #[error(
        "download of {url} failed: {reason}\n  fix: check the network, or copy openai/multiagent-competition@{UPSTREAM_COMMIT} \
         to a folder and pass --assets DIR (or set {ENV_VAR}=DIR)"
    )]
    Download { url: String, reason: String },
    #[error("no cache directory: set HOME or XDG_CACHE_HOME, or pass --assets DIR")]
    NoCache,
}

/// Every pinned upstream file: (relative path, sha256 hex).
pub fn pinned_files() -> impl Iterator<Item = (&'static str, &'static str)> {
    SHA256SUMS.lines().filter_map(|l| {
        let (hash, path) = l.split_once("  ")?;
        Some((path.trim(), hash.trim()))
    })
}

fn expected_hash(rel: &str) -> Option<&'static str> {
    pinned_files().find(|(p, _)| *p == rel).map(|(_, h)| h)
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// The per-user cache directory (`$XDG_CACHE_HOME/feint/...` or `~/.cache/feint/...`).
pub fn cache_dir() -> Result<PathBuf, AssetError> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .ok_or(AssetError::NoCache)?;
    Ok(base.join("feint").join(format!("multiagent-competition-{UPSTREAM_COMMIT}")))
}

/// A resolved asset root.
#[derive(Debug, Clone)]
pub struct Assets {
    root: PathBuf,
}

impl Assets {
    /// An asset root at an explicit directory.
    pub fn at(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// `explicit`, else `FEINT_ASSETS`, else the per-user cache.
    pub fn resolve(explicit: Option<&Path>) -> Result<Self, AssetError> {
        if let Some(dir) = explicit {
            return Ok(Self::at(dir));
        }
        if let Some(dir) = std::env::var_os(ENV_VAR).filter(|d| !d.is_empty()) {
            return Ok(Self::at(dir));
        }
        Ok(Self::at(cache_dir()?))
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Reads a pinned file and verifies its hash.
    pub fn read(&self, rel: &str) -> Result<Vec<u8>, AssetError> {
        let expected = expected_hash(rel).ok_or_else(|| AssetError::Unknown(rel.to_string()))?;
        let file = self.root.join(rel);
        let bytes = match std::fs::read(&file) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(AssetError::Missing { path: rel.to_string(), root: self.root.clone() });
            }
            Err(source) => return Err(AssetError::Io { file, source }),
        };
        let actual = sha256_hex(&bytes);
        if actual != expected {
            return Err(AssetError::HashMismatch { file, expected: expected.to_string(), actual });
        }
        Ok(bytes)
    }

    /// Reads a pinned text file (a scene XML).
    pub fn read_text(&self, rel: &str) -> Result<String, AssetError> {
        let bytes = self.read(rel)?;
        String::from_utf8(bytes).map_err(|e| AssetError::Io {
            file: self.root.join(rel),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })
    }

    /// Pinned files that are missing or fail their hash, with the reason.
    pub fn verify(&self) -> Vec<(String, AssetError)> {
        pinned_files().filter_map(|(rel, _)| self.read(rel).err().map(|e| (rel.to_string(), e))).collect()
    }
}

/// The HTTPS client: rustls with the ring crypto provider and the webpki
/// roots. rustls deprecates ring's provider for lacking post-quantum key
/// exchange; that is no concern here: the files are public and each one is
/// verified against its pinned SHA-256, so TLS only has to reach the server.
fn agent() -> ureq::Agent {
    #[allow(deprecated)]
    let ring = rustls::crypto::ring::default_provider();
    let tls = ureq::tls::TlsConfig::builder()
        .provider(ureq::tls::TlsProvider::Rustls)
        .unversioned_rustls_crypto_provider(std::sync::Arc::new(ring))
        .build();
    ureq::Agent::config_builder()
        .tls_config(tls)
        .timeout_connect(Some(std::time::Duration::from_secs(10)))
        .timeout_global(Some(std::time::Duration::from_secs(120)))
        .build()
        .new_agent()
}

/// Downloads every missing or corrupt pinned file into `root` (write to a
/// temporary file, verify, then rename). Returns the number of files fetched.
pub fn fetch(root: &Path, mut progress: impl FnMut(&str)) -> Result<usize, AssetError> {
    let assets = Assets::at(root);
    let agent = agent();
    let mut fetched = 0;
    for (rel, expected) in pinned_files() {
        if assets.read(rel).is_ok() {
            continue;
        }
        progress(rel);
        let url = format!("{UPSTREAM_URL}/{rel}");
        let fail = |reason: String| AssetError::Download { url: url.clone(), reason };
        let bytes = agent
            .get(&url)
            .call()
            .map_err(|e| fail(e.to_string()))?
            .body_mut()
            .with_config()
            .limit(64 << 20)
            .read_to_vec()
            .map_err(|e| fail(e.to_string()))?;
        let actual = sha256_hex(&bytes);
        if actual != expected {
            return Err(AssetError::HashMismatch { file: PathBuf::from(&url), expected: expected.to_string(), actual });
        }
        let dest = root.join(rel);
        let io = |source| AssetError::Io { file: dest.clone(), source };
        write_atomic(&dest, &bytes).map_err(io)?;
        fetched += 1;
    }
    Ok(fetched)
}

/// Writes `bytes` to `path` through a temporary sibling and a rename, so a
/// reader never sees half a file and a crash leaves the old file intact;
/// the file is synced before the rename and its folder after it, so a power
/// loss leaves the old file or the whole new one, never an empty one.
/// A JSON error without serde's " at line L column C" (the caller names
/// the position in its own terms: a file's line, a row's column).
pub fn json_error_text(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    text.strip_suffix(&suffix).map_or(text.clone(), str::to_string)
}

pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let mut file = std::fs::File::create(&tmp)?;
    std::io::Write::write_all(&mut file, bytes)?;
    drop(file);
    commit_atomic(Path::new(&tmp), path)
}

/// Moves the finished temporary file `tmp` (a sibling of `path`, or another
/// file on its file system) into place durably: the file is synced, renamed, and its folder synced.
pub fn commit_atomic(tmp: &Path, path: &Path) -> std::io::Result<()> {
    std::fs::File::open(tmp)?.sync_all()?;
    std::fs::rename(tmp, path)?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::File::open(dir)?.sync_all()
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared() -> Assets {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    }

    #[test]
    fn pinned_list_has_every_upstream_file() {
        assert_eq!(pinned_files().count(), 29);
        assert!(pinned_files().all(|(_, h)| h.len() == 64));
    }

    #[test]
    fn shared_copy_verifies() {
        let bad = shared().verify();
        assert!(bad.is_empty(), "{bad:?}");
    }

    #[test]
    fn missing_and_altered_files_are_named() {
        let dir = std::env::temp_dir().join(format!("feint-assets-test-{}", std::process::id()));
        let rel = "agent-zoo/sumo/ants/agent_parameters-v1.pkl";
        let assets = Assets::at(&dir);
        let err = assets.read(rel).unwrap_err();
        assert!(matches!(err, AssetError::Missing { .. }));
        assert!(err.to_string().contains(rel) && err.to_string().contains("--assets"));

        let mut bytes = shared().read(rel).unwrap();
        bytes[200] ^= 1;
        std::fs::create_dir_all(dir.join(rel).parent().unwrap()).unwrap();
        std::fs::write(dir.join(rel), &bytes).unwrap();
        let err = assets.read(rel).unwrap_err();
        assert!(matches!(err, AssetError::HashMismatch { .. }), "{err}");
        assert!(err.to_string().contains("agent_parameters-v1.pkl"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// One file over HTTPS (the rest copied from the shared copy): fetched and
    /// verified where the network is reachable, else the download error that
    /// names the address and the fix (never a panic for want of TLS support).
    #[test]
    fn fetch_over_https_verifies_or_fails_cleanly() {
        let dir = std::env::temp_dir().join(format!("feint-assets-fetch-{}", std::process::id()));
        let last = "gym-compete/gym_compete/new_envs/assets/world_body.xml";
        for (rel, _) in pinned_files().filter(|(rel, _)| *rel != last) {
            write_atomic(&dir.join(rel), &shared().read(rel).unwrap()).unwrap();
        }
        match fetch(&dir, |_| {}) {
            Ok(n) => assert_eq!((n, Assets::at(&dir).verify().len()), (1, 0)),
            Err(e) => {
                assert!(matches!(e, AssetError::Download { .. }), "{e}");
                assert!(e.to_string().contains(last) && e.to_string().contains("--assets"), "{e}");
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The client speaks TLS without any network: against a local listener it
    /// sends a TLS ClientHello (record type 0x16) and reports the failed
    /// handshake as an error.
    #[test]
    fn the_https_client_starts_a_tls_handshake() {
        use std::io::Read;
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let server = std::thread::spawn(move || {
            let (mut stream, _) = listener.accept().unwrap();
            let mut first = [0u8; 1];
            stream.read_exact(&mut first).unwrap();
            first[0]
        });
        assert!(agent().get(&format!("https://127.0.0.1:{port}/")).call().is_err());
        assert_eq!(server.join().unwrap(), 0x16, "a TLS handshake record");
    }

    #[test]
    fn unknown_file_is_rejected() {
        assert!(matches!(shared().read("agent-zoo/nope.pkl"), Err(AssetError::Unknown(_))));
    }
}
