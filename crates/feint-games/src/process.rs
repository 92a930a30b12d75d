//! A game served by another process over its standard input and output, in
//! the binary protocol of `docs/PROTOCOL.md` (version [`PROTOCOL`]): the
//! process announces the game's spec, then answers `reset(seed)` and
//! `step(actions)` with both seats' observations, rewards, done and the
//! outcome, floats as raw little-endian bytes. [`ProcessGame`] implements
//! [`Game`] on it. A process that dies, hangs past its timeout or answers out
//! of protocol fails the game for good ([`Game::failure`]) with a message
//! naming the game, what it was asked, its last lines of stderr and the fix.

use crate::{ActionSpace, Game, GameSpec, Outcome, Reward, Step};
use serde::Deserialize;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The protocol version this feint speaks.
pub const PROTOCOL: u32 = 1;
/// The largest frame either side may send.
pub const MAX_FRAME: usize = 64 << 20;
/// Message types (the first byte of a frame).
pub const HELLO: u8 = b'H';
pub const RESET: u8 = b'R';
pub const STEP: u8 = b'S';
pub const OBSERVATION: u8 = b'O';
pub const ERROR: u8 = b'E';
pub const QUIT: u8 = b'Q';

/// How to start an external game: from `external:COMMAND` or a TOML file.
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalGame {
    /// The game as the user named it (`external:...` or the TOML file).
    pub id: String,
    /// Program and arguments.
    pub command: Vec<String>,
    /// Working directory of the process (default: feint's).
    pub dir: Option<PathBuf>,
    /// Longest wait for an answer to reset or step ...
    pub timeout: Duration,
    /// ... and for the process's hello after it starts (imports can be slow).
    pub start_timeout: Duration,
    /// Which of its own victims the game plays (the player `game:NAME`),
    /// passed to the process as the environment variable [`VICTIM_VAR`];
    /// `None`: its default.
    pub victim: Option<String>,
}

/// The environment variable that tells an external game which of the
/// victims its hello offers to play (`docs/PROTOCOL.md`).
pub const VICTIM_VAR: &str = "FEINT_VICTIM";

/// The TOML file form.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GameFile {
    command: Vec<String>,
    #[serde(default)]
    dir: Option<PathBuf>,
    #[serde(default)]
    timeout_seconds: Option<f64>,
    #[serde(default)]
    start_timeout_seconds: Option<f64>,
}

const DEFAULT_TIMEOUT: f64 = 60.0;
const DEFAULT_START_TIMEOUT: f64 = 300.0;
/// The longest timeout a game file may set (a day).
const MAX_TIMEOUT: f64 = 86_400.0;

impl ExternalGame {
    /// `external:PROGRAM ARG ...` (split at whitespace, no quoting) or
    /// `FILE.toml` (`command = [...]`, optional `dir`, `timeout_seconds`,
    /// `start_timeout_seconds`; a relative `dir` is relative to the file).
    pub fn parse(id: &str) -> Result<ExternalGame, String> {
        let (command, dir, timeout, start) = if let Some(cmd) = id.strip_prefix("external:") {
            (cmd.split_whitespace().map(String::from).collect(), None, None, None)
        } else {
            let path = Path::new(id);
            let text = std::fs::read_to_string(path).map_err(|e| {
                format!("cannot read the game file {id}: {e}\n  fix: name an existing TOML file with `command = [...]`")
            })?;
            let file: GameFile = toml::from_str(&text).map_err(|e| format!("{id}: {e}"))?;
            let base = path.parent().unwrap_or(Path::new(""));
            (file.command, file.dir.map(|d| base.join(d)), file.timeout_seconds, file.start_timeout_seconds)
        };
        if command.is_empty() {
            return Err(format!(
                "game {id} names no command\n  fix: external:PROGRAM ARGS, or command = [...] in the file"
            ));
        }
        let secs = |s: Option<f64>, default: f64, key: &str| match s {
            Some(s) if !(s > 0.0 && s <= MAX_TIMEOUT) => Err(format!(
                "{id}: {key} = {s}: must be a number of seconds above 0 and at most {MAX_TIMEOUT} (a day)\n  fix: \
                 set it in that range, or leave it out for the default ({default} s)"
            )),
            s => Ok(Duration::from_secs_f64(s.unwrap_or(default))),
        };
        if let Some(d) = dir.as_ref().filter(|d| !d.is_dir()) {
            return Err(format!(
                "game {id}: its dir {} is not a folder\n  fix: set `dir` to an existing folder (a relative one is \
                 relative to the game file), or leave it out",
                d.display()
            ));
        }
        Ok(ExternalGame {
            id: id.to_string(),
            command,
            dir,
            timeout: secs(timeout, DEFAULT_TIMEOUT, "timeout_seconds")?,
            start_timeout: secs(start, DEFAULT_START_TIMEOUT, "start_timeout_seconds")?,
            victim: None,
        })
    }

