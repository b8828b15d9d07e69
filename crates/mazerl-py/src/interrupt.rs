//! Ctrl-C during long Rust work: the work runs on a helper thread without the GIL while the calling
//! (main) thread checks Python's signals every 50 ms. A pending `KeyboardInterrupt` (or any error a
//! Python signal handler raises) sets the work's stop flag, so the learners and sweeps end after
//! the dispatch in flight, as the CLI does on SIGINT; the error is raised once the work has
//! returned what it finished.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError};
use std::time::Duration;

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;

/// How often the main thread looks for a signal.
const POLL: Duration = Duration::from_millis(50);

/// Runs `work(stop)` without the GIL; returns its output and the error of a signal that arrived
/// meanwhile (`stop` was set then). `Err` only when the OS gives no thread for the work.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<(T, Option<PyErr>)> {
    let stop = AtomicBool::new(false);
    let mut signal: Option<PyErr> = None;
    let out = py.detach(|| {
        std::thread::scope(|s| {
            let (done, finished) = channel::<()>();
            let stop = &stop;
            // The main thread's stack size: the CPU kernels were written against it.
            let worker = std::thread::Builder::new()
                .name("mazerl".into())
                .stack_size(8 << 20)
                .spawn_scoped(s, move || {
                    let out = work(stop);
                    let _ = done.send(());
                    out
                })
                .map_err(|e| PyRuntimeError::new_err(format!("cannot start a thread for the work: {e}")))?;
            loop {
                match finished.recv_timeout(POLL) {
                    Ok(()) | Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) if signal.is_none() => {
                        if let Err(e) = Python::attach(|py| py.check_signals()) {
                            stop.store(true, Ordering::Relaxed);
                            signal = Some(e);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                }
            }
            Ok::<T, PyErr>(worker.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)))
        })
    })?;
    Ok((out, signal))
}

/// `Err(signal)` when a signal stopped the work; a `KeyboardInterrupt` carries `partial` as its
/// `result` attribute.
pub fn raise_with(py: Python<'_>, signal: Option<PyErr>, partial: &Bound<'_, PyAny>) -> PyResult<()> {
    let Some(e) = signal else { return Ok(()) };
    if e.is_instance_of::<PyKeyboardInterrupt>(py) {
        // Setting an attribute on the exception instance fails only for lack of memory; raise anyway.
        let _ = e.value(py).setattr("result", partial);
    }
    Err(e)
}
