//! The Gymnasium 1.4.0 MJCF assets and the MuJoCo library version check.

use std::path::{Path, PathBuf};

use mujoco_rs::wrappers::MjModel;
use sha2::{Digest, Sha256};

use crate::EnvError;

/// MuJoCo version this build is pinned to, as `mj_version()` reports it
/// (`mjVERSION_HEADER`: major·10⁶ + minor·10³ + patch since MuJoCo 3.4).
pub const MUJOCO_VERSION: u32 = 3_017_000;

/// SHA-256 of each asset in Gymnasium 1.4.0's `gymnasium/envs/mujoco/assets/`
/// (the wheel itself is pinned by hash in `scripts/setup.sh`).
pub const ASSET_SHA256: &[(&str, &str)] = &[
    (
        "ant.xml",
        "cd5f83ef0ea35b0969e65d360c5bacd5b74ccaef6b27e4433b5168c605e3e2be",
    ),
    (
        "half_cheetah.xml",
        "11797a5d69e8ac955e89ca6fdd3a0087f1c990094fda401ac51420de1b6c5494",
    ),
    (
        "hopper.xml",
        "3ce93a055ffdcd83c0c701d2400768e40d2cbb9532f3c4ae33377c27f8b39f9e",
    ),
    (
        "humanoid.xml",
        "85816f372c826d2094b4a598918233bd9c5843b2439119eece2733bdc2e0d073",
    ),
    (
        "humanoidstandup.xml",
        "9f72a3c4ef956d0d8b1fb555a6ae1a5c22334c5c58cf814ef987ea4d3880e8fc",
    ),
    (
        "inverted_double_pendulum.xml",
        "2b4eadf03bd79a8772abd4c1a626b5755747f841801a694ea9528cc49211ba46",
    ),
    (
        "inverted_pendulum.xml",
        "80910a9af85cd47072be82d6f92c5e6a115d0eecc3eb464e58542b285c89fb7f",
    ),
    (
        "point.xml",
        "d0f71754a08c82fb4421801c56abeab45f7c186aa55f88809909a8ae2ff5c24f",
    ),
    (
        "pusher.xml",
        "561fb1a4f254afbbcdaf44b980aeaeb1a77ed67773f5f4d1653ecf2e1457dff5",
    ),
    (
        "pusher_v5.xml",
        "3c9a717f6d2cecd555ab9b78694dba71019fa233230c68c8197ebb07d6713879",
    ),
    (
        "reacher.xml",
        "3fabc64fc738326485a8231a9a649f784090a0c3d8215f8d2ccd6038b8e60cc4",
    ),
    (
        "swimmer.xml",
        "25b0d46bf5522920fea6a579353aee39d391ad9e2a0574b53f83704c11b21b12",
    ),
    (
        "walker2d.xml",
        "ac13373c7ac9003a5311c4704b314ed11149b3dd7600bbc02770487300f9ad2d",
    ),
    (
        "walker2d_v5.xml",
        "6bed53a6cc3ca73c4fe8ac3486d3b4228927264a6454f4ef16d3eed3c58bc09d",
    ),
];

/// The folder holding the assets: `$RPSA_ASSETS_DIR` if set, else the
/// repository's `.deps/gymnasium-1.4.0/assets` (fixed at build time).
pub fn assets_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("RPSA_ASSETS_DIR") {
        return PathBuf::from(dir);
    }
    match option_env!("RPSA_DEFAULT_ASSETS_DIR") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(".deps/gymnasium-1.4.0/assets"),
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The path of asset `name` (e.g. `"hopper.xml"`), checked to exist and to
/// have Gymnasium 1.4.0's SHA-256.
pub fn asset_path(name: &str) -> Result<PathBuf, EnvError> {
    let Some((_, expected)) = ASSET_SHA256.iter().find(|(n, _)| *n == name) else {
        let known: Vec<&str> = ASSET_SHA256.iter().map(|(n, _)| *n).collect();
        return Err(EnvError::UnknownAsset(name.to_string(), known.join(", ")));
    };
    let path = assets_dir().join(name);
    if !path.is_file() {
        return Err(EnvError::AssetMissing {
            name: name.to_string(),
            path,
        });
    }
    let bytes = std::fs::read(&path).map_err(|source| EnvError::Io {
        path: path.clone(),
        source,
    })?;
    let found = hex(&Sha256::digest(&bytes));
    if found != *expected {
        return Err(EnvError::AssetHash {
            path,
            expected: expected.to_string(),
            found,
        });
    }
    Ok(path)
}

/// Checks that the linked MuJoCo library is the pinned version (mujoco-rs
/// would panic on a mismatch; this turns it into an error).
pub fn check_mujoco_version() -> Result<(), EnvError> {
    // SAFETY: mj_version is a pure query of the loaded library.
    let found = unsafe { mujoco_rs::mujoco_c::mj_version() } as u32;
    if found != MUJOCO_VERSION {
        return Err(EnvError::MujocoVersion {
            expected: fmt_version(MUJOCO_VERSION),
            found: fmt_version(found),
        });
    }
    Ok(())
}

fn fmt_version(v: u32) -> String {
    format!("{}.{}.{}", v / 1_000_000, (v / 1000) % 1000, v % 1000)
}

/// Loads asset `name` after the version and hash checks.
pub fn load_model(name: &str) -> Result<MjModel, EnvError> {
    check_mujoco_version()?;
    let path = asset_path(name)?;
    load_model_file(&path)
}

/// Loads an MJCF file (no hash check: for user models).
pub fn load_model_file(path: &Path) -> Result<MjModel, EnvError> {
    check_mujoco_version()?;
    // mujoco-rs passes the path as a C string (and panics on a NUL byte).
    if path.to_str().is_none_or(|p| p.contains('\0')) {
        return Err(EnvError::ModelLoad {
            path: path.to_path_buf(),
            message: "not a valid UTF-8 path without NUL bytes".into(),
        });
    }
    MjModel::from_xml(path).map_err(|e| EnvError::ModelLoad {
        path: path.to_path_buf(),
        message: format!("{e:?}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_formats() {
        assert_eq!(fmt_version(3_017_000), "3.17.0");
        assert_eq!(fmt_version(3_020_001), "3.20.1");
    }

    #[test]
    fn linked_library_is_pinned_version() {
        check_mujoco_version().unwrap();
    }

    #[test]
    fn unknown_asset_lists_known_ones() {
        let e = asset_path("nope.xml").unwrap_err().to_string();
        assert!(e.contains("hopper.xml"), "{e}");
    }
}