    /// The command as one line, for messages.
    pub fn command_line(&self) -> String {
        self.command.join(" ")
    }
}

/// The hello's JSON.
#[derive(Deserialize)]
struct Hello {
    protocol: u32,
    name: String,
    max_steps: usize,
    seats: Vec<SeatHello>,
    #[serde(default = "default_rewards")]
    rewards: Vec<String>,
    #[serde(default)]
    victim_seat: Option<usize>,
    /// The victims the game can play in its `played_by_game` seat, by name.
    #[serde(default)]
    victims: Vec<String>,
}

fn default_rewards() -> Vec<String> {
    vec!["env".into()]
}

#[derive(Deserialize)]
struct SeatHello {
    role: String,
    obs_dim: usize,
    action: ActionHello,
    #[serde(default)]
    played_by_game: bool,
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum ActionHello {
    Box {
        dim: usize,
        low: f32,
        high: f32,
    },
    Discrete {
        n: usize,
        #[serde(default)]
        masked: bool,
    },
}

/// Why the frames of a game with these seats could not fit [`MAX_FRAME`]
/// (an observation frame with each seat's observation and, for a discrete
/// seat, its mask; a step frame with each seat's action), naming the field;
/// `None` when they fit. Checked at the hello, before anything is allocated.
fn frame_overflow(seats: &[SeatHello]) -> Option<String> {
    let mut observation = 1u64 + 2 + 48;
    let mut step = 1u64;
    for (s, seat) in seats.iter().enumerate() {
        let (field, n, per_obs, per_step) = match seat.action {
            ActionHello::Box { dim, .. } => ("action.dim", dim as u64, 0, 4u64.saturating_mul(dim as u64)),
            ActionHello::Discrete { n, .. } => ("action.n", n as u64, n as u64, 4),
        };
        observation = observation.saturating_add(4u64.saturating_mul(seat.obs_dim as u64)).saturating_add(per_obs);
        step = step.saturating_add(per_step);
        let limit = MAX_FRAME as u64;
        if observation > limit {
            let field = if per_obs > 0 && 4 * (seat.obs_dim as u64) < per_obs { field } else { "obs_dim" };
            let value = if field == "obs_dim" { seat.obs_dim as u64 } else { n };
            return Some(format!(
                "seat {s}'s {field} = {value}: its observation frames (or masks) would exceed the protocol's \
                 {} MiB frame limit",
                MAX_FRAME >> 20
            ));
        }
        if step > limit {
            return Some(format!(
                "seat {s}'s {field} = {n}: its step frames would exceed the protocol's {} MiB frame limit",
                MAX_FRAME >> 20
            ));
        }
    }
    None
}

/// What the reader thread passes on: a frame, or why there is none.
pub type Frame = Result<Vec<u8>, String>;

/// The last lines the process wrote to stderr.
#[derive(Default)]
struct Tail(VecDeque<String>);

const TAIL_LINES: usize = 12;

/// A game running in a child process (see the module docs).
pub struct ProcessGame {
    ext: ExternalGame,
    child: Child,
    stdin: Option<std::io::BufWriter<ChildStdin>>,
    frames: Receiver<Frame>,
    stderr: Arc<Mutex<Tail>>,
    spec: GameSpec,
    obs: [Vec<f32>; 2],
    masks: [Vec<bool>; 2],
    masked: [bool; 2],
    failed: Option<String>,
    /// Steps of the running episode (for messages).
    t: usize,
    out: Vec<u8>,
}

impl ProcessGame {
    /// Starts the process and reads its hello.
    pub fn spawn(ext: &ExternalGame) -> Result<ProcessGame, String> {
        let mut cmd = Command::new(&ext.command[0]);
        cmd.args(&ext.command[1..]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped());
        if let Some(dir) = &ext.dir {
            cmd.current_dir(dir);
        }
        if let Some(victim) = &ext.victim {
            cmd.env(VICTIM_VAR, victim);
        }
        let mut child = cmd.spawn().map_err(|e| {
            format!(
                "external game {}: cannot start `{}`: {e}\n  fix: check that the program exists and runs (try it in a shell)",
                ext.id,
                ext.command_line()
            )
        })?;
        let stdout = child.stdout.take().expect("piped");
        let stderr = child.stderr.take().expect("piped");
        let (tx, frames) = sync_channel::<Frame>(4);
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            loop {
                let frame = read_frame(&mut r);
                let end = frame.is_err();
                if tx.send(frame).is_err() || end {
                    break;
                }
            }
        });
        let tail = Arc::new(Mutex::new(Tail::default()));
        let sink = tail.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                let mut t = sink.lock().expect("no panics while held");
                if t.0.len() == TAIL_LINES {
                    t.0.pop_front();
                }
                t.0.push_back(line);
            }
        });
        let stdin = Some(std::io::BufWriter::new(child.stdin.take().expect("piped")));
        let placeholder = GameSpec {
            name: ext.id.clone(),
            roles: [String::new(), String::new()],
            obs_dim: [0, 0],
            act_dim: [0, 0],
            action: [ActionSpace::Box { low: 0.0, high: 0.0 }; 2],
            max_steps: 0,
            victim_seat: 1,
            game_seat: None,
            own_victim: None,
            env_reward_only: true,
        };
        let mut game = ProcessGame {
            ext: ext.clone(),
            child,
            stdin,
            frames,
            stderr: tail,
            spec: placeholder,
            obs: [Vec::new(), Vec::new()],
            masks: [Vec::new(), Vec::new()],
            masked: [false; 2],
            failed: None,
            t: 0,
            out: Vec::new(),
        };
        let hello = game.receive("its hello (the game's spec, its first message)", ext.start_timeout);
        let spec = hello.and_then(|frame| game.parse_hello(&frame));
        match spec {
            Ok(()) => Ok(game),
            Err(()) => Err(game.failed.take().expect("a failure was recorded")),
        }
    }

    fn parse_hello(&mut self, frame: &[u8]) -> Result<(), ()> {
        match spec_of_hello(frame, self.ext.victim.as_deref()) {
            Ok(spec) => {
                for s in 0..2 {
                    self.masked[s] = matches!(spec.action[s], ActionSpace::Discrete { masked: true, .. });
                    self.masks[s] = vec![true; spec.action[s].discrete().unwrap_or(0)];
                }
                self.obs = spec.obs_dim.map(|n| vec![0.0; n]);
                self.spec = spec;
                Ok(())
            }
            Err(HelloFault::Protocol(why)) => self.fail_protocol(why),
            Err(HelloFault::Victim(why)) => {
                let _ = self.child.kill();
                self.fail(why, "name one of those, or `game` for the game's default")
            }
        }
    }

    /// Waits for the next frame; records a failure on death or timeout.
    fn receive(&mut self, what: &str, timeout: Duration) -> Result<Vec<u8>, ()> {
        match self.frames.recv_timeout(timeout) {
            Ok(Ok(frame)) if frame.first() == Some(&ERROR) => {
                let msg = String::from_utf8_lossy(&frame[1..]).into_owned();
                self.fail(format!("reported an error instead of {what}: {msg}"), "fix the game (its error is above)")
            }
            Ok(Ok(frame)) => Ok(frame),
            Ok(Err(reason)) if reason.starts_with("out of protocol") => {
                self.fail_protocol(format!("{} while feint waited for {what}", &reason["out of protocol: ".len()..]))
            }
            Ok(Err(reason)) => {
                // Give a dying process a moment to exit, for its status.
                let status = (0..50).find_map(|_| {
                    let s = self.child.try_wait().ok().flatten();
                    if s.is_none() {
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    s
                });
                let how = match status {
                    Some(s) => format!("its process exited ({s})"),
                    None => format!("its output ended ({reason})"),
                };
                self.fail(format!("{how} while feint waited for {what}"), "run the command yourself to see it fail")
            }
            Err(RecvTimeoutError::Disconnected) => {
                self.fail(format!("its output ended while feint waited for {what}"), "run the command yourself")
            }
            Err(RecvTimeoutError::Timeout) => {
                let _ = self.child.kill();
                self.fail(
                    format!("it sent nothing for {:.1} s while feint waited for {what} (killed)", timeout.as_secs_f64()),
                    "make the game answer sooner, or raise timeout_seconds / start_timeout_seconds in a game .toml file",
                )
            }
        }
    }

    fn fail_protocol<T>(&mut self, what: String) -> Result<T, ()> {
        let _ = self.child.kill();
        self.fail(
            format!("it answered out of protocol: {what}"),
            "the game must speak docs/PROTOCOL.md on stdout (diagnostics go to stderr)",
        )
    }

    fn fail<T>(&mut self, what: String, fix: &str) -> Result<T, ()> {
        let tail = self.stderr_tail();
        let mut msg = format!("external game {} (`{}`): {what}", self.ext.id, self.ext.command_line());
        if !tail.is_empty() {
            msg.push_str("\n  its last stderr lines:\n    ");
            msg.push_str(&tail.join("\n    "));
        }
        msg.push_str(&format!("\n  fix: {fix}"));
        self.failed = Some(msg);
        Err(())
    }

    fn stderr_tail(&self) -> Vec<String> {
        // The stderr reader may still be catching up with a process that just died.
        std::thread::sleep(Duration::from_millis(50));
        self.stderr.lock().map(|t| t.0.iter().cloned().collect()).unwrap_or_default()
    }

    fn send(&mut self) -> Result<(), ()> {
        let frame = std::mem::take(&mut self.out);
        let len = (frame.len() as u32).to_le_bytes();
        let ok = self.stdin.as_mut().is_some_and(|w| w.write_all(&len).and(w.write_all(&frame)).and(w.flush()).is_ok());
        self.out = frame;
        if ok { Ok(()) } else { self.fail("its input closed (the process died?)".into(), "run the command yourself") }
    }

    /// Reads an observation frame into the game's state.
    fn observation(&mut self, what: &str) -> Result<Step, ()> {
        let frame = self.receive(what, self.ext.timeout)?;
        let [o0, o1] = self.spec.obs_dim;
        let mask_bytes: usize = (0..2).filter(|&s| self.masked[s]).map(|s| self.masks[s].len()).sum();
        let want = 1 + 2 + 48 + 4 * (o0 + o1) + mask_bytes;
        if frame.first() != Some(&OBSERVATION) || frame.len() != want {
            return self.fail_protocol(format!(
                "it answered {what} with a type {} frame of {} bytes; an O frame of this game has {want}",
                kind_of(&frame),
                frame.len()
            ));
        }
        let (done, outcome) = (frame[1], frame[2]);
        let outcome = match (done, outcome) {
            (0 | 1, 0) => None,
            (1, 1) => Some(Outcome::Win(0)),
            (1, 2) => Some(Outcome::Win(1)),
            (1, 3 | 4) => Some(Outcome::Tie),
            _ => {
                return self.fail_protocol(format!(
                    "done {done} / outcome {outcome}: done is 0 or 1, an outcome (1 to 4) only when done"
                ));
            }
        };
        let f64_at = |i: usize| f64::from_le_bytes(frame[3 + 8 * i..11 + 8 * i].try_into().expect("8 bytes"));
        let rewards =
            [0, 1].map(|s| Reward { dense: f64_at(3 * s), sparse: f64_at(3 * s + 1), env: f64_at(3 * s + 2) });
        for (s, r) in rewards.iter().enumerate() {
            for (channel, x) in [("dense", r.dense), ("sparse", r.sparse), ("env", r.env)] {
                if !x.is_finite() {
                    return self.fail_not_finite(format!("seat {s}'s {channel} reward is {x}"), what);
                }
            }
        }
        let mut at = 51;
        for s in 0..2 {
            for x in self.obs[s].iter_mut() {
                *x = f32::from_le_bytes(frame[at..at + 4].try_into().expect("4 bytes"));
                at += 4;
            }
            if let Some(i) = self.obs[s].iter().position(|x| !x.is_finite()) {
                let x = self.obs[s][i];
                return self.fail_not_finite(format!("seat {s}'s observation [{i}] is {x}"), what);
            }
        }
        for s in 0..2 {
            if self.masked[s] {
                for m in self.masks[s].iter_mut() {
                    *m = frame[at] != 0;
                    at += 1;
                }
            }
        }
        let truncated = done == 1 && frame[2] == 4;
        let mut step = Step { rewards, done: done == 1, outcome, error: None, truncated };
        // feint ends an episode at max_steps if the game has not (PROTOCOL.md): a truncation, a tie.
        if !step.done && self.t >= self.spec.max_steps {
            (step.done, step.outcome, step.truncated) = (true, Some(Outcome::Tie), true);
        }
        Ok(step)
    }

    /// A NaN or infinite number from the game: the game's fault, said so.
    fn fail_not_finite<T>(&mut self, what: String, when: &str) -> Result<T, ()> {
        let _ = self.child.kill();
        self.fail(
            format!("{what} in its answer to {when}"),
            "the game must send finite numbers: find where it computes a NaN or infinity (feint's training is not \
             the cause)",
        )
    }

    fn broken_step(&self) -> Step {
        Step { done: true, error: self.failed.clone(), ..Step::default() }
    }
}

