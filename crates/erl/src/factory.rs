//! What the trainer and the serving MPI ranks both build from a run's
//! config: its ES (through the strategy registry), its rollout
//! environments and the actor's layout. Both sides import it, neither the
//! other.

use rpsa_agents::ActorLayout;
use rpsa_core::rng::{streams, sub_seed};
use rpsa_envs::{Env, Kwargs, make};
use rpsa_es::DynStrategy;

use crate::ErlError;
use crate::config::TrainConfig;

/// Builds the ES of a run through the strategy registry: the kind and λ rule
/// of `[es]`, its seed from the run's, maximising, sampling on the run's
/// thread count (the population does not depend on it). The trainer and the
/// MPI replicas build it here, so that both hold the same strategy.
pub(crate) fn build_es(cfg: &TrainConfig, m0: Vec<f64>) -> Result<Box<dyn DynStrategy>, ErlError> {
    let es_cfg = cfg.es.es_config(sub_seed(cfg.seed, streams::ES), m0)?;
    let mut es = rpsa_es::registry::build(&es_cfg)?;
    es.set_threads(Some(rollout_threads(cfg)));
    Ok(es)
}

/// Rollout worker threads of a run (`threads = 0`: all cores).
pub(crate) fn rollout_threads(cfg: &TrainConfig) -> usize {
    if cfg.threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        cfg.threads
    }
}

/// One environment per rollout thread.
pub(crate) fn rollout_envs(
    cfg: &TrainConfig,
    threads: usize,
) -> Result<Vec<Box<dyn Env>>, ErlError> {
    let kwargs = Kwargs(cfg.env_kwargs.clone());
    let limit = (cfg.max_episode_steps > 0).then_some(cfg.max_episode_steps);
    Ok((0..threads)
        .map(|_| make(&cfg.env, &kwargs, limit))
        .collect::<Result<Vec<_>, _>>()?)
}

/// What a rank that only plays episodes needs of a run: its rollout
/// environments and the actor's layout (as [`Trainer`] builds them).
pub(crate) fn rollout_envs_and_layout(
    cfg: &TrainConfig,
) -> Result<(Vec<Box<dyn Env>>, ActorLayout), ErlError> {
    cfg.validate()?;
    if cfg.foreign_env {
        return Err(ErlError::Config(format!(
            "foreign_env = true: the run steps a Python environment ({:?}), which only rank 0's \
             process has; run it in one process",
            cfg.env
        )));
    }
    let envs = rollout_envs(cfg, rollout_threads(cfg))?;
    let space = envs[0].action_space().clone();
    let layout = ActorLayout::new(
        envs[0].observation_space().dim(),
        cfg.actor_config().hidden().to_vec(),
        space.low.clone(),
        space.high.clone(),
    )?;
    Ok((envs, layout))
}
