//! Helpers for the build scripts of the crates whose binaries link MuJoCo.
//!
//! mujoco-rs links `libmujoco.so` dynamically but sets no rpath, so a binary
//! built against `.deps/mujoco-3.17.0/lib` would fail to start (exit 127)
//! unless `LD_LIBRARY_PATH` points there. `cargo::rustc-link-arg` only reaches
//! the targets of the package whose build script emits it, so every package
//! with binaries, tests or benches that link MuJoCo calls [`emit_mujoco_rpath`]
//! from its own `build.rs`.

use std::path::Path;

/// The environment variable mujoco-rs reads (set by `.cargo/config.toml`).
pub const MUJOCO_DIR_VAR: &str = "MUJOCO_DYNAMIC_LINK_DIR";

/// Emits `-Wl,-rpath,<dir>` for the MuJoCo library directory, and a clear
/// build error (not a linker error) where the library is missing.
pub fn emit_mujoco_rpath() {
    println!("cargo::rerun-if-env-changed={MUJOCO_DIR_VAR}");
    let Ok(dir) = std::env::var(MUJOCO_DIR_VAR) else {
        println!(
            "cargo::error={MUJOCO_DIR_VAR} is not set: run `scripts/setup.sh` from the repository \
             root (it lays out MuJoCo 3.17.0 in .deps/), or export {MUJOCO_DIR_VAR}=/abs/path/to/mujoco-3.17.0/lib"
        );
        return;
    };
    let lib = Path::new(&dir).join("libmujoco.so");
    println!("cargo::rerun-if-changed={}", lib.display());
    if !lib.is_file() {
        println!(
            "cargo::error=MuJoCo 3.17.0 is missing: {} does not exist. Run `scripts/setup.sh` from the \
             repository root, or point {MUJOCO_DIR_VAR} at the lib/ folder of a MuJoCo 3.17.0 install",
            lib.display()
        );
        return;
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
}

/// Like [`emit_mujoco_rpath`], for packages that link MuJoCo only when
/// Cargo's feature unification enables it (e.g. through a dev-dependency on
/// `rpsa-envs` in a workspace-wide test build): emits the rpath when the
/// library is there and stays silent otherwise.
pub fn emit_mujoco_rpath_if_present() {
    println!("cargo::rerun-if-env-changed={MUJOCO_DIR_VAR}");
    if let Ok(dir) = std::env::var(MUJOCO_DIR_VAR) {
        let lib = Path::new(&dir).join("libmujoco.so");
        println!("cargo::rerun-if-changed={}", lib.display());
        if lib.is_file() {
            println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
        }
    }
}
