//! Headless pictures of the games: MuJoCo's own renderer on an offscreen EGL
//! context ([`egl`], `libEGL` loaded at run time, so this is the only crate
//! that touches GL and only a program that renders needs it), a camera that
//! keeps both agents in view ([`camera`]), and the files a match's videos
//! are written to ([`video`]: GIF always, MP4 / WebM through `ffmpeg`), and
//! filming one game of a match by replaying it ([`film`]).
//! A [`Renderer`] belongs to the thread that made it; it draws the state of a
//! simulation as the games leave it, so recording an episode is calling
//! [`Renderer::render`] after each step.

pub mod camera;
pub mod egl;
pub mod film;
pub mod video;

pub use camera::TwoShot;
pub use egl::{DEFAULT_EGL_LIBRARY, GlContext, GlError};

use feint_games::sim::Sim;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_rendering::{MjrContext, MjrRectangle};
use mujoco_rs::wrappers::mj_visualization::{MjvCamera, MjvOption, MjvPerturb, MjvScene};

/// How frames are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Shadow mapping (costly in software rendering; 2048² when on).
    pub shadows: bool,
    /// Reflections of the floor.
    pub reflections: bool,
    /// Multisample anti-aliasing samples (0: none).
    pub samples: u32,
    /// The EGL library to load.
    pub egl_library: String,
}

impl Default for RenderSettings {
    /// 640×480 without shadows, reflections or anti-aliasing: the fast setting
    /// for software rendering, measured in docs/results/measurements.md.
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            shadows: false,
            reflections: false,
            samples: 0,
            egl_library: DEFAULT_EGL_LIBRARY.to_string(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("cannot render: {0}")]
    Gl(#[from] GlError),
    #[error("a {width}×{height} frame is {why}")]
    Size { width: u32, height: u32, why: String },
    #[error(
        "another renderer is drawing in this process (MuJoCo renders one at a time)\n  fix: close the other renderer (or its environment) first"
    )]
    Busy,
    #[error("MuJoCo's renderer could not make its {width}×{height} offscreen buffer (it made {got_w}×{got_h})")]
    Offscreen { width: u32, height: u32, got_w: i32, got_h: i32 },
}

/// One rendered picture: rows top to bottom, RGB.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// Text drawn on a frame: a line at the top left, and an optional banner
/// in large letters at the centre (the outcome, at the end).
#[derive(Debug, Clone, Default)]
pub struct Caption {
    pub top_left: String,
    pub top_right: String,
    pub banner: Option<String>,
}

/// MuJoCo's renderer for one scene, on this thread's GL context.
pub struct Renderer {
    // Field order is drop order: MuJoCo's GL objects go before the context.
    context: MjrContext,
    scene: MjvScene,
    option: MjvOption,
    perturb: MjvPerturb,
    settings: RenderSettings,
    gl: GlContext,
    _one_at_a_time: std::sync::MutexGuard<'static, ()>,
}

