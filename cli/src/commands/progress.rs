//! Progress bars of the long commands (reading bags, training epochs), drawn on stderr.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `total` steps prefixed `[what]`; hidden when stderr is not a terminal.
pub fn bar(what: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    let style = ProgressStyle::with_template("[{prefix}] {msg} [{bar:30}] {pos}/{len}, {eta} left").unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("#>.");
    bar.set_style(style);
    bar.set_prefix(what.to_string());
    bar
}

/// A callback for `episodes::load_episodes` that draws "reading bags" on a bar.
pub fn reading_bags(what: &str) -> (ProgressBar, impl FnMut(usize, usize)) {
    let bar = bar(what, 0);
    bar.set_message("reading bags");
    let b = bar.clone();
    (bar, move |done, total| {
        b.set_length(total as u64);
        b.set_position(done as u64);
    })
}
