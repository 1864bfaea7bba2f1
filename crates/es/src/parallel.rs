//! Sampling a population on several threads: contiguous groups of
//! candidates, one group per thread. Every candidate draws from its own
//! normal stream `(seed, ES, t, k)` and is computed alone, so the population
//! is the same bits whatever the number of threads.

/// With automatic threading (`set_threads(None)`), populations of at least
/// this many coordinates (λ n) are sampled on several threads.
pub const PARALLEL_MIN_COORDS: usize = 1 << 18;

/// Threads to sample `lambda` candidates of `dim` coordinates: `threads` when
/// set, else the machine's for populations of at least
/// [`PARALLEL_MIN_COORDS`]; never more than the candidates.
pub(crate) fn sampling_threads(threads: Option<usize>, lambda: usize, dim: usize) -> usize {
    let t = match threads {
        Some(t) => t,
        None if lambda * dim >= PARALLEL_MIN_COORDS => {
            std::thread::available_parallelism().map_or(1, |t| t.get())
        }
        None => 1,
    };
    t.clamp(1, lambda.max(1))
}

/// The rows of λ candidates in `B` buffers, each λ rows of its own width
/// (row-major), to be filled on threads.
pub(crate) struct Rows<'a, const B: usize> {
    lambda: usize,
    bufs: [&'a mut [f64]; B],
}

