//! `twin run`'s options: the nodes of a run and what goes around them.

use std::ffi::OsString;
use std::path::PathBuf;

use twin_protocol::{Prefix, Stepping};

use super::{parse_fci_address, people_args};
use crate::run::{RunOptions, Selection, Setting};
/// `twin run`: a scenario on the twin with the controller node.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML); default the embedded data/scenarios/human-path-nsbm.toml with
    /// the shipped person.
    pub file: Option<PathBuf>,
    /// Step as fast as the CPU allows, the twin waiting for each cycle's command.
    #[arg(long)]
    pub lockstep: bool,
    /// With --lockstep: a run that repeats byte for byte. The controller's solve times read
    /// the twin's clock (0: they are not measured) and its id is fixed, and --record logs each
    /// message at its own stamp in one canonical order (a node's exact repeat of its last
    /// message kept once), so that the same run gives the same MCAP file.
    #[arg(long, requires = "lockstep", conflicts_with = "split")]
    pub repeatable: bool,
    /// One zenoh session per node, joined on this host (--link).
    #[arg(long, conflicts_with = "split")]
    pub isolated: bool,
    /// Each node in its own process, joined on this host (--link).
    #[arg(long)]
    pub split: bool,
    /// How the sessions of --isolated and --split join on this host: a Unix domain socket
    /// (the faster, `twin bench lockstep` measures both) or loopback TCP.
    #[arg(long, value_enum, default_value_t)]
    pub link: twin_bus::LocalLink,
    /// Also listen here, so outside tools (twin echo, Python) can join the run.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// With --split: the lab's zenoh configurations (scripts/make-lab-certs.sh): a router from
    /// DIR/router.json5 and each node a client of it with its own DIR/NODE.json5 (mutual TLS,
    /// the router's access control), in place of loopback TCP.
    #[arg(
        long,
        value_name = "DIR",
        requires = "split",
        conflicts_with = "listen"
    )]
    pub zenoh_config_dir: Option<PathBuf>,
    /// Key prefix.
    #[arg(long, default_value = "twin")]
    pub prefix: String,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Cycles to run instead of the scenario's duration.
    #[arg(long)]
    pub cycles: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// A person's recording (.mcap suit recording, .bvh or .mvnx), replayed by a human tracker
    /// node in place of the scenario's people (repeat for several people).
    #[arg(long, value_name = "FILE")]
    pub human: Vec<PathBuf>,
    /// Where the matching --human stands: the suit frame's origin (its floor point) in the
    /// robot's base frame and heading, `X,Y,Z[,YAW_DEG]` (m, deg; default 1,0,-0.75,180).
    #[arg(long, value_name = "X,Y,Z[,YAW_DEG]", allow_hyphen_values = true)]
    pub human_at: Vec<String>,
    /// The redundancy resolution in place of the scenario's: none, gpm:K (GPM as printed,
    /// gain K), ogpm or nsbm.
    #[arg(long, value_name = "none|gpm:K|ogpm|nsbm")]
    pub method: Option<twin_world::Method>,
    /// Record every message of the run into this MCAP file (ROS 2 CDR, ros2msg schemas).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the run live to the Foxglove app (WebSocket) at HOST:PORT.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1,
          default_missing_value = bridges::viz::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
    /// Also publish /joint_states and /wrench for ROS 2 nodes on rmw_zenoh, on this
    /// ROS_DOMAIN_ID (default 0).
    #[arg(long, value_name = "DOMAIN_ID", num_args = 0..=1, default_missing_value = "0")]
    pub ros2: Option<u32>,
    /// Compensate the wrist sensor's readings with this file from `twin identify-payload`
    /// (in place of the scenario's `[compensation]`).
    #[arg(long)]
    pub payload: Option<PathBuf>,
    /// The admittance's mode in place of the scenario's (a guiding scenario with the other
    /// controller of the thesis's comparison).
    #[arg(long, value_enum)]
    pub admittance: Option<AdmittanceArg>,
    /// A libfranka program drives the arm instead of the project's controller: the twin is a
    /// robot libfranka connects to at HOST (port 1337, or HOST:PORT), with the scenario's
    /// people, operator, recording and bridges around it; runs until Ctrl-C unless --cycles.
    #[arg(long, value_name = "HOST", value_parser = parse_fci_address)]
    pub fci: Option<std::net::SocketAddr>,
    /// A real Panda or FR3 in the twin's place: the bridge (`twin franka`) connects to its FCI
    /// at HOST (port 1337, or HOST:PORT), with the scenario's world, people, operator and the
    /// project's controller around it; runs until Ctrl-C unless --cycles.
    #[arg(long, value_name = "HOST", value_parser = parse_fci_address, conflicts_with = "fci")]
    pub robot: Option<std::net::SocketAddr>,
    /// With --robot: the robot server version to speak.
    #[arg(long, value_enum, default_value_t)]
    pub robot_version: super::FciVersionArg,
    /// Live people from a suit's network stream, beside the scenario's recorded ones (or
    /// instead, with --people-only): `mvn:udp/ADDRESS:PORT` (Xsens MVN's Network Streamer, e.g.
    /// mvn:udp/0.0.0.0:9763; TCP as mvn:tcp/...). Real time only.
    #[arg(long, value_name = "mvn:ENDPOINT")]
    pub people: Option<String>,
    /// Where the live suit's frame lies in the robot's base frame, `X,Y,Z[,YAW_DEG]` (m, deg;
    /// default 1,0,-0.75,180).
    #[arg(
        long,
        value_name = "X,Y,Z[,YAW_DEG]",
        allow_hyphen_values = true,
        requires = "people",
        conflicts_with = "people_placement"
    )]
    pub people_at: Option<String>,
    /// The live suit's placement as `twin calibrate-suit` measured it (TOML).
    #[arg(long, value_name = "FILE", requires = "people")]
    pub people_placement: Option<PathBuf>,
    /// The live people alone: the scenario's recorded ones are left out.
    #[arg(long, requires = "people")]
    pub people_only: bool,
    /// Real-time scheduling, as libfranka's RealtimeConfig: with --robot default enforce (the
    /// bridge does not start without it), otherwise try (SCHED_FIFO and locked memory where
    /// the system grants them, saying which was); a lockstep run takes none.
    #[arg(long, value_enum)]
    pub realtime: Option<super::RealtimeArg>,
}

