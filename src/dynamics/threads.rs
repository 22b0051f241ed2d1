//! Where the engine's parallel loops run.
//!
//! The engine splits each step into a few parallel loops (contacts, force sums, integrators). A
//! loop started from a thread outside rayon's pool hands its work to the pool and sleeps until
//! it is done: a wake-up and a sleep for every loop of every step, which costs most at small
//! samples, where a step takes ≈ 100 µs. Started from one of the pool's own threads, a loop
//! runs its first half in place and wakes another thread only for the rest.
//! [`on_pool`] runs a whole simulation on one of the pool's threads.

/// Runs `f` on a thread of rayon's global pool (at once, if this is one) and returns its
/// result. The results do not depend on it: every parallel loop of the engine gives the same
/// bits for any thread and any thread count.
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    // The pool's threads get a main thread's stack (8 MiB), not a spawned thread's 2 MiB. When
    // the global pool has already been built, the pool as built is used.
    let _ = rayon::ThreadPoolBuilder::new()
        .stack_size(8 << 20)
        .build_global();
    let mut out = None;
    rayon::scope(|_| out = Some(f()));
    out.expect("the scope ran its closure")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_on_a_pool_thread_and_returns_the_result() {
        let (index, value) = on_pool(|| (rayon::current_thread_index(), 41 + 1));
        assert!(index.is_some(), "the closure ran outside the pool");
        assert_eq!(value, 42);
        // Called again from a pool thread, it runs in place, on that thread.
        on_pool(|| {
            let here = rayon::current_thread_index();
            assert_eq!(on_pool(rayon::current_thread_index), here);
        });
    }
}
