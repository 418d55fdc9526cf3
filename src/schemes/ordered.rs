//! Work items produced on worker threads and consumed in index order, with a bounded number
//! of items alive at once: `simulate` and `eval` stream their episodes' rows to the files
//! this way, so memory does not grow with the episode count.

use anyhow::{anyhow, Result};
use std::collections::BTreeMap;
use std::sync::{mpsc, Condvar, Mutex, MutexGuard};

/// Items that arrive out of order, released in index order.
pub struct ReorderBuffer<T> {
    next: usize,
    pending: BTreeMap<usize, T>,
    max_held: usize,
}

impl<T> ReorderBuffer<T> {
    /// A buffer whose first item to release has index `first`.
    pub fn new(first: usize) -> Self {
        Self {
            next: first,
            pending: BTreeMap::new(),
            max_held: 0,
        }
    }

    /// Holds `item` until every lower index has been released.
    pub fn insert(&mut self, index: usize, item: T) {
        assert!(
            index >= self.next && !self.pending.contains_key(&index),
            "item {index} inserted twice"
        );
        self.pending.insert(index, item);
        self.max_held = self.max_held.max(self.pending.len());
    }

    /// The next item in index order, if it has arrived.
    pub fn pop(&mut self) -> Option<(usize, T)> {
        let item = self.pending.remove(&self.next)?;
        self.next += 1;
        Some((self.next - 1, item))
    }

    /// Index of the next item to release.
    pub fn next_index(&self) -> usize {
        self.next
    }

    /// Items held now.
    pub fn held(&self) -> usize {
        self.pending.len()
    }

    /// The most items held at once so far.
    pub fn max_held(&self) -> usize {
        self.max_held
    }
}

/// Which index a worker takes next, and how far consumption has got.
struct Gate {
    /// Next index to hand out.
    handed: usize,
    /// Next index to consume.
    consumed: usize,
    stop: bool,
}

struct Shared {
    gate: Mutex<Gate>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Gate> {
        self.gate.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn stop(&self) {
        self.lock().stop = true;
        self.changed.notify_all();
    }
}

/// Stops the other workers when a worker panics (the panic then surfaces at the join).
struct StopOnPanic<'a>(&'a Shared);

impl Drop for StopOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.stop();
        }
    }
}