/// `--admittance`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AdmittanceArg {
    Full,
    Translational,
}

impl RunArgs {
    /// Its subcommand: `twin run`.
    pub const NAME: &'static str = "run";

    /// The run these options ask for.
    pub fn options(&self) -> anyhow::Result<RunOptions> {
        let mut people = people_args(&self.human, &self.human_at)?;
        let live = self.live_people()?;
        if self.people_only {
            people = Some(Vec::new());
        }
        Ok(RunOptions {
            selection: Selection {
                scenario_path: self.file.clone(),
                people,
                method: self.method,
                payload: self.payload.clone(),
                admittance: self.admittance.map(|a| match a {
                    AdmittanceArg::Full => twin_world::AdmittanceMode::Full,
                    AdmittanceArg::Translational => twin_world::AdmittanceMode::Translational,
                }),
            },
            stepping: if self.lockstep {
                Stepping::Lockstep
            } else {
                Stepping::RealTime
            },
            setting: if self.split {
                Setting::Split
            } else if self.isolated {
                Setting::Isolated
            } else {
                Setting::Shared
            },
            listen: self.listen.clone(),
            link: self.link,
            zenoh_config_dir: self.zenoh_config_dir.clone(),
            prefix: Prefix::new(&self.prefix)?,
            cycles: self.cycles,
            exe: None,
            record: self.record.clone(),
            foxglove: self.foxglove.clone(),
            ros2: self.ros2,
            fci: self.fci,
            robot: self.robot.map(|address| crate::run::RobotBridge {
                address,
                version: self.robot_version.version(),
                realtime: self.realtime.unwrap_or_default().realtime(),
            }),
            live,
            repeatable: self.repeatable,
        })
    }

