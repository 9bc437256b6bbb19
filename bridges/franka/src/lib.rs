//! The bridge to a real arm, its pure core (no I/O): a Franka robot state as libfranka's FCI
//! sends it, put on the contract as the twin's `robot/state`, and the gate every command of
//! the project's controller passes before it reaches the arm.
//!
//! The gate keeps its own record of the command stream (what it sent, integrated as the
//! robot's stream check integrates it) and sends only what that check passes: the
//! controller's command when it came in time and is within every bound; when it did not come,
//! the last motion extrapolated at constant acceleration (the robot's own model of a lost
//! packet) within the safe bounds, counted; after [`STALE_STOP_CYCLES`] of those in a row, or
//! on a command that is not finite or breaks a bound, the jerk-limited stop
//! ([`twin_model::stop_command`]) to rest. Nothing non-finite or out of bounds ever leaves it.

use franka_fci as fci;
use twin_model::CollisionThresholds;
use twin_model::{
    safe_bounds, stop_command, JointLimits, LimitViolation, Link, MotionCheck, MotionState, Panda,
    SafeBoundsConfig, Vector7, CYCLE_S, DTAU_MAX, TAU_MAX,
};
use twin_protocol::{FrankaError, RobotMode, RobotState, Stamp, Stepping};

/// Cycles in a row without a fresh command after which the bridge brings the arm to rest: half
/// of the robot's own 20 (libfranka's communication reflex), so the stop is the bridge's,
/// jerk-limited, and not the arm's.
pub const STALE_STOP_CYCLES: u32 = 10;

/// The gate's relative slack on every bound: the controller answers the state the arm sent,
/// which version 10 rounds to single precision, so a command riding a bound may pass it by some
/// 1e-7 of the bound in the arm's own (double precision) check; within this slack the gate
/// clamps such a command into the bounds instead of stopping the arm.
pub const TOLERANCE: f64 = 1e-5;

/// The contract's mode of an FCI robot mode: the contract knows idle, moving and stopped; the
/// arm's user stop, its own guiding mode and its recovery are all "not commandable" (reflex),
/// the reason in the error or the bridge's log.
pub fn mode_of(m: fci::RobotMode) -> RobotMode {
    match m {
        fci::RobotMode::Idle => RobotMode::Idle,
        fci::RobotMode::Move => RobotMode::Move,
        _ => RobotMode::Reflex,
    }
}

/// The error the contract carries for a state: the first of the arm's current errors, else,
/// in reflex, the first reason of its last motion's end.
pub fn error_of(s: &fci::RobotState) -> FrankaError {
    s.errors
        .errors()
        .next()
        .or_else(|| {
            (s.robot_mode == fci::RobotMode::Reflex)
                .then(|| s.reflex_reason.errors().next())
                .flatten()
        })
        .unwrap_or(FrankaError::None)
}

/// What the bridge tells the arm of the scenario before any motion, as a libfranka program
/// would: the tool on the flange (`SetLoad`: its mass, centre of mass and inertia, so that the
/// arm's own gravity compensation and collision model carry it, as the twin's do), and, when a
/// person guides the arm, the guiding collision thresholds (`SetCollisionBehavior`, the twin's
/// [`CollisionThresholds::for_guided`]: libfranka's defaults would stop a firm push).
pub fn arm_setup(scenario: &twin_world::Scenario) -> Vec<fci::Request> {
    let mut r = Vec::new();
    if let Some(t) = &scenario.tool {
        let load = twin_model::Load::from_payload(&t.tool().whole);
        let mut i_load = [0.0; 9];
        // column-major, as libfranka's arrays
        i_load.copy_from_slice(load.i_total.as_slice());
        r.push(fci::Request::SetLoad {
            m_load: load.m_total,
            f_x_cload: load.f_x_ctotal.into(),
            i_load,
        });
    }
    if scenario.operator.is_some() {
        let c = CollisionThresholds::for_guided(true);
        r.push(fci::Request::SetCollisionBehavior {
            lower_torque_thresholds_acceleration: c.lower_torque,
            upper_torque_thresholds_acceleration: c.upper_torque,
            lower_torque_thresholds_nominal: c.lower_torque,
            upper_torque_thresholds_nominal: c.upper_torque,
            lower_force_thresholds_acceleration: c.lower_force,
            upper_force_thresholds_acceleration: c.upper_force,
            lower_force_thresholds_nominal: c.lower_force,
            upper_force_thresholds_nominal: c.upper_force,
        });
    }
    r
}

