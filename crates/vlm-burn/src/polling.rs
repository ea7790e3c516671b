//! Keeping rayon's workers awake through a decode step ([`with_workers_polling`]).
//!
//! Between two matrix products a decode step's own thread does a few microseconds of host work
//! (norms, rotary, attention): long enough for an idle rayon worker to go to sleep, so each of a
//! token's ~120 products began by waking it through the system (`perf` of a decode run put about
//! 14 % of the samples in `sched_yield` and futex sleep and wake-up). For the length of a step the
//! other workers instead poll the pool, taking the products' tasks as they appear.

use std::sync::atomic::{AtomicBool, Ordering};

/// Whether some step's pollers are running. One step at a time may have them: a poller runs until
/// its step ends, and two steps' pollers, each taken up by the other step's thread while it
/// waits, would each wait for ever.
static POLLERS_RUNNING: AtomicBool = AtomicBool::new(false);

/// The right to run pollers, held by one step at a time and given back when dropped.
struct PollerSlot;

impl PollerSlot {
    fn take() -> Option<Self> {
        POLLERS_RUNNING.compare_exchange(false, true, Ordering::AcqRel, Ordering::Relaxed).ok().map(|_| PollerSlot)
    }
}

impl Drop for PollerSlot {
    fn drop(&mut self) {
        POLLERS_RUNNING.store(false, Ordering::Release);
    }
}

/// Sets its flag when dropped: at the end of `f`, on an early return or while unwinding.
struct SetOnDrop<'a>(&'a AtomicBool);

impl Drop for SetOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Runs `f` on a rayon worker (so that its parallel loops start without a hand-over from a thread
/// outside the pool) while every other worker polls the pool for work instead of sleeping. A
/// poller that `f`'s own thread picks up returns at once (it would otherwise wait on itself);
/// while another call's pollers run, `f` runs without any.
pub(crate) fn with_workers_polling<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let slot = PollerSlot::take();
    let done = AtomicBool::new(false);
    let result = rayon::scope(|scope| {
        if slot.is_some() {
            let owner = rayon::current_thread_index();
            let done = &done;
            for _ in 1..rayon::current_num_threads() {
                scope.spawn(move |_| {
                    if rayon::current_thread_index() == owner {
                        return;
                    }
                    while !done.load(Ordering::Acquire) {
                        if rayon::yield_now() != Some(rayon::Yield::Executed) {
                            std::hint::spin_loop();
                        }
                    }
                });
            }
        }
        let _done = SetOnDrop(&done);
        f()
    });
    // The scope has waited for the pollers: only now may another call start its own.
    drop(slot);
    result
}

#[cfg(test)]
mod tests {
    use rayon::prelude::*;

    use super::*;

    #[test]
    fn returns_the_result_of_its_parallel_work() {
        let sum: u64 = with_workers_polling(|| (0..10_000u64).into_par_iter().sum());
        assert_eq!(sum, 49_995_000);
    }

    #[test]
    fn calls_from_several_threads_and_nested_calls_finish() {
        let handles: Vec<_> = (0..3)
            .map(|t| {
                std::thread::spawn(move || {
                    (0..200u64)
                        .map(|i| {
                            with_workers_polling(|| {
                                let inner: u64 = with_workers_polling(|| (0..100u64).into_par_iter().sum());
                                inner + (0..1_000u64).into_par_iter().map(|x| x * (t + i)).sum::<u64>()
                            })
                        })
                        .sum::<u64>()
                })
            })
            .collect();
        for (t, h) in handles.into_iter().enumerate() {
            let want: u64 = (0..200u64).map(|i| 4_950 + 499_500 * (t as u64 + i)).sum();
            assert_eq!(h.join().expect("no panic"), want);
        }
    }

    #[test]
    fn a_panic_in_the_step_reaches_the_caller() {
        let caught = std::panic::catch_unwind(|| with_workers_polling(|| panic!("step failed")));
        assert!(caught.is_err());
        assert_eq!(with_workers_polling(|| 7), 7, "later calls still run");
    }
}
