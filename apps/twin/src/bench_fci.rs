//! `twin bench fci`: the FCI loop's round trip (the twin's state sent to the client's command
//! received, on the twin's real-time 1 kHz clock) with a Rust client, with the bridge to a
//! real arm (`twin franka`) and the project's controller behind it (one process, and two),
//! and with pylibfranka, against the zenoh loop (the same twin with the project's controller)
//! in the same run.

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use franka_fci::{
    MoveControllerMode, MoveMotionGenerator, MoveRequest, Request, RobotCommand, Version,
};
use twin_fci_server::FciClient;
use twin_node::{Setting, SimNodeConfig};
use twin_protocol::{Prefix, Stepping};
use twin_world::Percentiles;

use crate::run::RunOptions;

/// One row: who answered the twin's states, and the round trips.
#[derive(Debug, Clone)]
pub struct Row {
    pub client: String,
    pub round_trip: Percentiles,
    /// Cycles of the motion without their command.
    pub lost: u64,
    pub cycles: u64,
}

/// The twin alone with its FCI server for `seconds` of motion, `client` driving it.
fn fci_row(
    name: &str,
    client: impl FnOnce(std::net::SocketAddr) -> Result<()> + Send,
) -> Result<Row> {
    let address = twin_fci_server::free_loopback_address()?;
    let session = twin_bus::open(twin_bus::config_with(&[], &[])?)?;
    let mut cfg = SimNodeConfig::new(
        twin_world::load_or_default(None)?,
        Prefix::default(),
        Stepping::RealTime,
    );
    cfg.cycles = 0;
    cfg.fci = Some(address);
    let stop = AtomicBool::new(false);
    let report = std::thread::scope(|scope| -> Result<_> {
        let twin =
            scope.spawn(|| twin_node::run(&session, &cfg, Setting::External, |_, _| {}, &stop));
        std::thread::sleep(Duration::from_millis(300));
        let r = client(address);
        stop.store(true, Ordering::Relaxed);
        let report = twin
            .join()
            .map_err(|_| anyhow::anyhow!("the twin panicked"))??;
        r?;
        Ok(report)
    })?;
    let f = report.fci.context("no FCI statistics")?;
    Ok(Row {
        client: name.into(),
        round_trip: f.round_trip_us,
        lost: f.lost_cycles,
        cycles: f.commands + f.lost_cycles,
    })
}

/// A Rust client holding the arm still (zero joint velocities) for `seconds`.
fn rust_client(address: std::net::SocketAddr, seconds: f64) -> Result<()> {
    let mut c = FciClient::connect(address, Version::V10, Duration::from_secs(2))?;
    let (status, _) = c.request(&Request::GetRobotModel)?;
    anyhow::ensure!(
        status == franka_fci::Status::Success,
        "GetRobotModel: {status:?}"
    );
    let (status, _) = c.request(&Request::Move(MoveRequest::new(
        MoveControllerMode::JointImpedance,
        MoveMotionGenerator::JointVelocity,
    )))?;
    anyhow::ensure!(
        status == franka_fci::Status::MotionStarted,
        "Move: {status:?}"
    );
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut finishing = false;
    loop {
        let s = c.read_state()?;
        if finishing && s.motion_generator_mode == franka_fci::MotionGeneratorMode::Idle {
            break;
        }
        if s.motion_generator_mode != franka_fci::MotionGeneratorMode::JointVelocity && !finishing {
            continue;
        }
        finishing |= Instant::now() > end;
        c.send_command(&RobotCommand {
            message_id: s.message_id,
            motion_generation_finished: finishing,
            ..RobotCommand::default()
        })?;
    }
    let status = c.move_end()?;
    anyhow::ensure!(
        status == franka_fci::Status::Success,
        "the motion ended {status:?}"
    );
    Ok(())
}

/// The bridge (`twin franka`) and the project's controller driving the twin's FCI arm for
/// `seconds` of motion: in this process on one shared session, or as two processes over
/// loopback TCP.
fn bridge_client(address: std::net::SocketAddr, seconds: f64, split: bool) -> Result<()> {
    use twin_franka::node::{FrankaConfig, Realtime};
    let prefix = Prefix::new("bench-arm")?;
    let cycles = (seconds * 1000.0) as usize;
    let scenario = twin_world::load_or_default(None)?;
    if split {
        let exe = std::env::current_exe()?;
        let ep = twin_bus::free_loopback_endpoint()?;
        let mut bridge = Command::new(&exe)
            .args([
                "franka",
                "--robot",
                &address.to_string(),
                "--realtime",
                "ignore",
            ])
            .args(["--cycles", &cycles.to_string(), "--prefix", prefix.as_str()])
            .args(["--listen", &ep])
            .stderr(std::process::Stdio::null())
            .spawn()?;
        let mut ctl = Command::new(&exe)
            .args(["controller", "--prefix", prefix.as_str(), "--connect", &ep])
            .stderr(std::process::Stdio::null())
            .spawn()?;
        let status = bridge.wait()?;
        let _ = ctl.kill();
        let _ = ctl.wait();
        anyhow::ensure!(status.success(), "twin franka: {status}");
        return Ok(());
    }
    let session = twin_bus::open(twin_bus::config_with(&[], &[])?)?;
    let mut cfg = FrankaConfig::new(address, scenario.clone());
    cfg.realtime = Realtime::Ignore;
    cfg.cycles = cycles;
    cfg.prefix = prefix.clone();
    let (stop, stop_ctl) = (AtomicBool::new(false), AtomicBool::new(false));
    let node_cfg = controller::node::NodeConfig::new(scenario, prefix.clone());
    std::thread::scope(|scope| -> Result<()> {
        let ctl = scope.spawn(|| controller::node::run(&session, &node_cfg, &stop_ctl));
        let halt = AtomicBool::new(false);
        let stops = twin_franka::node::Stops {
            stop: &stop,
            halt: &halt,
        };
        let r = twin_franka::node::run(&session, &cfg, stops);
        stop_ctl.store(true, Ordering::Relaxed);
        ctl.join()
            .map_err(|_| anyhow::anyhow!("the controller panicked"))??;
        r?;
        Ok(())
    })
}

