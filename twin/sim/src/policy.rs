//! The twin node's decisions, pure: who drives the robot this cycle (an FCI client or a zenoh
//! controller), how long the cycle waits for its command, which operator message counts,
//! when a run ends. The node (`twin-node`) only carries them out, so every rule is unit-tested
//! here without a socket or a clock.

use std::time::Duration;

use twin_types::{RobotMode, Stepping};

/// Cycles without a word from the operator's node after which its hands leave the handle
/// (0.1 s): a silent operator is not pushing the arm on with their last push.
pub const OPERATOR_SILENT_CYCLES: u64 = 100;

/// Lockstep: the wait for a command after a cycle that got none (the controller is likely
/// gone: 20 such cycles to its reflex take 2 s, not 20 full waits).
pub const LOCKSTEP_AFTER_MISS: Duration = Duration::from_millis(100);

/// Lockstep: the wait for the first command of an FCI motion, and of a robot that an FCI
/// server idles (the client may still be reading older states; the cycle goes on at the
/// clock's pace).
pub const LOCKSTEP_FCI_GLANCE: Duration = Duration::from_millis(1);

/// Lockstep: the wait for a controller to take an idle robot before the cycle goes on (the
/// idle state is sent again: a controller that subscribed after the last one answers this
/// one, so a run's start waits a few milliseconds, not tens; the idle clock stands).
pub const LOCKSTEP_BEFORE_START: Duration = Duration::from_millis(2);

/// Lockstep: how long the twin polls for a cycle's answer before it blocks (an answer from
/// the same session is there before the wait begins; one from another session or process
/// takes a round trip, two wake-ups of blocked threads, which `twin bench lockstep` measures).
pub const LOCKSTEP_POLL: Duration = Duration::from_micros(300);

/// Who commands the robot this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Driver {
    /// A libfranka client's motion: its UDP command is the cycle's, zenoh commands are refused.
    Fci,
    /// The zenoh controller (or nobody).
    Zenoh,
}

/// How the cycle waits for its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// Real time: until the next 1 ms tick of the twin's clock, then whatever has arrived.
    Clock,
    /// Lockstep: up to this long for the command answering this cycle's state; `first` takes
    /// the first command that comes, whichever state it answers (an FCI motion's start).
    Command { timeout: Duration, first: bool },
    /// Lockstep in reflex, where no controller commands: no wait, but a robot standing still
    /// paces at the cycle rate (`sleep`) rather than flooding its peers with states.
    Reflex { sleep: bool },
}

/// The cycle's plan: who drives, and how long to wait for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    pub driver: Driver,
    pub wait: Wait,
}

/// What the node knows at a cycle's start, as the decisions need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleView {
    pub mode: RobotMode,
    /// The robot is braking to a stop (an FCI motion ended, or a zenoh controller left).
    pub stopping: bool,
    /// Every joint velocity is exactly zero.
    pub standing: bool,
    /// A controller has taken control (the run's cycles count from then).
    pub started: bool,
    /// The previous cycle got no command while started.
    pub missed_last: bool,
    /// The node serves FCI.
    pub fci: bool,
    /// An FCI client's motion is running.
    pub fci_motion: bool,
    /// That motion has sent at least one command.
    pub fci_commanded: bool,
}

/// The node's fixed rules of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Policy {
    pub stepping: Stepping,
    /// Lockstep: a cycle's full wait for its command.
    pub lockstep_timeout: Duration,
    /// Cycles to run once started; 0 runs until stopped.
    pub cycles: usize,
}

