//! Command lines shared by the `twin` binary, the runs that start its nodes as child
//! processes and the tests that start it: each is parsed by clap and written back by
//! `to_args`, so a split run's children (and a test's `twin`) get exactly the options their
//! parser reads (a test parses every `to_args` back). Each struct's `NAME` is its subcommand,
//! the name the binary's command line gives it.

mod franka;
mod lab;
mod run;
mod sim;
#[cfg(test)]
mod tests;
mod tools;

use std::path::PathBuf;

pub use franka::{FciVersionArg, FrankaArgs, RealtimeArg, WrenchArg};
pub use lab::{CompareArgs, CompareGuidingArgs, ExpectedMotionArgs, FrameArg, ScenarioRunArgs};
pub use run::{AdmittanceArg, RunArgs};
pub use sim::SimArgs;
pub use tools::{EchoArgs, PlotArgs, RecordArgs, ReplayArgs};

/// `HOST` (libfranka's port 1337) or `HOST:PORT`.
pub fn parse_fci_address(s: &str) -> Result<std::net::SocketAddr, String> {
    if let Ok(a) = s.parse::<std::net::SocketAddr>() {
        return Ok(a);
    }
    s.parse::<std::net::IpAddr>()
        .map(|ip| std::net::SocketAddr::new(ip, franka_fci::COMMAND_PORT))
        .map_err(|_| format!("{s:?} is neither an IP address nor IP:PORT"))
}

/// The people of `--human FILE --human-at X,Y,Z[,YAW]` pairs (`None` without `--human`).
fn people_args(
    human: &[PathBuf],
    human_at: &[String],
) -> anyhow::Result<Option<Vec<crate::run::PersonRun>>> {
    if human_at.len() > human.len() {
        anyhow::bail!(
            "{} --human-at for {} --human: each place needs its person",
            human_at.len(),
            human.len()
        );
    }
    let mut people = Vec::new();
    for (k, file) in human.iter().enumerate() {
        let placement = match human_at.get(k) {
            Some(at) => human_tracker::Placement::parse(at)
                .map_err(|e| anyhow::anyhow!("--human-at {e}"))?,
            None => human_tracker::Placement::default(),
        };
        people.push(crate::run::PersonRun {
            id: format!("person{}", k + 1),
            file: file.clone().into(),
            placement,
            leave_s: None,
        });
    }
    Ok((!human.is_empty()).then_some(people))
}
