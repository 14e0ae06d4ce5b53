//! Progress bars, hidden when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// A progress bar over `len` units with a message; hidden off-terminal or when `show` is false.
pub fn progress_bar(len: u64, message: &str, show: bool) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(
        Some(len),
        if show && std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    pb.set_style(
        ProgressStyle::with_template(
            "{msg:12} [{bar:40.cyan/blue}] {percent:>3}% {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_message(message.to_string());
    pb
}

/// Whether a Ctrl-C handler has set the stage's interrupt flag.
pub fn interrupted(flag: &Option<std::sync::Arc<std::sync::atomic::AtomicBool>>) -> bool {
    flag.as_ref()
        .is_some_and(|i| i.load(std::sync::atomic::Ordering::Relaxed))
}

/// Loads a pose dataset with a progress bar.
pub fn load_dataset(
    dir: &std::path::Path,
    limit: Option<usize>,
    show: bool,
) -> Result<crate::pose::data::PoseDataset, crate::pose::PoseError> {
    let bar = progress_bar(0, "loading dataset", show);
    let ds = crate::pose::data::PoseDataset::load(dir, limit, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    ds
}