impl<'a, const B: usize> Rows<'a, B> {
    pub(crate) fn new(lambda: usize, bufs: [&'a mut [f64]; B]) -> Self {
        Self { lambda, bufs }
    }

    /// Each buffer's row width.
    fn widths(&self) -> [usize; B] {
        std::array::from_fn(|b| self.bufs[b].len() / self.lambda.max(1))
    }

    /// Splits the buffers into `threads` contiguous groups of candidates and
    /// calls `f(first, group)` for each, where `first` is the group's first
    /// candidate and `group[b]` its rows of buffer b; the last group on the
    /// calling thread.
    pub(crate) fn per_group(self, threads: usize, f: impl Fn(usize, [&mut [f64]; B]) + Sync) {
        let widths = self.widths();
        in_groups(threads, self.lambda, &widths, self.bufs, f);
    }

    /// Calls `f(k, rows)` for each candidate k, `rows[b]` its row of buffer
    /// b, over [`per_group`](Self::per_group)'s groups.
    pub(crate) fn per_candidate(self, threads: usize, f: impl Fn(usize, [&mut [f64]; B]) + Sync) {
        if self.lambda == 0 {
            return;
        }
        let widths = self.widths();
        self.per_group(threads, |first, group| {
            let count = if B == 0 || widths[0] == 0 {
                0
            } else {
                group[0].len() / widths[0]
            };
            let mut rest = group;
            for k in first..first + count {
                f(k, take_rows(&mut rest, &widths, 1));
            }
        });
    }
}

/// Splits `B` vectors of `n` coordinates each into `threads` contiguous
/// ranges of whole blocks of `block` coordinates (the last block may be
/// short), calls `f(lo, slices)` for each range, `lo` its first coordinate
/// and `slices[b]` its part of buffer b, the last range on the calling
/// thread, and returns the results in coordinate order. A caller that keeps
/// each block's arithmetic to itself, and combines per-block results in
/// block order, gets the same bits for any thread count.
pub(crate) fn per_range<const B: usize, R: Send>(
    threads: usize,
    n: usize,
    block: usize,
    bufs: [&mut [f64]; B],
    f: impl Fn(usize, [&mut [f64]; B]) -> R + Sync,
) -> Vec<R> {
    debug_assert!(bufs.iter().all(|b| b.len() == n) && block > 0);
    in_groups(
        threads,
        n.div_ceil(block),
        &[block; B],
        bufs,
        |first, slices| f(first * block, slices),
    )
}

/// `units` units of `widths[b]` values in each buffer b, split into `threads`
/// contiguous groups: `f(first, group)` for each, `first` the group's first
/// unit and `group[b]` its part of buffer b (the last group takes whatever
/// is left, e.g. a short last block), the last group on the calling thread;
/// the results in group order.
fn in_groups<const B: usize, R: Send>(
    threads: usize,
    units: usize,
    widths: &[usize; B],
    bufs: [&mut [f64]; B],
    f: impl Fn(usize, [&mut [f64]; B]) -> R + Sync,
) -> Vec<R> {
    let threads = threads.clamp(1, units.max(1));
    if threads == 1 {
        return vec![f(0, bufs)];
    }
    std::thread::scope(|scope| {
        let f = &f;
        let mut rest = bufs;
        let mut first = 0;
        let mut handles = Vec::with_capacity(threads - 1);
        for g in 0..threads - 1 {
            let count = (units - first) / (threads - g);
            let mine = take_rows(&mut rest, widths, count);
            let start = first;
            first += count;
            handles.push(scope.spawn(move || f(start, mine)));
        }
        let last = f(first, rest);
        let mut out: Vec<R> = handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect();
        out.push(last);
        out
    })
}

/// The first `count` rows of each buffer of `rest` (rows of `widths[b]`),
/// which keeps the others.
fn take_rows<'a, const B: usize>(
    rest: &mut [&'a mut [f64]; B],
    widths: &[usize; B],
    count: usize,
) -> [&'a mut [f64]; B] {
    std::array::from_fn(|b| {
        let (head, tail) = std::mem::take(&mut rest[b]).split_at_mut(count * widths[b]);
        rest[b] = tail;
        head
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every candidate's rows are the ones of its index, for any thread
    /// count, and each is visited once.
    #[test]
    fn candidates_get_their_own_rows_on_any_thread_count() {
        let (lambda, n, m) = (7, 5, 3);
        let fill = |threads: usize| {
            let mut a = vec![0.0; lambda * n];
            let mut b = vec![0.0; lambda * m];
            Rows::new(lambda, [&mut a[..], &mut b[..]]).per_candidate(threads, |k, [ra, rb]| {
                assert_eq!((ra.len(), rb.len()), (n, m));
                ra.iter_mut().for_each(|v| *v += k as f64);
                rb.iter_mut().for_each(|v| *v += 10.0 * k as f64);
            });
            (a, b)
        };
        let (a, b) = fill(1);
        for k in 0..lambda {
            assert!(a[k * n..(k + 1) * n].iter().all(|&v| v == k as f64));
            assert!(b[k * m..(k + 1) * m].iter().all(|&v| v == 10.0 * k as f64));
        }
        for threads in [2, 3, 7, 16] {
            assert_eq!(fill(threads), (a.clone(), b.clone()), "{threads} threads");
        }
    }

    /// Ranges cover every coordinate once, in whole blocks, and come back in
    /// order, for any thread count.
    #[test]
    fn ranges_are_whole_blocks_in_order_on_any_thread_count() {
        let (n, block) = (1031, 100);
        for threads in [1, 2, 3, 11, 40] {
            let mut a = vec![0.0; n];
            let mut b = vec![0.0; n];
            let got = per_range(
                threads,
                n,
                block,
                [&mut a[..], &mut b[..]],
                |lo, [ra, rb]| {
                    assert_eq!(lo % block, 0);
                    assert_eq!(ra.len(), rb.len());
                    assert!(ra.len() % block == 0 || lo + ra.len() == n);
                    ra.iter_mut()
                        .enumerate()
                        .for_each(|(j, v)| *v += (lo + j) as f64);
                    rb.iter_mut().for_each(|v| *v += 1.0);
                    (lo, ra.len())
                },
            );
            assert_eq!(
                got.len(),
                threads.min(n.div_ceil(block)),
                "{threads} threads"
            );
            assert!(got.windows(2).all(|w| w[0].0 + w[0].1 == w[1].0));
            assert_eq!(got[0].0, 0);
            assert!(a.iter().enumerate().all(|(j, &v)| v == j as f64));
            assert!(b.iter().all(|&v| v == 1.0));
        }
    }

    #[test]
    fn automatic_threads_start_at_the_size_bound() {
        assert_eq!(sampling_threads(None, 10, 100), 1);
        assert_eq!(sampling_threads(Some(4), 10, 100), 4);
        assert_eq!(sampling_threads(Some(40), 10, 100), 10);
        assert_eq!(sampling_threads(Some(0), 10, 100), 1);
    }
}
