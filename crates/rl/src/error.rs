//! Errors of the RL crate.

/// Everything that can go wrong in `rpsa-agents`.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// A configuration field outside its allowed range.
    #[error("invalid {learner} config: `{field}` = {value}; allowed: {allowed}")]
    Config {
        /// The learner whose settings they are ("SAC", "TD3").
        learner: &'static str,
        field: &'static str,
        value: String,
        allowed: &'static str,
    },
    /// A vector of the wrong length (observation, action, flat parameters...).
    #[error("{what}: expected length {expected}, got {got}")]
    Dim {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// A non-finite (NaN or infinite) input value.
    #[error("{what}: non-finite value {value} at index {index}")]
    NonFiniteInput {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// Action bounds that are not finite or not `low < high`.
    #[error(
        "action bounds: coordinate {index} has low {low}, high {high}; both must be finite with low < high"
    )]
    ActionBounds { index: usize, low: f64, high: f64 },
    /// A loss became NaN or infinite; the update was not applied.
    #[error("non-finite {loss} loss ({value}) at update {update}; the update was not applied")]
    NonFiniteLoss {
        loss: &'static str,
        value: f64,
        update: u64,
    },
    /// A gradient became NaN or infinite; the update was not applied.
    #[error(
        "non-finite gradient of {network} parameter `{tensor}` at update {update}; the update was not applied"
    )]
    NonFiniteGradient {
        network: &'static str,
        tensor: String,
        update: u64,
    },
    /// A parameter became NaN or infinite after an optimiser step.
    #[error(
        "non-finite {network} parameter `{tensor}` after update {update}; the agent is poisoned and will not be saved"
    )]
    NonFiniteParameter {
        network: &'static str,
        tensor: String,
        update: u64,
    },
    /// An operation on an agent that earlier hit a non-finite parameter.
    #[error("the agent is poisoned by an earlier error ({0}); load a checkpoint")]
    Poisoned(String),
    /// The replay buffer holds fewer transitions than a batch needs.
    #[error("replay buffer holds {len} transitions; a batch needs at least {needed}")]
    BufferTooSmall { len: usize, needed: usize },
    /// A checkpoint that cannot be decoded.
    #[error("corrupt or incompatible {what} checkpoint: {reason}")]
    Checkpoint { what: &'static str, reason: String },
    /// A config or checkpoint names a gradient engine this build leaves out.
    #[error(
        "SAC engine \"{engine}\" is not in this build; rebuild with `--features {feature}` \
         (the cargo feature `{feature}` of rpsa-agents, rpsa-erl and rpsa-rl)"
    )]
    EngineNotBuilt {
        engine: &'static str,
        feature: &'static str,
    },
    /// An operation a learner does not implement.
    #[error("the {learner} learner does not implement {what}")]
    Unsupported {
        learner: &'static str,
        what: &'static str,
    },
    /// A policy file (safetensors or ONNX export) that cannot be written or read.
    #[error("policy file: {0}")]
    PolicyFile(String),
    /// An error reported by an environment.
    #[error("environment: {0}")]
    Env(String),
    /// A size whose memory exceeds the machine's (replay buffer, network
    /// widths, batch activations).
    #[error(transparent)]
    Memory(#[from] rpsa_core::memory::TooLarge),
}
