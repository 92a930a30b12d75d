//! A headless OpenGL context through EGL, with `libEGL` loaded at run time
//! (`dlopen`), so nothing links a GL library and a program that never renders
//! needs none installed. The context has no surface (MuJoCo draws into its own
//! offscreen framebuffer) and belongs to the thread that made it.
//!
//! Everything MuJoCo would abort on is checked here first: the library, a
//! display, an OpenGL (not GLES) context, GL 1.5 with framebuffer objects,
//! and a renderbuffer size large enough for the frame.

use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_NOW};
use std::ffi::{CStr, CString, c_char, c_void};
use std::marker::PhantomData;

/// The EGL library loaded when none is named.
pub const DEFAULT_EGL_LIBRARY: &str = "libEGL.so.1";

type Display = *mut c_void;
type Config = *mut c_void;
type Context = *mut c_void;
type Device = *mut c_void;

const EGL_NONE: i32 = 0x3038;
const EGL_EXTENSIONS: i32 = 0x3055;
const EGL_SURFACE_TYPE: i32 = 0x3033;
const EGL_PBUFFER_BIT: i32 = 0x0001;
const EGL_RENDERABLE_TYPE: i32 = 0x3040;
const EGL_OPENGL_BIT: i32 = 0x0008;
const EGL_RED_SIZE: i32 = 0x3024;
const EGL_GREEN_SIZE: i32 = 0x3023;
const EGL_BLUE_SIZE: i32 = 0x3022;
const EGL_ALPHA_SIZE: i32 = 0x3021;
const EGL_DEPTH_SIZE: i32 = 0x3025;
const EGL_STENCIL_SIZE: i32 = 0x3026;
const EGL_OPENGL_API: u32 = 0x30A2;
const EGL_PLATFORM_DEVICE_EXT: u32 = 0x313F;
const EGL_PLATFORM_SURFACELESS_MESA: u32 = 0x31DD;

const GL_VENDOR: u32 = 0x1F00;
const GL_RENDERER: u32 = 0x1F01;
const GL_VERSION: u32 = 0x1F02;
const GL_MAX_RENDERBUFFER_SIZE: u32 = 0x84E8;
const GL_MAX_TEXTURE_SIZE: u32 = 0x0D33;

/// Why no GL context could be made; each names what to install or check.
#[derive(Debug, thiserror::Error)]
pub enum GlError {
    #[error(
        "cannot load the EGL library `{library}` ({reason}); rendering needs EGL and Mesa's OpenGL driver: \
         on Debian or Ubuntu `sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri` (no display or GPU needed)"
    )]
    NoLibrary { library: String, reason: String },
    #[error("the EGL library `{library}` has no function {function}; it is not a usable EGL 1.4+ library")]
    MissingFunction { library: String, function: String },
    #[error(
        "EGL found no display to render on (tried {tried}); install Mesa's EGL driver for software rendering: \
         `sudo apt-get install libegl-mesa0 libgl1-mesa-dri`"
    )]
    NoDisplay { tried: String },
    #[error("EGL could not {what} (EGL error 0x{code:04x}){hint}")]
    Egl { what: &'static str, code: i32, hint: &'static str },
    #[error("the OpenGL context is unusable for MuJoCo: {0}")]
    Gl(String),
}

/// The EGL entry points feint uses, resolved from the loaded library.
struct Api {
    get_proc_address: unsafe extern "C" fn(*const c_char) -> *mut c_void,
    get_error: unsafe extern "C" fn() -> i32,
    get_display: unsafe extern "C" fn(*mut c_void) -> Display,
    initialize: unsafe extern "C" fn(Display, *mut i32, *mut i32) -> u32,
    terminate: unsafe extern "C" fn(Display) -> u32,
    query_string: unsafe extern "C" fn(Display, i32) -> *const c_char,
    bind_api: unsafe extern "C" fn(u32) -> u32,
    choose_config: unsafe extern "C" fn(Display, *const i32, *mut Config, i32, *mut i32) -> u32,
    create_context: unsafe extern "C" fn(Display, Config, Context, *const i32) -> Context,
    destroy_context: unsafe extern "C" fn(Display, Context) -> u32,
    make_current: unsafe extern "C" fn(Display, *mut c_void, *mut c_void, Context) -> u32,
    release_thread: unsafe extern "C" fn() -> u32,
}

