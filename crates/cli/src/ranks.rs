//! `rpsa` across the ranks of an MPI job (`mpirun -np N rpsa ...`, `srun
//! rpsa ...`), with the cargo feature `mpi`.
//!
//! MPI is started only when a launcher started this process (its
//! environment variables are set) and [`NO_MPI_ENV`] is not: a plain `rpsa`
//! never touches MPI, and the runs that a grid starts as child processes
//! set [`NO_MPI_ENV`] so that they do not join the job. With one rank,
//! everything is as without MPI. With more:
//! - `train` and `resume`: rank 0 trains, the other ranks play episodes
//!   ([`rpsa_erl::dist`]); the files are the same bytes as without MPI.
//! - `experiment`: rank 0 hands runs to ranks as they become free, each run
//!   trains on one rank ([`rpsa_grid::ranks`]).
//! - any other command runs on rank 0 alone.

use anyhow::Result;
use rpsa_erl::dist::Transport;

/// Set (to anything) in a process's environment: never start MPI.
pub const NO_MPI_ENV: &str = "RPSA_NO_MPI";

/// Environment variables that MPI launchers set for the processes they
/// start, with the job's size: Open MPI, PMIx (Slurm's srun, Open MPI 5),
/// PMI/PMI2 (MPICH's Hydra, srun --mpi=pmi2).
#[cfg(not(feature = "mpi"))]
const SIZE_VARS: [&str; 3] = ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"];
const LAUNCHER_VARS: [&str; 5] = [
    "OMPI_COMM_WORLD_SIZE",
    "PMI_SIZE",
    "PMIX_SIZE",
    "PMIX_RANK",
    "PMI_RANK",
];

/// Whether an MPI launcher started this process (and MPI is not switched off).
pub fn launched_by_mpi() -> bool {
    std::env::var_os(NO_MPI_ENV).is_none()
        && LAUNCHER_VARS.iter().any(|v| std::env::var_os(v).is_some())
}

/// The job's size as the launcher's environment says (1 when it says nothing).
#[cfg(not(feature = "mpi"))]
fn launcher_size() -> usize {
    SIZE_VARS
        .iter()
        .filter_map(|v| std::env::var(v).ok()?.parse().ok())
        .next()
        .unwrap_or(1)
}

/// This process's place in the job.
pub struct Ranks {
    #[cfg(feature = "mpi")]
    mpi: Option<imp::Mpi>,
}

impl Ranks {
    /// Starts MPI when a launcher started this process.
    pub fn init() -> Result<Self> {
        #[cfg(feature = "mpi")]
        {
            let mpi = if launched_by_mpi() {
                Some(imp::Mpi::init()?)
            } else {
                None
            };
            Ok(Self { mpi })
        }
        #[cfg(not(feature = "mpi"))]
        {
            if launched_by_mpi() && launcher_size() > 1 {
                anyhow::bail!(
                    "started by an MPI launcher with {} ranks, but this rpsa was built without \
                     MPI: build it with `cargo build --release -p rpsa-rl --features mpi` after \
                     `scripts/setup.sh --mpi` (or run it without mpirun)",
                    launcher_size()
                );
            }
            Ok(Self {})
        }
    }

    pub fn rank(&self) -> usize {
        #[cfg(feature = "mpi")]
        if let Some(m) = &self.mpi {
            return m.rank();
        }
        0
    }

    pub fn size(&self) -> usize {
        #[cfg(feature = "mpi")]
        if let Some(m) = &self.mpi {
            return m.size();
        }
        1
    }

    /// The transport to the other ranks, when there are any.
    pub fn transport(&self) -> Option<Box<dyn Transport>> {
        #[cfg(feature = "mpi")]
        if let Some(m) = &self.mpi
            && m.size() > 1
        {
            return Some(Box::new(m.transport()));
        }
        None
    }

    /// Stops every rank of the job (after an error on a rank other than 0,
    /// which rank 0 would otherwise wait for).
    pub fn abort(&self, code: i32) {
        #[cfg(feature = "mpi")]
        if let Some(m) = &self.mpi {
            m.abort(code);
        }
        let _ = code;
    }
}

#[cfg(feature = "mpi")]
mod imp {
    use anyhow::{Result, anyhow};
    use mpi::datatype::Equivalence;
    use mpi::environment::Universe;
    use mpi::topology::{Communicator, SimpleCommunicator};
    use mpi::traits::{Destination, Source};
    use rpsa_erl::ErlError;
    use rpsa_erl::dist::Transport;

    pub struct Mpi {
        _universe: Universe,
        rank: usize,
        size: usize,
    }

    impl Mpi {
        pub fn init() -> Result<Self> {
            // Only the main thread calls MPI; the others play episodes.
            let (universe, _level) = mpi::initialize_with_threading(mpi::Threading::Funneled)
                .ok_or_else(|| anyhow!("MPI was already initialised"))?;
            let world = universe.world();
            Ok(Self {
                rank: world.rank() as usize,
                size: world.size() as usize,
                _universe: universe,
            })
        }

        pub fn rank(&self) -> usize {
            self.rank
        }

        pub fn size(&self) -> usize {
            self.size
        }

        pub fn transport(&self) -> MpiTransport {
            MpiTransport {
                rank: self.rank,
                size: self.size,
            }
        }

        pub fn abort(&self, code: i32) {
            SimpleCommunicator::world().abort(code);
        }
    }

    /// Point-to-point messages of bytes on `MPI_COMM_WORLD`.
    pub struct MpiTransport {
        rank: usize,
        size: usize,
    }

    impl Transport for MpiTransport {
        fn rank(&self) -> usize {
            self.rank
        }

        fn size(&self) -> usize {
            self.size
        }

        fn send(&mut self, to: usize, bytes: &[u8]) -> Result<(), ErlError> {
            if to >= self.size {
                return Err(ErlError::Dist(format!(
                    "no rank {to} in a job of {}",
                    self.size
                )));
            }
            SimpleCommunicator::world()
                .process_at_rank(to as i32)
                .send(bytes);
            Ok(())
        }

        fn try_recv(&mut self) -> Result<Option<(usize, Vec<u8>)>, ErlError> {
            let world = SimpleCommunicator::world();
            let Some((msg, status)) = world.any_process().immediate_matched_probe() else {
                return Ok(None);
            };
            let n = status.count(u8::equivalent_datatype());
            let mut buf = vec![0u8; n.max(0) as usize];
            msg.matched_receive_into(&mut buf[..]);
            Ok(Some((status.source_rank() as usize, buf)))
        }
    }
}
