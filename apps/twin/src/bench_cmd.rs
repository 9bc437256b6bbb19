//! `twin bench`: the benchmarks that print their figures, and their subcommands.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Result;
use clap::Subcommand;
use twin_bus::{Role, ZenohArgs};

use crate::STOP;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// The twin -> controller -> twin loop against raw zenoh ping-pong, per setting.
    Loop {
        /// Round trips / cycles per measurement.
        #[arg(long, default_value_t = 5000)]
        cycles: usize,
    },
    /// What recording costs: the default run in real time and in lockstep, without and
    /// with --record, side by side (missed cycles, CPU, the recorder thread's CPU).
    Record {
        /// Seconds of real time per run (lockstep runs ten times as many cycles).
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
    },
    /// What reading a recording costs: read whole against memory-mapped (as replay, repair
    /// and plot read), on a fresh lockstep recording of the default run.
    Replay {
        /// Seconds of the run recorded (lockstep).
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
    },
    /// What the sensor model and the simulated operator cost per cycle, against the same
    /// cycle without them (the ideal-arm loop on guide-circle-yz).
    Guiding {
        #[arg(long, default_value_t = 10000)]
        cycles: usize,
        #[arg(long, default_value_t = 5)]
        reps: usize,
    },
    /// The FCI loop's round trip with a Rust client and with pylibfranka against the zenoh
    /// loop, on the twin's real-time clock, in the same run.
    Fci {
        /// Seconds of motion per client.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// A Python with pylibfranka (default: $TWIN_PYTHON; the row is left out without).
        #[arg(long)]
        python: Option<PathBuf>,
    },
    /// Where the default run's time goes in lockstep: the whole command per setting (one
    /// shared session, isolated sessions, processes), split into start-up, the twin's step,
    /// the controller, the people's cost and messaging, against the ideal-arm runner.
    Lockstep {
        /// Repetitions per setting (the median is shown).
        #[arg(long, default_value_t = 5)]
        reps: usize,
    },
    /// Echo pings back (the far end of `bench loop`'s separate-process row).
    Pong {
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
}

/// `twin bench`: the benchmarks that print their figures.
pub fn bench(command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Loop { cycles } => {
            let rows = twin::bench::loop_vs_ping_pong(cycles.max(100), None)?;
            print!(
                "{}",
                twin::bench::table(&rows, twin::bench::state_sized_payload().len())
            );
        }
        BenchCommand::Fci { seconds, python } => {
            let python = python.or_else(|| std::env::var_os("TWIN_PYTHON").map(PathBuf::from));
            let rows = twin::bench_fci::measure(seconds.clamp(0.5, 3600.0), python)?;
            print!("{}", twin::bench_fci::table(&rows));
        }
        BenchCommand::Guiding { cycles, reps } => {
            let rows = twin::bench_guiding::measure(cycles.max(100), reps)?;
            print!("{}", twin::bench_guiding::table(&rows));
        }
        BenchCommand::Lockstep { reps } => {
            let settings = twin::bench_lockstep::SETTINGS
                .iter()
                .map(|(name, args)| (*name, args.iter().map(|a| a.to_string()).collect()))
                .collect::<Vec<_>>();
            let f = twin::bench_lockstep::measure(reps, &settings, None)?;
            print!("{}", twin::bench_lockstep::table(&f));
        }
        BenchCommand::Record { seconds } => {
            let rows = twin::bench_record::recorder_cost(seconds)?;
            print!("{}", twin::bench_record::table(&rows));
        }
        BenchCommand::Replay { seconds } => {
            let (file_mb, rows) = twin::bench_replay::reading_cost(seconds)?;
            print!("{}", twin::bench_replay::table(file_mb, &rows));
        }
        BenchCommand::Pong { zenoh } => {
            let session = zenoh.open(Role::Connector)?;
            let _pong = twin::bench::pong(&session, &zenoh.prefix()?)?;
            while !STOP.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    Ok(())
}
