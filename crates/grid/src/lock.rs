//! Who holds a run directory: the grid's side of rpsa-core's [`RunLock`].
//!
//! The scheduler [`claim`]s a run before it looks at its files again and
//! prepares it, starts the child with [`HANDOFF_ENV`] naming itself, and
//! hands the lock to the child (`rpsa train`/`rpsa resume` take it over with
//! `RunLock::acquire_handed`); once the child has exited, [`release`] removes
//! a lock the child did not (it never took it, or it was killed).

use std::path::Path;

use rpsa_core::LockError;
pub use rpsa_core::lock::{HANDOFF_ENV, LOCK_FILE, RunLock};

use crate::error::Result;

/// The pid in a run's lock file, if the file exists and names a live process.
pub fn live_lock(dir: &Path) -> Option<u32> {
    rpsa_core::lock::holder(dir)
}

/// Takes a run's lock for this process: `None` when another live process
/// holds it (or is writing it right now).
pub fn claim(dir: &Path) -> Result<Option<RunLock>> {
    match RunLock::acquire(dir) {
        Ok(l) => Ok(Some(l)),
        Err(LockError::Held { .. } | LockError::Busy { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// After the child `pid`, which was handed `dir`'s lock, has exited.
pub fn release(dir: &Path, pid: u32) -> Result<()> {
    Ok(rpsa_core::lock::release_handed(dir, pid)?)
}