/// What the bridge knows of a cycle besides the arm's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInfo {
    pub seq: u64,
    /// The state message's stamp (the bridge's clock: the wall clock in real time).
    pub stamp: Stamp,
    /// Time since the controller took the arm (s); 0 before.
    pub time_s: f64,
    pub stepping: Stepping,
    /// Consecutive cycles the controller's command did not come in time.
    pub missed_cycles: u32,
    pub last_command_seq: u64,
}

/// The contract's `RobotState` of an FCI state: the measured joints, the commanded velocity
/// and acceleration (`commanded`: the stream the gate has sent, which is what the arm's check
/// compares the next command with; `None`, no motion: at rest), the flange from the measured
/// joints by the project's kinematics (as the twin computes it, so every node reads the same
/// pose from the arm as from the twin), the mode and the error. The stream is the gate's own
/// record, not the arm's `dq_d` and `ddq_d`: version 10 rounds those to single precision, and
/// other servers (franky-sim) fill them otherwise.
pub fn state_message(
    s: &fci::RobotState,
    commanded: Option<&MotionState>,
    panda: &Panda,
    info: &CycleInfo,
) -> RobotState {
    let q = Vector7::from(s.q);
    let kin = panda.forward_kinematics(&q);
    let flange = kin.frame(Link::Flange);
    let quat = nalgebra::UnitQuaternion::from_rotation_matrix(&flange.rotation);
    RobotState {
        seq: info.seq,
        stamp: info.stamp,
        time_s: info.time_s,
        q: s.q,
        dq: s.dq,
        dq_c: commanded.map_or([0.0; 7], |c| c.dq.into()),
        ddq_c: commanded.map_or([0.0; 7], |c| c.ddq.into()),
        flange_position: flange.translation.vector.into(),
        flange_orientation: [quat.i, quat.j, quat.k, quat.w],
        mode: mode_of(s.robot_mode),
        error: error_of(s),
        stepping: info.stepping,
        missed_cycles: info.missed_cycles,
        last_command_seq: info.last_command_seq,
    }
}

/// Why the gate stops the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// No command for [`STALE_STOP_CYCLES`] cycles: the controller or the link is gone.
    Stale,
    /// The controller's command has a joint that is not finite.
    NotFinite { joint: usize },
    /// The controller's command breaks a bound from the stream the arm has followed.
    Refused(LimitViolation),
    /// The controller's torque is beyond the joint's range.
    TorqueRange { joint: usize, value: f64 },
    /// The bridge was asked to end the motion (Ctrl-C, the run's end).
    Asked,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Stale => write!(
                f,
                "no command from the controller for {STALE_STOP_CYCLES} cycles"
            ),
            StopReason::NotFinite { joint } => write!(
                f,
                "the controller's command for joint {} is not finite",
                joint + 1
            ),
            StopReason::Refused(v) => write!(f, "the controller's command breaks a bound: {v}"),
            StopReason::TorqueRange { joint, value } => write!(
                f,
                "the controller's torque for joint {} is {value} N m, beyond its {} N m",
                joint + 1,
                TAU_MAX[*joint]
            ),
            StopReason::Asked => f.write_str("asked to stop"),
        }
    }
}

/// What the gate sent this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// The controller's command, within every bound.
    Sent,
    /// No command came in time: the last motion extrapolated (counted).
    Extrapolated,
    /// Braking to rest on the jerk-limited stop.
    Stopping(StopReason),
    /// At rest after a stop: the motion can end.
    Stopped(StopReason),
}

/// What the gate counted over a motion.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GateCounts {
    pub sent: u64,
    /// Of those, brought into the bounds from a hair beyond them (within [`TOLERANCE`]).
    pub clamped: u64,
    pub extrapolated: u64,
    pub stopping: u64,
    pub refused: u64,
}

impl GateCounts {
    pub fn add(&mut self, o: &GateCounts) {
        self.sent += o.sent;
        self.clamped += o.clamped;
        self.extrapolated += o.extrapolated;
        self.stopping += o.stopping;
        self.refused += o.refused;
    }
}

/// The gate between the controller and the arm, for one motion.
#[derive(Debug, Clone)]
pub struct Gate {
    /// The robot's own check, to the robot's own slack.
    check: MotionCheck,
    /// The same with [`TOLERANCE`]: what passes it and not the robot's is clamped, not refused.
    tolerant: MotionCheck,
    safe: SafeBoundsConfig,
    /// The command stream as sent, integrated as the robot's check integrates it.
    commanded: MotionState,
    stale: u32,
    stop: Option<StopReason>,
    counts: GateCounts,
}

