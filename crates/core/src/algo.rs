//! The algorithm presets: the paper's four and the TD3 pairings, the one
//! place their names are written. The trainer's presets, the config files, the experiment grids,
//! the plots and the reports all take the names from [`Algo`].

use serde::{Deserialize, Serialize};

/// The algorithm presets of one code path: the paper's four and their
/// TD3 counterparts. Serialised (config files, experiment grids) by
/// [`Algo::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(into = "&'static str", try_from = "String")]
pub enum Algo {
    /// R1-ES with RPSA population-size control + SAC (the paper's method).
    RpsaRl,
    /// R1-ES with fixed λ + SAC.
    R1esRl,
    /// R1-ES alone: no SAC, no replay buffer, no gradient steps.
    R1es,
    /// SAC alone: no ES.
    Sac,
    /// TD3 alone (Fujimoto et al. 2018): no ES.
    Td3,
    /// The paper's framework with TD3 in SAC's place: R1-ES with RPSA + TD3.
    RpsaTd3,
    /// CEM-RL (Pourchot & Sigaud 2019): a diagonal CEM whose population's
    /// better half is trained by TD3's critic before it is evaluated.
    CemRl,
}

/// A name that is not one of [`Algo::ALL`]'s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm {given:?}; allowed: {}", Algo::NAMES.join(", "))]
pub struct UnknownAlgo {
    pub given: String,
}

impl Algo {
    /// Every preset: the paper's four in the order of its legend, then the
    /// TD3 pairings and CEM-RL.
    pub const ALL: [Algo; 7] = [
        Algo::RpsaRl,
        Algo::R1esRl,
        Algo::R1es,
        Algo::Sac,
        Algo::Td3,
        Algo::RpsaTd3,
        Algo::CemRl,
    ];

    /// The four algorithms of the paper's comparison, in its legend's order.
    pub const PAPER: [Algo; 4] = [Algo::RpsaRl, Algo::R1esRl, Algo::R1es, Algo::Sac];

    /// [`Algo::ALL`]'s names, in the same order.
    pub const NAMES: [&'static str; Algo::ALL.len()] = {
        let mut n = [""; Algo::ALL.len()];
        let mut i = 0;
        while i < n.len() {
            n[i] = Self::ALL[i].name();
            i += 1;
        }
        n
    };

    /// The name used on the command line, in config files and in run paths.
    pub const fn name(self) -> &'static str {
        match self {
            Algo::RpsaRl => "rpsa-rl",
            Algo::R1esRl => "r1es-rl",
            Algo::R1es => "r1es",
            Algo::Sac => "sac",
            Algo::Td3 => "td3",
            Algo::RpsaTd3 => "rpsa-td3",
            Algo::CemRl => "cem-rl",
        }
    }

    /// The algorithm named `s`; the error lists the allowed names.
    pub fn parse(s: &str) -> Result<Self, UnknownAlgo> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| UnknownAlgo { given: s.into() })
    }

    /// Whether it runs the ES half.
    pub const fn uses_es(self) -> bool {
        !matches!(self, Algo::Sac | Algo::Td3)
    }

    /// Whether it runs an off-policy learner (replay buffer, gradient steps).
    pub const fn uses_rl(self) -> bool {
        !matches!(self, Algo::R1es)
    }

    /// The registry name of its off-policy learner (`rpsa_agents::learner`),
    /// `None` for R1-ES alone.
    pub const fn learner(self) -> Option<&'static str> {
        match self {
            Algo::R1es => None,
            Algo::Td3 | Algo::RpsaTd3 | Algo::CemRl => Some("td3"),
            Algo::RpsaRl | Algo::R1esRl | Algo::Sac => Some("sac"),
        }
    }

    /// The preset that differs from this one only in its learner, the one
    /// of registry name `kind`: `rpsa-rl` and `rpsa-td3`, `sac` and `td3`
    /// (itself when `kind` is its own learner). `None` where no preset
    /// names that pairing (`r1es-rl` or `cem-rl` with another learner,
    /// R1-ES alone with any).
    pub fn with_learner(self, kind: &str) -> Option<Algo> {
        if self.learner() == Some(kind) {
            return Some(self);
        }
        match (self, kind) {
            (Algo::RpsaRl, "td3") => Some(Algo::RpsaTd3),
            (Algo::RpsaTd3, "sac") => Some(Algo::RpsaRl),
            (Algo::Sac, "td3") => Some(Algo::Td3),
            (Algo::Td3, "sac") => Some(Algo::Sac),
            _ => None,
        }
    }

    /// The name a run of this preset with learner `kind` goes by in run
    /// paths and reports: the preset's name where `kind` is its own learner
    /// (or `"none"` for R1-ES alone), `<name>+<kind>` otherwise
    /// (`cem-rl+sac`), so that runs of two learners never share a name.
    pub fn label(self, kind: &str) -> String {
        match self.learner() {
            Some(own) if own != kind => format!("{}+{kind}", self.name()),
            None if kind != "none" => format!("{}+{kind}", self.name()),
            _ => self.name().to_string(),
        }
    }

    /// Whether it is a hybrid that deploys either its ES mean or its
    /// learner's actor, chosen on held-out selection episodes.
    pub const fn is_hybrid(self) -> bool {
        self.uses_es() && self.uses_rl() && !matches!(self, Algo::CemRl)
    }

    /// Whether it is CEM-RL's scheme (`hybrid.scheme = "cem-rl"`): the
    /// learner trains ES candidates instead of playing episodes of its own,
    /// and the ES mean is the one policy reported.
    pub const fn is_cem_rl(self) -> bool {
        matches!(self, Algo::CemRl)
    }

    /// Whether its λ follows RPSA (eqs. 16-20) by preset.
    pub const fn uses_rpsa(self) -> bool {
        matches!(self, Algo::RpsaRl | Algo::RpsaTd3)
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

impl std::str::FromStr for Algo {
    type Err = UnknownAlgo;
    fn from_str(s: &str) -> Result<Self, UnknownAlgo> {
        Self::parse(s)
    }
}

impl From<Algo> for &'static str {
    fn from(a: Algo) -> Self {
        a.name()
    }
}

