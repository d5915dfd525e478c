//! Progress of long work (the diagnosis' stages, refits and held-out folds): a callback the
//! caller gives, called with the stage's name, the units done and the stage's total. The Python
//! layer turns it into a progress bar on stderr (a terminal) or plain lines, or calls the user's
//! `progress=` function; without one nothing is reported and nothing is spent.

use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// The callback itself: `(stage, done, total)`.
pub type Callback = dyn Fn(&str, usize, usize) + Send + Sync;

/// A progress callback `(stage, done, total)`; may be called from rayon's worker threads (in
/// completion order, `done` counting up to `total`).
#[derive(Clone, Default)]
pub struct Progress(Option<Arc<Callback>>);

impl fmt::Debug for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "Progress(callback)"
        } else {
            "Progress(none)"
        })
    }
}

impl Progress {
    /// Progress reported to `f(stage, done, total)` (called from any thread).
    pub fn new(f: impl Fn(&str, usize, usize) + Send + Sync + 'static) -> Progress {
        Progress(Some(Arc::new(f)))
    }

    /// Report `done` of `total` in `stage`.
    pub fn report(&self, stage: &str, done: usize, total: usize) {
        if let Some(f) = &self.0 {
            f(stage, done, total);
        }
    }

    /// A counter over `total` units of `stage`: [`Counter::tick`] reports one more done (from
    /// any thread). Reports 0 of `total` at once.
    pub fn counter(&self, stage: impl Into<String>, total: usize) -> Counter<'_> {
        let stage = stage.into();
        self.report(&stage, 0, total);
        Counter {
            progress: self,
            stage,
            total,
            done: AtomicUsize::new(0),
        }
    }
}

/// A count of done units of one stage ([`Progress::counter`]).
pub struct Counter<'a> {
    progress: &'a Progress,
    stage: String,
    total: usize,
    done: AtomicUsize,
}

impl Counter<'_> {
    /// One more unit done: reports the new count.
    pub fn tick(&self) {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        self.progress.report(&self.stage, d, self.total);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn counts_up_to_the_total() {
        let seen = Arc::new(Mutex::new(vec![]));
        let s2 = seen.clone();
        let p = Progress::new(move |st, d, t| s2.lock().unwrap().push((st.to_string(), d, t)));
        let c = p.counter("refits", 3);
        (0..3).for_each(|_| c.tick());
        let v = seen.lock().unwrap().clone();
        assert_eq!(v.iter().map(|x| x.1).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
        assert!(v.iter().all(|x| x.0 == "refits" && x.2 == 3));
        Progress::default().report("nothing", 1, 1); // no callback: nothing happens
    }
}
