//! Real-time scheduling for a node's process, as libfranka's `RealtimeConfig` asks for it:
//! SCHED_FIFO for the calling thread (the threads it starts afterwards inherit it, zenoh's
//! among them when the session opens later) and the process's memory locked, each page as it
//! is first touched (`MCL_ONFAULT`), so that none is paged out under the cycle.
//! `Try` takes what the system grants and says what it refused, for a twin on a desktop.

use std::fmt;

/// What a node asks of the system, as libfranka's `RealtimeConfig` (`kEnforce`, `kIgnore`) and
/// the twin's `Try`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Realtime {
    /// SCHED_FIFO and locked memory, or the node does not start (a real arm's bridge).
    #[default]
    Enforce,
    /// Both asked for; what is refused is said and the node runs without it (the twin and the
    /// controller on a machine that may not grant them).
    Try,
    /// Neither asked for.
    Ignore,
}

impl Realtime {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Realtime::Enforce => "enforce",
            Realtime::Try => "try",
            Realtime::Ignore => "ignore",
        }
    }
}

/// The SCHED_FIFO priority the nodes take: libfranka's default (`setCurrentThreadToHighestSchedulerPriority`
/// takes the highest; 80 leaves room above for the kernel's own threads and a bridge's watchdog).
pub const PRIORITY: i32 = 80;

/// What the system granted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Granted {
    /// Asked for (not with `Ignore`).
    pub asked: bool,
    pub fifo: bool,
    pub locked: bool,
}

impl fmt::Display for Granted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.asked {
            return f.write_str("real time not asked for (--realtime ignore)");
        }
        let said = |b: bool| if b { "granted" } else { "refused" };
        write!(
            f,
            "SCHED_FIFO priority {PRIORITY} {}, memory locking {}",
            said(self.fifo),
            said(self.locked)
        )
    }
}

/// `Enforce` was asked and the system refused part of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("real time refused: {0} (run as root, with CAP_SYS_NICE and CAP_IPC_LOCK, or with rtprio and memlock limits; --realtime ignore runs without)")]
pub struct Refused(pub Granted);

/// Takes SCHED_FIFO for the calling thread and locks the process's memory, as `r` asks.
pub fn take(r: Realtime) -> Result<Granted, Refused> {
    if r == Realtime::Ignore {
        return Ok(Granted {
            asked: false,
            fifo: false,
            locked: false,
        });
    }
    let (fifo, locked) = os::take();
    let g = Granted {
        asked: true,
        fifo,
        locked,
    };
    match (r, fifo && locked) {
        (Realtime::Enforce, false) => Err(Refused(g)),
        _ => Ok(g),
    }
}

#[cfg(target_os = "linux")]
mod os {
    /// (SCHED_FIFO granted, memory locked).
    pub fn take() -> (bool, bool) {
        // SAFETY: plain system calls on this thread and process with valid arguments
        unsafe {
            let param = libc::sched_param {
                sched_priority: super::PRIORITY,
            };
            let fifo = libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0;
            // on fault: a page is locked when first touched, not every mapping filled when
            // made (MCL_FUTURE alone faulted in each buffer zenoh maps: on the soak it missed
            // 7.6 times the cycles of no real time at all, SCHED_FIFO alone 0.18 times)
            let locked =
                libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) == 0;
            (fifo, locked)
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod os {
    /// Neither is available here.
    pub fn take() -> (bool, bool) {
        (false, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ignore_asks_for_nothing_and_says_so() {
        let g = take(Realtime::Ignore).unwrap();
        assert!(!g.asked && !g.fifo && !g.locked);
        assert!(g.to_string().contains("not asked"));
    }

    #[test]
    fn a_refusal_names_what_was_refused() {
        let g = Granted {
            asked: true,
            fifo: true,
            locked: false,
        };
        let e = Refused(g).to_string();
        assert!(e.contains("SCHED_FIFO priority 80 granted"), "{e}");
        assert!(e.contains("memory locking refused"), "{e}");
    }
}
