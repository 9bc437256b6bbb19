//! The digital twin: the simulated Panda ([`sim`], pure), its zenoh node ([`sim_node`]), and
//! the launcher's runs ([`run`]) and tools ([`echo`]). The `twin` binary is a thin command
//! line over these.

pub mod bench;
pub mod echo;
pub mod run;
pub mod sim;
pub mod sim_node;

/// A progress bar over cycles (hidden when `quiet`), for the commands that run scenarios.
pub fn progress_bar(quiet: bool, name: &str) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(1)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} cycles {elapsed}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    bar
}

/// The progress callback of a run, drawing on `bar`.
pub fn progress_to(bar: &indicatif::ProgressBar) -> impl FnMut(usize, usize) + '_ {
    move |k, n| {
        bar.set_length(n as u64);
        bar.set_position(k as u64);
    }
}
