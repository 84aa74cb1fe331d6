//! Headless OpenGL contexts: EGL on Mesa's surfaceless platform, or OSMesa.
//!
//! The GL libraries are opened at run time with `dlopen`, so simrun starts (and can report
//! what is missing) on machines without them, and so a failed EGL attempt can be unloaded
//! before OSMesa is tried: MuJoCo 2.2 finds GL functions by scanning the libraries loaded
//! into the process, EGL first, and a lingering libEGL would break an OSMesa context.

use std::ffi::c_void;
use std::os::raw::{c_int, c_uint};

use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};

use super::Error;

mod osmesa;
use osmesa::OsMesa;

/// Which GL implementation to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlRequest {
    /// EGL, then OSMesa.
    Auto,
    /// EGL with Mesa's surfaceless platform (no display, no GPU).
    Egl,
    /// Mesa's off-screen software renderer.
    OsMesa,
}

/// The GL implementation a context was made with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlBackend {
    /// EGL, surfaceless platform.
    Egl,
    /// OSMesa.
    OsMesa,
}

impl std::fmt::Display for GlBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            GlBackend::Egl => "egl",
            GlBackend::OsMesa => "osmesa",
        })
    }
}

const EGL_PACKAGES: &str = "libegl1 libegl-mesa0 libgl1-mesa-dri";
const OSMESA_PACKAGES: &str = "libosmesa6";

/// A GL context of the thread that made it. `!Send` by construction (raw pointers).
///
/// Several may live on one thread; [`GlContext::make_current`] selects the one GL calls go
/// to, so each user makes its own current before drawing.
pub struct GlContext {
    inner: Inner,
    renderer: String,
}

/// The context lives as long as the variant's value; its `Drop` releases it.
enum Inner {
    Egl(Egl),
    OsMesa(OsMesa),
}

impl GlContext {
    /// Makes a context current on this thread. `width`×`height` sizes OSMesa's window buffer.
    pub fn new(request: GlRequest, width: u32, height: u32) -> Result<GlContext, Error> {
        let inner = match request {
            GlRequest::Egl => Inner::Egl(Egl::new()?),
            GlRequest::OsMesa => Inner::OsMesa(OsMesa::new(width, height)?),
            GlRequest::Auto => match Egl::new() {
                Ok(egl) => Inner::Egl(egl),
                Err(egl_err) => {
                    if egl_still_loaded() {
                        return Err(Error::Gl(format!(
                            "{egl_err}; OSMesa cannot be tried in the same process once libEGL is loaded: run with --gl osmesa"
                        )));
                    }
                    Inner::OsMesa(OsMesa::new(width, height).map_err(|osm_err| {
                        Error::Gl(format!("no headless OpenGL: {egl_err}; {osm_err}"))
                    })?)
                }
            },
        };
        // The new context is current: ask it what it runs on.
        let renderer = match &inner {
            Inner::Egl(egl) => egl.describe(),
            Inner::OsMesa(osmesa) => osmesa.describe(),
        };
        Ok(GlContext { inner, renderer })
    }

    /// What the context renders with, as GL names it: `GL_RENDERER` and `GL_VERSION`
    /// ("llvmpipe (LLVM 15.0.6, 256 bits), OpenGL 4.5 (Compatibility Profile) Mesa 22.3.6").
    pub fn renderer(&self) -> &str {
        &self.renderer
    }

    /// Makes this context the one the thread's GL calls go to. Cheap when it already is.
    pub fn make_current(&self) -> Result<(), Error> {
        match &self.inner {
            Inner::Egl(egl) => egl.make_current(),
            Inner::OsMesa(osmesa) => osmesa.make_current(),
        }
    }

    /// Whether the context draws on a hardware device (a GPU); false on llvmpipe and OSMesa.
    pub fn hardware(&self) -> bool {
        match &self.inner {
            Inner::Egl(egl) => egl.hardware,
            Inner::OsMesa(_) => false,
        }
    }

    /// The backend in use.
    pub fn backend(&self) -> GlBackend {
        match self.inner {
            Inner::Egl(_) => GlBackend::Egl,
            Inner::OsMesa(_) => GlBackend::OsMesa,
        }
    }
}