impl Gate {
    /// For a motion from the arm at rest at `q`.
    pub fn at_rest(q: Vector7, limits: JointLimits) -> Self {
        Gate {
            check: MotionCheck::new(limits),
            tolerant: MotionCheck {
                relative_tolerance: TOLERANCE,
                ..MotionCheck::new(limits)
            },
            safe: SafeBoundsConfig::default(),
            commanded: MotionState::at_rest(q),
            stale: 0,
            stop: None,
            counts: GateCounts::default(),
        }
    }

    /// The pre-flight: whether `dq` may start a motion from the arm at rest (finite and within
    /// every bound of the robot's stream check), without changing the gate.
    pub fn admits(&self, dq: &Vector7) -> Result<(), StopReason> {
        if let Some(joint) = dq.iter().position(|v| !v.is_finite()) {
            return Err(StopReason::NotFinite { joint });
        }
        self.tolerant
            .check(&self.commanded, dq)
            .map(|_| ())
            .map_err(StopReason::Refused)
    }

    /// `dq`, which [`Gate::admits`]: as it is when the robot's own check passes it, else
    /// clamped into the safe bounds of the stream (a hair beyond a bound, from states rounded
    /// on the wire); `None` if even that fails.
    fn within(&self, dq: &Vector7) -> Option<(Vector7, bool)> {
        if self.check.check(&self.commanded, dq).is_ok() {
            return Some((*dq, false));
        }
        let b = safe_bounds(&self.commanded, &self.check.limits, &self.safe);
        let c = Vector7::from_fn(|i, _| dq[i].clamp(b.lo[i], b.hi[i]));
        self.check
            .check(&self.commanded, &c)
            .is_ok()
            .then_some((c, true))
    }

    /// The command stream as sent so far.
    pub fn commanded(&self) -> &MotionState {
        &self.commanded
    }

    pub fn counts(&self) -> GateCounts {
        self.counts
    }

    /// Brings the arm to rest from the next cycle on, whatever comes.
    pub fn stop(&mut self, reason: StopReason) {
        self.stop.get_or_insert(reason);
    }

    /// This cycle's command for the controller's `answer` (`None`: it did not come in time),
    /// and what was done with it.
    pub fn next(&mut self, answer: Option<&Vector7>) -> (Vector7, Verdict) {
        if self.stop.is_none() {
            match answer {
                Some(dq) => match self.admits(dq).map(|()| self.within(dq)) {
                    Ok(Some((dq, clamped))) => {
                        self.stale = 0;
                        self.counts.sent += 1;
                        self.counts.clamped += u64::from(clamped);
                        return (self.advance(&dq), Verdict::Sent);
                    }
                    Ok(None) => {
                        self.counts.refused += 1;
                        self.stop = Some(match self.check.check(&self.commanded, dq) {
                            Err(v) => StopReason::Refused(v),
                            Ok(_) => StopReason::Asked,
                        });
                    }
                    Err(reason) => {
                        self.counts.refused += 1;
                        self.stop = Some(reason);
                    }
                },
                None => {
                    self.stale += 1;
                    if self.stale > STALE_STOP_CYCLES {
                        self.stop = Some(StopReason::Stale);
                    } else if let Some(dq) = self.extrapolation() {
                        self.counts.extrapolated += 1;
                        return (self.advance(&dq), Verdict::Extrapolated);
                    } else {
                        self.stop = Some(StopReason::Stale);
                    }
                }
            }
        }
        let reason = self.stop.unwrap_or(StopReason::Asked);
        if self.commanded.dq.iter().all(|v| *v == 0.0)
            && self.commanded.ddq.iter().all(|v| *v == 0.0)
        {
            return (Vector7::zeros(), Verdict::Stopped(reason));
        }
        self.counts.stopping += 1;
        let dq = stop_command(&self.commanded, &self.check.limits, &self.safe);
        // the stop is within the bounds by construction; a stream the check would refuse
        // holds the last velocity (never a jump)
        let dq = if self.check.check(&self.commanded, &dq).is_ok() {
            dq
        } else {
            self.commanded.dq
        };
        (self.advance(&dq), Verdict::Stopping(reason))
    }

    /// The last motion at constant acceleration, within the safe bounds, if the check passes it.
    fn extrapolation(&self) -> Option<Vector7> {
        let b = safe_bounds(&self.commanded, &self.check.limits, &self.safe);
        let s = &self.commanded;
        let dq = Vector7::from_fn(|i, _| {
            (s.dq[i] + s.ddq[i] * self.check.period).clamp(b.lo[i], b.hi[i])
        });
        self.check.check(&self.commanded, &dq).is_ok().then_some(dq)
    }

