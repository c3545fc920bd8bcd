//! Long calls: off the GIL, on a local rayon pool, interruptible, with progress.

use super::*;

/// What a long call's workers share with the thread that waits for them.
pub(crate) struct Ctl {
    cancel: AtomicBool,
    done: AtomicU64,
    total: u64,
}

/// The payload of the unwinding that stops a cancelled fit (no panic message printed).
pub(crate) struct Cancelled;

impl Ctl {
    pub fn tick(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
    /// Stop the current worker if the call was cancelled (unwinds; caught by [`long_call`]).
    pub fn stop_if_cancelled(&self) {
        if self.cancelled() {
            std::panic::resume_unwind(Box::new(Cancelled));
        }
    }
    fn fraction(&self) -> f64 {
        if self.total == 0 { 0.0 } else { (self.done.load(Ordering::Relaxed) as f64 / self.total as f64).min(1.0) }
    }
}

/// Check `threads` as `hillfit --threads` does; `None` is every core.
pub(crate) fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let n = threads.unwrap_or(cores);
    adapt::check_threads(n, cores).map_err(|e| bad(e.to_string()))?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("hillfit-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("threads = {n}: {e}")))
}

/// Run `work` on a local pool of `threads` workers with the GIL released. The calling
/// thread waits, checking for signals (Ctrl-C raises `KeyboardInterrupt` within 0.1 s:
/// the workers see the cancel flag and stop) and handing the fraction done to
/// `progress` as it changes (and 1.0 at the end).
pub(crate) fn long_call<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
    total: u64,
    work: impl FnOnce(&Ctl) -> PyResult<T> + Send,
) -> PyResult<T> {
    let pool = pool(threads)?;
    let ctl = Ctl { cancel: AtomicBool::new(false), done: AtomicU64::new(0), total };
    let progress: Option<Py<PyAny>> = progress.filter(|p| !p.is_none()).map(|p| p.clone().unbind());
    if let Some(cb) = &progress {
        cb.call1(py, (0.0,))?;
    }
    let mut interrupt: Option<PyErr> = None;
    let outcome = py.allow_threads(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            let ctl = &ctl;
            let pool = &pool;
            s.spawn(move || {
                let r = catch_unwind(AssertUnwindSafe(|| pool.install(|| work(ctl))));
                let _ = tx.send(r);
            });
            let mut last = 0.0;
            loop {
                match rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(r) => return r,
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        return Err(Box::new("worker thread ended without a result") as Box<dyn std::any::Any + Send>);
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                }
                if interrupt.is_some() {
                    continue;
                }
                Python::with_gil(|py| {
                    if let Err(e) = py.check_signals() {
                        interrupt = Some(e);
                    } else if let Some(cb) = &progress {
                        let f = ctl.fraction();
                        if f > last {
                            last = f;
                            if let Err(e) = cb.call1(py, (f,)) {
                                interrupt = Some(e);
                            }
                        }
                    }
                });
                if interrupt.is_some() {
                    ctl.cancel.store(true, Ordering::SeqCst);
                }
            }
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    match outcome {
        Ok(r) => {
            let r = r?;
            if let Some(cb) = &progress {
                cb.call1(py, (1.0,))?;
            }
            Ok(r)
        }
        Err(p) if p.is::<Cancelled>() => Err(PyKeyboardInterrupt::new_err("interrupted")),
        Err(p) => Err(panic_error(p)),
    }
}