fn egl_still_loaded() -> bool {
    // SAFETY: RTLD_NOLOAD only queries whether the library is already mapped.
    unsafe { Library::open(Some("libEGL.so.1"), RTLD_NOW | libc_rtld_noload()).is_ok() }
}

const fn libc_rtld_noload() -> c_int {
    4 // RTLD_NOLOAD on Linux (glibc and musl)
}

type EglDisplay = *mut c_void;
type EglConfig = *mut c_void;
type EglContext = *mut c_void;

const EGL_PLATFORM_SURFACELESS_MESA: c_uint = 0x31DD;
const EGL_NONE: c_int = 0x3038;
const EGL_SURFACE_TYPE: c_int = 0x3033;
const EGL_PBUFFER_BIT: c_int = 0x0001;
const EGL_RENDERABLE_TYPE: c_int = 0x3040;
const EGL_OPENGL_BIT: c_int = 0x0008;
const EGL_RED_SIZE: c_int = 0x3024;
const EGL_GREEN_SIZE: c_int = 0x3023;
const EGL_BLUE_SIZE: c_int = 0x3022;
const EGL_ALPHA_SIZE: c_int = 0x3021;
const EGL_DEPTH_SIZE: c_int = 0x3025;
const EGL_STENCIL_SIZE: c_int = 0x3026;
const EGL_OPENGL_API: c_uint = 0x30A2;

const EGL_PLATFORM_DEVICE_EXT: c_uint = 0x313F;
const EGL_EXTENSIONS: c_int = 0x3055;

/// Most EGL displays simrun spreads its contexts over.
const MAX_DISPLAYS: usize = 8;

/// An EGL display simrun can draw on: a platform, its native display and an attribute list.
///
/// Mesa's llvmpipe draws every context of one display with that display's one rasterizer,
/// under a lock, so two contexts on one display take turns. Mesa keys displays by platform,
/// native display and attribute list, so the same platform asked with an empty attribute list
/// is a second display, with a rasterizer of its own.
#[derive(Clone, Copy)]
struct Display {
    platform: c_uint,
    native: *mut c_void,
    attribs: *const isize,
    hardware: bool,
}

impl Display {
    /// Of `choices`, the display with the fewest `contexts`, the first on a tie, and its
    /// slot; the surfaceless platform when EGL offers none.
    fn least_used(choices: &[Display], contexts: &[usize; MAX_DISPLAYS]) -> (usize, Display) {
        let slot = (0..choices.len().max(1))
            .min_by_key(|&k| contexts[k])
            .unwrap_or(0);
        let choice = choices.get(slot).copied().unwrap_or(Display {
            platform: EGL_PLATFORM_SURFACELESS_MESA,
            native: std::ptr::null_mut(),
            attribs: std::ptr::null(),
            hardware: false,
        });
        (slot, choice)
    }

    /// Its platform, as messages name it.
    fn platform_name(&self) -> &'static str {
        match self.platform {
            EGL_PLATFORM_DEVICE_EXT => "device",
            _ => "surfaceless",
        }
    }
}

/// An attribute list with no attributes (not the same as none at all; see [`Display`]).
static NO_ATTRIBS: [isize; 1] = [EGL_NONE as isize];

