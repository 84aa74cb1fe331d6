//! Generates FFI bindings for Debian's MuJoCo 2.2.2 (`libmujoco-dev`) and links `libmujoco`.
//!
//! Debian ships no pkg-config file for MuJoCo, so the header and library are looked for in the
//! standard system locations (override with `MUJOCO_INCLUDE_DIR` / `MUJOCO_LIB_DIR`). A missing
//! system package stops the build with one line that names the package to install.

use std::env;
use std::path::{Path, PathBuf};
use std::process;

const INCLUDE_DIRS: &[&str] = &["/usr/include", "/usr/local/include"];
const LIB_DIRS: &[&str] = &[
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib",
    "/usr/local/lib",
];

fn fail(message: &str) -> ! {
    // cargo shows a build script's stderr; one line, then stop.
    eprintln!("error: {message}");
    process::exit(1);
}

fn find_dir(var: &str, defaults: &[&str], wanted: &str) -> Option<PathBuf> {
    println!("cargo:rerun-if-env-changed={var}");
    let candidates: Vec<PathBuf> = match env::var_os(var) {
        Some(dir) => vec![PathBuf::from(dir)],
        None => defaults.iter().map(PathBuf::from).collect(),
    };
    candidates.into_iter().find(|dir| dir.join(wanted).exists())
}

fn main() {
    let include = find_dir("MUJOCO_INCLUDE_DIR", INCLUDE_DIRS, "mujoco/mujoco.h").unwrap_or_else(
        || fail("MuJoCo headers not found (mujoco/mujoco.h): install Debian's libmujoco-dev (apt-get install libmujoco-dev)"),
    );
    let lib = find_dir("MUJOCO_LIB_DIR", LIB_DIRS, "libmujoco.so").unwrap_or_else(|| {
        fail("libmujoco.so not found: install Debian's libmujoco-dev (apt-get install libmujoco-dev)")
    });
    if env::var_os("LIBCLANG_PATH").is_none() && !libclang_present() {
        fail("libclang not found (bindgen needs it): install Debian's libclang1-14 and libclang-common-14-dev");
    }
    let header = include.join("mujoco/mujoco.h");
    println!("cargo:rerun-if-changed={}", header.display());
    println!("cargo:rustc-link-search=native={}", lib.display());
    println!("cargo:rustc-link-lib=dylib=mujoco");

    // bindgen panics on some failures (for example a libclang it cannot load); keep the
    // one-line promise by turning a panic into the same message as an error.
    std::panic::set_hook(Box::new(|_| {}));
    let generated = std::panic::catch_unwind(|| generate(&header, &include));
    let _ = std::panic::take_hook();
    let bindings = match generated {
        Ok(Ok(b)) => b,
        Ok(Err(e)) => fail(&bindgen_failure(&e)),
        Err(panic) => {
            let text = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            fail(&bindgen_failure(&text))
        }
    };
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("mujoco_bindings.rs"))
        .unwrap_or_else(|e| fail(&format!("cannot write bindings to {}: {e}", out.display())));
}

fn generate(header: &Path, include: &Path) -> Result<bindgen::Bindings, String> {
    bindgen::Builder::default()
        .header(header.to_string_lossy().into_owned())
        .clang_arg(format!("-I{}", include.display()))
        // Only MuJoCo's own names: the build stays fast and math.h's duplicate
        // FP_* macros never reach the output.
        .allowlist_function("mj.*")
        .allowlist_type("mj.*")
        .allowlist_var("mj.*")
        .layout_tests(false)
        .prepend_enum_name(false)
        .derive_default(true)
        .generate()
        .map_err(|e| e.to_string())
}

/// Whether a libclang shared library is in one of the places clang-sys searches on Debian.
fn libclang_present() -> bool {
    let mut dirs: Vec<PathBuf> = LIB_DIRS.iter().map(PathBuf::from).collect();
    if let Ok(entries) = std::fs::read_dir("/usr/lib") {
        dirs.extend(
            entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("llvm-"))
                })
                .map(|p| p.join("lib")),
        );
    }
    dirs.iter().any(|dir| {
        std::fs::read_dir(dir).is_ok_and(|entries| {
            entries.flatten().any(|e| {
                let n = e.file_name().to_string_lossy().into_owned();
                (n.starts_with("libclang.so") || n.starts_with("libclang-1"))
                    && !n.starts_with("libclang-cpp")
            })
        })
    })
}

/// Turns bindgen's failure into one line that says which Debian package fixes it.
fn bindgen_failure(detail: &str) -> String {
    let first = detail.lines().next().unwrap_or(detail);
    if detail.contains("libclang") {
        format!("bindgen cannot load libclang ({first}): install Debian's libclang1-14 and libclang-common-14-dev")
    } else if detail.contains("stddef.h") || detail.contains("file not found") {
        format!("bindgen cannot find system C headers ({first}): install Debian's libclang-common-14-dev")
    } else {
        format!("bindgen failed on mujoco.h: {first}")
    }
}
