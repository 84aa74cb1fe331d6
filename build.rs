//! Generates FFI bindings for MuJoCo and links `libmujoco`.
//!
//! The default build uses Debian's MuJoCo 2.2.2 (`libmujoco-dev`). Debian ships no pkg-config
//! file for MuJoCo, so the header and library are looked for in the standard system locations
//! (override with `MUJOCO_INCLUDE_DIR` / `MUJOCO_LIB_DIR`). A missing system package stops the
//! build with one line that names the package to install.
//!
//! `MUJOCO_DIR` builds against current MuJoCo instead: the folder of the PyPI `mujoco` wheel,
//! which holds `libmujoco.so.X.Y.Z` and `include/mujoco/*.h`. The library has no unversioned
//! name there, so a `libmujoco.so` link to it is made in the build's own folder, and the
//! binary gets an rpath to `MUJOCO_DIR` so it finds the library without `LD_LIBRARY_PATH`.
//! Headers of MuJoCo 3 or later set the `mujoco3` cfg, which `src/mj/` reads.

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

/// The include folder and the folder holding a `libmujoco.so` of the `MUJOCO_DIR` build.
fn current_mujoco(dir: &Path, out: &Path) -> (PathBuf, PathBuf) {
    let include = dir.join("include");
    if !include.join("mujoco/mujoco.h").is_file() {
        fail(&format!(
            "MUJOCO_DIR={}: no include/mujoco/mujoco.h there (point it at the folder of the PyPI mujoco package: python -c 'import mujoco,os;print(os.path.dirname(mujoco.__file__))')",
            dir.display()
        ));
    }
    let library = std::fs::read_dir(dir)
        .ok()
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("libmujoco.so"))
        })
        .max()
        .unwrap_or_else(|| {
            fail(&format!(
                "MUJOCO_DIR={}: no libmujoco.so.* there",
                dir.display()
            ))
        });
    let link = out.join("libmujoco.so");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&library, &link)
        .unwrap_or_else(|e| fail(&format!("cannot link {}: {e}", link.display())));
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    // Tests that run a copy of the binary as another user give it a readable copy of this.
    println!(
        "cargo:rustc-env=SIMRUN_MUJOCO_LIBRARY={}",
        library.display()
    );
    (include, out.to_path_buf())
}

/// `mjVERSION_HEADER` of a `mujoco.h`.
fn header_version(header: &Path) -> i64 {
    std::fs::read_to_string(header)
        .ok()
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.trim().strip_prefix("#define mjVERSION_HEADER"))
                .and_then(|v| v.trim().parse().ok())
        })
        .unwrap_or(0)
}

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DIR");
    println!("cargo:rustc-check-cfg=cfg(mujoco3)");
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let (include, lib) = match env::var_os("MUJOCO_DIR") {
        Some(dir) => current_mujoco(Path::new(&dir), &out),
        None => (
            find_dir("MUJOCO_INCLUDE_DIR", INCLUDE_DIRS, "mujoco/mujoco.h").unwrap_or_else(
                || fail("MuJoCo headers not found (mujoco/mujoco.h): install Debian's libmujoco-dev (apt-get install libmujoco-dev)"),
            ),
            find_dir("MUJOCO_LIB_DIR", LIB_DIRS, "libmujoco.so").unwrap_or_else(|| {
                fail("libmujoco.so not found: install Debian's libmujoco-dev (apt-get install libmujoco-dev)")
            }),
        ),
    };
    if env::var_os("LIBCLANG_PATH").is_none() && !libclang_present() {
        fail("libclang not found (bindgen needs it): install Debian's libclang1-14 and libclang-common-14-dev");
    }
    let header = include.join("mujoco/mujoco.h");
    println!("cargo:rerun-if-changed={}", header.display());
    // MuJoCo 3 numbered its headers 3xx; 4.0.1 writes 4000001.
    if header_version(&header) >= 300 {
        println!("cargo:rustc-cfg=mujoco3");
    }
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
