//! `twin check`: a pre-flight test of a controller. The twin runs in real time with its FCI
//! server on a free loopback address (or its zenoh endpoint, `--zenoh`), the program runs
//! against it, and the report says what a real Panda would have done: every reflex with its
//! joint and bound, the command stream's margins to each bound, cycles lost, the success rate,
//! and how much libfranka's rate limiter would have changed the stream. Faults on the link
//! ([`LinkFaults`]) and a busy neighbour on the cores test the program's timing; `--lockstep`
//! sets the program's timing aside (the faults still strike, by message id) for a repeatable
//! verdict on its command stream.

mod report;
mod stream;
#[cfg(test)]
mod tests;

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use twin_fci_server::LinkFaults;
use twin_node::{RunReport, Setting, SimNodeConfig};
use twin_protocol::{topics, Prefix, RobotMode, RobotState, Stepping};

pub use report::{
    markdown, CheckReport, FaultsApplied, Margins, RateLimiterEffect, Reflex, TorqueMargins,
};
pub use stream::{limit_rate, StreamCheck};

use report::{check_report, write};

/// `twin check`'s options.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct CheckArgs {
    /// Scenario whose start pose, bounds and world the twin runs; default plane-nsbm.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Directory for check.json, check.md and the plots.
    #[arg(long)]
    pub out: PathBuf,
    /// A stall of this many ms on the link (no packet either way) ...
    #[arg(long, default_value_t = 0.0)]
    pub delay_ms: f64,
    /// ... every this many seconds.
    #[arg(long, default_value_t = 1.0)]
    pub delay_every_s: f64,
    /// Mean of an exponential delay of each command (ms).
    #[arg(long, default_value_t = 0.0)]
    pub jitter_ms: f64,
    /// Probability of losing each packet (each direction).
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
    /// Packets lost together when a loss strikes.
    #[arg(long, default_value_t = 1)]
    pub loss_burst: u32,
    /// A busy neighbour: this fraction of every core kept busy while the program runs.
    #[arg(long, default_value_t = 0.0)]
    pub cpu_load: f64,
    /// Seed of the injected faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Lockstep: the twin waits for each command, so the program's own timing is set aside
    /// and the run is repeatable; the link's faults still strike, decided by message id.
    #[arg(long)]
    pub lockstep: bool,
    /// The program is a zenoh controller: it gets the twin's endpoint (`{endpoint}` in its
    /// arguments, `TWIN_ZENOH_CONNECT`) instead of an FCI address.
    #[arg(long)]
    pub zenoh: bool,
    /// The longest the program may run (s); it is killed after and the check fails.
    #[arg(long, default_value_t = 600.0)]
    pub timeout_s: f64,
    /// Stop the program after this many seconds as the end of the check (for a program that
    /// runs until stopped, as the zenoh controller does).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// The program and its arguments (`{host}` is replaced by the twin's FCI address, which
    /// is also in `FRANKA_HOST`).
    #[arg(last = true, required = true)]
    pub program: Vec<String>,
}

impl CheckArgs {
    /// Its subcommand: `twin check`.
    pub const NAME: &'static str = "check";

    /// The command line that parses back into these options (`twin check ARGS -- PROGRAM`;
    /// a unit test in `cli` parses it back).
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        use std::ffi::OsString;
        // numbers as `FLAG=VALUE`, one word: a negative one is then the flag's value
        let number = |flag: &str, v: &dyn std::fmt::Display| OsString::from(format!("{flag}={v}"));
        let mut a: Vec<OsString> = Vec::new();
        if let Some(p) = &self.scenario {
            a.extend(["--scenario".into(), p.into()]);
        }
        a.extend(["--out".into(), (&self.out).into()]);
        a.push(number("--delay-ms", &self.delay_ms));
        a.push(number("--delay-every-s", &self.delay_every_s));
        a.push(number("--jitter-ms", &self.jitter_ms));
        a.push(number("--loss", &self.loss));
        a.push(number("--loss-burst", &self.loss_burst));
        a.push(number("--cpu-load", &self.cpu_load));
        a.push(number("--seed", &self.seed));
        if self.lockstep {
            a.push("--lockstep".into());
        }
        if self.zenoh {
            a.push("--zenoh".into());
        }
        a.push(number("--timeout-s", &self.timeout_s));
        if let Some(d) = self.duration_s {
            a.push(number("--duration-s", &d));
        }
        a.push("--".into());
        a.extend(self.program.iter().map(Into::into));
        a
    }
}

/// Keeps `fraction` of every core busy until `stop`.
fn busy_neighbour(fraction: f64, stop: &AtomicBool) {
    let period = Duration::from_millis(10);
    let busy = period.mul_f64(fraction.clamp(0.0, 1.0));
    while !stop.load(Ordering::Relaxed) {
        let t0 = Instant::now();
        while t0.elapsed() < busy {
            std::hint::spin_loop();
        }
        std::thread::sleep(period.saturating_sub(t0.elapsed()));
    }
}

