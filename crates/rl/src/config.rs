//! SAC hyperparameters, with the paper's preset and the SB3/CleanRL preset.

use serde::{Deserialize, Serialize};

use crate::RlError;
use crate::checks::shared_settings;

/// How [`crate::Sac::update`] computes a gradient step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SacEngine {
    /// burn (Flex backend, autodiff): the networks as burn tensors. The
    /// engine of every run written before `engine` existed, so a config or
    /// checkpoint without the key resumes bit-exactly with it. Built only
    /// with the cargo feature `burn` (of `rpsa-agents`, `rpsa-erl` and
    /// `rpsa-rl`); without it, a config that names it fails validation.
    Burn,
    /// Hand-derived forward and backward passes over preallocated buffers,
    /// the matmuls on the `gemm` crate, the twin critics on two threads when
    /// the pool has them (`crate::fused`). Same math as `Burn` (checked
    /// against it and against finite differences), not the same bits.
    Fused,
}

impl SacEngine {
    /// Every engine, built in or not.
    pub const ALL: [SacEngine; 2] = [SacEngine::Fused, SacEngine::Burn];

    /// The name a config uses (its serde name).
    pub fn name(self) -> &'static str {
        match self {
            SacEngine::Burn => "burn",
            SacEngine::Fused => "fused",
        }
    }

    /// Whether this build has the engine (`burn` needs the cargo feature `burn`).
    pub fn is_built(self) -> bool {
        match self {
            SacEngine::Burn => cfg!(feature = "burn"),
            SacEngine::Fused => true,
        }
    }

    /// The engines this build has.
    pub fn built() -> Vec<SacEngine> {
        Self::ALL.into_iter().filter(|e| e.is_built()).collect()
    }

    /// `Ok` when this build has the engine, otherwise the error that says
    /// which cargo feature to rebuild with.
    pub fn check_built(self) -> Result<(), RlError> {
        if self.is_built() {
            Ok(())
        } else {
            Err(self.not_built())
        }
    }

    pub(crate) fn not_built(self) -> RlError {
        RlError::EngineNotBuilt {
            engine: self.name(),
            feature: self.name(),
        }
    }
}

fn legacy_engine() -> SacEngine {
    SacEngine::Burn
}

