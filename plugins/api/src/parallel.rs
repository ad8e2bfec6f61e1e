//! Work shared among threads: for stages that split one frame's work across the cores.

/// Threads to use for `threads` (0 = one per core).
pub fn threads(threads: usize) -> usize {
    match threads {
        // asked once: each answer reads the cgroup's files
        0 => {
            static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
            *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        }
        n => n,
    }
}

/// `f` of each item, in order, worked out on up to `threads` threads (items dealt round-robin,
/// so that neighbouring items of similar cost spread evenly; 0 counts as 1: [`threads`] turns
/// an option's 0 into all cores). A panic in `f` is re-raised.
pub fn map<T: Sync, R: Send>(items: &[T], threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    map_with(items, threads, || (), |_, item| f(item))
}

/// [`map`] with scratch space: each thread makes its own with `scratch` and passes it to every
/// `f` it runs.
pub fn map_with<T: Sync, R: Send, S>(
    items: &[T],
    threads: usize,
    scratch: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, &T) -> R + Sync,
) -> Vec<R> {
    let threads = threads.min(items.len()).max(1);
    if threads == 1 {
        let mut work = scratch();
        return items.iter().map(|item| f(&mut work, item)).collect();
    }
    let (f, scratch) = (&f, &scratch);
    let mut results: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    let mut work = scratch();
                    (t..items.len())
                        .step_by(threads)
                        .map(|i| (i, f(&mut work, &items[i])))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for worker in workers {
            match worker.join() {
                Ok(done) => done.into_iter().for_each(|(i, r)| results[i] = Some(r)),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every item is dealt to a worker"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_the_items_order_whatever_the_threads() {
        let items: Vec<u64> = (0..37).collect();
        let squares: Vec<u64> = items.iter().map(|i| i * i).collect();
        for threads in [1, 2, 3, 8, 100] {
            assert_eq!(
                map(&items, threads, |i| i * i),
                squares,
                "{threads} threads"
            );
        }
        assert!(map(&[] as &[u64], 4, |i| *i).is_empty());
        // each thread's scratch is its own: counting its items, it never sees another's
        let counts = map_with(
            &items,
            3,
            || 0,
            |seen: &mut usize, _| {
                *seen += 1;
                *seen
            },
        );
        assert_eq!(counts.iter().filter(|&&c| c == 1).count(), 3, "{counts:?}");
        assert_eq!(threads(3), 3);
        assert!(threads(0) >= 1);
    }
}
