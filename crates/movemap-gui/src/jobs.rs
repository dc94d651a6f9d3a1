//! Long work off the UI thread: a job runs on its own thread, reports its
//! progress (a fraction and a message) and stops at its next step when
//! cancelled. Its result, or its error as text, is picked up by polling.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Returned by [`Progress::step`] once the job was cancelled.
#[derive(Debug, thiserror::Error)]
#[error("cancelled")]
pub struct Cancelled;

/// Shared between a job and the UI.
#[derive(Debug, Default)]
pub struct Progress {
    fraction_bits: AtomicU32,
    message: Mutex<String>,
    cancelled: AtomicBool,
    repaint: Mutex<Option<egui::Context>>,
}

impl Progress {
    /// A progress that asks `ctx` (when given) to repaint at every step.
    pub fn new(ctx: Option<egui::Context>) -> Progress {
        Progress {
            repaint: Mutex::new(ctx),
            ..Progress::default()
        }
    }

    /// Records how far the job is; `Err(Cancelled)` once it was cancelled,
    /// so a job can `?` its way out.
    pub fn step(&self, fraction: f32, message: String) -> Result<(), Cancelled> {
        self.fraction_bits
            .store(fraction.clamp(0.0, 1.0).to_bits(), Ordering::Relaxed);
        if let Ok(mut m) = self.message.lock() {
            *m = message;
        }
        if let Ok(ctx) = self.repaint.lock() {
            if let Some(ctx) = ctx.as_ref() {
                ctx.request_repaint();
            }
        }
        if self.cancelled.load(Ordering::Relaxed) {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }

    /// Fraction done, 0 to 1.
    pub fn fraction(&self) -> f32 {
        f32::from_bits(self.fraction_bits.load(Ordering::Relaxed))
    }

    /// What the job is doing.
    pub fn message(&self) -> String {
        self.message.lock().map(|m| m.clone()).unwrap_or_default()
    }

    /// Asks the job to stop.
    pub fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    /// Whether [`Progress::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
}

/// How a job ended.
#[derive(Debug)]
pub enum Outcome<T> {
    /// It finished.
    Done(T),
    /// It failed (the error with its causes).
    Failed(String),
    /// It was cancelled.
    Cancelled,
}

/// A running job that yields a `T`.
pub struct Job<T> {
    /// What it does, for the status bar.
    pub label: String,
    /// Its progress.
    pub progress: Arc<Progress>,
    handle: Option<JoinHandle<anyhow::Result<T>>>,
}

impl<T: Send + 'static> Job<T> {
    /// Starts `work` on a new thread.
    pub fn spawn(
        label: impl Into<String>,
        ctx: Option<egui::Context>,
        work: impl FnOnce(&Progress) -> anyhow::Result<T> + Send + 'static,
    ) -> Job<T> {
        let progress = Arc::new(Progress::new(ctx));
        let shared = Arc::clone(&progress);
        let handle = std::thread::spawn(move || {
            let result = work(&shared);
            // Wake the UI for the result.
            let _ = shared.step(1.0, String::new());
            result
        });
        Job {
            label: label.into(),
            progress,
            handle: Some(handle),
        }
    }

    /// Whether the job's thread has ended.
    pub fn is_finished(&self) -> bool {
        self.handle.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// The outcome once the job has ended (taken once), else `None`.
    pub fn poll(&mut self) -> Option<Outcome<T>> {
        if !self.is_finished() {
            return None;
        }
        self.wait()
    }

    /// Waits for the job to end and takes its outcome (`None` if already taken).
    pub fn wait(&mut self) -> Option<Outcome<T>> {
        let handle = self.handle.take()?;
        let cancelled = self.progress.is_cancelled();
        Some(match handle.join() {
            Ok(Ok(value)) if !cancelled => Outcome::Done(value),
            Ok(Err(e)) if e.is::<Cancelled>() => Outcome::Cancelled,
            _ if cancelled => Outcome::Cancelled,
            Ok(Err(e)) => Outcome::Failed(format!("{e:#}")),
            Ok(Ok(_)) => Outcome::Cancelled,
            Err(_) => Outcome::Failed(format!("{}: the job stopped unexpectedly", self.label)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_reports_its_result_its_error_or_its_cancellation() {
        let mut done = Job::spawn("sum", None, |p| {
            p.step(0.5, "half".into())?;
            Ok(2 + 2)
        });
        assert!(matches!(done.wait(), Some(Outcome::Done(4))));
        assert!(done.wait().is_none(), "the outcome is taken once");

        let mut failed: Job<()> = Job::spawn("fail", None, |_| anyhow::bail!("no such file"));
        assert!(matches!(failed.wait(), Some(Outcome::Failed(m)) if m.contains("no such file")));

        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let mut cancelled = Job::spawn("wait", None, move |p| {
            rx.recv().ok();
            p.step(0.1, "after the wait".into())?;
            Ok(())
        });
        cancelled.progress.cancel();
        tx.send(()).ok();
        assert!(matches!(cancelled.wait(), Some(Outcome::Cancelled)));
    }
}