impl TryFrom<String> for Algo {
    type Error = UnknownAlgo;
    fn try_from(s: String) -> Result<Self, UnknownAlgo> {
        Self::parse(&s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_are_distinct() {
        for a in Algo::ALL {
            assert_eq!(Algo::parse(a.name()), Ok(a));
            assert_eq!(a.to_string(), a.name());
        }
        let mut n = Algo::NAMES.to_vec();
        n.sort();
        n.dedup();
        assert_eq!(n.len(), Algo::ALL.len());
        assert_eq!(Algo::NAMES[0], Algo::RpsaRl.name());
    }

    #[test]
    fn unknown_names_list_every_allowed_one() {
        let e = Algo::parse("ppo").unwrap_err().to_string();
        assert!(e.contains("\"ppo\""), "{e}");
        for n in Algo::NAMES {
            assert!(e.contains(n), "{e} lacks {n}");
        }
    }

    #[test]
    fn serde_uses_the_names() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct W {
            algo: Algo,
        }
        let j = serde_json::to_string(&W { algo: Algo::R1esRl }).unwrap();
        assert_eq!(j, r#"{"algo":"r1es-rl"}"#);
        assert_eq!(
            serde_json::from_str::<W>(&j).unwrap(),
            W { algo: Algo::R1esRl }
        );
        let e = serde_json::from_str::<W>(r#"{"algo":"ppo"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ppo") && e.contains("rpsa-td3"), "{e}");
        assert!(Algo::Sac.uses_rl() && !Algo::Sac.uses_es());
        assert!(Algo::R1es.uses_es() && !Algo::R1es.uses_rl());
        assert!(Algo::Td3.uses_rl() && !Algo::Td3.uses_es());
        assert_eq!(Algo::RpsaTd3.learner(), Some("td3"));
        assert!(Algo::RpsaTd3.is_hybrid() && Algo::RpsaTd3.uses_rpsa());
        assert!(!Algo::Td3.is_hybrid() && !Algo::R1es.is_hybrid());
        assert_eq!(Algo::PAPER, Algo::ALL[..4]);
        assert!(Algo::CemRl.uses_es() && Algo::CemRl.uses_rl() && !Algo::CemRl.is_hybrid());
        assert_eq!(Algo::parse("cem-rl"), Ok(Algo::CemRl));
    }

    #[test]
    fn with_learner_pairs_presets_that_differ_only_in_their_learner() {
        assert_eq!(Algo::RpsaRl.with_learner("td3"), Some(Algo::RpsaTd3));
        assert_eq!(Algo::RpsaTd3.with_learner("sac"), Some(Algo::RpsaRl));
        assert_eq!(Algo::Sac.with_learner("td3"), Some(Algo::Td3));
        assert_eq!(Algo::Td3.with_learner("sac"), Some(Algo::Sac));
        assert_eq!(Algo::CemRl.with_learner("sac"), None);
        assert_eq!(Algo::R1esRl.with_learner("td3"), None);
        assert_eq!(Algo::R1es.with_learner("sac"), None);
        assert_eq!(Algo::CemRl.label("sac"), "cem-rl+sac");
        assert_eq!(Algo::CemRl.label("td3"), "cem-rl");
        assert_eq!(Algo::R1es.label("none"), "r1es");
        assert_eq!(Algo::RpsaRl.label("sac"), "rpsa-rl");
        for a in Algo::ALL {
            if let Some(kind) = a.learner() {
                assert_eq!(a.with_learner(kind), Some(a));
                for other in ["sac", "td3"] {
                    if let Some(b) = a.with_learner(other) {
                        assert_eq!(b.learner(), Some(other));
                        assert_eq!(b.with_learner(kind), Some(a));
                        assert_eq!((a.uses_es(), a.uses_rpsa()), (b.uses_es(), b.uses_rpsa()));
                    }
                }
            }
        }
    }
}