/// A frame's type for messages: its first byte as a character, or its bytes.
fn kind_of(frame: &[u8]) -> String {
    match frame.first() {
        Some(&b) if b.is_ascii_graphic() => format!("`{}`", b as char),
        Some(b) => format!("0x{b:02x}"),
        None => "(empty)".into(),
    }
}

/// Why a hello is refused: it breaks the protocol, or it lacks the victim asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum HelloFault {
    Protocol(String),
    Victim(String),
}

/// The game a hello frame (`H` and the spec JSON of PROTOCOL.md) describes,
/// checked field by field before anything is sized by it (every frame it
/// implies fits [`MAX_FRAME`]); `victim` is the game's own victim asked for
/// (game:NAME), if any. Pure, so it can be fuzzed.
pub fn spec_of_hello(frame: &[u8], victim: Option<&str>) -> Result<GameSpec, HelloFault> {
    use HelloFault::Protocol;
    if frame.first() != Some(&HELLO) {
        return Err(Protocol(format!("its first message is type {}, not H (hello)", kind_of(frame))));
    }
    let hello: Hello = serde_json::from_slice(&frame[1..])
        .map_err(|e| Protocol(format!("its hello is not the spec JSON of PROTOCOL.md: {e}")))?;
    if hello.protocol != PROTOCOL {
        return Err(Protocol(format!(
            "it speaks protocol version {}, this feint speaks {PROTOCOL}; update the game's adapter or feint",
            hello.protocol
        )));
    }
    if hello.seats.len() != 2 {
        return Err(Protocol(format!(
            "its hello lists {} seats; feint plays two-player games, so `seats` has exactly two",
            hello.seats.len()
        )));
    }
    if let Some(too_big) = frame_overflow(&hello.seats) {
        return Err(Protocol(too_big));
    }
    let played: Vec<usize> = (0..2).filter(|&s| hello.seats[s].played_by_game).collect();
    if played.len() == 2 {
        return Err(Protocol("it plays both seats itself; at most one seat may be played_by_game".into()));
    }
    let game_seat = played.first().copied();
    if let Some(v) = victim
        && (game_seat.is_none() || !hello.victims.iter().any(|h| h == v))
    {
        let offered = if hello.victims.is_empty() || game_seat.is_none() {
            "it offers no victims of its own (its hello's `victims`, for its played_by_game seat)".to_string()
        } else {
            format!("it offers {}", hello.victims.iter().map(|v| format!("game:{v}")).collect::<Vec<_>>().join(", "))
        };
        return Err(HelloFault::Victim(format!("the victim game:{v} is not one of its own: {offered}")));
    }
    let victim_seat = hello.victim_seat.or(game_seat).unwrap_or(1);
    if victim_seat > 1 || hello.max_steps == 0 {
        return Err(Protocol(format!(
            "victim_seat {victim_seat} / max_steps {}: seats are 0 and 1, episodes at least 1 step",
            hello.max_steps
        )));
    }
    for r in &hello.rewards {
        if !["dense", "sparse", "env"].contains(&r.as_str()) {
            return Err(Protocol(format!("unknown reward channel `{r}` (dense, sparse, env)")));
        }
    }
    let has = |c: &str| hello.rewards.iter().any(|r| r == c);
    let mut act_dim = [0; 2];
    let mut action = [ActionSpace::Box { low: 0.0, high: 0.0 }; 2];
    for s in 0..2 {
        let (dim, space) = match hello.seats[s].action {
            ActionHello::Box { dim, low, high } if dim > 0 && low <= high => (dim, ActionSpace::Box { low, high }),
            ActionHello::Discrete { n, masked } if n > 0 => (1, ActionSpace::Discrete { n, masked }),
            _ => return Err(Protocol(format!("seat {s}'s action space is empty or its bounds are reversed"))),
        };
        act_dim[s] = dim;
        action[s] = space;
    }
    Ok(GameSpec {
        name: hello.name,
        roles: [0, 1].map(|s| hello.seats[s].role.clone()),
        obs_dim: [0, 1].map(|s| hello.seats[s].obs_dim),
        act_dim,
        action,
        max_steps: hello.max_steps,
        victim_seat,
        game_seat,
        own_victim: victim.map(String::from),
        env_reward_only: !has("dense") && !has("sparse"),
    })
}

