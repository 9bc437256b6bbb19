//! The operator's zenoh node: [`OperatorLoop`] answering every robot state of the twin.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use twin_bus::zenoh::Session;
use twin_bus::{lock, on_message, BusError, Pub};
use twin_protocol::{topics, BodyCapsules, Prefix, RobotMode, RobotState};
use twin_world::Scenario;

use super::*;

/// What the operator node did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OperatorStats {
    /// States answered, and body frames published.
    pub answered: u64,
    pub frames: u64,
}

/// Runs the operator of `scenario` on `session` until `stop` is set: every robot state gets
/// the hands' wrench on `operator/wrench`, the body goes to `human/capsules/<id>` at
/// [`BODY_RATE_HZ`] of the twin's clock (repeated while the robot is idle, for whoever joins
/// late).
pub fn run(
    session: &Session,
    scenario: &Scenario,
    prefix: &Prefix,
    stop: &AtomicBool,
) -> Result<OperatorStats, OperatorError> {
    let Some(lp) = OperatorLoop::of(scenario)? else {
        return Err(OperatorError::NoOperator(scenario.name.clone()));
    };
    let body_key = prefix.person_key(lp.id())?;
    let wrench = Pub::new(session, prefix, &topics::OPERATOR_WRENCH)?;
    let bodies: Pub<BodyCapsules> = Pub::at(session, body_key)?;
    let shared = Arc::new(Mutex::new((
        lp,
        wrench,
        bodies,
        OperatorStats::default(),
        None,
    )));
    let sh = shared.clone();
    // the last state answered: an idle twin of a repeatable run sends its state again, and the
    // hands, a simulation of their own, answer it once (the body and the wrench sent again)
    let answered = std::sync::atomic::AtomicU64::new(u64::MAX);
    let _states = on_message(session, prefix, &topics::ROBOT_STATE, move |m, _| {
        let Ok(state): Result<RobotState, _> = m else {
            return;
        };
        let mut g = lock(&sh);
        let (lp, wrench, bodies, stats, failure) = &mut *g;
        if answered.swap(state.seq, Ordering::Relaxed) == state.seq {
            let mut r = Ok(());
            if let Some(b) = lp.last_body() {
                r = bodies.put(b);
            }
            if let (Ok(()), Some(w)) = (&r, lp.last_wrench()) {
                r = wrench.put(w);
            }
            if let Err(e) = r {
                *failure = Some(e);
            }
            return;
        }
        let stamp = twin_bus::stamp_for(state.stepping, state.time_s);
        let answer = lp.answer(state.seq, stamp, state.time_s, &flange_of(&state));
        let (w, fresh) = (answer.wrench, answer.body.is_some());
        // the body first: a controller in lockstep waits for it before it answers the state
        let mut r = Ok(());
        if fresh || state.mode == RobotMode::Idle {
            if let Some(b) = lp.last_body() {
                r = bodies.put(b);
            }
        }
        if fresh {
            stats.frames += 1;
        }
        let r = r.and_then(|()| wrench.put(&w));
        stats.answered += 1;
        if let Err(e) = r {
            *failure = Some(e);
        }
    })?;
    while !stop.load(Ordering::Relaxed) {
        // parked, so that whoever stops the node can wake it at once (a run's end)
        std::thread::park_timeout(Duration::from_millis(10));
        if let Some(e) = lock(&shared).4.take() {
            return Err(e.into());
        }
    }
    let stats = lock(&shared).3;
    Ok(stats)
}

/// Why the operator node could not run.
#[derive(Debug, thiserror::Error)]
pub enum OperatorError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Body(#[from] BodyError),
    #[error(transparent)]
    Person(#[from] twin_protocol::PrefixError),
    #[error("scenario {0} has no [operator]")]
    NoOperator(String),
}

/// `twin operator`'s command line.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct OperatorArgs {
    #[command(flatten)]
    pub zenoh: twin_bus::ZenohArgs,
    /// The scenario (TOML) whose `[operator]` to play; default the one the twin serves.
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
    /// Seconds to wait for the twin to serve its scenario.
    #[arg(long, default_value_t = 60.0)]
    pub wait_s: f64,
}

impl OperatorArgs {
    /// The command line that parses back into these options (`twin run --split`'s child).
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a = self.zenoh.to_args();
        if let Some(p) = &self.scenario {
            a.extend(["--scenario".into(), p.into()]);
        }
        a.extend(["--wait-s".into(), self.wait_s.to_string().into()]);
        a
    }
}

/// Runs `twin operator` until `stop` is set.
pub fn main_with(args: &OperatorArgs, stop: &AtomicBool) -> anyhow::Result<OperatorStats> {
    let prefix = args.zenoh.prefix()?;
    let session = args.zenoh.open(twin_bus::Role::Connector)?;
    let scenario = match &args.scenario {
        Some(p) => Scenario::from_file(p)?,
        None => {
            let until = std::time::Instant::now()
                + Duration::from_secs_f64(args.wait_s.clamp(0.1, 86_400.0));
            loop {
                if stop.load(Ordering::Relaxed) {
                    return Ok(OperatorStats::default());
                }
                let r = twin_bus::query(
                    &session,
                    &prefix,
                    &topics::SCENARIO,
                    Duration::from_millis(250),
                )?;
                if let Some(r) = r {
                    break Scenario::from_toml_str(&r.toml, "the twin's scenario")?;
                }
                anyhow::ensure!(
                    std::time::Instant::now() < until,
                    "no twin served its scenario on `{}` (is one running, on this endpoint and prefix?)",
                    prefix.service_key(&topics::SCENARIO)
                );
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    Ok(run(&session, &scenario, &prefix, stop)?)
}