/// The displays to draw on, best first, at most [`MAX_DISPLAYS`]: the hardware devices when
/// EGL has any (`EGL_EXT_device_enumeration`; a device without `EGL_MESA_device_software`),
/// else Mesa's surfaceless platform and then its software devices, each twice (see
/// [`Display`]). Always the same list in one process, so that an index names a display.
///
/// # Safety
/// `lib` is libEGL, loaded.
unsafe fn displays(lib: &Library) -> Vec<Display> {
    type QueryDevices = unsafe extern "C" fn(c_int, *mut *mut c_void, *mut c_int) -> c_uint;
    type QueryDeviceString =
        unsafe extern "C" fn(*mut c_void, c_int) -> *const std::os::raw::c_char;
    let twice = |platform, native, hardware| {
        [std::ptr::null(), NO_ATTRIBS.as_ptr()].map(|attribs| Display {
            platform,
            native,
            attribs,
            hardware,
        })
    };
    let (mut hardware, mut software) = (Vec::new(), Vec::new());
    // SAFETY: eglGetProcAddress returns the extension functions' addresses (or null), which
    // have the EGL_EXT_device_enumeration / device_query signatures; the device handles
    // they return stay valid while libEGL is loaded; the strings are static.
    unsafe {
        let proc = |name: &std::ffi::CStr| -> *const c_void {
            lib.get::<GetProcAddress>(b"eglGetProcAddress\0")
                .map_or(std::ptr::null(), |get| get(name.as_ptr()))
        };
        let (query, query_string) = (
            proc(c"eglQueryDevicesEXT"),
            proc(c"eglQueryDeviceStringEXT"),
        );
        if !query.is_null() && !query_string.is_null() {
            let query: QueryDevices = std::mem::transmute(query);
            let query_string: QueryDeviceString = std::mem::transmute(query_string);
            let mut devices = [std::ptr::null_mut(); MAX_DISPLAYS];
            let mut count = 0;
            if query(MAX_DISPLAYS as c_int, devices.as_mut_ptr(), &mut count) != 0 {
                for &device in &devices[..count.clamp(0, MAX_DISPLAYS as c_int) as usize] {
                    let extensions = query_string(device, EGL_EXTENSIONS);
                    let soft = extensions.is_null()
                        || std::ffi::CStr::from_ptr(extensions)
                            .to_string_lossy()
                            .split(' ')
                            .any(|e| e == "EGL_MESA_device_software");
                    match soft {
                        true => software.extend(twice(EGL_PLATFORM_DEVICE_EXT, device, false)),
                        false => hardware.extend(twice(EGL_PLATFORM_DEVICE_EXT, device, true)),
                    }
                }
            }
        }
    }
    let mut list = hardware;
    if list.is_empty() {
        list.extend(twice(
            EGL_PLATFORM_SURFACELESS_MESA,
            std::ptr::null_mut(),
            false,
        ));
        list.extend(software);
    }
    list.truncate(MAX_DISPLAYS);
    list
}

/// EGL contexts alive in the process, per display of [`displays`]. `eglTerminate` on a display
/// ends every context made on it, so it is terminated only when its last context goes. The
/// lock also orders initialising against terminating across threads.
static EGL_CONTEXTS: std::sync::Mutex<[usize; MAX_DISPLAYS]> =
    std::sync::Mutex::new([0; MAX_DISPLAYS]);

fn egl_contexts() -> std::sync::MutexGuard<'static, [usize; MAX_DISPLAYS]> {
    EGL_CONTEXTS
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// `eglMakeCurrent`'s signature.
type EglMakeCurrent =
    unsafe extern "C" fn(EglDisplay, *mut c_void, *mut c_void, EglContext) -> c_uint;

/// `eglChooseConfig`'s signature.
type EglChooseConfig =
    unsafe extern "C" fn(EglDisplay, *const c_int, *mut EglConfig, c_int, *mut c_int) -> c_uint;

struct Egl {
    display: EglDisplay,
    /// Which of [`displays`].
    slot: usize,
    /// Made on a hardware device.
    hardware: bool,
    context: EglContext,
    make_current: EglMakeCurrent,
    get_current_context: unsafe extern "C" fn() -> EglContext,
    destroy_context: unsafe extern "C" fn(EglDisplay, EglContext) -> c_uint,
    terminate: unsafe extern "C" fn(EglDisplay) -> c_uint,
    // Last: the library must outlive the function pointers above.
    _lib: Library,
}

/// A library that would not load, with dlopen's reason ("No such file or directory", "file
/// too short", …) and the packages that provide it.
fn missing(lib: &str, packages: &str, err: &libloading::Error) -> Error {
    let text = err.to_string();
    let reason = text.rsplit(": ").next().unwrap_or(&text);
    Error::Gl(format!(
        "{lib} cannot be loaded ({reason}): install Debian's {packages}"
    ))
}

