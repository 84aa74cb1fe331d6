//! What differs between Debian's MuJoCo 2.2 and current MuJoCo (3.x, 4.x), in one place. The
//! `mujoco3` cfg is set by build.rs when it builds against headers of MuJoCo 3 or later.

use std::ffi::CStr;
use std::os::raw::c_char;

use super::ffi;

/// MuJoCo's boolean fields: `mjtByte` (an unsigned char) in 2.2, `bool` in the bindings of
/// current MuJoCo.
pub(crate) trait Flag: Copy {
    /// Whether the flag is set.
    fn is_set(self) -> bool;
}

impl Flag for u8 {
    fn is_set(self) -> bool {
        self != 0
    }
}

impl Flag for bool {
    fn is_set(self) -> bool {
        self
    }
}

/// Longest virtual file name, NUL included.
#[cfg(not(mujoco3))]
pub(crate) const MAX_VFS_NAME: usize = ffi::mjMAXVFSNAME as usize;
/// Current MuJoCo has no fixed limit; file names are paths.
#[cfg(mujoco3)]
pub(crate) const MAX_VFS_NAME: usize = 1024;

/// Compiles `xml` held in memory as the virtual file `name`; `err` receives MuJoCo's message.
/// Returns NULL on failure, like `mj_loadXML`.
///
/// # Safety
/// `err` must be writable for its whole length.
#[cfg(not(mujoco3))]
pub(crate) unsafe fn load_xml_from_memory(
    xml: &str,
    name: &CStr,
    err: &mut [c_char],
) -> Result<*mut ffi::mjModel, String> {
    let size = i32::try_from(xml.len()).map_err(|_| "model text is too large".to_string())?;
    // mjVFS is about 2 MB: allocate it zeroed on the heap, never on the stack.
    // SAFETY: mjVFS is plain data (ints, chars, pointers); all-zero is a valid value.
    let mut vfs: Box<ffi::mjVFS> = unsafe { Box::<ffi::mjVFS>::new_zeroed().assume_init() };
    // SAFETY: vfs points to a valid mjVFS; the file name is NUL-terminated and shorter than
    // mjMAXVFSNAME (checked by the caller); after mj_makeEmptyFileVFS returns 0 the last slot
    // holds `size` writable bytes. mj_deleteVFS frees what mj_makeEmptyFileVFS allocated.
    unsafe {
        ffi::mj_defaultVFS(&mut *vfs);
        if ffi::mj_makeEmptyFileVFS(&mut *vfs, name.as_ptr(), size) != 0 {
            ffi::mj_deleteVFS(&mut *vfs);
            return Err("cannot stage model text in memory".into());
        }
        let slot = (vfs.nfile - 1) as usize;
        std::ptr::copy_nonoverlapping(xml.as_ptr(), vfs.filedata[slot] as *mut u8, xml.len());
        let raw = ffi::mj_loadXML(name.as_ptr(), &*vfs, err.as_mut_ptr(), err.len() as i32);
        ffi::mj_deleteVFS(&mut *vfs);
        Ok(raw)
    }
}

/// As above, for current MuJoCo: its VFS is opaque and copies buffers added to it.
///
/// # Safety
/// `err` must be writable for its whole length.
#[cfg(mujoco3)]
pub(crate) unsafe fn load_xml_from_memory(
    xml: &str,
    name: &CStr,
    err: &mut [c_char],
) -> Result<*mut ffi::mjModel, String> {
    let size = i32::try_from(xml.len()).map_err(|_| "model text is too large".to_string())?;
    // SAFETY: mjVFS is a handle that mj_defaultVFS initialises; all-zero is what it expects
    // before that. mj_addBufferVFS copies `size` bytes from xml; mj_deleteVFS frees the copy.
    unsafe {
        let mut vfs: Box<ffi::mjVFS> = Box::<ffi::mjVFS>::new_zeroed().assume_init();
        ffi::mj_defaultVFS(&mut *vfs);
        if ffi::mj_addBufferVFS(&mut *vfs, name.as_ptr(), xml.as_ptr().cast(), size) != 0 {
            ffi::mj_deleteVFS(&mut *vfs);
            return Err("cannot stage model text in memory".into());
        }
        let raw = ffi::mj_loadXML(name.as_ptr(), &*vfs, err.as_mut_ptr(), err.len() as i32);
        ffi::mj_deleteVFS(&mut *vfs);
        Ok(raw)
    }
}

