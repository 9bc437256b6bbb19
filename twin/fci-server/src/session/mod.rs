//! One libfranka client's session with the twin, pure: its requests answered against the
//! [`Twin`], its motion's commands turned into the joint velocities the twin's strict
//! interface checks, and the robot state it reads each cycle. The server
//! ([`crate::server`]) is the thin shell that moves the bytes.

use franka_fci::service::{encode_response, MoveRequest};
use franka_fci::{
    Command, ControllerMode, ErrorSet, MotionGeneratorMode, MoveControllerMode,
    MoveMotionGenerator, Request, RobotCommand, Status, Version,
};
use nalgebra::{Matrix3, Matrix6, Rotation3};
use twin_model::{rotation_error, Link, Matrix6x7, Pose, Vector6, Vector7, CYCLE_S};
use twin_protocol::{FrankaError, RobotMode as TwinMode};

use twin_model::Load;
use twin_sim::robot::{error_of, FinishError, TickEvent};
use twin_sim::torque::CollisionThresholds;
use twin_sim::Twin;

mod state;

/// The Panda URDF the twin answers `GetRobotModel` with: the arm alone, named as libfranka's
/// client-side model expects (made by `scripts/make-fci-urdf.py` from the shipped URDF).
pub const PANDA_FCI_URDF: &str = include_str!("../../../../data/panda/panda_fci.urdf");

/// Cycles over which `control_command_success_rate` is counted (libfranka reports its
/// losses against the last 100 packets).
const SUCCESS_WINDOW: usize = 100;

/// The settings a client made; the EE and K frames and the load appear in the state.
#[derive(Debug, Clone, PartialEq)]
#[allow(non_snake_case)]
pub struct Settings {
    /// Column-major, as on the wire.
    pub NE_T_EE: [f64; 16],
    pub EE_T_K: [f64; 16],
    pub m_load: f64,
    pub F_x_Cload: [f64; 3],
    pub I_load: [f64; 9],
    pub joint_impedance: [f64; 7],
    pub cartesian_impedance: [f64; 6],
    pub guiding_mode: [bool; 6],
    pub guiding_nullspace: bool,
    /// `SetCollisionBehavior`'s thresholds (the nominal ones; the twin does not tell the
    /// acceleration phase apart): a torque motion's reflexes.
    pub collision: CollisionThresholds,
}

const IDENTITY: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

impl Default for Settings {
    fn default() -> Self {
        Settings {
            NE_T_EE: IDENTITY,
            EE_T_K: IDENTITY,
            m_load: 0.0,
            F_x_Cload: [0.0; 3],
            I_load: [0.0; 9],
            joint_impedance: [3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0],
            cartesian_impedance: [3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0],
            guiding_mode: [true; 6],
            guiding_nullspace: false,
            collision: CollisionThresholds::default(),
        }
    }
}

/// The motion a `Move` started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// The `Move`'s command id: its end is answered with it.
    pub move_id: u32,
    pub generator: MotionGeneratorMode,
    pub controller: ControllerMode,
    /// An external controller's motion: the commands are joint torques on the dynamic plant
    /// (a motion generator beside it is followed as libfranka sends it, not executed).
    pub torque: bool,
    /// Commands applied.
    pub commands: u64,
    /// The client finished the motion while the arm still moved: the robot brakes it to rest
    /// on its own, the state shows the motion running until then (libfranka repeats its last
    /// command until it does), and the `Move` is answered once the arm is idle, so that the
    /// program's next motion finds the robot ready however fast the first one ended.
    pub finishing: bool,
}

/// What a request leads to.
#[derive(Debug, Clone, PartialEq)]
pub enum Handled {
    /// The response to send now.
    Reply(Vec<u8>),
    /// Answered in a later cycle (a recovery waiting for the arm to stand still).
    Later,
}

/// A line for the log: what the twin did not do, and why.
pub type Note = String;

/// A client's session.
#[derive(Debug, Clone)]
pub struct FciSession {
    version: Version,
    /// The model library version 5 clients load, read once by the server.
    library: crate::model_library::Preloaded,
    settings: Settings,
    motion: Option<Motion>,
    /// `last_motion_errors`: the errors that ended the last motion.
    reflex_reason: ErrorSet,
    /// A recovery asked for while the arm still brakes (its command id).
    pending_recovery: Option<u32>,
    /// Recent motion cycles: whether each got its command.
    window: [bool; SUCCESS_WINDOW],
    window_len: usize,
    window_next: usize,
    /// Totals over the session.
    pub motions: u64,
    pub commands: u64,
    pub lost: u64,
    pub reflexes: u64,
}