/// The EGL config simrun renders into: a pbuffer-capable desktop-OpenGL config with 8-bit RGBA,
/// a 24-bit depth and an 8-bit stencil buffer.
const CONFIG_ATTRIBS: [c_int; 17] = [
    EGL_SURFACE_TYPE,
    EGL_PBUFFER_BIT,
    EGL_RENDERABLE_TYPE,
    EGL_OPENGL_BIT,
    EGL_RED_SIZE,
    8,
    EGL_GREEN_SIZE,
    8,
    EGL_BLUE_SIZE,
    8,
    EGL_ALPHA_SIZE,
    8,
    EGL_DEPTH_SIZE,
    24,
    EGL_STENCIL_SIZE,
    8,
    EGL_NONE,
];

impl Egl {
    fn new() -> Result<Egl, Error> {
        // A plain, closable dlopen (not RTLD_NODELETE): see the module docs.
        // SAFETY: loading libEGL runs only its initialisers, which have no preconditions.
        let lib = unsafe { Library::open(Some("libEGL.so.1"), RTLD_NOW | RTLD_LOCAL) }
            .map_err(|e| missing("libEGL.so.1", EGL_PACKAGES, &e))?;
        // SAFETY: every symbol is looked up with the signature of the EGL 1.5 specification.
        unsafe {
            let get_platform_display: libloading::os::unix::Symbol<
                unsafe extern "C" fn(c_uint, *mut c_void, *const isize) -> EglDisplay,
            > = lib.get(b"eglGetPlatformDisplay\0").map_err(|_| {
                Error::Gl("libEGL.so.1 lacks eglGetPlatformDisplay (EGL 1.5 needed)".into())
            })?;
            let initialize: libloading::os::unix::Symbol<
                unsafe extern "C" fn(EglDisplay, *mut c_int, *mut c_int) -> c_uint,
            > = sym(&lib, b"eglInitialize\0")?;
            let choose_config: libloading::os::unix::Symbol<EglChooseConfig> =
                sym(&lib, b"eglChooseConfig\0")?;
            let bind_api: libloading::os::unix::Symbol<unsafe extern "C" fn(c_uint) -> c_uint> =
                sym(&lib, b"eglBindAPI\0")?;
            let create_context: libloading::os::unix::Symbol<
                unsafe extern "C" fn(EglDisplay, EglConfig, EglContext, *const c_int) -> EglContext,
            > = sym(&lib, b"eglCreateContext\0")?;
            let make_current: EglMakeCurrent = *sym(&lib, b"eglMakeCurrent\0")?;
            let destroy_context: unsafe extern "C" fn(EglDisplay, EglContext) -> c_uint =
                *sym(&lib, b"eglDestroyContext\0")?;
            let terminate: unsafe extern "C" fn(EglDisplay) -> c_uint =
                *sym(&lib, b"eglTerminate\0")?;
            let get_current_context: unsafe extern "C" fn() -> EglContext =
                *sym(&lib, b"eglGetCurrentContext\0")?;
            let mut contexts = egl_contexts();
            let (slot, choice) = Display::least_used(&displays(&lib), &contexts);
            // Terminates the display on an error unless other contexts still use it.
            let terminate_unused = |display| {
                if contexts[slot] == 0 {
                    terminate(display);
                }
            };

            let display = get_platform_display(choice.platform, choice.native, choice.attribs);
            let platform = choice.platform_name();
            if display.is_null() {
                return Err(Error::Gl(format!(
                    "EGL has no {platform} platform (Mesa's EGL is needed: install Debian's {EGL_PACKAGES})"
                )));
            }
            let (mut major, mut minor) = (0, 0);
            if initialize(display, &mut major, &mut minor) == 0 {
                return Err(Error::Gl(format!(
                    "eglInitialize failed on the {platform} platform (install Debian's {EGL_PACKAGES})"
                )));
            }
            let mut config: EglConfig = std::ptr::null_mut();
            let mut count = 0;
            if choose_config(display, CONFIG_ATTRIBS.as_ptr(), &mut config, 1, &mut count) == 0
                || count < 1
            {
                terminate_unused(display);
                return Err(Error::Gl(
                    "EGL offers no RGBA8 config with depth and OpenGL support".into(),
                ));
            }
            if bind_api(EGL_OPENGL_API) == 0 {
                terminate_unused(display);
                return Err(Error::Gl("EGL cannot bind the desktop OpenGL API".into()));
            }
            let context =
                create_context(display, config, std::ptr::null_mut(), [EGL_NONE].as_ptr());
            if context.is_null() {
                terminate_unused(display);
                return Err(Error::Gl("eglCreateContext failed".into()));
            }
            if make_current(display, std::ptr::null_mut(), std::ptr::null_mut(), context) == 0 {
                destroy_context(display, context);
                terminate_unused(display);
                return Err(Error::Gl("eglMakeCurrent without a surface failed".into()));
            }
            contexts[slot] += 1;
            Ok(Egl {
                display,
                slot,
                hardware: choice.hardware,
                context,
                make_current,
                get_current_context,
                destroy_context,
                terminate,
                _lib: lib,
            })
        }
    }
}