/// An OpenGL context current on the thread that made it (not `Send`).
pub struct GlContext {
    api: Api,
    display: Display,
    context: Context,
    /// What the driver says it is, e.g. `Mesa llvmpipe (LLVM 15.0.6, 256 bits), OpenGL 4.5 (Compatibility Profile) Mesa 22.3.6`.
    pub description: String,
    /// Largest offscreen framebuffer side the driver allows.
    pub max_size: u32,
    // Kept last so the library is unloaded after the context is destroyed.
    _library: Library,
    _not_send: PhantomData<*mut ()>,
}

impl GlContext {
    /// Loads `library` (e.g. [`DEFAULT_EGL_LIBRARY`]) and makes a surfaceless
    /// OpenGL context current on this thread.
    pub fn new(library: &str) -> Result<GlContext, GlError> {
        // RTLD_GLOBAL: MuJoCo resolves GL functions through the loaded eglGetProcAddress.
        // SAFETY: loading a system library runs its initializers; libEGL's are sound.
        let lib = unsafe { Library::open(Some(library), RTLD_NOW | RTLD_GLOBAL) }
            .map_err(|e| GlError::NoLibrary { library: library.to_string(), reason: e.to_string() })?;
        // Never unloaded: MuJoCo keeps the GL function pointers it resolved through it,
        // so a later renderer after a dlclose crashed. This handle is leaked on purpose.
        // SAFETY: as above; the library is already loaded.
        if let Ok(keep) = unsafe { Library::open(Some(library), RTLD_NOW | RTLD_GLOBAL) } {
            std::mem::forget(keep);
        }
        let api = Api::load(&lib, library)?;
        let display = open_display(&api)?;
        match make_context(&api, display) {
            Ok(context) => {
                let mut ctx = GlContext {
                    api,
                    display,
                    context,
                    description: String::new(),
                    max_size: 0,
                    _library: lib,
                    _not_send: PhantomData,
                };
                ctx.check_gl()?;
                Ok(ctx)
            }
            Err(e) => {
                // SAFETY: the display was initialized by open_display.
                unsafe { (api.terminate)(display) };
                Err(e)
            }
        }
    }

    /// Reads the GL version and limits; refuses what MuJoCo cannot use.
    fn check_gl(&mut self) -> Result<(), GlError> {
        let get_string: Option<unsafe extern "C" fn(u32) -> *const u8> = self.gl_fn("glGetString");
        let get_integer: Option<unsafe extern "C" fn(u32, *mut i32)> = self.gl_fn("glGetIntegerv");
        let (Some(get_string), Some(get_integer)) = (get_string, get_integer) else {
            return Err(GlError::Gl("EGL gives no glGetString / glGetIntegerv".into()));
        };
        let text = |name| {
            // SAFETY: the context is current; glGetString returns a static NUL-terminated string or null.
            let p = unsafe { get_string(name) };
            if p.is_null() { String::new() } else { unsafe { CStr::from_ptr(p.cast()) }.to_string_lossy().into_owned() }
        };
        let (vendor, renderer, version) = (text(GL_VENDOR), text(GL_RENDERER), text(GL_VERSION));
        if version.is_empty() {
            return Err(GlError::Gl("glGetString(GL_VERSION) returned nothing".into()));
        }
        let (major, minor) =
            parse_gl_version(&version).ok_or_else(|| GlError::Gl(format!("cannot read the GL version `{version}`")))?;
        if (major, minor) < (1, 5) {
            return Err(GlError::Gl(format!("MuJoCo needs OpenGL 1.5 or newer; the driver offers {version}")));
        }
        if major < 3 && self.gl_fn::<unsafe extern "C" fn()>("glGenFramebuffers").is_none() {
            return Err(GlError::Gl(format!("OpenGL {version} has no framebuffer objects, which MuJoCo needs")));
        }
        let (mut rb, mut tex) = (0i32, 0i32);
        // SAFETY: the context is current; each call writes one integer.
        unsafe {
            get_integer(GL_MAX_RENDERBUFFER_SIZE, &mut rb);
            get_integer(GL_MAX_TEXTURE_SIZE, &mut tex);
        }
        self.max_size = rb.min(tex).max(0) as u32;
        self.description = format!("{vendor} {renderer}, OpenGL {version}");
        Ok(())
    }