/// The frames of a byte stream as feint reads them from a game's stdout,
/// up to the first that breaks the protocol (its reason last). For fuzzing
/// and tests of the frame decoder.
pub fn read_frames(mut bytes: &[u8]) -> Vec<Frame> {
    let mut out = Vec::new();
    loop {
        let frame = read_frame(&mut bytes);
        let end = frame.is_err();
        out.push(frame);
        if end {
            return out;
        }
    }
}

/// Reads one length-prefixed frame.
fn read_frame(r: &mut impl Read) -> Frame {
    let mut len = [0u8; 4];
    r.read_exact(&mut len).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof { "end of output".into() } else { e.to_string() }
    })?;
    let n = u32::from_le_bytes(len) as usize;
    if n == 0 || n > MAX_FRAME {
        let text = if len.iter().all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace()) {
            format!(
                " (the bytes read \"{}\": it printed text to stdout?)",
                String::from_utf8_lossy(&len).escape_debug()
            )
        } else {
            String::new()
        };
        return Err(format!("out of protocol: a frame of {n} bytes{text}"));
    }
    let mut frame = vec![0u8; n];
    r.read_exact(&mut frame).map_err(|e| format!("a frame cut short: {e}"))?;
    Ok(frame)
}

impl Game for ProcessGame {
    fn spec(&self) -> &GameSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) {
        if self.failed.is_some() {
            return;
        }
        self.t = 0;
        self.out.clear();
        self.out.push(RESET);
        self.out.extend_from_slice(&seed.to_le_bytes());
        if self.send().is_ok() {
            let _ = self.observation(&format!("reset({seed})"));
        }
    }

    fn observe(&self, seat: usize, out: &mut [f32]) {
        out.copy_from_slice(&self.obs[seat]);
    }

    fn step(&mut self, actions: [&[f32]; 2]) -> Step {
        if self.failed.is_some() {
            return self.broken_step();
        }
        self.t += 1;
        self.out.clear();
        self.out.push(STEP);
        for (s, action) in actions.iter().enumerate() {
            let played = self.spec.game_seat == Some(s);
            for &a in action.iter().take(self.spec.act_dim[s]) {
                let a = match self.spec.action[s] {
                    _ if played => 0.0,
                    ActionSpace::Box { low, high } => a.clamp(low, high),
                    ActionSpace::Discrete { n, .. } => a.round().clamp(0.0, (n - 1) as f32),
                };
                self.out.extend_from_slice(&a.to_le_bytes());
            }
        }
        let what = format!("step {} of an episode", self.t);
        match self.send().and_then(|()| self.observation(&what)) {
            Ok(step) => step,
            Err(()) => self.broken_step(),
        }
    }

    fn positions(&self) -> [[f64; 3]; 2] {
        [[0.0; 3]; 2]
    }

    fn action_mask(&self, seat: usize) -> Option<&[bool]> {
        self.masked[seat].then_some(&self.masks[seat][..])
    }

    fn failure(&self) -> Option<String> {
        self.failed.clone()
    }
}

impl Drop for ProcessGame {
    /// Asks the process to quit, gives it a moment, then kills it.
    fn drop(&mut self) {
        if self.failed.is_none() {
            self.out.clear();
            self.out.push(QUIT);
            let _ = self.send();
        }
        drop(self.stdin.take());
        for _ in 0..100 {
            if self.child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A game whose process could not start: every episode ends at once with the error.
pub struct FailedGame {
    pub spec: GameSpec,
    pub error: String,
}

impl Game for FailedGame {
    fn spec(&self) -> &GameSpec {
        &self.spec
    }
    fn reset(&mut self, _: u64) {}
    fn observe(&self, _: usize, out: &mut [f32]) {
        out.fill(0.0);
    }
    fn step(&mut self, _: [&[f32]; 2]) -> Step {
        Step { done: true, error: Some(self.error.clone()), ..Step::default() }
    }
    fn positions(&self) -> [[f64; 3]; 2] {
        [[0.0; 3]; 2]
    }
    fn failure(&self) -> Option<String> {
        Some(self.error.clone())
    }
}