impl Policy {
    /// Who drives this cycle and how long it waits for them.
    pub fn plan(&self, v: &CycleView) -> Plan {
        let after_miss = self.lockstep_timeout.min(LOCKSTEP_AFTER_MISS);
        if v.fci_motion {
            let wait = match self.stepping {
                Stepping::RealTime => Wait::Clock,
                // until the motion's first command the client may still be reading older
                // states; from then on each state waits for its own
                Stepping::Lockstep if !v.fci_commanded => Wait::Command {
                    timeout: LOCKSTEP_FCI_GLANCE,
                    first: true,
                },
                Stepping::Lockstep => Wait::Command {
                    timeout: if v.missed_last {
                        after_miss
                    } else {
                        self.lockstep_timeout
                    },
                    first: false,
                },
            };
            return Plan {
                driver: Driver::Fci,
                wait,
            };
        }
        let wait = match self.stepping {
            Stepping::RealTime => Wait::Clock,
            // in reflex no controller commands: nothing to wait for
            Stepping::Lockstep if v.mode == RobotMode::Reflex => Wait::Reflex { sleep: v.standing },
            Stepping::Lockstep => {
                // with an FCI server, a robot nobody drives idles at the cycle rate in
                // lockstep too; a controller that answered the last state gets the whole wait
                // (it may be waiting for a person's frame, or descheduled); one that missed it
                // is likely gone, and the robot extrapolates to its reflex without a long wait
                let fci_idle = v.fci && (v.mode != RobotMode::Move || v.stopping);
                let timeout = match (v.started, v.missed_last) {
                    _ if fci_idle => LOCKSTEP_FCI_GLANCE,
                    (false, _) => LOCKSTEP_BEFORE_START,
                    (true, false) => self.lockstep_timeout,
                    (true, true) => after_miss,
                };
                Wait::Command {
                    timeout,
                    first: false,
                }
            }
        };
        Plan {
            driver: Driver::Zenoh,
            wait,
        }
    }

    /// Whether the run is over: stopped from outside, or its cycles done once started.
    pub fn finished(&self, stop: bool, started: bool, cycles: usize) -> bool {
        stop || (started && self.cycles != 0 && cycles >= self.cycles)
    }

    /// Whether an operator message answering state `operator_seq` acts on the state `seq`:
    /// in lockstep only its answer to this very state, in real time the newest.
    pub fn operator_counts(&self, operator_seq: u64, seq: u64) -> bool {
        self.stepping == Stepping::RealTime || operator_seq == seq
    }
}

/// Whether a zenoh controller drives the FCI server's robot this cycle: the one that owns the
/// moving robot keeps it while no libfranka motion runs.
pub fn zenoh_drives(owner: bool, mode: RobotMode, fci_motion: bool) -> bool {
    owner && mode == RobotMode::Move && !fci_motion
}

/// What the robot does with a zenoh command of one interface (torque or velocity), given its
/// mode and whether a torque motion runs: within a motion only that motion's interface is
/// acted on; a torque command on an idle robot starts a torque motion; one while the robot
/// stands in reflex is ignored, as a velocity command is (the robot's own tick ignores those).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohCommand {
    Act,
    StartTorque,
    Refuse,
    Ignore,
}

pub fn zenoh_command(torque: bool, mode: RobotMode, torque_motion: bool) -> ZenohCommand {
    let torque_motion = mode == RobotMode::Move && torque_motion;
    match (torque, mode) {
        (true, RobotMode::Move) if !torque_motion => ZenohCommand::Refuse,
        (false, RobotMode::Move) if torque_motion => ZenohCommand::Refuse,
        (true, RobotMode::Idle) => ZenohCommand::StartTorque,
        (true, RobotMode::Move) | (false, _) => ZenohCommand::Act,
        (true, _) => ZenohCommand::Ignore,
    }
}

/// Whether this cycle got no command for its state (counted only once the run started).
pub fn missed(started: bool, driver: Driver, fci_command: bool, zenoh_command: bool) -> bool {
    started
        && match driver {
            Driver::Fci => !fci_command,
            Driver::Zenoh => !zenoh_command,
        }
}

/// Lockstep: an FCI motion that has not sent its first command yet holds the twin (its state
/// goes out again under the next message id, nothing steps), so that where the motion starts
/// never depends on how fast the client answered its first state: a loaded machine gives the
/// same run. In real time the arm moves on, as a real one does.
pub fn holds(plan: &Plan, fci_command: bool) -> bool {
    plan.driver == Driver::Fci
        && matches!(plan.wait, Wait::Command { first: true, .. })
        && !fci_command
}

/// Whether the cycle's command decides the robot's owner: whoever commands an idle robot
/// takes it over (none: it has no owner), unless a libfranka motion has it.
pub fn takes_ownership(mode: RobotMode, driver: Driver) -> bool {
    mode == RobotMode::Idle && driver == Driver::Zenoh
}