    /// A GL function from the current driver, if it has one.
    fn gl_fn<F: Copy>(&self, name: &str) -> Option<F> {
        let c = CString::new(name).expect("GL function names have no NUL");
        // SAFETY: eglGetProcAddress takes a NUL-terminated name and returns a function pointer or null.
        let p = unsafe { (self.api.get_proc_address)(c.as_ptr()) };
        // SAFETY: F is a function-pointer type of the same size as the pointer MuJoCo's loader would use.
        (!p.is_null()).then(|| unsafe { std::mem::transmute_copy::<*mut c_void, F>(&p) })
    }
}

impl Drop for GlContext {
    fn drop(&mut self) {
        // SAFETY: display and context were made by this value on this thread (it is not Send).
        unsafe {
            (self.api.make_current)(self.display, std::ptr::null_mut(), std::ptr::null_mut(), std::ptr::null_mut());
            (self.api.destroy_context)(self.display, self.context);
            (self.api.release_thread)();
        }
        // The display is left initialized: EGL displays are shared per process, and terminating
        // one a second context still uses would break it.
    }
}

impl Api {
    fn load(lib: &Library, library: &str) -> Result<Api, GlError> {
        macro_rules! sym {
            ($name:literal) => {{
                // SAFETY: the symbol is the EGL 1.4 function of this name, with the type of the field it fills.
                let s = unsafe { lib.get::<*mut c_void>(concat!($name, "\0").as_bytes()) }
                    .map_err(|_| GlError::MissingFunction { library: library.to_string(), function: $name.into() })?;
                // SAFETY: as above.
                unsafe { std::mem::transmute_copy(&s.into_raw()) }
            }};
        }
        Ok(Api {
            get_proc_address: sym!("eglGetProcAddress"),
            get_error: sym!("eglGetError"),
            get_display: sym!("eglGetDisplay"),
            initialize: sym!("eglInitialize"),
            terminate: sym!("eglTerminate"),
            query_string: sym!("eglQueryString"),
            bind_api: sym!("eglBindAPI"),
            choose_config: sym!("eglChooseConfig"),
            create_context: sym!("eglCreateContext"),
            destroy_context: sym!("eglDestroyContext"),
            make_current: sym!("eglMakeCurrent"),
            release_thread: sym!("eglReleaseThread"),
        })
    }

    fn proc<F: Copy>(&self, name: &str) -> Option<F> {
        let c = CString::new(name).expect("EGL function names have no NUL");
        // SAFETY: see GlContext::gl_fn.
        let p = unsafe { (self.get_proc_address)(c.as_ptr()) };
        (!p.is_null()).then(|| unsafe { std::mem::transmute_copy::<*mut c_void, F>(&p) })
    }

    fn error(&self) -> i32 {
        // SAFETY: eglGetError has no preconditions.
        unsafe { (self.get_error)() }
    }

    fn client_extensions(&self) -> String {
        // SAFETY: EGL_NO_DISPLAY with EGL_EXTENSIONS asks for client extensions; null if unsupported.
        let p = unsafe { (self.query_string)(std::ptr::null_mut(), EGL_EXTENSIONS) };
        if p.is_null() { String::new() } else { unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned() }
    }
}

