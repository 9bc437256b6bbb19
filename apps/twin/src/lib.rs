//! The digital twin's launcher: runs that wire the nodes together ([`run`]: the simulated
//! Panda of `twin-node` and the controller node, in one process or several), the pre-flight
//! check of a libfranka program ([`check`]) and tools ([`echo`], [`bench`](mod@bench)). The
//! experiments without zenoh (the ideal runner, the comparisons, payload identification) are
//! the `twin-lab` library's. The `twin` binary is a thin command line over these; this is the
//! one crate that depends on every other.

pub mod bench;
pub mod bench_fci;
pub mod bench_guiding;
pub mod bench_lockstep;
pub mod bench_record;
pub mod bench_replay;
pub mod calibrate;
pub mod check;
pub mod cli;
pub mod echo;
pub mod run;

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