/// pylibfranka holding the arm still for `seconds`.
fn python_client(python: &PathBuf, address: std::net::SocketAddr, seconds: f64) -> Result<()> {
    let script = format!(
        "import pylibfranka as f\n\
         r = f.Robot('{}', f.RealtimeConfig.kIgnore)\n\
         c = r.start_joint_velocity_control(f.ControllerMode.JointImpedance)\n\
         t = 0.0\n\
         while True:\n\
         \x20   s, d = c.readOnce()\n\
         \x20   t += d.to_sec()\n\
         \x20   v = f.JointVelocities([0.0] * 7)\n\
         \x20   v.motion_finished = t >= {seconds}\n\
         \x20   c.writeOnce(v)\n\
         \x20   if v.motion_finished:\n\
         \x20       break\n",
        address.ip()
    );
    let out = Command::new(python).args(["-c", &script]).output()?;
    anyhow::ensure!(
        out.status.success(),
        "pylibfranka: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(())
}

/// Measures the rows; `python` an interpreter with pylibfranka (the row is left out without).
pub fn measure(seconds: f64, python: Option<PathBuf>) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    // the zenoh loop: the same twin, real time, the project's controller, in one process on
    // the shared session and as processes over loopback TCP
    for (setting, name) in [
        (Setting::Shared, "zenoh controller, shared session"),
        (Setting::Split, "zenoh controller, processes over TCP"),
    ] {
        let r = crate::run::run(
            &RunOptions {
                selection: twin_lab::Selection::file(default_plane()?),
                cycles: Some((seconds * 1000.0) as usize),
                setting,
                ..RunOptions::default()
            },
            |_, _| {},
            &AtomicBool::new(false),
        )?;
        rows.push(Row {
            client: format!("{name} (messaging)"),
            round_trip: r.loop_transport_us,
            lost: r.missed_cycles,
            cycles: r.report.cycles as u64,
        });
    }
    rows.push(fci_row("FCI, Rust client (loopback UDP)", |a| {
        rust_client(a, seconds)
    })?);
    // the bridge to a real arm in the client's place, with the project's controller behind it
    rows.push(fci_row(
        "FCI, twin franka + controller, one process",
        |a| bridge_client(a, seconds, false),
    )?);
    rows.push(fci_row("FCI, twin franka + controller, processes", |a| {
        bridge_client(a, seconds, true)
    })?);
    if let Some(py) = python {
        rows.push(fci_row("FCI, pylibfranka 0.21 (loopback UDP)", |a| {
            python_client(&py, a, seconds)
        })?);
    }
    Ok(rows)
}

fn default_plane() -> Result<PathBuf> {
    let path = std::env::temp_dir().join(format!("twin-bench-fci-{}.toml", std::process::id()));
    std::fs::write(&path, twin_world::DEFAULT_SCENARIO)?;
    Ok(path)
}

/// The table, each row's p50 and p99 also as a ratio of the zenoh loop's (the first row) and
/// of the bare FCI loop's (the Rust client's: what the bridge adds to it).
pub fn table(rows: &[Row]) -> String {
    let mut s = format!(
        "round trip on the twin's real-time 1 kHz clock: state sent -> command received (us);\n\
         zenoh rows: the loop less the controller's own computation; ratios to the first row \
         and to the Rust FCI client's\n\
         {:<46} {:>8} {:>8} {:>8} {:>7} {:>7} {:>9} {:>9} {:>10}\n",
        "client", "p50", "p99", "max", "p50 x", "p99 x", "p50 xFCI", "p99 xFCI", "lost/cycles"
    );
    let base = rows.first().map(|r| r.round_trip);
    let fci = rows
        .iter()
        .find(|r| r.client.starts_with("FCI, Rust"))
        .map(|r| r.round_trip);
    let ratio = |r: &Row, b: Option<Percentiles>| {
        b.map_or((1.0, 1.0), |b| {
            (r.round_trip.p50 / b.p50, r.round_trip.p99 / b.p99)
        })
    };
    for r in rows {
        let (x50, x99) = ratio(r, base);
        let (f50, f99) = ratio(r, fci);
        s += &format!(
            "{:<46} {:>8.1} {:>8.1} {:>8.1} {:>6.2}x {:>6.2}x {:>8.2}x {:>8.2}x {:>5}/{}\n",
            r.client,
            r.round_trip.p50,
            r.round_trip.p99,
            r.round_trip.max,
            x50,
            x99,
            f50,
            f99,
            r.lost,
            r.cycles
        );
    }
    s
}
