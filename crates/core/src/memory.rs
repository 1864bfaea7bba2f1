//! Upper bounds on sizes, checked before anything is allocated: a setting
//! that would take more memory than the machine has (λ, a dimension, a
//! replay buffer, a network's widths) is an error naming the setting and the
//! memory it would take, not an aborted allocation.

/// A size whose memory exceeds the machine's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{key} = {value} would take {} of memory, more than this machine's {} (allowed: a value whose memory fits)",
    human(*bytes),
    human(*limit)
)]
pub struct TooLarge {
    pub key: String,
    pub value: String,
    pub bytes: u128,
    pub limit: u128,
}

/// `bytes` as B, KiB, MiB, GiB, TiB, PiB.
pub fn human(bytes: u128) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

/// The machine's physical memory (`MemTotal` of /proc/meminfo), or 64 GiB
/// where it cannot be read.
pub fn physical_memory() -> u128 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u128>().ok())
        })
        .map_or(64 << 30, |kb| kb * 1024)
}

/// `Ok` when `bytes` (what setting `key` = `value` would allocate) fit in
/// the machine's physical memory.
pub fn check(key: &str, value: impl std::fmt::Display, bytes: u128) -> Result<(), TooLarge> {
    let limit = physical_memory();
    if bytes > limit {
        return Err(TooLarge {
            key: key.to_string(),
            value: value.to_string(),
            bytes,
            limit,
        });
    }
    Ok(())
}

/// The product of `factors` in `u128`, saturating (sizes multiplied
/// without overflow).
pub fn product(factors: &[usize]) -> u128 {
    factors
        .iter()
        .fold(1u128, |acc, &f| acc.saturating_mul(f as u128))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_size_beyond_the_machine_is_named_with_its_memory() {
        let e = check("es.r1es.lambda", 1_000_000_000u64, product(&[1 << 40, 8])).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("es.r1es.lambda = 1000000000"), "{s}");
        assert!(s.contains("8.0 TiB"), "{s}");
        assert!(check("x", 1, 1 << 20).is_ok());
        assert_eq!(product(&[usize::MAX, usize::MAX, usize::MAX]), u128::MAX);
        assert_eq!(human(1536), "1.5 KiB");
        assert!(physical_memory() >= 1 << 20);
    }
}
