//! OSMesa: Mesa's off-screen software renderer, a context drawing into a buffer of our own.

use std::ffi::c_void;
use std::os::raw::{c_int, c_uint};

use libloading::os::unix::{Library, RTLD_LOCAL, RTLD_NOW};

use super::{describe_current, missing, sym, OSMESA_PACKAGES};
use crate::mj::Error;

const OSMESA_RGBA: c_uint = 0x1908;
const GL_UNSIGNED_BYTE: c_uint = 0x1401;

pub(super) struct OsMesa {
    context: *mut c_void,
    make_current: unsafe extern "C" fn(*mut c_void, *mut c_void, c_uint, c_int, c_int) -> u8,
    get_current_context: unsafe extern "C" fn() -> *mut c_void,
    destroy: unsafe extern "C" fn(*mut c_void),
    /// The window buffer OSMesa draws into (MuJoCo renders to its own offscreen FBO), and
    /// the pointer OSMesa is given, taken once: the vector itself is not touched again.
    _buffer: Vec<u8>,
    buffer_ptr: *mut c_void,
    width: c_int,
    height: c_int,
    _lib: Library,
}

impl OsMesa {
    pub(super) fn new(width: u32, height: u32) -> Result<OsMesa, Error> {
        // SAFETY: loading libOSMesa runs only its initialisers.
        let lib = unsafe { Library::open(Some("libOSMesa.so.8"), RTLD_NOW | RTLD_LOCAL) }
            .or_else(|_| unsafe { Library::open(Some("libOSMesa.so"), RTLD_NOW | RTLD_LOCAL) })
            .map_err(|e| missing("libOSMesa.so.8", OSMESA_PACKAGES, &e))?;
        // SAFETY: symbols are looked up with the signatures of Mesa's osmesa.h.
        unsafe {
            let create: libloading::os::unix::Symbol<
                unsafe extern "C" fn(c_uint, c_int, c_int, c_int, *mut c_void) -> *mut c_void,
            > = sym(&lib, b"OSMesaCreateContextExt\0")?;
            let make_current: unsafe extern "C" fn(
                *mut c_void,
                *mut c_void,
                c_uint,
                c_int,
                c_int,
            ) -> u8 = *sym(&lib, b"OSMesaMakeCurrent\0")?;
            let get_current_context: unsafe extern "C" fn() -> *mut c_void =
                *sym(&lib, b"OSMesaGetCurrentContext\0")?;
            let destroy: unsafe extern "C" fn(*mut c_void) = *sym(&lib, b"OSMesaDestroyContext\0")?;
            let context = create(OSMESA_RGBA, 24, 8, 0, std::ptr::null_mut());
            if context.is_null() {
                return Err(Error::Gl("OSMesaCreateContextExt failed".into()));
            }
            let (width, height) = (width.max(1) as c_int, height.max(1) as c_int);
            let mut buffer = vec![0u8; 4 * width as usize * height as usize];
            let osmesa = OsMesa {
                context,
                make_current,
                get_current_context,
                destroy,
                buffer_ptr: buffer.as_mut_ptr().cast(),
                _buffer: buffer,
                width,
                height,
                _lib: lib,
            };
            osmesa.make_current()?;
            Ok(osmesa)
        }
    }
}

impl OsMesa {
    pub(super) fn describe(&self) -> String {
        describe_current(&self._lib, b"OSMesaGetProcAddress\0")
    }

    pub(super) fn make_current(&self) -> Result<(), Error> {
        // SAFETY: the context and its window buffer (width×height RGBA bytes) are this
        // value's; OSMesa writes into the buffer only while the value lives.
        unsafe {
            if (self.get_current_context)() == self.context {
                return Ok(());
            }
            if (self.make_current)(
                self.context,
                self.buffer_ptr,
                GL_UNSIGNED_BYTE,
                self.width,
                self.height,
            ) == 0
            {
                return Err(Error::Gl("OSMesaMakeCurrent failed".into()));
            }
        }
        Ok(())
    }
}

impl Drop for OsMesa {
    fn drop(&mut self) {
        // SAFETY: the context was created by this value and is destroyed once.
        unsafe { (self.destroy)(self.context) }
    }
}
