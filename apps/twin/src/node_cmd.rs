//! `twin sim`, `twin recover` and `twin echo`: the simulated Panda node, and the tools that
//! ask a running twin over zenoh.

use std::time::Duration;

use anyhow::Result;
use twin::cli::{EchoArgs, FrankaArgs, SimArgs};
use twin::run::Setting;
use twin_bus::{Role, ZenohArgs};
use twin_node::SimNodeConfig;
use twin_protocol::Stepping;

use crate::{finish_run, STOP};

/// `twin echo`: live messages on a key expression as JSON lines; an error when fewer came
/// than asked for.
pub fn echo(args: &EchoArgs) -> Result<()> {
    let EchoArgs {
        key_expr,
        zenoh,
        count,
        timeout_s,
    } = args.clone();
    let session = zenoh.open(Role::Connector)?;
    let timeout = timeout_s.map(|s| Duration::from_secs_f64(s.clamp(0.0, 1e6)));
    let printed = twin::echo::echo(
        &session,
        &key_expr,
        count,
        timeout,
        &mut std::io::stdout().lock(),
    )?;
    let waited = timeout.map_or(0.0, |t| t.as_secs_f64());
    match count {
        _ if printed == 0 => anyhow::bail!(
            "no message on `{key_expr}` within {waited} s (is a twin publishing there, \
             on this endpoint and prefix?)"
        ),
        Some(c) if printed < c => anyhow::bail!(
            "{printed} of the {c} messages asked for arrived on `{key_expr}` within \
             {waited} s"
        ),
        _ => {}
    }
    Ok(())
}

/// `twin sim`: the simulated Panda node until its cycles are run or Ctrl-C.
pub fn sim(args: &SimArgs) -> Result<()> {
    let sc = twin_world::load_or_default(args.scenario.as_deref())?;
    let stepping = if args.lockstep {
        Stepping::Lockstep
    } else {
        Stepping::RealTime
    };
    let mut cfg = SimNodeConfig::new(sc, args.zenoh.prefix()?, stepping);
    cfg.fci = args.fci;
    if args.fci.is_some() {
        // a robot libfranka drives runs until stopped
        cfg.cycles = 0;
        eprintln!(
            "twin fci: a robot for libfranka at {} (robot server versions 5 and 10); Ctrl-C to stop",
            args.fci.map(|a| a.ip().to_string()).unwrap_or_default()
        );
    }
    if let Some(c) = args.cycles {
        cfg.cycles = c;
    }
    cfg.start_timeout = Duration::from_secs_f64(args.wait_s.clamp(0.1, 86_400.0));
    if let Some(s) = args.stats_every_s {
        anyhow::ensure!(
            s.is_finite() && s >= 0.001,
            "--stats-every-s takes a number of seconds of at least 0.001, not {s}"
        );
        cfg.stats_every = Some((s / twin_model::CYCLE_S).round() as usize);
    }
    if stepping == Stepping::RealTime {
        // before the session opens: zenoh's threads, which deliver the commands, inherit it
        let granted = twin_bus::realtime::take(args.realtime)?;
        eprintln!("twin sim: {granted}");
    }
    let session = args.zenoh.open(Role::Listener)?;
    let b = twin::progress_bar(args.quiet, "twin sim");
    let r = twin_node::run(
        &session,
        &cfg,
        Setting::External,
        twin::progress_to(&b),
        &STOP,
    )?;
    b.finish_and_clear();
    finish_run(&r, args.report.as_ref())
}

/// `twin franka`: the bridge to a real arm until its cycles are run or Ctrl-C.
pub fn franka(args: &FrankaArgs, halt: &std::sync::atomic::AtomicBool) -> Result<()> {
    use twin::cli::WrenchArg;
    use twin_franka::node::{FrankaConfig, WrenchSource};
    let sc = twin_world::load_or_default(args.scenario.as_deref())?;
    let mut cfg = FrankaConfig::new(args.robot, sc);
    cfg.prefix = args.zenoh.prefix()?;
    cfg.version = args.version.version();
    cfg.stepping = if args.lockstep {
        Stepping::Lockstep
    } else {
        Stepping::RealTime
    };
    cfg.cycles = args.cycles.unwrap_or(0);
    cfg.wrench = match args.wrench {
        WrenchArg::Node => WrenchSource::Node,
        WrenchArg::Arm => WrenchSource::Arm,
    };
    cfg.realtime = args.realtime.realtime();
    cfg.deadline = Duration::from_micros(args.deadline_us.clamp(50, 5_000));
    let session = args.zenoh.open(Role::Listener)?;
    eprintln!(
        "twin franka: the arm at {} on `{}` (scenario {})",
        args.robot,
        cfg.prefix.key(&twin_protocol::topics::ROBOT_STATE),
        cfg.scenario.name
    );
    let stops = twin_franka::node::Stops { stop: &STOP, halt };
    let stats = twin_franka::node::run(&session, &cfg, stops)?;
    eprintln!("{stats}");
    Ok(())
}

/// `twin recover`: the recovery query; an error when refused or unanswered.
pub fn recover(zenoh: &ZenohArgs, timeout_s: f64) -> Result<()> {
    let session = zenoh.open(Role::Connector)?;
    let prefix = zenoh.prefix()?;
    let timeout = Duration::from_secs_f64(timeout_s.clamp(0.1, 3600.0));
    match twin_node::request_recovery(&session, &prefix, timeout)? {
        Some(r) if r.recovered => match r.cleared {
            twin_protocol::FrankaError::None => println!("no error to clear"),
            e => println!("recovered from {}", e.name()),
        },
        Some(r) => anyhow::bail!("the robot refused recovery: {}", r.message),
        None => anyhow::bail!(
            "no robot answered on {} within {timeout_s} s",
            prefix.service_key(&twin_protocol::topics::ROBOT_RECOVER)
        ),
    }
    Ok(())
}