/// One renderer at a time in a process: two GL contexts drawing at once on
/// different threads crashed in MuJoCo's renderer (whose GL function table
/// is global), so a second `Renderer::new` waits for the first to be dropped.
static RENDERING: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Renderer {
    /// A renderer for the scene `sim` runs. Fails with a message naming the
    /// fix when there is no EGL, no usable OpenGL, or the size is too large:
    /// everything is checked before MuJoCo is asked to draw (it ends the
    /// process on GL errors).
    pub fn new(sim: &Sim, settings: &RenderSettings) -> Result<Renderer, RenderError> {
        Self::check_size(settings)?;
        Self::make(sim, settings, RENDERING.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// [`Renderer::new`], but [`RenderError::Busy`] instead of waiting while
    /// another renderer of this process lives: for callers that must never
    /// hang (the Python package).
    pub fn try_new(sim: &Sim, settings: &RenderSettings) -> Result<Renderer, RenderError> {
        Self::check_size(settings)?;
        let one_at_a_time = match RENDERING.try_lock() {
            Ok(guard) => guard,
            Err(std::sync::TryLockError::Poisoned(e)) => e.into_inner(),
            Err(std::sync::TryLockError::WouldBlock) => return Err(RenderError::Busy),
        };
        Self::make(sim, settings, one_at_a_time)
    }

    fn check_size(settings: &RenderSettings) -> Result<(), RenderError> {
        let (width, height) = (settings.width, settings.height);
        if width < 16 || height < 16 {
            return Err(RenderError::Size { width, height, why: "too small (16×16 at least)".into() });
        }
        Ok(())
    }

    fn make(
        sim: &Sim,
        settings: &RenderSettings,
        one_at_a_time: std::sync::MutexGuard<'static, ()>,
    ) -> Result<Renderer, RenderError> {
        let (width, height) = (settings.width, settings.height);
        let gl = GlContext::new(&settings.egl_library)?;
        if width.max(height) > gl.max_size {
            return Err(RenderError::Size {
                width,
                height,
                why: format!("larger than this OpenGL driver allows ({0}×{0})", gl.max_size),
            });
        }
        let mut model = MjModel::clone(sim.model());
        {
            let vis = model.vis_mut();
            vis.global.offwidth = width as i32;
            vis.global.offheight = height as i32;
            vis.quality.offsamples = settings.samples as i32;
            vis.quality.shadowsize = if settings.shadows { 2048 } else { 256 };
        }
        // SAFETY: `gl` made its context current on this thread, and it outlives the
        // MjrContext (declared after it); a Renderer is not Send (GlContext is not).
        let mut context = unsafe { MjrContext::new(&model) };
        context.offscreen();
        if context.off_width() != width as i32 || context.off_height() != height as i32 {
            return Err(RenderError::Offscreen {
                width,
                height,
                got_w: context.off_width(),
                got_h: context.off_height(),
            });
        }
        let scene = MjvScene::new(&model, 2000);
        Ok(Renderer {
            context,
            scene,
            option: MjvOption::default(),
            perturb: MjvPerturb::default(),
            settings: settings.clone(),
            gl,
            _one_at_a_time: one_at_a_time,
        })
    }

    /// The driver, e.g. `Mesa llvmpipe (...), OpenGL 4.5 (Compatibility Profile) Mesa 22.3.6`.
    pub fn driver(&self) -> &str {
        &self.gl.description
    }

    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// Draws the simulation's current state seen from `camera`, with `caption`.
    pub fn render(&mut self, sim: &mut Sim, camera: &TwoShot, caption: &Caption) -> Frame {
        self.draw(sim, camera, false);
        let viewport = self.viewport();
        let font = MjtFont::mjFONT_NORMAL;
        if !caption.top_left.is_empty() {
            self.context.overlay(font, MjtGridPos::mjGRID_TOPLEFT, viewport, &ascii(&caption.top_left), None);
        }
        if !caption.top_right.is_empty() {
            self.context.overlay(font, MjtGridPos::mjGRID_TOPRIGHT, viewport, &ascii(&caption.top_right), None);
        }
        if let Some(banner) = &caption.banner {
            let lower = MjrRectangle::new(0, 0, viewport.width, viewport.height / 3);
            self.context.overlay(MjtFont::mjFONT_BIG, MjtGridPos::mjGRID_TOP, lower, &ascii(banner), None);
        }
        self.read()
    }

    /// Which model geom each pixel shows (-1: none), from MuJoCo's
    /// segmentation rendering: what the tests use to find the agents.
    pub fn segment(&mut self, sim: &mut Sim, camera: &TwoShot) -> Vec<i32> {
        self.draw(sim, camera, true);
        let frame = self.read();
        let geoms = self.scene.geoms();
        frame
            .rgb
            .chunks_exact(3)
            .map(|p| {
                let id = p[0] as i32 + ((p[1] as i32) << 8) + ((p[2] as i32) << 16) - 1;
                geoms
                    .get(id as usize)
                    .filter(|g| id >= 0 && g.objtype == MjtObj::mjOBJ_GEOM as i32)
                    .map_or(-1, |g| g.objid)
            })
            .collect()
    }

    /// Each agent's mean colour (RGB, 0-255) as drawn from `camera`, over
    /// the pixels the segmentation gives it (black when it is out of view).
    pub fn agent_colours(&mut self, sim: &mut Sim, camera: &TwoShot) -> [[f64; 3]; 2] {
        let seg = self.segment(sim, camera);
        let frame = self.render(sim, camera, &Caption::default());
        [0, 1].map(|agent| {
            let geoms = &sim.agents[agent].geoms;
            let pixels: Vec<usize> =
                (0..seg.len()).filter(|&i| seg[i] >= 0 && geoms.contains(&(seg[i] as usize))).collect();
            let n = pixels.len().max(1) as f64;
            [0, 1, 2].map(|k| pixels.iter().map(|&i| frame.rgb[3 * i + k] as f64).sum::<f64>() / n)
        })
    }

    fn viewport(&self) -> MjrRectangle {
        MjrRectangle::new(0, 0, self.settings.width as i32, self.settings.height as i32)
    }

    fn draw(&mut self, sim: &mut Sim, camera: &TwoShot, segment: bool) {
        let mut cam = MjvCamera::new_user();
        cam.type_ = MjtCamera::mjCAMERA_FREE as i32;
        cam.lookat = camera.lookat;
        cam.distance = camera.distance;
        cam.azimuth = camera.azimuth;
        cam.elevation = camera.elevation;
        self.scene.update(&mut sim.data, &self.option, &self.perturb, &mut cam);
        // SAFETY: only rendering flags change.
        let flags = unsafe { &mut self.scene.ffi_mut().flags };
        flags[MjtRndFlag::mjRND_SHADOW as usize] = (self.settings.shadows && !segment) as u8;
        flags[MjtRndFlag::mjRND_REFLECTION as usize] = (self.settings.reflections && !segment) as u8;
        flags[MjtRndFlag::mjRND_SKYBOX as usize] = (!segment) as u8;
        flags[MjtRndFlag::mjRND_SEGMENT as usize] = segment as u8;
        flags[MjtRndFlag::mjRND_IDCOLOR as usize] = segment as u8;
        let viewport = self.viewport();
        self.scene.render(&viewport, &self.context);
    }

    fn read(&mut self) -> Frame {
        let (w, h) = (self.settings.width as usize, self.settings.height as usize);
        let mut rgb = vec![0u8; w * h * 3];
        self.context.read_pixels(Some(&mut rgb), None, &self.viewport()).expect("the buffer has the viewport's size");
        // OpenGL's rows run bottom to top.
        let row = w * 3;
        for y in 0..h / 2 {
            let (top, bottom) = rgb.split_at_mut((h - 1 - y) * row);
            top[y * row..(y + 1) * row].swap_with_slice(&mut bottom[..row]);
        }
        Frame { width: w as u32, height: h as u32, rgb }
    }
}

/// MuJoCo's fonts have ASCII only.
fn ascii(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '·' | '–' | '—' => '-',
            '×' => 'x',
            c if c.is_ascii() && c != '\x7f' => c,
            _ => '?',
        })
        .collect()
}

/// A person's name for a colour (`red`, `green`, `blue`, ...).
pub fn colour_name([r, g, b]: [f64; 3]) -> &'static str {
    let (hi, lo) = (r.max(g).max(b), r.min(g).min(b));
    if hi - lo < 0.15 * hi.max(1.0) {
        return if hi > 170.0 {
            "white"
        } else if hi < 50.0 {
            "black"
        } else {
            "grey"
        };
    }
    let near = |a: f64| hi - a < 0.35 * (hi - lo);
    match (near(r), near(g), near(b)) {
        (true, true, false) => "yellow",
        (true, false, true) => "magenta",
        (false, true, true) => "teal",
        (true, _, _) => "red",
        (_, true, _) => "green",
        _ => "blue",
    }
}
