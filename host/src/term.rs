//! What the terminal shows while work runs (progress bars, spinners) and Ctrl-C handling.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use fringe_recon::pipeline::Progress;
use fringe_rig::flash::{FlashProgress, Phase};
use fringe_sim::{Simulator, Written};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Runs `f` with a spinner showing `message` on a terminal; returns its result and duration.
pub fn with_spinner<T>(message: String, f: impl FnOnce() -> T) -> (T, Duration) {
    let spinner = indicatif::ProgressBar::new_spinner();
    spinner.set_message(message);
    spinner.enable_steady_tick(Duration::from_millis(120));
    let t = Instant::now();
    let out = f();
    let elapsed = t.elapsed();
    spinner.finish_and_clear();
    (out, elapsed)
}

/// Traces the scene (`make`), then renders and writes the capture to `out`, with spinners.
/// Returns what was written and the tracing and writing durations.
pub fn simulate(
    make: impl FnOnce() -> anyhow::Result<Simulator>,
    out: &std::path::Path,
) -> anyhow::Result<(Written, [Duration; 2])> {
    let (sim, trace) = with_spinner("tracing the scene".into(), make);
    let sim = sim?;
    let (written, write) = with_spinner(
        format!(
            "rendering {} frames and writing {}",
            sim.frame_count() + sim.gray_frame_count(),
            out.display()
        ),
        || sim.write_capture(out),
    );
    let written = anyhow::Context::with_context(written, || {
        format!("writing the simulated capture to {}", out.display())
    })?;
    Ok((written, [trace, write]))
}

/// Set by SIGINT/SIGTERM: the capture stops after the current frame, leaving OUT.partial/.
pub static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Routes Ctrl-C and SIGTERM to [`INTERRUPTED`].
pub fn catch_interrupts() {
    #[cfg(unix)]
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// The progress bar of reconstruction, capture, scan and flash stages: on stderr, shown only
/// on a terminal and only once work has taken > 1 s.
pub struct Bar {
    bar: ProgressBar,
    start: Instant,
    terminal: bool,
    shown: bool,
}

impl Bar {
    /// A hidden bar that appears when needed.
    pub fn new() -> Self {
        let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg:<18} [{bar:30}] {pos}/{len} {elapsed}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Self { bar, start: Instant::now(), terminal: std::io::stderr().is_terminal(), shown: false }
    }

    /// Prints a note line above the bar (indented), however the bar is drawn.
    pub fn printer(&self) -> impl FnMut(&str) + use<> {
        let bar = self.bar.clone();
        move |m: &str| bar.suspend(|| println!("  {m}"))
    }

    fn maybe_show(&mut self) {
        if self.terminal && !self.shown && self.start.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.bar.enable_steady_tick(Duration::from_millis(120));
            self.shown = true;
        }
    }
}

impl Default for Bar {
    fn default() -> Self {
        Self::new()
    }
}

impl Progress for Bar {
    fn stage(&mut self, name: &str, total: u64) {
        self.maybe_show();
        self.bar.set_message(name.to_owned());
        self.bar.set_length(total);
        self.bar.set_position(0);
    }
    fn set(&mut self, done: u64) {
        self.maybe_show();
        self.bar.set_position(done);
    }
    fn finish(&mut self) {
        self.bar.finish_and_clear();
    }
}

impl FlashProgress for Bar {
    fn begin(&mut self, phase: Phase, total: u64) {
        let name = match phase {
            Phase::Comparing => "comparing bytes",
            Phase::Erasing => "erasing sectors",
            Phase::Downloading => "downloading bytes",
            Phase::Verifying => "verifying",
        };
        self.stage(name, total);
    }
    fn advance(&mut self, n: u64) {
        self.maybe_show();
        self.bar.inc(n);
    }
    fn note(&mut self, text: &str) {
        self.bar.suspend(|| eprintln!("{text}"));
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