    fn advance(&mut self, dq: &Vector7) -> Vector7 {
        self.commanded = self.commanded.advanced(dq, self.check.period);
        *dq
    }
}

/// The gate of a torque motion: the controller's torque (without gravity, which the arm adds)
/// when it came in time, is finite and within each joint's range, its change limited to the
/// arm's 1000 N m/s as libfranka's rate limiter limits it (counted as clamped); when none came,
/// the last torque held (as the arm holds it), counted; after [`STALE_STOP_CYCLES`] of those,
/// or on a torque that is not finite or beyond the range, every joint's torque brought to zero
/// at that rate, and the motion ends (the arm's own controller then holds it).
#[derive(Debug, Clone)]
pub struct TorqueGate {
    last: Vector7,
    stale: u32,
    stop: Option<StopReason>,
    counts: GateCounts,
}

/// The torque change per cycle the gate lets through: the arm's bound less a millionth.
const DTAU_STEP: f64 = DTAU_MAX * CYCLE_S * (1.0 - 1e-6);

impl Default for TorqueGate {
    fn default() -> Self {
        Self::new()
    }
}

impl TorqueGate {
    /// For a motion from no torque.
    pub fn new() -> Self {
        TorqueGate {
            last: Vector7::zeros(),
            stale: 0,
            stop: None,
            counts: GateCounts::default(),
        }
    }

    /// The pre-flight: a torque that may start a motion (finite, within the range).
    pub fn admits(tau: &Vector7) -> Result<(), StopReason> {
        if let Some(joint) = tau.iter().position(|v| !v.is_finite()) {
            return Err(StopReason::NotFinite { joint });
        }
        match (0..7).find(|&i| tau[i].abs() > TAU_MAX[i]) {
            Some(joint) => Err(StopReason::TorqueRange {
                joint,
                value: tau[joint],
            }),
            None => Ok(()),
        }
    }

    pub fn counts(&self) -> GateCounts {
        self.counts
    }

    /// The last torque sent.
    pub fn last(&self) -> &Vector7 {
        &self.last
    }

    /// Brings the torque to zero from the next cycle on, whatever comes.
    pub fn stop(&mut self, reason: StopReason) {
        self.stop.get_or_insert(reason);
    }

    /// This cycle's torque for the controller's `answer` (`None`: it did not come in time).
    pub fn next(&mut self, answer: Option<&Vector7>) -> (Vector7, Verdict) {
        if self.stop.is_none() {
            match answer {
                Some(tau) => match Self::admits(tau) {
                    Ok(()) => {
                        self.stale = 0;
                        self.counts.sent += 1;
                        let (tau, clamped) = self.rate_limited(tau);
                        self.counts.clamped += u64::from(clamped);
                        self.last = tau;
                        return (tau, Verdict::Sent);
                    }
                    Err(reason) => {
                        self.counts.refused += 1;
                        self.stop = Some(reason);
                    }
                },
                None => {
                    self.stale += 1;
                    if self.stale > STALE_STOP_CYCLES {
                        self.stop = Some(StopReason::Stale);
                    } else {
                        self.counts.extrapolated += 1;
                        return (self.last, Verdict::Extrapolated);
                    }
                }
            }
        }
        let reason = self.stop.unwrap_or(StopReason::Asked);
        if self.last.iter().all(|v| *v == 0.0) {
            return (Vector7::zeros(), Verdict::Stopped(reason));
        }
        self.counts.stopping += 1;
        let (tau, _) = self.rate_limited(&Vector7::zeros());
        self.last = tau;
        (tau, Verdict::Stopping(reason))
    }

    /// `tau` with each joint's change from the last limited to [`DTAU_STEP`].
    fn rate_limited(&self, tau: &Vector7) -> (Vector7, bool) {
        let mut clamped = false;
        let out = Vector7::from_fn(|i, _| {
            let d = tau[i] - self.last[i];
            if d.abs() > DTAU_STEP {
                clamped = true;
                self.last[i] + DTAU_STEP.copysign(d)
            } else {
                tau[i]
            }
        });
        (out, clamped)
    }
}

pub mod report;
#[cfg(test)]
mod tests;

// the zenoh node (feature `node`, on by default): `twin franka`
#[cfg(feature = "node")]
pub mod node;