/// Runs the check; returns the report and where the files went.
pub fn check(args: &CheckArgs) -> Result<(CheckReport, Vec<PathBuf>)> {
    if args.program.is_empty() {
        bail!("no program to check: give it after `--`");
    }
    for (name, v) in [("--loss", args.loss), ("--cpu-load", args.cpu_load)] {
        if !(0.0..=1.0).contains(&v) {
            bail!("{name} must be in [0, 1], got {v}");
        }
    }
    let sc = twin_world::load_or_default(args.scenario.as_deref())?;
    let limits = sc.limits()?;
    let endpoint = twin_bus::free_loopback_endpoint()?;
    let session = twin_bus::open(twin_bus::config_with(std::slice::from_ref(&endpoint), &[])?)?;
    let stepping = if args.lockstep {
        Stepping::Lockstep
    } else {
        Stepping::RealTime
    };
    let (cfg, host) = twin_config(args, sc, stepping)?;
    // every state, on the twin's own thread (a shared session delivers in order, none lost)
    let stream = Arc::new(Mutex::new((
        StreamCheck::new(limits),
        Vec::<RobotState>::new(),
    )));
    let s2 = stream.clone();
    let _sub = twin_bus::on_message(
        &session,
        &Prefix::default(),
        &topics::ROBOT_STATE,
        move |m, _| {
            if let Ok(s) = m {
                let mut g = s2.lock().unwrap_or_else(|e| e.into_inner());
                g.0.observe(&s);
                if g.1.len() < 600_000 && (s.mode != RobotMode::Idle || !g.1.is_empty()) {
                    g.1.push(s);
                }
            }
        },
    )?;
    // a torque program's torques, each just before its state
    let s3 = stream.clone();
    let _torques = twin_bus::on_message(
        &session,
        &Prefix::default(),
        &topics::ROBOT_TORQUES,
        move |m, _| {
            if let Ok(t) = m {
                let mut g = s3.lock().unwrap_or_else(|e| e.into_inner());
                g.0.observe_torques(&t);
            }
        },
    )?;
    let stop = AtomicBool::new(false);
    let load_stop = AtomicBool::new(false);
    let (report, exit_code) = std::thread::scope(|scope| -> Result<(RunReport, Option<i32>)> {
        let twin =
            scope.spawn(|| twin_node::run(&session, &cfg, Setting::External, |_, _| {}, &stop));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if args.cpu_load > 0.0 {
            for _ in 0..cores {
                scope.spawn(|| busy_neighbour(args.cpu_load, &load_stop));
            }
        }
        let exit = run_program(args, host.as_deref(), &endpoint);
        load_stop.store(true, Ordering::Relaxed);
        stop.store(true, Ordering::Relaxed);
        let report = twin
            .join()
            .map_err(|_| anyhow::anyhow!("the twin panicked"))??;
        Ok((report, exit?))
    })?;
    let (margins, rate_limiter, states) = {
        let g = stream.lock().unwrap_or_else(|e| e.into_inner());
        (
            g.0.margins().clone(),
            g.0.rate_limiter().clone(),
            g.1.clone(),
        )
    };
    let c = check_report(args, report, margins, rate_limiter, exit_code);
    let files = write(&c, &states, &limits, &args.out)?;
    Ok((c, files))
}

/// The twin of a check: the scenario until stopped, serving FCI on a free loopback address
/// with the asked-for link faults (the host the program is given), or zenoh only.
fn twin_config(
    args: &CheckArgs,
    sc: twin_world::Scenario,
    stepping: Stepping,
) -> Result<(SimNodeConfig, Option<String>)> {
    let mut cfg = SimNodeConfig::new(sc, Prefix::default(), stepping);
    cfg.cycles = 0;
    if args.zenoh {
        return Ok((cfg, None));
    }
    let a = twin_fci_server::free_loopback_address()?;
    cfg.fci = Some(a);
    cfg.fci_faults = LinkFaults {
        seed: args.seed,
        stall_ms: args.delay_ms,
        stall_every_s: args.delay_every_s,
        jitter_ms: args.jitter_ms,
        loss: args.loss,
        loss_burst: args.loss_burst.max(1),
    };
    Ok((cfg, Some(a.ip().to_string())))
}

/// Runs the program (`{host}` and `{endpoint}` replaced, FRANKA_HOST and TWIN_ZENOH_CONNECT
/// set) until it exits, its `--duration-s` is up (killed, no code) or its `--timeout-s` is
/// (killed, an error); its exit code.
fn run_program(args: &CheckArgs, host: Option<&str>, endpoint: &str) -> Result<Option<i32>> {
    let replace = |a: &String| {
        a.replace("{host}", host.unwrap_or(""))
            .replace("{endpoint}", endpoint)
    };
    let mut cmd = Command::new(&args.program[0]);
    cmd.args(args.program[1..].iter().map(replace))
        .env("TWIN_ZENOH_CONNECT", endpoint);
    if let Some(h) = host {
        cmd.env("FRANKA_HOST", h);
    }
    let program = cmd.spawn();
    match program {
        Ok(mut child) => {
            let started = Instant::now();
            let until = started + Duration::from_secs_f64(args.timeout_s.clamp(1.0, 86_400.0));
            loop {
                if let Some(s) = child.try_wait()? {
                    break Ok(s.code());
                }
                if args
                    .duration_s
                    .is_some_and(|d| started.elapsed().as_secs_f64() >= d)
                {
                    let _ = child.kill();
                    let _ = child.wait();
                    break Ok(None);
                }
                if Instant::now() > until {
                    let _ = child.kill();
                    let _ = child.wait();
                    break Err(anyhow::anyhow!(
                        "{} ran over --timeout-s {} and was killed",
                        args.program[0],
                        args.timeout_s
                    ));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        Err(e) => Err(anyhow::anyhow!("cannot start {}: {e}", args.program[0])),
    }
}