impl Egl {
    fn describe(&self) -> String {
        describe_current(&self._lib, b"eglGetProcAddress\0")
    }

    fn make_current(&self) -> Result<(), Error> {
        // SAFETY: display and context are this value's, alive until it drops.
        unsafe {
            if (self.get_current_context)() == self.context {
                return Ok(());
            }
            if (self.make_current)(
                self.display,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                self.context,
            ) == 0
            {
                return Err(Error::Gl("eglMakeCurrent failed".into()));
            }
        }
        Ok(())
    }
}

const GL_RENDERER: c_uint = 0x1F01;
const GL_VERSION: c_uint = 0x1F02;

type GetProcAddress = unsafe extern "C" fn(*const std::os::raw::c_char) -> *const c_void;

/// `GL_RENDERER` and `GL_VERSION` of the current context, through the platform's
/// `*GetProcAddress` named `getter` in `lib`; "unknown" if either is missing.
fn describe_current(lib: &Library, getter: &[u8]) -> String {
    type GetString = unsafe extern "C" fn(c_uint) -> *const std::os::raw::c_char;
    // SAFETY: `getter` is eglGetProcAddress or OSMesaGetProcAddress, which both return
    // glGetString's address (or null) for its name; glGetString is called on the context
    // made current just before, and returns static NUL-terminated strings or null.
    unsafe {
        let Ok(get_proc) = lib.get::<GetProcAddress>(getter) else {
            return "unknown".into();
        };
        let address = get_proc(c"glGetString".as_ptr());
        if address.is_null() {
            return "unknown".into();
        }
        let get_string: GetString = std::mem::transmute(address);
        let text = |name| {
            let p = get_string(name);
            (!p.is_null()).then(|| std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned())
        };
        match (text(GL_RENDERER), text(GL_VERSION)) {
            (Some(r), Some(v)) => format!("{r}, OpenGL {v}"),
            (Some(r), None) => r,
            _ => "unknown".into(),
        }
    }
}

unsafe fn sym<T: Copy>(
    lib: &Library,
    name: &[u8],
) -> Result<libloading::os::unix::Symbol<T>, Error> {
    // SAFETY: the caller names the symbol's true type.
    unsafe { lib.get(name) }.map_err(|_| {
        Error::Gl(format!(
            "GL library lacks {}",
            String::from_utf8_lossy(&name[..name.len() - 1])
        ))
    })
}

impl Drop for Egl {
    fn drop(&mut self) {
        let mut contexts = egl_contexts();
        contexts[self.slot] -= 1;
        // SAFETY: display and context were created by this value and are released once; the
        // display is terminated only when no other context is made on it.
        unsafe {
            if (self.get_current_context)() == self.context {
                (self.make_current)(
                    self.display,
                    std::ptr::null_mut(),
                    std::ptr::null_mut(),
                    std::ptr::null_mut(),
                );
            }
            (self.destroy_context)(self.display, self.context);
            if contexts[self.slot] == 0 {
                (self.terminate)(self.display);
            }
        }
    }
}