    /// `--people mvn:ENDPOINT` and its placement, as the live node's options (the run's own
    /// prefix and session are its).
    fn live_people(&self) -> anyhow::Result<Option<human_tracker::cli::LiveArgs>> {
        let Some(source) = &self.people else {
            return Ok(None);
        };
        let Some(endpoint) = source.strip_prefix("mvn:") else {
            anyhow::bail!(
                "--people `{source}`: the live sources are `mvn:udp/ADDRESS:PORT` (Xsens MVN's \
                 network stream) and `mvn:tcp/ADDRESS:PORT`"
            );
        };
        if self.lockstep {
            anyhow::bail!(
                "--people {source}: a live stream has no lockstep (the suit streams in real \
                 time): run without --lockstep"
            );
        }
        if self.isolated || self.split {
            anyhow::bail!(
                "--people joins the run's own session: with --isolated or --split, run `twin \
                 human-tracker live --mvn {endpoint} --connect ENDPOINT` beside the run (it \
                 joins the run's --listen endpoint)"
            );
        }
        let mut live = human_tracker::cli::LiveArgs::at(endpoint);
        live.at = self.people_at.clone();
        live.placement = self.people_placement.clone();
        live.twin_clock = true;
        live.quiet = self.quiet;
        live.report_every_s = 0.0;
        // checked now, before anything starts
        live.config()?;
        Ok(Some(live))
    }

    /// The command line that parses back into these options (`twin run ARGS`; the tests
    /// start their runs from it).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = self.file.iter().map(Into::into).collect();
        for (on, flag) in [
            (self.lockstep, "--lockstep"),
            (self.repeatable, "--repeatable"),
            (self.isolated, "--isolated"),
            (self.split, "--split"),
            (self.quiet, "--quiet"),
        ] {
            if on {
                a.push(flag.into());
            }
        }
        for e in &self.listen {
            a.extend(["--listen".into(), e.into()]);
        }
        a.extend(["--link".into(), super::franka::name(&self.link)]);
        if let Some(d) = &self.zenoh_config_dir {
            a.extend(["--zenoh-config-dir".into(), d.into()]);
        }
        a.extend(["--prefix".into(), (&self.prefix).into()]);
        if let Some(p) = &self.report {
            a.extend(["--report".into(), p.into()]);
        }
        if let Some(c) = self.cycles {
            a.extend(["--cycles".into(), c.to_string().into()]);
        }
        for h in &self.human {
            a.extend(["--human".into(), h.into()]);
        }
        for at in &self.human_at {
            a.extend(["--human-at".into(), at.into()]);
        }
        if let Some(m) = &self.method {
            a.extend(["--method".into(), m.label().into()]);
        }
        if let Some(p) = &self.record {
            a.extend(["--record".into(), p.into()]);
        }
        // the two options whose value may be left out take it in the same word
        if let Some(f) = &self.foxglove {
            a.push(format!("--foxglove={f}").into());
        }
        if let Some(d) = self.ros2 {
            a.push(format!("--ros2={d}").into());
        }
        if let Some(p) = &self.payload {
            a.extend(["--payload".into(), p.into()]);
        }
        if let Some(m) = self.admittance {
            let v = clap::ValueEnum::to_possible_value(&m).expect("no --admittance is hidden");
            a.extend(["--admittance".into(), v.get_name().into()]);
        }
        if let Some(f) = self.fci {
            a.extend(["--fci".into(), f.to_string().into()]);
        }
        if let Some(r) = self.robot {
            a.extend(["--robot".into(), r.to_string().into()]);
        }
        a.extend([
            "--robot-version".into(),
            super::franka::name(&self.robot_version),
        ]);
        if let Some(r) = &self.realtime {
            a.extend(["--realtime".into(), super::franka::name(r)]);
        }
        if let Some(p) = &self.people {
            a.extend(["--people".into(), p.into()]);
        }
        if let Some(p) = &self.people_at {
            a.extend(["--people-at".into(), p.into()]);
        }
        if let Some(p) = &self.people_placement {
            a.extend(["--people-placement".into(), p.into()]);
        }
        if self.people_only {
            a.push("--people-only".into());
        }
        a
    }
}
