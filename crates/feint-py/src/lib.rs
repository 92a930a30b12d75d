//! `feint._feint`, the compiled half of the Python package `feint`
//! (`python/feint`, built by maturin as one abi3 wheel): the built-in games
//! with feint's players in their seats, stepped in Rust. [`envs::Envs`] is
//! the one engine under the three Python views — `feint.make` (one game, one
//! seat played from Python), `feint.make_vec` (many games on Rust threads)
//! and `feint.parallel_env` (both seats from Python) — and plays every
//! episode through `feint_rollout::Episode`, the engine of `feint match`, so
//! the same seeds and players give the same games. [`player::Player`] is
//! one feint player (`zoo:1`, `run:DIR`, ...) acting on observations Python
//! hands it; [`render`] draws a game with `feint-render`. Arrays cross the
//! boundary as little-endian bytes, which the Python side views with numpy.
//! Every bad input is a `ValueError` with feint's message and nothing panics
//! on one; a closed environment is a `RuntimeError`.

mod envs;
mod player;
mod render;

use feint_assets::Assets;
use feint_games::{GameId, GameKind, GameSpec};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A bad argument: Python's `ValueError` with feint's message.
fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(for_python(e.to_string()))
}

/// Something that went wrong while running (assets, rendering, a closed env).
fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(for_python(e.to_string()))
}

/// feint's messages are written for the CLI; the `fix:` lines that name one
/// of its flags name the Python argument instead (`feint assets fetch`
/// stays: the package installs the `feint` command).
fn for_python(mut message: String) -> String {
    for (flag, argument) in [
        ("--assets DIR", "assets=DIR"),
        ("the --out directory of a `feint attack` run", "the folder of a `feint attack --out DIR` run"),
    ] {
        message = message.replace(flag, argument);
    }
    // A run trained for another seat or game: "play it as --agentS with --game G".
    const AS: &str = "play it as --agent";
    const GAME: &str = " with --game ";
    if let Some(start) = message.find(AS) {
        let rest = &message[start + AS.len()..];
        if let Some((seat, after)) = rest.split_once(GAME) {
            let game: String = after.chars().take_while(|c| !c.is_whitespace() && *c != ',').collect();
            let end = start + AS.len() + seat.len() + GAME.len() + game.len();
            let fix = format!("play it in seat={seat} of game=\"{game}\"");
            message.replace_range(start..end, &fix);
        }
    }
    message
}

/// The asset root: `assets`, else `FEINT_ASSETS`, else the cache.
fn assets(dir: Option<PathBuf>) -> PyResult<Assets> {
    Assets::resolve(dir.as_deref()).map_err(runtime_error)
}

/// A built-in game by name; external games are the CLI's (they are served
/// from another process, which Python code can drive directly).
fn builtin(game: &str) -> PyResult<GameKind> {
    match game.parse::<GameId>().map_err(value_error)? {
        GameId::Builtin(kind) => Ok(kind),
        GameId::External(id) => Err(value_error(format!(
            "the Python package plays the built-in games, not the external game {id}\n  fix: use one of: {}",
            GameKind::ALL.map(GameKind::name).join(", ")
        ))),
    }
}

/// A seat number, checked.
fn seat(seat: usize, spec: &GameSpec) -> PyResult<usize> {
    if seat > 1 {
        return Err(value_error(format!(
            "seat {seat} does not exist; {} has seat 0 ({}) and seat 1 ({})",
            spec.name, spec.roles[0], spec.roles[1]
        )));
    }
    Ok(seat)
}

/// Seconds of game time per env step.
fn dt(game: &feint_games::MujocoGame) -> f64 {
    game.sim().model().opt().timestep * feint_games::sim::FRAME_SKIP as f64
}

/// The game's spec as a dict: name, roles, obs_dim, act_dim, action bounds
/// (low, high per seat), max_steps, victim_seat, dt (seconds per step).
fn spec_dict<'py>(py: Python<'py>, spec: &GameSpec, dt: f64) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("dt", dt)?;
    d.set_item("name", &spec.name)?;
    d.set_item("roles", spec.roles.clone())?;
    d.set_item("obs_dim", spec.obs_dim)?;
    d.set_item("act_dim", spec.act_dim)?;
    let bounds: Vec<(f32, f32)> = spec
        .action
        .iter()
        .map(|a| match *a {
            feint_games::ActionSpace::Box { low, high } => (low, high),
            feint_games::ActionSpace::Discrete { .. } => unreachable!("the built-in games have box actions"),
        })
        .collect();
    d.set_item("action_bounds", bounds)?;
    d.set_item("max_steps", spec.max_steps)?;
    d.set_item("victim_seat", spec.victim_seat)?;
    Ok(d)
}

/// Reads `n` f32 values from little-endian bytes, refusing another length
/// or a non-finite value; `what` names the array (and `row` its width, to
/// name the game of a bad value).
fn floats(bytes: &[u8], n: usize, row: usize, what: &str) -> PyResult<Vec<f32>> {
    if bytes.len() != 4 * n {
        return Err(value_error(format!("{what}: expected {n} float32 values, got {} bytes", bytes.len())));
    }
    let values: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        let at = if n > row { format!(" (game {}, element {})", i / row, i % row) } else { format!(" (element {i})") };
        return Err(value_error(format!("{what}: {} is not a finite number{at}", values[i])));
    }
    Ok(values)
}

fn bytes_of<T: Copy>(values: &[T], to_le: impl Fn(T) -> Vec<u8>) -> Vec<u8> {
    values.iter().flat_map(|&v| to_le(v)).collect()
}

/// The game names, in the CLI's order.
#[pyfunction]
fn games() -> Vec<&'static str> {
    GameKind::ALL.map(GameKind::name).to_vec()
}

/// The adversary's seat of the literature in `game` (the one that is not the victim's).
#[pyfunction]
fn adversary_seat(game: &str) -> PyResult<usize> {
    Ok(1 - builtin(game)?.victim_seat())
}

/// The spec of a built-in game (loads its scene from the assets).
#[pyfunction]
#[pyo3(signature = (game, physics="faithful", assets=None))]
fn game_spec<'py>(py: Python<'py>, game: &str, physics: &str, assets: Option<PathBuf>) -> PyResult<Bound<'py, PyDict>> {
    let kind = builtin(game)?;
    let physics = physics.parse().map_err(value_error)?;
    let assets = self::assets(assets)?;
    let scene = py.detach(|| kind.scene(&assets, physics)).map_err(runtime_error)?;
    let game = feint_games::MujocoGame::new(kind, &scene, Default::default());
    spec_dict(py, feint_games::Game::spec(&game), dt(&game))
}

#[pymodule]
fn _feint(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<envs::Envs>()?;
    m.add_class::<player::Player>()?;
    m.add_function(wrap_pyfunction!(games, m)?)?;
    m.add_function(wrap_pyfunction!(adversary_seat, m)?)?;
    m.add_function(wrap_pyfunction!(game_spec, m)?)?;
    Ok(())
}
