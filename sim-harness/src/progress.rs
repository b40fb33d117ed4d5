//! Progress bars for the long commands (indicatif), hidden for `--json` and `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use slamnav_sim::experiment::run::{EvalRow, Progress};
use slamnav_sim::experiment::train::Reporter;

pub fn plain_bar(len: u64, hidden: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(len),
        if hidden { ProgressDrawTarget::hidden() } else { ProgressDrawTarget::stderr() },
    );
    if let Ok(style) =
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps [{elapsed_precise} < {eta_precise}] {msg}")
    {
        bar.set_style(style);
    }
    bar
}

/// The training bar: steps, steps/s, episodes, recent success, critic loss, last evaluation.
pub struct Bar {
    bar: ProgressBar,
    last_eval: String,
    /// Set by SIGINT/SIGTERM: the session checkpoints and ends.
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl Bar {
    pub fn new(total_steps: u64, hidden: bool) -> Self {
        Self { bar: plain_bar(total_steps, hidden), last_eval: String::new(), stop: None }
    }

    pub fn stop_on(mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) -> Self {
        self.stop = Some(flag);
        self
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Reporter for Bar {
    fn should_stop(&mut self) -> bool {
        self.stop.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::SeqCst))
    }

    fn progress(&mut self, p: &Progress, recent_success: f64, critic_loss: f32, steps_per_s: f64) {
        self.bar.set_position(p.steps);
        self.bar.set_message(format!(
            "{steps_per_s:.0} steps/s | {} episodes | recent success {:.0}% | critic loss {critic_loss:.3}{}",
            p.episodes,
            100.0 * recent_success,
            self.last_eval
        ));
    }

    fn warn(&mut self, message: &str) {
        self.bar.println(format!("warning: {message}"));
    }

    fn evaluated(&mut self, row: &EvalRow) {
        self.last_eval = format!(" | eval@{}: success {:.0}%", row.step, 100.0 * row.summary.success_rate);
        self.bar.println(format!(
            "eval at {} steps: success {:.0}%, collision {:.0}%, lost {:.0}%, diverged {:.0}%, timeout {:.0}%",
            row.step,
            100.0 * row.summary.success_rate,
            100.0 * row.summary.collision_rate,
            100.0 * row.summary.slam_lost_rate,
            100.0 * row.summary.pose_diverged_rate,
            100.0 * row.summary.timeout_rate
        ));
    }
}