/// Turns `g` into a line from `a` to `b` of `width` pixels.
///
/// # Safety
/// `g` must point to an initialised `mjvGeom`.
pub(crate) unsafe fn connector(g: *mut ffi::mjvGeom, width: f64, a: [f64; 3], b: [f64; 3]) {
    // SAFETY: the caller's promise; MuJoCo only writes into g.
    unsafe {
        #[cfg(not(mujoco3))]
        ffi::mjv_makeConnector(
            g,
            ffi::mjGEOM_LINE as i32,
            width,
            a[0],
            a[1],
            a[2],
            b[0],
            b[1],
            b[2],
        );
        #[cfg(mujoco3)]
        ffi::mjv_connector(g, ffi::mjGEOM_LINE as i32, width, a.as_ptr(), b.as_ptr());
    }
}

/// What MuJoCo 2.2 does not know of today's models: `(attribute or keyword, where)`.
#[cfg(not(mujoco3))]
const NEWER_THAN_22: [(&str, &str); 7] = [
    (
        "implicitfast",
        "integrator=\"implicitfast\" (2.2 has implicit)",
    ),
    ("kv", "kv on <position>"),
    ("dampratio", "dampratio on <position>"),
    ("inheritrange", "inheritrange on <position>"),
    ("resolution", "resolution on <camera>"),
    ("gravcomp", "gravcomp on <body>"),
    ("autolimits", "autolimits"),
];

/// For a model that MuJoCo 2.2 rejected because it uses something newer (MuJoCo's message
/// `text`), one line naming it, where it is, and the build that loads it; `None` otherwise.
#[cfg(not(mujoco3))]
pub(crate) fn newer_feature(text: &str, shown: &str) -> Option<String> {
    let quoted = |after: &str| -> Option<String> {
        let rest = &text[text.find(after)? + after.len()..];
        let rest = rest.strip_prefix('\'')?;
        Some(rest[..rest.find('\'')?].to_string())
    };
    let word = quoted("unrecognized attribute: ").or_else(|| quoted("invalid keyword: "))?;
    let what = NEWER_THAN_22.iter().find(|(w, _)| *w == word)?.1;
    let line = text
        .rfind("line ")
        .and_then(|i| text[i + 5..].split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse::<u32>().ok())
        .unwrap_or(0);
    let place = if line > 0 {
        format!("{shown}:{line}")
    } else {
        format!("{shown} (in a file it includes)")
    };
    Some(format!(
        "{place}: {what} is newer than MuJoCo 2.2; the current-MuJoCo build loads it (MUJOCO_DIR=… cargo build --release, see docs/models.md), or edit the model for 2.2"
    ))
}

/// Current MuJoCo loads what it rejects for other reasons only.
#[cfg(mujoco3)]
pub(crate) fn newer_feature(_text: &str, _shown: &str) -> Option<String> {
    None
}

/// MuJoCo's warning kinds in `mjtWarning` order, as simrun reports them; `{}` is the
/// warning's `lastinfo` (a degree of freedom, an actuator or a count). 2.2 has eight kinds;
/// 3.x dropped "too many visual geoms".
#[cfg(not(mujoco3))]
pub const WARNING_KINDS: [&str; 8] = [
    "inertia matrix too close to singular at DOF {}",
    "too many contacts ({} in the contact list)",
    "too many constraints ({})",
    "too many visual geoms ({})",
    "Nan, Inf or huge value in QPOS at DOF {}: the simulation is unstable",
    "Nan, Inf or huge value in QVEL at DOF {}: the simulation is unstable",
    "Nan, Inf or huge value in QACC at DOF {}: the simulation is unstable",
    "Nan, Inf or huge value in CTRL at actuator {}: the simulation is unstable",
];
/// As above, for current MuJoCo.
#[cfg(mujoco3)]
pub const WARNING_KINDS: [&str; 7] = [
    "inertia matrix too close to singular at DOF {}",
    "too many contacts ({} in the contact list)",
    "too many constraints ({})",
    "Nan, Inf or huge value in QPOS at DOF {}: the simulation is unstable",
    "Nan, Inf or huge value in QVEL at DOF {}: the simulation is unstable",
    "Nan, Inf or huge value in QACC at DOF {}: the simulation is unstable",
    "Nan, Inf or huge value in CTRL at actuator {}: the simulation is unstable",
];
const _: () = assert!(WARNING_KINDS.len() == ffi::mjNWARNING as usize);

/// The two bodies of a `<pair>` or `<exclude>` signature: `(b1 + 1) << 16 | (b2 + 1)` in 2.2,
/// `b1 << 16 | b2` in current MuJoCo.
pub(crate) fn signature_bodies(signature: i32) -> [usize; 2] {
    #[cfg(not(mujoco3))]
    const OFFSET: i32 = 1;
    #[cfg(mujoco3)]
    const OFFSET: i32 = 0;
    [
        ((signature >> 16) - OFFSET).max(0) as usize,
        ((signature & 0xFFFF) - OFFSET).max(0) as usize,
    ]
}