/// Whether the operator has been silent so long (their newest message answered `operator_seq`,
/// the state is `seq`) that their hands leave the handle.
pub fn operator_silent(operator_seq: u64, seq: u64) -> bool {
    seq > operator_seq + OPERATOR_SILENT_CYCLES
}

/// Whether a missed cycle counts against the run: a robot standing in reflex or idle misses
/// nothing, only a moving one.
pub fn counts_as_missed(missed_last: bool, mode: RobotMode) -> bool {
    missed_last && mode == RobotMode::Move
}

#[cfg(test)]
mod tests {
    use super::*;

    const FULL: Duration = Duration::from_secs(2);

    fn policy(stepping: Stepping) -> Policy {
        Policy {
            stepping,
            lockstep_timeout: FULL,
            cycles: 10,
        }
    }

    fn view() -> CycleView {
        CycleView {
            mode: RobotMode::Move,
            stopping: false,
            standing: false,
            started: true,
            missed_last: false,
            fci: false,
            fci_motion: false,
            fci_commanded: false,
        }
    }

    fn command(timeout: Duration) -> Wait {
        Wait::Command {
            timeout,
            first: false,
        }
    }

    #[test]
    fn real_time_always_waits_for_the_clock() {
        let p = policy(Stepping::RealTime);
        for fci_motion in [false, true] {
            for mode in RobotMode::ALL {
                let v = CycleView {
                    mode: *mode,
                    fci_motion,
                    fci: fci_motion,
                    ..view()
                };
                assert_eq!(p.plan(&v).wait, Wait::Clock, "{mode} fci {fci_motion}");
            }
        }
    }

    #[test]
    fn lockstep_gives_a_controller_that_answered_the_whole_wait_and_one_that_missed_less() {
        let p = policy(Stepping::Lockstep);
        assert_eq!(
            p.plan(&view()),
            Plan {
                driver: Driver::Zenoh,
                wait: command(FULL)
            }
        );
        let missed = CycleView {
            missed_last: true,
            ..view()
        };
        assert_eq!(p.plan(&missed).wait, command(LOCKSTEP_AFTER_MISS));
        let short = Policy {
            lockstep_timeout: Duration::from_millis(30),
            ..p
        };
        assert_eq!(short.plan(&missed).wait, command(Duration::from_millis(30)));
        let before = CycleView {
            started: false,
            missed_last: true,
            ..view()
        };
        assert_eq!(p.plan(&before).wait, command(LOCKSTEP_BEFORE_START));
    }

    #[test]
    fn lockstep_in_reflex_does_not_wait_and_paces_only_a_standing_robot() {
        let p = policy(Stepping::Lockstep);
        let reflex = CycleView {
            mode: RobotMode::Reflex,
            ..view()
        };
        assert_eq!(p.plan(&reflex).wait, Wait::Reflex { sleep: false });
        let standing = CycleView {
            standing: true,
            ..reflex
        };
        assert_eq!(p.plan(&standing).wait, Wait::Reflex { sleep: true });
    }

    #[test]
    fn an_fci_server_idles_an_undriven_robot_at_the_cycle_rate() {
        let p = policy(Stepping::Lockstep);
        for v in [
            CycleView {
                fci: true,
                mode: RobotMode::Idle,
                ..view()
            },
            CycleView {
                fci: true,
                stopping: true,
                ..view()
            },
        ] {
            assert_eq!(p.plan(&v).wait, command(LOCKSTEP_FCI_GLANCE), "{v:?}");
        }
        // a zenoh controller moving the robot of an FCI twin gets the whole wait
        assert_eq!(
            p.plan(&CycleView {
                fci: true,
                ..view()
            })
            .wait,
            command(FULL)
        );
    }