/// Runs `produce(state, i)` for i = 1..=count on `workers` threads (each with its own
/// `state` from `init`) and `consume(i, item)` on the calling thread in index order. Indices
/// are handed out in order and only while i < (next index to consume) + `window`, so at
/// most `window` items are alive (being produced or waiting) at once. The first error in
/// index order, of `init`, `produce` or `consume`, stops the run and is returned; `consume`
/// has then seen exactly the items before it.
pub fn run_ordered<S, T: Send>(
    count: usize,
    workers: usize,
    window: usize,
    init: impl Fn() -> Result<S> + Sync,
    produce: impl Fn(&mut S, usize) -> Result<T> + Sync,
    mut consume: impl FnMut(usize, T) -> Result<()>,
) -> Result<()> {
    let workers = workers.clamp(1, count.max(1));
    let window = window.max(1);
    let shared = Shared {
        gate: Mutex::new(Gate {
            handed: 1,
            consumed: 1,
            stop: false,
        }),
        changed: Condvar::new(),
    };
    let (shared, init, produce) = (&shared, &init, &produce);
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<(usize, Result<T>)>();
        for _ in 0..workers {
            let tx = tx.clone();
            scope.spawn(move || {
                let _guard = StopOnPanic(shared);
                let mut state = init();
                loop {
                    let i = {
                        let mut g = shared.lock();
                        while !g.stop && g.handed <= count && g.handed >= g.consumed + window {
                            g = shared.changed.wait(g).unwrap_or_else(|e| e.into_inner());
                        }
                        if g.stop || g.handed > count {
                            return;
                        }
                        g.handed += 1;
                        g.handed - 1
                    };
                    let item = match &mut state {
                        Ok(s) => produce(s, i),
                        Err(e) => Err(anyhow!("{e:#}")),
                    };
                    let failed = item.is_err();
                    if tx.send((i, item)).is_err() || failed {
                        return;
                    }
                }
            });
        }
        drop(tx);
        let mut buffer = ReorderBuffer::new(1);
        let mut outcome = Ok(());
        'receive: for (i, item) in rx.iter() {
            buffer.insert(i, item);
            while let Some((i, item)) = buffer.pop() {
                if let Err(e) = item.and_then(|t| consume(i, t)) {
                    outcome = Err(e);
                    break 'receive;
                }
                shared.lock().consumed = i + 1;
                shared.changed.notify_all();
            }
        }
        shared.stop();
        // A worker that panicked left an index unproduced; the join reports its panic.
        if outcome.is_ok() && buffer.next_index() <= count {
            outcome = Err(anyhow!(
                "a worker stopped before item {}",
                buffer.next_index()
            ));
        }
        outcome
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn reorder_buffer_releases_in_index_order() {
        let mut b = ReorderBuffer::new(1);
        b.insert(3, "c");
        b.insert(2, "b");
        assert_eq!(b.pop(), None, "1 has not arrived");
        assert_eq!(b.held(), 2);
        b.insert(1, "a");
        assert_eq!(b.pop(), Some((1, "a")));
        assert_eq!(b.pop(), Some((2, "b")));
        assert_eq!(b.pop(), Some((3, "c")));
        assert_eq!(b.pop(), None);
        assert_eq!(b.next_index(), 4);
        assert_eq!((b.held(), b.max_held()), (0, 3));
    }

    /// Items finish out of order: item i with i % 4 == 1 waits until the three after it
    /// have been produced. Consumption stays in order and at most `window` items are alive.
    #[test]
    fn out_of_order_workers_are_consumed_in_order_within_the_window() {
        const COUNT: usize = 20;
        const WINDOW: usize = 4;
        let produced = (Mutex::new(HashSet::new()), Condvar::new());
        // Items started and not yet consumed, and the most at once.
        let alive = Mutex::new((0usize, 0usize));
        let mut order = Vec::new();
        run_ordered(
            COUNT,
            3,
            WINDOW,
            || Ok(()),
            |_, i| {
                {
                    let mut a = alive.lock().unwrap();
                    a.0 += 1;
                    a.1 = a.1.max(a.0);
                }
                let (done, cv) = &produced;
                if i % 4 == 1 {
                    let mut d = done.lock().unwrap();
                    while !(i + 1..=i + 3).all(|j| d.contains(&j)) {
                        d = cv.wait(d).unwrap();
                    }
                }
                done.lock().unwrap().insert(i);
                cv.notify_all();
                Ok(i * 10)
            },
            |i, v| {
                assert_eq!(v, i * 10);
                order.push(i);
                alive.lock().unwrap().0 -= 1;
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(order, (1..=COUNT).collect::<Vec<_>>());
        // Items 1..=4 were all alive at once (1 waits for 2, 3, 4); never more.
        assert_eq!(alive.lock().unwrap().1, WINDOW);
    }

    #[test]
    fn the_first_error_in_index_order_stops_the_run() {
        let mut seen = Vec::new();
        let err = run_ordered(
            50,
            2,
            4,
            || Ok(()),
            |_, i| {
                if i == 7 || i == 9 {
                    anyhow::bail!("item {i} failed")
                }
                Ok(i)
            },
            |i, _| {
                seen.push(i);
                Ok(())
            },
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "item 7 failed");
        assert_eq!(seen, (1..=6).collect::<Vec<_>>());

        let err = run_ordered(
            50,
            2,
            4,
            || Ok(()),
            |_, i| Ok(i),
            |i, _| {
                if i == 3 {
                    anyhow::bail!("cannot write item {i}")
                }
                Ok(())
            },
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "cannot write item 3");

        let err = run_ordered(
            5,
            2,
            4,
            || -> Result<()> { anyhow::bail!("no controller") },
            |_, i| Ok(i),
            |_, _| Ok(()),
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "no controller");
    }
}
