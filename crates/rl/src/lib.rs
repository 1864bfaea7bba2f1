//! Off-policy reinforcement learning on burn (Flex CPU backend with autodiff):
//! multilayer perceptrons, a replay buffer and SAC.

pub mod mlp;