/// The first display that initializes: an EGL device (no X or Wayland), then
/// Mesa's surfaceless platform, then the default display.
fn open_display(api: &Api) -> Result<Display, GlError> {
    type GetPlatformDisplay = unsafe extern "C" fn(u32, *mut c_void, *const i32) -> Display;
    type QueryDevices = unsafe extern "C" fn(i32, *mut Device, *mut i32) -> u32;
    let ext = api.client_extensions();
    let mut tried = Vec::new();
    let init = |d: Display| -> bool {
        let (mut major, mut minor) = (0, 0);
        // SAFETY: d is a display handle from EGL (non-null checked by the caller).
        !d.is_null() && unsafe { (api.initialize)(d, &mut major, &mut minor) } != 0
    };
    let platform: Option<GetPlatformDisplay> = api.proc("eglGetPlatformDisplayEXT");
    if let Some(get_platform_display) = platform {
        let query: Option<QueryDevices> = api.proc("eglQueryDevicesEXT");
        if let (Some(query), true) = (query, ext.contains("EGL_EXT_platform_device")) {
            let mut devices = [std::ptr::null_mut(); 16];
            let mut n = 0;
            // SAFETY: the array holds 16 device handles; n receives how many were written.
            if unsafe { query(devices.len() as i32, devices.as_mut_ptr(), &mut n) } != 0 {
                for &dev in &devices[..n.clamp(0, 16) as usize] {
                    // SAFETY: dev is a device handle EGL returned.
                    let d = unsafe { get_platform_display(EGL_PLATFORM_DEVICE_EXT, dev, std::ptr::null()) };
                    if init(d) {
                        return Ok(d);
                    }
                }
            }
            tried.push("EGL devices");
        }
        if ext.contains("EGL_MESA_platform_surfaceless") {
            // SAFETY: the surfaceless platform takes EGL_DEFAULT_DISPLAY (null).
            let d =
                unsafe { get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, std::ptr::null_mut(), std::ptr::null()) };
            if init(d) {
                return Ok(d);
            }
            tried.push("Mesa's surfaceless platform");
        }
    }
    // SAFETY: EGL_DEFAULT_DISPLAY is null.
    let d = unsafe { (api.get_display)(std::ptr::null_mut()) };
    if init(d) {
        return Ok(d);
    }
    tried.push("the default display");
    Err(GlError::NoDisplay { tried: tried.join(", ") })
}

fn make_context(api: &Api, display: Display) -> Result<Context, GlError> {
    let fail = |what, hint| GlError::Egl { what, code: api.error(), hint };
    // SAFETY: binding an API has no preconditions.
    if unsafe { (api.bind_api)(EGL_OPENGL_API) } == 0 {
        return Err(fail("bind the desktop OpenGL API", "; the EGL driver offers only OpenGL ES, MuJoCo needs OpenGL"));
    }
    #[rustfmt::skip]
    let attribs = [
        EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
        EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8,
        EGL_DEPTH_SIZE, 24, EGL_STENCIL_SIZE, 8, EGL_NONE,
    ];
    let mut config = std::ptr::null_mut();
    let mut n = 0;
    // SAFETY: attribs ends with EGL_NONE; room for one config.
    if unsafe { (api.choose_config)(display, attribs.as_ptr(), &mut config, 1, &mut n) } == 0 || n < 1 {
        return Err(fail("find an RGBA8 OpenGL configuration with depth and stencil", ""));
    }
    let none = [EGL_NONE];
    // SAFETY: a config from eglChooseConfig; no shared context; attribute list terminated.
    let context = unsafe { (api.create_context)(display, config, std::ptr::null_mut(), none.as_ptr()) };
    if context.is_null() {
        return Err(fail("create an OpenGL context", ""));
    }
    // SAFETY: no surface: EGL_KHR_surfaceless_context, which Mesa has.
    if unsafe { (api.make_current)(display, std::ptr::null_mut(), std::ptr::null_mut(), context) } == 0 {
        let e =
            fail("make the OpenGL context current without a surface", "; the driver lacks EGL_KHR_surfaceless_context");
        // SAFETY: the context was just created and is not current.
        unsafe { (api.destroy_context)(display, context) };
        return Err(e);
    }
    Ok(context)
}

/// `major.minor` from a GL version string such as `4.5 (Compatibility Profile) Mesa 22.3.6`.
fn parse_gl_version(v: &str) -> Option<(u32, u32)> {
    let num = v.split_whitespace().next()?;
    let mut parts = num.split('.');
    Some((parts.next()?.parse().ok()?, parts.next()?.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gl_versions_parse() {
        assert_eq!(parse_gl_version("4.5 (Compatibility Profile) Mesa 22.3.6"), Some((4, 5)));
        assert_eq!(parse_gl_version("1.4"), Some((1, 4)));
        assert_eq!(parse_gl_version("OpenGL ES 3.2"), None);
    }

    #[test]
    fn a_missing_library_is_a_clear_error() {
        let err = GlContext::new("libfeint-no-such-egl.so.1").err().expect("no such library");
        let text = err.to_string();
        assert!(text.contains("libfeint-no-such-egl.so.1"), "{text}");
        assert!(text.contains("apt-get install libegl1"), "{text}");
    }
}
