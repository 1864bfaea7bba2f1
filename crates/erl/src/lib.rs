//! The hybrid trainer: Algorithm 1 of the RPSA-RL paper, and the presets
//! `rpsa-rl`, `r1es-rl`, `r1es` and `sac` as one code path with parts off.