/// Soft Actor-Critic hyperparameters.
///
/// `Default` is the paper's preset ([`SacConfig::paper`]); [`SacConfig::sb3`]
/// is Stable-Baselines3's `SAC("MlpPolicy")` / CleanRL's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SacConfig {
    /// Hidden layer widths of the actor and of each critic (ReLU between layers).
    pub hidden: Vec<usize>,
    /// Adam learning rate of the actor.
    pub actor_lr: f64,
    /// Adam learning rate of the twin critics.
    pub critic_lr: f64,
    /// Adam learning rate of `log α` (SB3 uses the policy's learning rate).
    pub alpha_lr: f64,
    /// Transitions per gradient step.
    pub batch_size: usize,
    /// Replay buffer capacity (transitions); the oldest are overwritten.
    pub buffer_size: usize,
    /// Discount factor γ of eq. (6).
    pub gamma: f64,
    /// Polyak coefficient τ: `target ← (1 − τ) target + τ online` (eq. (9) with ρ = 1 − τ).
    pub tau: f64,
    /// Environment steps with uniformly random actions before the first gradient step.
    pub learning_starts: usize,
    /// Environment steps between rounds of gradient steps.
    pub train_freq: usize,
    /// Gradient steps per round.
    pub gradient_steps: usize,
    /// Gradient steps between target-network updates.
    pub target_update_interval: usize,
    /// Learn the entropy temperature α (Haarnoja et al. 2018b); otherwise keep `init_alpha`.
    pub auto_alpha: bool,
    /// Initial (or, with `auto_alpha = false`, fixed) entropy temperature α.
    pub init_alpha: f64,
    /// Target entropy of the automatic temperature; `None` means −dim(A).
    pub target_entropy: Option<f64>,
    /// Lower clamp of the actor's log standard deviation.
    pub log_std_min: f64,
    /// Upper clamp of the actor's log standard deviation.
    pub log_std_max: f64,
    /// Adam β₁.
    pub adam_beta1: f64,
    /// Adam β₂.
    pub adam_beta2: f64,
    /// Adam ε (added to the bias-corrected √v, as in PyTorch).
    pub adam_eps: f64,
    /// Gradient-step engine: `"fused"` (the presets) or `"burn"` (cargo
    /// feature `burn`); absent means `"burn"`, the engine of configs written
    /// before this key.
    #[serde(default = "legacy_engine")]
    pub engine: SacEngine,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl SacConfig {
    /// The paper's settings (section 3.3): actor lr 5e-5, critic lr 5e-4,
    /// batch 128, buffer 1e6, γ 0.99. Unstated there, taken from SB3: 256-256,
    /// τ 0.005, one gradient step per environment step, α automatic from 1.
    pub fn paper() -> Self {
        Self {
            actor_lr: 5e-5,
            critic_lr: 5e-4,
            // Not in the paper. The ablation (results/alpha_ablation/,
            // REPORT.md §1.1) against 5e-4 (the critic's lr, CleanRL's tie):
            // 5e-5 leaves SAC alone near 0 on HalfCheetah for 40k steps but
            // ends ahead at 100k on HalfCheetah and Hopper, which the
            // criterion fixed before the last runs were read picks.
            alpha_lr: 5e-5,
            batch_size: 128,
            ..Self::sb3()
        }
    }

    /// Stable-Baselines3 2.x `SAC` defaults (also CleanRL's `sac_continuous_action`
    /// up to its policy delay): lr 3e-4 everywhere, batch 256, 256-256, τ 0.005,
    /// γ 0.99, buffer 1e6, learning_starts 100, one gradient step per env step,
    /// α automatic from 1 with target entropy −dim(A).
    pub fn sb3() -> Self {
        Self {
            hidden: vec![256, 256],
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            alpha_lr: 3e-4,
            batch_size: 256,
            buffer_size: 1_000_000,
            gamma: 0.99,
            tau: 0.005,
            learning_starts: 100,
            train_freq: 1,
            gradient_steps: 1,
            target_update_interval: 1,
            auto_alpha: true,
            init_alpha: 1.0,
            target_entropy: None,
            log_std_min: -20.0,
            log_std_max: 2.0,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            engine: SacEngine::Fused,
        }
    }

    /// A preset by name: `"paper"` or `"sb3"`.
    pub fn preset(name: &str) -> Result<Self, RlError> {
        match name {
            "paper" => Ok(Self::paper()),
            "sb3" => Ok(Self::sb3()),
            _ => Err(RlError::Config {
                learner: "SAC",
                field: "preset",
                value: name.to_string(),
                allowed: "\"paper\" or \"sb3\"",
            }),
        }
    }

    /// Checks every field; the error names the field and its allowed range,
    /// or, for an engine this build lacks, the cargo feature to add.
    pub fn validate(&self) -> Result<(), RlError> {
        let s = shared_settings!("SAC", self);
        s.check_head(&[
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("alpha_lr", self.alpha_lr),
        ])?;
        if self.target_update_interval == 0 {
            return Err(s.err(
                "target_update_interval",
                self.target_update_interval,
                ">= 1",
            ));
        }
        if !(self.init_alpha.is_finite() && self.init_alpha > 0.0) {
            return Err(s.err("init_alpha", self.init_alpha, "finite and > 0"));
        }
        if let Some(t) = self.target_entropy
            && !t.is_finite()
        {
            return Err(s.err("target_entropy", t, "a finite number or absent (−dim(A))"));
        }
        if !(self.log_std_min.is_finite()
            && self.log_std_max.is_finite()
            && self.log_std_min < self.log_std_max)
        {
            return Err(s.err(
                "log_std_min",
                format!("{} (log_std_max {})", self.log_std_min, self.log_std_max),
                "finite, log_std_min < log_std_max",
            ));
        }
        s.check_adam()?;
        self.engine.check_built()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_roundtrip() {
        for c in [SacConfig::paper(), SacConfig::sb3()] {
            c.validate().unwrap();
            let s = serde_json::to_string(&c).unwrap();
            assert_eq!(serde_json::from_str::<SacConfig>(&s).unwrap(), c);
        }
        assert_eq!(SacConfig::default(), SacConfig::paper());
        assert_eq!(SacConfig::paper().batch_size, 128);
        assert_eq!(SacConfig::sb3().engine, SacEngine::Fused);
    }

    #[test]
    fn a_config_without_engine_is_burn() {
        let mut v = serde_json::to_value(SacConfig::sb3()).unwrap();
        v.as_object_mut().unwrap().remove("engine");
        let c: SacConfig = serde_json::from_value(v).unwrap();
        assert_eq!(c.engine, SacEngine::Burn);
        let mut v = serde_json::to_value(SacConfig::sb3()).unwrap();
        v["engine"] = "numpy".into();
        let e = serde_json::from_value::<SacConfig>(v)
            .unwrap_err()
            .to_string();
        assert!(e.contains("numpy") && e.contains("fused"), "{e}");
    }

    #[test]
    fn engine_names_are_the_serde_names() {
        for e in SacEngine::ALL {
            assert_eq!(serde_json::to_value(e).unwrap(), e.name());
        }
        assert!(SacEngine::built().contains(&SacEngine::Fused));
        assert_eq!(
            SacEngine::built().contains(&SacEngine::Burn),
            cfg!(feature = "burn")
        );
    }

    #[test]
    fn an_engine_not_built_is_a_clear_error() {
        let c = SacConfig {
            engine: SacEngine::Burn,
            ..SacConfig::sb3()
        };
        if cfg!(feature = "burn") {
            c.validate().unwrap();
        } else {
            let e = c.validate().unwrap_err().to_string();
            assert!(
                e.contains("\"burn\"") && e.contains("--features burn"),
                "{e}"
            );
        }
    }

    #[test]
    fn errors_name_the_field() {
        let c = SacConfig {
            tau: 1.5,
            ..SacConfig::sb3()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`tau`") && e.contains("(0, 1]"), "{e}");
        let c = SacConfig {
            hidden: vec![],
            ..SacConfig::sb3()
        };
        assert!(c.validate().unwrap_err().to_string().contains("hidden"));
        let mut v = serde_json::to_value(SacConfig::sb3()).unwrap();
        v["bogus"] = 1.into();
        let e = serde_json::from_value::<SacConfig>(v)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
