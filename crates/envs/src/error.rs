use std::path::PathBuf;

/// What can go wrong when making or stepping an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(
        "MuJoCo model asset {name} is missing at {path}: run `scripts/setup.sh` from the repository root \
         (it lays out the Gymnasium 1.4.0 assets), or set RPSA_ASSETS_DIR to a folder holding them"
    )]
    AssetMissing { name: String, path: PathBuf },
    #[error(
        "MuJoCo model asset {path} has SHA-256 {found}, not the pinned {expected} of Gymnasium 1.4.0: \
         rerun `scripts/setup.sh` (delete .deps/gymnasium-1.4.0 first) or point RPSA_ASSETS_DIR at Gymnasium 1.4.0's assets"
    )]
    AssetHash {
        path: PathBuf,
        expected: String,
        found: String,
    },
    #[error("unknown MuJoCo model asset {0:?}; known: {1}")]
    UnknownAsset(String, String),
    #[error(
        "linked MuJoCo library is version {found}, but this build needs {expected}: run `scripts/setup.sh` \
         (it lays out MuJoCo 3.17.0), or point MUJOCO_DYNAMIC_LINK_DIR at a MuJoCo 3.17.0 lib/ folder and rebuild"
    )]
    MujocoVersion { expected: String, found: String },
    #[error("MuJoCo failed to load {path}: {message}")]
    ModelLoad { path: PathBuf, message: String },
    #[error("{env}: action has {got} entries, the action space has {expected}")]
    ActionDim {
        env: String,
        expected: usize,
        got: usize,
    },
    #[error("{env}: action entry {index} is {value}, not a finite number")]
    ActionNotFinite {
        env: String,
        index: usize,
        value: f64,
    },
    /// An observation or reward the environment gave that is not a finite
    /// number, caught by the episode loop where it arose.
    #[error("{env}: non-finite {what} = {value} at episode step {step} (0: the reset)")]
    NotFinite {
        env: String,
        /// `observation[i]` or `reward`.
        what: String,
        value: f64,
        step: usize,
    },
    #[error("{env}: state has the wrong shape: {message}")]
    BadState { env: String, message: String },
    #[error("unknown environment {id:?}; available: {available}")]
    UnknownEnv { id: String, available: String },
    #[error("{env}: unknown keyword argument {key:?}; accepted: {accepted}")]
    UnknownKwarg {
        env: String,
        key: String,
        accepted: String,
    },
    #[error("{env}: keyword argument {key}: {message}")]
    BadKwarg {
        env: String,
        key: String,
        message: String,
    },
    /// An environment implemented outside this crate (e.g. a Python
    /// `gymnasium.Env` stepped through the `rpsa` package) failed.
    #[error("{env}: {message}")]
    Foreign { env: String, message: String },
    #[error("replay input: {0}")]
    BadReplay(String),
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