    #[test]
    fn an_fci_motion_drives_and_its_first_command_is_taken_as_it_comes() {
        let p = policy(Stepping::Lockstep);
        let start = CycleView {
            fci: true,
            fci_motion: true,
            ..view()
        };
        assert_eq!(
            p.plan(&start),
            Plan {
                driver: Driver::Fci,
                wait: Wait::Command {
                    timeout: LOCKSTEP_FCI_GLANCE,
                    first: true
                }
            }
        );
        let on = CycleView {
            fci_commanded: true,
            ..start
        };
        assert_eq!(p.plan(&on).wait, command(FULL));
        let missed = CycleView {
            missed_last: true,
            ..on
        };
        assert_eq!(p.plan(&missed).wait, command(LOCKSTEP_AFTER_MISS));
        // even in reflex the motion's client is the driver (libfranka reads the error)
        let reflex = CycleView {
            mode: RobotMode::Reflex,
            ..on
        };
        assert_eq!(p.plan(&reflex).driver, Driver::Fci);
        // until that first command the twin holds; from it on, or in real time, it steps
        assert!(holds(&p.plan(&start), false));
        assert!(!holds(&p.plan(&start), true));
        assert!(!holds(&p.plan(&on), false));
        assert!(!holds(&policy(Stepping::RealTime).plan(&start), false));
    }

    #[test]
    fn a_zenoh_controller_keeps_a_moving_robot_only_while_no_libfranka_motion_runs() {
        assert!(zenoh_drives(true, RobotMode::Move, false));
        assert!(!zenoh_drives(true, RobotMode::Move, true));
        assert!(!zenoh_drives(false, RobotMode::Move, false));
        assert!(!zenoh_drives(true, RobotMode::Idle, false));
    }

    #[test]
    fn misses_count_the_driver_s_command_and_only_once_started() {
        assert!(missed(true, Driver::Zenoh, true, false));
        assert!(!missed(true, Driver::Zenoh, false, true));
        assert!(missed(true, Driver::Fci, false, true));
        assert!(!missed(true, Driver::Fci, true, false));
        assert!(!missed(false, Driver::Zenoh, false, false));
        assert!(counts_as_missed(true, RobotMode::Move));
        assert!(!counts_as_missed(true, RobotMode::Reflex));
        assert!(!counts_as_missed(true, RobotMode::Idle));
    }

    #[test]
    fn an_idle_robot_goes_to_whoever_commands_it_unless_libfranka_moves_it() {
        assert!(takes_ownership(RobotMode::Idle, Driver::Zenoh));
        assert!(!takes_ownership(RobotMode::Idle, Driver::Fci));
        assert!(!takes_ownership(RobotMode::Move, Driver::Zenoh));
    }

    #[test]
    fn lockstep_takes_only_the_operator_s_answer_to_this_state_real_time_the_newest() {
        assert!(policy(Stepping::Lockstep).operator_counts(7, 7));
        assert!(!policy(Stepping::Lockstep).operator_counts(6, 7));
        assert!(policy(Stepping::RealTime).operator_counts(6, 7));
        assert!(!operator_silent(0, OPERATOR_SILENT_CYCLES));
        assert!(operator_silent(0, OPERATOR_SILENT_CYCLES + 1));
    }

    #[test]
    fn a_run_ends_when_stopped_or_when_its_cycles_are_done_and_an_endless_one_only_when_stopped() {
        let p = policy(Stepping::Lockstep);
        assert!(!p.finished(false, false, 100));
        assert!(!p.finished(false, true, 9));
        assert!(p.finished(false, true, 10));
        assert!(p.finished(true, false, 0));
        let endless = Policy { cycles: 0, ..p };
        assert!(!endless.finished(false, true, 1_000_000));
        assert!(endless.finished(true, true, 1));
    }

    #[test]
    fn a_motion_follows_one_interface() {
        use ZenohCommand::*;
        // idle: a torque command starts a torque motion, a velocity command a velocity one
        assert_eq!(zenoh_command(true, RobotMode::Idle, false), StartTorque);
        assert_eq!(zenoh_command(false, RobotMode::Idle, false), Act);
        // moving: only the motion's own interface
        assert_eq!(zenoh_command(true, RobotMode::Move, true), Act);
        assert_eq!(zenoh_command(false, RobotMode::Move, true), Refuse);
        assert_eq!(zenoh_command(true, RobotMode::Move, false), Refuse);
        assert_eq!(zenoh_command(false, RobotMode::Move, false), Act);
        // in reflex: nothing starts
        assert_eq!(zenoh_command(true, RobotMode::Reflex, false), Ignore);
        assert_eq!(zenoh_command(false, RobotMode::Reflex, false), Act);
    }
}
