//! `human-tracker`: import captures into suit recordings, describe them, and replay them as
//! body capsules over zenoh (see [`human_tracker::cli`]).

use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;
use human_tracker::cli::{self, Command};

#[derive(Parser)]
#[command(
    name = "human-tracker",
    version,
    about = "A 17-IMU suit as a body of capsules"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

static STOP: AtomicBool = AtomicBool::new(false);

fn main() {
    let cli = Cli::parse();
    // before any session opens: Ctrl-C / SIGTERM end the replay cleanly
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::Relaxed));
    if let Err(e) = cli::run(cli.command, &STOP) {
        // each cause once (zenoh's errors print theirs in their own message too)
        eprintln!("error: {}", twin_types::Chain(e.as_ref()));
        std::process::exit(2);
    }
}