/// libfranka's error for the twin's reflex `e` in a motion of `generator` (a Cartesian
/// generator's joint-space faults have names of their own).
pub fn error_in(e: FrankaError, generator: MotionGeneratorMode) -> FrankaError {
    match generator {
        MotionGeneratorMode::CartesianPosition | MotionGeneratorMode::CartesianVelocity => {
            e.in_cartesian_motion()
        }
        _ => e,
    }
}

impl FciSession {
    pub fn new(version: Version, library: crate::model_library::Preloaded) -> Self {
        FciSession {
            version,
            library,
            settings: Settings::default(),
            motion: None,
            reflex_reason: ErrorSet::default(),
            pending_recovery: None,
            window: [true; SUCCESS_WINDOW],
            window_len: 0,
            window_next: 0,
            motions: 0,
            commands: 0,
            lost: 0,
            reflexes: 0,
        }
    }

    pub fn version(&self) -> Version {
        self.version
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The running motion, if one is.
    pub fn motion(&self) -> Option<&Motion> {
        self.motion.as_ref()
    }

    fn bytes(&self, command: Command, id: u32, status: Status, body: &[u8]) -> Vec<u8> {
        encode_response(self.version, command, id, status, body)
            .expect("a status of the command in this version")
    }

    fn reply(&self, command: Command, id: u32, status: Status, body: &[u8]) -> Handled {
        Handled::Reply(self.bytes(command, id, status, body))
    }

    /// Answers request `id` (not `Connect`, which the server answers before the session
    /// exists). `zenoh_driven`: a zenoh controller has the robot. Notes say what the twin
    /// refused and why.
    pub fn handle(
        &mut self,
        id: u32,
        request: &Request,
        twin: &mut Twin,
        zenoh_driven: bool,
        notes: &mut Vec<Note>,
    ) -> Handled {
        let command = request.command();
        match request {
            Request::Connect { .. } => self.reply(command, id, Status::Success, &[]),
            Request::Move(m) => {
                let status = self.start(id, m, twin, zenoh_driven, notes);
                self.reply(command, id, status, &[])
            }
            Request::StopMove => {
                let mut out = self.bytes(command, id, Status::Success, &[]);
                if let Some(m) = self.motion.take() {
                    twin.stop_motion();
                    // the stopped motion's Move ends preempted
                    out.extend(self.bytes(Command::Move, m.move_id, Status::Preempted, &[]));
                }
                Handled::Reply(out)
            }
            Request::AutomaticErrorRecovery => {
                if self.motion.is_some() {
                    return self.reply(command, id, Status::CommandNotPossibleRejected, &[]);
                }
                match twin.recover() {
                    Ok(_) => {
                        self.reflex_reason = ErrorSet::default();
                        self.reply(command, id, Status::Success, &[])
                    }
                    Err(_) => {
                        self.pending_recovery = Some(id);
                        Handled::Later
                    }
                }
            }
            Request::SetCollisionBehavior {
                lower_torque_thresholds_nominal,
                upper_torque_thresholds_nominal,
                lower_force_thresholds_nominal,
                upper_force_thresholds_nominal,
                ..
            } => {
                self.settings.collision = CollisionThresholds {
                    lower_torque: *lower_torque_thresholds_nominal,
                    upper_torque: *upper_torque_thresholds_nominal,
                    lower_force: *lower_force_thresholds_nominal,
                    upper_force: *upper_force_thresholds_nominal,
                };
                self.reply(command, id, Status::Success, &[])
            }
            Request::SetJointImpedance { k_theta } => {
                self.settings.joint_impedance = *k_theta;
                twin.set_joint_impedance(&Vector7::from(*k_theta));
                self.reply(command, id, Status::Success, &[])
            }
            Request::SetCartesianImpedance { k_x } => {
                self.settings.cartesian_impedance = *k_x;
                self.reply(command, id, Status::Success, &[])
            }
            Request::SetGuidingMode {
                guiding_mode,
                nullspace,
            } => {
                self.settings.guiding_mode = *guiding_mode;
                self.settings.guiding_nullspace = *nullspace;
                self.reply(command, id, Status::Success, &[])
            }
            Request::SetEEToK { ee_t_k: m } | Request::SetNEToEE { ne_t_ee: m } => {
                if !homogeneous(m) {
                    return self.reply(command, id, Status::InvalidArgumentRejected, &[]);
                }
                if matches!(request, Request::SetEEToK { .. }) {
                    self.settings.EE_T_K = *m;
                } else {
                    self.settings.NE_T_EE = *m;
                }
                self.reply(command, id, Status::Success, &[])
            }
            Request::SetLoad {
                m_load,
                f_x_cload,
                i_load,
            } => {
                let finite = std::iter::once(m_load)
                    .chain(f_x_cload)
                    .chain(i_load)
                    .all(|x| x.is_finite());
                if !finite || *m_load < 0.0 {
                    return self.reply(command, id, Status::InvalidArgumentRejected, &[]);
                }
                self.settings.m_load = *m_load;
                self.settings.F_x_Cload = *f_x_cload;
                self.settings.I_load = *i_load;
                self.reply(command, id, Status::Success, &[])
            }
            Request::SetFilters { .. } => self.reply(command, id, Status::Success, &[]),
            Request::GetCartesianLimit { .. } => {
                // no virtual walls: a zero-sized, inactive one
                let mut body = [0u8; 153];
                for (i, x) in IDENTITY.iter().enumerate() {
                    body[24 + 8 * i..32 + 8 * i].copy_from_slice(&x.to_le_bytes());
                }
                self.reply(command, id, Status::Success, &body)
            }
            Request::LoadModelLibrary {
                architecture,
                system,
            } => self.model_library(id, *architecture, *system, notes),
            Request::GetRobotModel => {
                self.reply(command, id, Status::Success, PANDA_FCI_URDF.as_bytes())
            }
        }
    }

    /// `LoadModelLibrary` (version 5's `Robot::loadModel()`): the twin's own model library
    /// (crate `twin-fci-models`, built with the server and carried in its bytes; see
    /// [`crate::model_library`]), or `Error` and a note saying why not.
    fn model_library(
        &self,
        id: u32,
        architecture: u8,
        system: u8,
        notes: &mut Vec<Note>,
    ) -> Handled {
        let command = Command::LoadModelLibrary;
        match crate::model_library::for_client(architecture, system, &self.library) {
            Ok(found) => {
                notes.push(format!(
                    "serving the twin's model library, {} ({} bytes)",
                    found.source,
                    found.bytes.len()
                ));
                self.reply(command, id, Status::Success, &found.bytes)
            }
            Err(why) => {
                notes.push(format!("refused LoadModelLibrary: {why}"));
                self.reply(command, id, Status::Error, &[])
            }
        }
    }

    /// The load the client told the robot of (`SetLoad`), for the robot's own model.
    fn model_load(&self) -> Load {
        let s = &self.settings;
        Load::from_franka(s.m_load, s.F_x_Cload, s.I_load)
    }

    fn start(
        &mut self,
        id: u32,
        m: &MoveRequest,
        twin: &mut Twin,
        zenoh_driven: bool,
        notes: &mut Vec<Note>,
    ) -> Status {
        let refuse = |notes: &mut Vec<Note>, why: &str| {
            notes.push(format!("refused Move: {why}"));
            Status::CommandNotPossibleRejected
        };
        if self.motion.is_some() {
            return refuse(notes, "a motion is running");
        }
        if zenoh_driven {
            return refuse(
                notes,
                "a zenoh controller drives the robot (one robot, one master)",
            );
        }
        match twin.robot().mode() {
            TwinMode::Reflex => return refuse(notes, "the robot is in reflex (recover first)"),
            TwinMode::Move => return refuse(notes, "the robot is still braking"),
            TwinMode::Idle => {}
        }
        let torque = m.controller_mode == MoveControllerMode::ExternalController;
        if !torque && m.motion_generator == MoveMotionGenerator::None {
            return refuse(
                notes,
                "a motion needs a motion generator or an external controller",
            );
        }
        if m.use_async_motion_generator {
            return refuse(notes, "the asynchronous motion generator is not modelled");
        }
        if torque {
            if let Err(e) = twin.start_torque(self.model_load(), self.settings.collision) {
                return refuse(
                    notes,
                    &format!(
                        "the torque motion could not start: {}",
                        twin_types::Chain(&e)
                    ),
                );
            }
        }
        self.motion = Some(Motion {
            move_id: id,
            generator: MotionGeneratorMode::of_move(m.motion_generator),
            controller: ControllerMode::of_move(m.controller_mode),
            torque,
            commands: 0,
            finishing: false,
        });
        self.reflex_reason = ErrorSet::default();
        self.motions += 1;
        Status::MotionStarted
    }

    /// A recovery that waited for the arm to stand still, answered once it does.
    pub fn poll_recovery(&mut self, twin: &mut Twin) -> Option<Vec<u8>> {
        let id = self.pending_recovery?;
        twin.recover().ok()?;
        self.pending_recovery = None;
        self.reflex_reason = ErrorSet::default();
        Some(self.bytes(Command::AutomaticErrorRecovery, id, Status::Success, &[]))
    }

    /// The flange-to-EE transform (`F_T_EE = F_T_NE NE_T_EE`; no hand: `F_T_NE` is identity).
    fn f_t_ee(&self) -> Pose {
        pose_of(&self.settings.NE_T_EE)
    }

    /// The joint velocity command of the motion's command `c` at the twin's current state
    /// (`None`: no motion runs). Joint positions become their difference over one cycle;
    /// Cartesian commands go through the EE's Jacobian with joint 3 as the elbow.
    pub fn joint_command(&self, c: &RobotCommand, twin: &Twin) -> Option<Vector7> {
        let motion = self.motion.filter(|m| !m.finishing)?;
        if motion.torque {
            return Some(Vector7::from(c.tau_J_d));
        }
        let s = twin.robot().state();
        Some(match motion.generator {
            MotionGeneratorMode::JointVelocity => Vector7::from(c.dq_c),
            MotionGeneratorMode::JointPosition => (Vector7::from(c.q_c) - s.q) / CYCLE_S,
            MotionGeneratorMode::CartesianVelocity => {
                self.cartesian(twin, &Vector6::from(c.O_dP_EE_c), c)
            }
            MotionGeneratorMode::CartesianPosition => {
                let target = pose_of(&c.O_T_EE_c);
                let ee = twin.kinematics().frame(Link::Flange) * self.f_t_ee();
                let dp = (target.translation.vector - ee.translation.vector) / CYCLE_S;
                let dr = rotation_error(&target.rotation, &ee.rotation) / CYCLE_S;
                let v = Vector6::new(dp[0], dp[1], dp[2], dr[0], dr[1], dr[2]);
                self.cartesian(twin, &v, c)
            }
            MotionGeneratorMode::Idle | MotionGeneratorMode::None => return None,
        })
    }

    /// Joint velocities for EE twist `v`, joint 3 moving as the elbow command asks (held
    /// when it is not valid). A singular pose gives non-finite values, which the robot's check
    /// refuses as a velocity fault.
    fn cartesian(&self, twin: &Twin, v: &Vector6, c: &RobotCommand) -> Vector7 {
        let s = twin.robot().state();
        let j = self.ee_jacobian(twin);
        let dq3 = if c.valid_elbow {
            (c.elbow_c[0] - s.q[2]) / CYCLE_S
        } else {
            0.0
        };
        let mut a = Matrix6::zeros();
        for (col, joint) in [0usize, 1, 3, 4, 5, 6].iter().enumerate() {
            a.set_column(col, &j.column(*joint));
        }
        let b = v - j.column(2) * dq3;
        let x = a
            .lu()
            .solve(&b)
            .unwrap_or_else(|| Vector6::repeat(f64::NAN));
        Vector7::from([x[0], x[1], dq3, x[2], x[3], x[4], x[5]])
    }

    /// The EE's geometric Jacobian (base frame, linear rows first).
    fn ee_jacobian(&self, twin: &Twin) -> Matrix6x7 {
        let kin = twin.kinematics();
        let mut j = kin.jacobian(); // at the flange (the twin's arm carries no TCP)
        let flange = kin.frame(Link::Flange);
        let r = (flange * self.f_t_ee()).translation.vector - flange.translation.vector;
        let skew = Matrix3::new(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0);
        let lin = j.fixed_rows::<3>(0) - skew * j.fixed_rows::<3>(3);
        j.fixed_rows_mut::<3>(0).copy_from(&lin);
        j
    }

    /// After the cycle the twin ran with the motion's command `c` (if one came): a reflex or
    /// a finished motion ends the motion and answers its `Move`.
    pub fn after_cycle(
        &mut self,
        twin: &mut Twin,
        event: TickEvent,
        c: Option<&RobotCommand>,
    ) -> Option<Vec<u8>> {
        let motion = self.motion.as_mut()?;
        if motion.finishing {
            // braking to rest by the robot's own stop: the client's repeated last command is
            // no command, and no cycle of it counts as lost
            let status = match event {
                TickEvent::Raised(e) => {
                    self.reflex_reason = ErrorSet::default().with(error_in(e, motion.generator));
                    self.reflexes += 1;
                    Status::ReflexAborted
                }
                _ if ready(twin) => Status::Success,
                _ => return None,
            };
            let move_id = motion.move_id;
            self.motion = None;
            return Some(self.bytes(Command::Move, move_id, status, &[]));
        }
        let got = c.is_some();
        // the rate counts from the motion's first command (the client starts when it has
        // seen the motion in a state)
        if got || motion.commands > 0 {
            self.window[self.window_next] = got;
            self.window_next = (self.window_next + 1) % SUCCESS_WINDOW;
            self.window_len = (self.window_len + 1).min(SUCCESS_WINDOW);
        }
        if got {
            motion.commands += 1;
            self.commands += 1;
        } else if twin.robot().mode() != TwinMode::Idle {
            self.lost += 1;
        }
        let generator = motion.generator;
        let move_id = motion.move_id;
        let status = match event {
            TickEvent::Raised(e) => {
                self.reflex_reason = ErrorSet::default().with(error_in(e, generator));
                Some(Status::ReflexAborted)
            }
            _ if c.is_some_and(|c| c.motion_generation_finished || c.torque_command_finished) => {
                match twin.finish_motion() {
                    Ok(()) | Err(FinishError::NotMoving) if ready(twin) => Some(Status::Success),
                    Ok(()) | Err(FinishError::NotMoving) => {
                        motion.finishing = true;
                        None
                    }
                    Err(FinishError::StillMoving(bound)) => {
                        let e = error_of(bound);
                        twin.abort(e);
                        self.reflex_reason = ErrorSet::default().with(error_in(e, generator));
                        Some(Status::ReflexAborted)
                    }
                }
            }
            _ => None,
        }?;
        if status == Status::ReflexAborted {
            self.reflexes += 1;
        }
        self.motion = None;
        Some(self.bytes(Command::Move, move_id, status, &[]))
    }
}

/// Whether the robot stands idle, ready for the next `Move`.
fn ready(twin: &Twin) -> bool {
    twin.robot().mode() == TwinMode::Idle && !twin.robot().stopping()
}

/// A column-major 4x4 as a pose (its rotation part re-orthonormalised is not needed: the
/// setters refuse what is not homogeneous).
fn pose_of(m: &[f64; 16]) -> Pose {
    let r = Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
    Pose::from_parts(
        nalgebra::Translation3::new(m[12], m[13], m[14]),
        Rotation3::from_matrix_unchecked(r),
    )
}

fn matrix_of(p: &Pose) -> [f64; 16] {
    let r = p.rotation.matrix();
    let t = p.translation.vector;
    [
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        0.0,
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        0.0,
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
        0.0,
        t[0],
        t[1],
        t[2],
        1.0,
    ]
}

/// A column-major 4x4 with an orthonormal rotation and a last row of (0, 0, 0, 1).
fn homogeneous(m: &[f64; 16]) -> bool {
    if !m.iter().all(|x| x.is_finite()) {
        return false;
    }
    let last_row = [m[3], m[7], m[11], m[15]];
    if last_row != [0.0, 0.0, 0.0, 1.0] {
        return false;
    }
    let r = Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
    (r.transpose() * r - Matrix3::identity()).norm() < 1e-6 && (r.determinant() - 1.0).abs() < 1e-6
}
