//! The extension finds `libmujoco.so.3.17.0` in the `mujoco` package installed
//! beside it (`site-packages/mujoco/`, from PyPI's `mujoco==3.17.0`) through
//! an rpath relative to itself (`site-packages/rpsa/_core.abi3.so`). The
//! package's `__init__.py` also loads that library (by path) before importing
//! the extension, so an install layout the rpath does not fit still works,
//! and a missing or mismatched `mujoco` is an ImportError naming the fix.
//! (Linking needs the library at build time too: `scripts/setup.sh` lays it
//! out in `.deps/`, where `.cargo/config.toml` points mujoco-rs.)
fn main() {
    println!("cargo::rustc-link-arg-cdylib=-Wl,-rpath,$ORIGIN/../mujoco");
}
