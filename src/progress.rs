//! What long work shows while it runs and how it stops: one progress bar ([`Bar`], on indicatif)
//! for `train`, `sweep run`, `paper` and `bench`, with its rate in the work's own units
//! (agent-steps/s, runs/s) and an ETA, drawn on stderr only when stderr is a terminal; and the
//! Ctrl-C flag ([`interrupt_flag`]) long work checks between dispatches.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar on stderr (invisible when stderr is not a terminal, so logs stay clean).
#[derive(Debug)]
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    /// A bar over `len` units of `what` ("episodes", "runs").
    pub fn new(len: u64, what: &str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        let template =
            format!("{{bar:30}} {{percent:>3}}%  {{human_pos}}/{{human_len}} {what}  {{msg}}  ETA {{eta}}");
        if let Ok(style) = ProgressStyle::with_template(&template) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.enable_steady_tick(Duration::from_millis(250));
        Self { bar }
    }

    /// Another handle on the same bar (for a callback that updates it).
    pub fn clone_handle(&self) -> Self {
        Self { bar: self.bar.clone() }
    }

    /// A bar that draws nothing (for library callers and tests).
    pub fn hidden() -> Self {
        Self { bar: ProgressBar::hidden() }
    }

    /// Moves to `pos` of the length, showing `rate` (see [`rate`]) beside it.
    pub fn set(&self, pos: u64, rate: &str) {
        self.bar.set_position(pos);
        self.bar.set_message(rate.to_string());
    }

    /// Changes the length (a sweep learns it once it knows what is already done).
    pub fn set_len(&self, len: u64) {
        self.bar.set_length(len);
    }

    /// Prints `line` above the bar without tearing it.
    pub fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Removes the bar (finished or interrupted: the caller prints what happened).
    pub fn clear(&self) {
        self.bar.finish_and_clear();
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}

/// `value` per second in `unit`, as the bar shows it: `1.23e7 agent-steps/s`.
pub fn rate(count: f64, seconds: f64, unit: &str) -> String {
    format!("{:.2e} {unit}/s", count / seconds.max(1e-9))
}

/// The flag Ctrl-C sets: long work stops after the dispatch in flight, keeping what is done. A
/// second Ctrl-C exits at once with status 130. The handler is installed on first use.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        let _ = ctrlc::set_handler(move || {
            if f.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: stopping after the current dispatch (Ctrl-C again to quit now)");
        });
        flag
    })
    .clone()
}
