//! Frames for `render_mode="rgb_array"`: `feint-render`'s headless
//! renderer (EGL, software rendering is fine) and its two-agent camera.
//! A renderer belongs to its thread and MuJoCo draws with one at a time,
//! so each thread keeps one, made for the scene and size last asked for
//! (remade when another is asked for); a renderer alive on another thread
//! is an error, never a wait.

use crate::runtime_error;
use feint_games::{GameKind, MujocoGame, Physics};
use feint_render::{Caption, RenderSettings, Renderer, TwoShot};
use pyo3::PyResult;
use std::cell::RefCell;

type Key = (&'static str, Physics, u32, u32);

thread_local! {
    static RENDERER: RefCell<Option<(Key, Renderer)>> = const { RefCell::new(None) };
}

/// The frame of `game` as it stands (RGB rows, top to bottom), its camera
/// kept in `camera` (set on an episode's first frame, then following).
pub fn frame(
    kind: GameKind,
    physics: Physics,
    game: &mut MujocoGame,
    camera: &mut Option<TwoShot>,
    width: u32,
    height: u32,
) -> PyResult<Vec<u8>> {
    let key = (kind.scene_file(), physics, width, height);
    RENDERER.with_borrow_mut(|slot| {
        if slot.as_ref().is_none_or(|(k, _)| *k != key) {
            // The old renderer goes first: it holds the process's rendering lock.
            *slot = None;
            let settings = RenderSettings {
                width,
                height,
                egl_library: std::env::var("FEINT_EGL_LIBRARY")
                    .unwrap_or_else(|_| feint_render::DEFAULT_EGL_LIBRARY.into()),
                ..RenderSettings::default()
            };
            *slot = Some((key, Renderer::try_new(game.sim(), &settings).map_err(runtime_error)?));
        }
        let (_, renderer) = slot.as_mut().expect("made above");
        let sim = game.sim_mut();
        match camera {
            Some(shot) => shot.follow(sim),
            None => *camera = Some(TwoShot::new(sim, f64::from(width) / f64::from(height))),
        }
        let frame = renderer.render(sim, camera.as_ref().expect("set above"), &Caption::default());
        Ok(frame.rgb)
    })
}
