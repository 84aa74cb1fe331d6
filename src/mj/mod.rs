//! The only module that touches MuJoCo's C API and the headless GL libraries.
//!
//! Everything here is a safe type over a C object whose `Drop` frees it: [`Model`] (shared,
//! `Send + Sync`), [`Data`] (borrows its model), [`Renderer`] (`!Send`: it lives on the thread
//! whose GL context is current). Names become ids through lookups that return `Option`, and ids
//! and sizes are checked in Rust before any call, so user input never reaches MuJoCo's error
//! handler. That handler is still replaced at start-up ([`init`]): if MuJoCo reports an internal
//! error anyway, simrun prints it on one line and exits with [`EXIT_MUJOCO_FATAL`] instead of
//! blocking on stdin as the default handler does.

mod collision;
mod compat;
mod data;
mod error;
mod ffi;
mod gl;
mod model;
mod render;

use std::ffi::CStr;
use std::os::raw::c_char;
use std::sync::Once;

pub use collision::{Contact, GeomId, GeomShape};
pub use data::Data;
pub use gl::{GlBackend, GlRequest};
pub use model::{
    ActuatorId, ActuatorSpec, Bias, BodyId, CameraId, ChainBody, ChainJoint, Gain, Integrator,
    JointKind, KeyId, Model, SiteId,
};
pub use render::{Camera, Decorations, Renderer};

/// How many kinds of warning MuJoCo counts ([`Data::warning_counts`]'s length).
pub(crate) const WARNING_KIND_COUNT: usize = compat::WARNING_KINDS.len();

pub use error::Error;

/// Exit code used when MuJoCo reports a fatal internal error.
pub const EXIT_MUJOCO_FATAL: i32 = 70;

/// Version of the MuJoCo headers simrun was compiled against, e.g. 222 for 2.2.2.
pub const HEADER_VERSION: i32 = ffi::mjVERSION_HEADER as i32;

/// Version of the loaded MuJoCo library, e.g. 222 for 2.2.2.
pub fn library_version() -> i32 {
    // SAFETY: mj_version takes no arguments and only returns a constant.
    unsafe { ffi::mj_version() }
}

extern "C" fn fatal_error(message: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message that lives for this call.
    let text = unsafe { CStr::from_ptr(message) }.to_string_lossy();
    eprintln!("simrun: MuJoCo fatal error: {}", text.trim());
    // Returning would let MuJoCo continue on corrupted state; unwinding out of an extern "C"
    // function aborts. Exit without running destructors: MuJoCo's state cannot be trusted.
    std::process::exit(EXIT_MUJOCO_FATAL);
}

extern "C" fn record_warning(_message: *const c_char) {
    // MuJoCo's default handler prints to stdout. simrun reads the warning from the mjData it
    // was raised in instead (`Data::new_warning`): a process-wide last message would let one
    // sweep cell quote another cell's warning.
}

/// Checks that the MuJoCo library matches the headers and installs simrun's error handlers.
/// Idempotent; every constructor in this module calls it.
pub fn init() -> Result<(), Error> {
    static INSTALL: Once = Once::new();
    let lib = library_version();
    if lib != HEADER_VERSION {
        return Err(Error::Setup(format!(
            "MuJoCo library version {} does not match the headers simrun was built with ({}); rebuild simrun against the installed libmujoco-dev",
            version_text(lib),
            version_text(HEADER_VERSION)
        )));
    }
    INSTALL.call_once(|| {
        // SAFETY: the handlers are plain function pointers with the C signature MuJoCo expects;
        // they are written once, before any other MuJoCo call of this process.
        unsafe {
            ffi::mju_user_error = Some(fatal_error);
            ffi::mju_user_warning = Some(record_warning);
        }
    });
    Ok(())
}

/// "2.2.2" for 222 (MuJoCo 2 and 3 number versions with three digits), "4.0.1" for 4000001
/// (MuJoCo 4: major × 10⁶ + minor × 10³ + patch).
pub fn version_text(v: i32) -> String {
    if v >= 1_000_000 {
        format!("{}.{}.{}", v / 1_000_000, (v / 1000) % 1000, v % 1000)
    } else {
        format!("{}.{}.{}", v / 100, (v / 10) % 10, v % 10)
    }
}
