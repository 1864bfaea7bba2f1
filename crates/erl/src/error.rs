/// What can stop a training run.
#[derive(Debug, thiserror::Error)]
pub enum ErlError {
    #[error("config: {0}")]
    Config(String),
    #[error(transparent)]
    Env(#[from] rpsa_envs::EnvError),
    #[error("ES: {0}")]
    Es(#[from] rpsa_es::EsError),
    /// The learner's or an actor's error (the learner is named in it where
    /// it matters: "invalid TD3 config ...").
    #[error("{0}")]
    Rl(#[from] rpsa_agents::RlError),
    #[error(transparent)]
    Fs(#[from] rpsa_core::FsError),
    #[error(transparent)]
    Checkpoint(#[from] rpsa_core::CheckpointError),
    #[error("{0}")]
    Data(String),
    #[error("threads: {0}")]
    Threads(String),
    /// A run across processes (MPI ranks): a message that cannot be read, a
    /// rank out of step, a rank's error.
    #[error("distributed run: {0}")]
    Dist(String),
}
