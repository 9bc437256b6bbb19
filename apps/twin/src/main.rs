//! `twin`: the digital twin's launcher. Each subcommand is a thin shell over the libraries.

mod bench_cmd;
mod fk;
mod lab_cmd;
mod node_cmd;
mod record_cmd;
mod scenario_cmd;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use bench_cmd::{bench, BenchCommand};
use clap::{Parser, Subcommand};
use lab_cmd::{compare, identify_payload};
use node_cmd::{echo, recover, sim};
use twin::check::CheckArgs;
use twin::cli::{
    CompareArgs, CompareGuidingArgs, EchoArgs, ExpectedMotionArgs, FrankaArgs, PlotArgs,
    RealtimeArg, RecordArgs, ReplayArgs, RunArgs, ScenarioRunArgs, SimArgs,
};
use twin_bus::{Mode, Role, ZenohArgs};
use twin_model::{JointLimits, Vector7, Q_START};

#[derive(Parser)]
#[command(
    name = "twin",
    version,
    about = "Digital twin of a hand-guided Franka Emika Panda"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Forward kinematics, flange Jacobian and null space of one pose.
    Fk {
        /// Joint angles Q1,...,Q7 in rad; default the thesis's start pose
        /// 0,-0.7854,0,-2.3562,0,2.0071,0.
        #[arg(long, allow_hyphen_values = true)]
        q: Option<String>,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Compute poses outside the joint bounds of Table 3.1 instead of refusing them.
        #[arg(long)]
        allow_out_of_bounds: bool,
    },
    /// Run a scenario on the twin with the controller node (and a human tracker per person)
    /// over zenoh (default: the embedded human-path-nsbm with the shipped person, in real
    /// time, every node in one process on one shared session).
    #[command(name = RunArgs::NAME)]
    Run {
        #[command(flatten)]
        args: RunArgs,
    },
    /// The redundancy resolution methods side by side on one scenario and the same recording
    /// (lockstep, people replayed in the loop): DIR/compare.md and DIR/compare.json.
    #[command(name = CompareArgs::NAME)]
    Compare {
        #[command(flatten)]
        args: CompareArgs,
    },
    /// The simulated Panda node: 1 kHz joint-velocity interface, reflexes, the scenario's world;
    /// serves its scenario to the nodes that join it.
    #[command(name = SimArgs::NAME)]
    Sim {
        #[command(flatten)]
        args: SimArgs,
    },
    /// The bridge to a real Panda or FR3: an FCI client of the arm that puts it on the twin's
    /// contract (robot/state, robot/command, robot/recover, the scenario), so every node that
    /// drives the twin drives the arm; start it instead of `twin sim`.
    #[command(name = FrankaArgs::NAME)]
    Franka {
        #[command(flatten)]
        args: FrankaArgs,
    },
    /// The controller node (the same as the `controller` binary).
    Controller {
        #[command(flatten)]
        args: controller::node::ControllerArgs,
    },
    /// The thesis's comparison of the hand-guiding controllers (Figures 2.65-2.67): each
    /// guiding scenario with the operator in the loop, with the translational and the full
    /// admittance (velocity interface), translational impedance and the helping controller
    /// (torque interface, dynamic arm); writes compare-guiding.json, .md and bar charts.
    #[command(name = CompareGuidingArgs::NAME)]
    CompareGuiding {
        #[command(flatten)]
        args: CompareGuidingArgs,
    },
    /// A guiding scenario's measured motion against the motion its desired dynamics (2.40)
    /// promise for the wrench the controller acted on (the thesis's expected against measured,
    /// Figures 2.7-2.10 and 2.15-2.31), in lockstep; writes expected-motion.json, .md and a
    /// chart.
    #[command(name = ExpectedMotionArgs::NAME)]
    ExpectedMotion {
        #[command(flatten)]
        args: ExpectedMotionArgs,
    },
    /// Pre-flight test of a controller: the twin with its FCI server on a free loopback
    /// address, the program run against it (`{host}` and FRANKA_HOST), and what a real Panda
    /// would have done: reflexes, margins to every bound, lost cycles, libfranka's rate
    /// limiter. Exits 1 when a reflex was raised.
    #[command(name = CheckArgs::NAME)]
    Check {
        #[command(flatten)]
        args: CheckArgs,
    },
    /// Identify the mass beyond the wrist sensor, its centre and the sensor's biases: the twin
    /// moves through static poses (jerk-limited, settled, averaged) and solves least squares;
    /// writes the compensation a scenario's `[compensation]` or `--payload` takes.
    IdentifyPayload {
        /// Scenario (TOML) with the `[tool]` and `[sensor]`; default the drill beyond a
        /// flange-mounted sensor.
        scenario: Option<PathBuf>,
        /// The TOML to write (`mass_kg`, `com_m`, `force_bias_n`, `torque_bias_nm`,
        /// `condition_number`, the residuals).
        #[arg(long)]
        out: PathBuf,
        /// Poses in the spread set.
        #[arg(long, default_value_t = 20)]
        poses: usize,
        /// Your own pose set instead (TOML `poses = [[q1, ..., q7], ...]`, rad).
        #[arg(long, conflicts_with = "poses")]
        pose_file: Option<PathBuf>,
    },
    /// Register a live suit's frame to the robot's base: the operator holds the handle still
    /// at a few poses while the suit streams (MVN); writes the placement (TOML) that `twin run
    /// --people-placement` and `twin human-tracker live --placement` take.
    #[command(name = twin::calibrate::CalibrateArgs::NAME)]
    CalibrateSuit {
        #[command(flatten)]
        args: twin::calibrate::CalibrateArgs,
    },
    /// Write the model library a libfranka 0.9 client downloads with `loadModel()` (the
    /// twin's own, built with this binary and carried in it) to FILE.
    ModelLibrary {
        /// Where to write it (e.g. libtwin_fci_models.so).
        out: PathBuf,
    },
    /// The simulated operator as its own node: guides the handle of the twin's scenario's
    /// `[operator]` (its wrench on `operator/wrench`, its body on `human/capsules/<id>`).
    Operator {
        #[command(flatten)]
        args: human_tracker::operator::OperatorArgs,
    },
    /// The human tracker (the same as the `human-tracker` binary): import captures, describe
    /// recordings, replay a person as body capsules.
    HumanTracker {
        #[command(subcommand)]
        command: human_tracker::cli::Command,
    },
    /// Ask the robot to clear its reflex once it stands still (libfranka's
    /// automaticErrorRecovery); exits non-zero if it refuses or nobody answers.
    Recover {
        #[command(flatten)]
        zenoh: ZenohArgs,
        /// Seconds to wait for the answer.
        #[arg(long, default_value_t = 5.0)]
        timeout_s: f64,
    },
    /// A zenoh router, for deployments that want one (default listens on tcp/127.0.0.1:7447);
    /// the nodes then connect to it with `--mode client`.
    Router {
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// Print live messages on KEY_EXPR decoded, one JSON object a line (like ros2 topic echo).
    #[command(name = EchoArgs::NAME)]
    Echo {
        #[command(flatten)]
        args: EchoArgs,
    },
    /// Record every message under the prefix (or of the given key expressions) into MCAP:
    /// ROS 2 CDR with ros2msg schemas, chunked and indexed; `--repair` mends a cut file.
    #[command(name = RecordArgs::NAME)]
    Record {
        #[command(flatten)]
        args: RecordArgs,
    },
    /// Publish an MCAP recording back over zenoh: at its pace, as fast as possible, or in
    /// lockstep against a live controller (`--step`); serves the recorded scenario.
    #[command(name = ReplayArgs::NAME)]
    Replay {
        #[command(flatten)]
        args: ReplayArgs,
    },
    /// Serve a running twin live to the Foxglove app (WebSocket): the arm, the people, the
    /// obstacles, the closest pair and every message of the contract.
    Viz {
        #[command(flatten)]
        args: record_cmd::VizArgs,
    },
    /// Thesis-style figures (PNG and SVG) of a run report, a recording or a compare.json:
    /// joints against their bounds, distance and activation, gain or coefficients, drift.
    #[command(name = PlotArgs::NAME)]
    Plot {
        #[command(flatten)]
        args: PlotArgs,
    },
    /// Publish a running twin's robot state and wrench as ROS 2 /joint_states
    /// (sensor_msgs/msg/JointState) and /wrench (geometry_msgs/msg/WrenchStamped) on
    /// rmw_zenoh's key layout, with its attachment and liveliness tokens.
    Ros2 {
        #[command(flatten)]
        args: record_cmd::Ros2Args,
    },
    /// Scenarios: the controller against a moving obstacle on an ideal arm.
    Scenario {
        #[command(subcommand)]
        command: ScenarioCommand,
    },
    /// Benchmarks that print their figures (build with --release).
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

#[derive(Subcommand)]
enum ScenarioCommand {
    /// Run a scenario in lockstep (as fast as the CPU allows) and print a summary.
    #[command(name = ScenarioRunArgs::NAME)]
    Run {
        #[command(flatten)]
        args: ScenarioRunArgs,
    },
}

fn main() {
    let cli = Cli::parse();
    // before any session opens: Ctrl-C / SIGTERM end every loop cleanly (reports written)
    // the first Ctrl-C stops (each node winds down), a second halts (the bridge to a real arm
    // ends its motion with StopMove at once)
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            HALT.store(true, Ordering::SeqCst);
        }
    });
    // Ctrl-\ (SIGQUIT) halts at once
    // SAFETY: the handler only stores to two atomics, which is async-signal-safe
    unsafe {
        libc::signal(
            libc::SIGQUIT,
            on_quit as extern "C" fn(libc::c_int) as libc::sighandler_t,
        );
    }
    if let Err(e) = run(cli) {
        // each cause once (zenoh's errors print theirs in their own message too)
        eprintln!("error: {}", twin_types::Chain(e.as_ref()));
        std::process::exit(2);
    }
}

fn write_json(path: &PathBuf, value: &impl serde::Serialize) -> Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("cannot write report {}", path.display()))?;
    serde_json::to_writer_pretty(std::io::BufWriter::new(file), value)
        .with_context(|| format!("writing report {}", path.display()))
}

/// Writes a run's report if asked, and prints its summary.
fn finish_run(r: &twin_node::RunReport, report: Option<&PathBuf>) -> Result<()> {
    if let Some(path) = report {
        write_json(path, r)?;
    }
    println!("{}", twin::run::summary(r));
    Ok(())
}

/// `twin run` on the twin: every node in this process (or as processes with --split).
fn run_scenario(args: &RunArgs) -> Result<()> {
    if !args.lockstep && !args.split {
        // every node of the run in this process: before the sessions open, so that zenoh's
        // threads (the controller's cycles run on them) inherit it
        let r = args.realtime.unwrap_or(RealtimeArg::Try).realtime();
        eprintln!("twin run: {}", twin_bus::realtime::take(r)?);
    }
    let b = twin::progress_bar(args.quiet, "twin run");
    let r = twin::run::run(&args.options()?, twin::progress_to(&b), &STOP)?;
    b.finish_and_clear();
    finish_run(&r, args.report.as_ref())
}

static STOP: AtomicBool = AtomicBool::new(false);

/// A second Ctrl-C, or Ctrl-\\ (SIGQUIT).
static HALT: AtomicBool = AtomicBool::new(false);

/// SIGQUIT: halt (and stop).
extern "C" fn on_quit(_: libc::c_int) {
    HALT.store(true, Ordering::SeqCst);
    STOP.store(true, Ordering::SeqCst);
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { args } if args.robot.is_some() => {
            let opts = args.options()?;
            let arm = opts.robot.expect("--robot was given");
            let (stats, measured) =
                twin::run::run_on_arm(&opts, &arm, &STOP, &HALT, args.report.is_some())?;
            eprintln!("{stats}");
            if let Some(path) = &args.report {
                // the arm's run measured from its states, as the twin's report measures the twin's
                match measured {
                    Some(r) => write_json(path, &r)?,
                    None => anyhow::bail!(
                        "the controller answered no state of the arm: no report to write to {}",
                        path.display()
                    ),
                }
            }
        }
        Command::Run { args } => run_scenario(&args)?,
        Command::Compare { args } => compare(&args)?,
        Command::Sim { args } => sim(&args)?,
        Command::Franka { args } => node_cmd::franka(&args, &HALT)?,
        Command::Check { args } => {
            let (c, files) = twin::check::check(&args)?;
            println!("{}", twin::check::markdown(&c));
            println!("wrote {} files into {}", files.len(), args.out.display());
            if !c.reflexes.is_empty() {
                std::process::exit(1);
            }
        }
        Command::Controller { args } => {
            let stats = controller::node::main_with(&args, &STOP)?;
            eprintln!("{stats}");
        }
        Command::HumanTracker { command } => human_tracker::cli::run(command, &STOP)?,
        Command::CompareGuiding { args } => {
            let bar = twin::progress_bar(args.quiet, "twin compare-guiding");
            let rows = if args.no_null_space {
                twin_lab::compare_guiding::Rows::Thesis
            } else {
                twin_lab::compare_guiding::Rows::WithNullSpace
            };
            let (c, _) =
                twin_lab::compare_guiding::compare(&args.scenarios, rows, twin::progress_to(&bar))?;
            bar.finish_and_clear();
            let files = twin_lab::compare_guiding::write(&c, &args.out)?;
            println!("{}", twin_lab::compare_guiding::markdown(&c));
            println!("wrote {} files into {}", files.len(), args.out.display());
        }
        Command::ExpectedMotion { args } => {
            let scenario = twin_world::Scenario::from_file(&args.scenario)?;
            let bar = twin::progress_bar(args.quiet, "twin expected-motion");
            let (r, report) =
                twin_lab::expected::run(&scenario, args.frame.into(), twin::progress_to(&bar))?;
            bar.finish_and_clear();
            let files = twin_lab::expected::write(&r, &args.out, args.series_every)?;
            println!("{}", twin_lab::expected::markdown(&r));
            if report.limit_violations > 0 {
                println!(
                    "{} cycles the robot would have refused",
                    report.limit_violations
                );
            }
            println!("wrote {} files into {}", files.len(), args.out.display());
        }
        Command::IdentifyPayload {
            scenario,
            out,
            poses,
            pose_file,
        } => identify_payload(scenario.as_deref(), &out, poses, pose_file.as_deref())?,
        Command::Operator { args } => {
            let stats = human_tracker::operator::main_with(&args, &STOP)?;
            eprintln!(
                "operator: {} states answered, {} body frames",
                stats.answered, stats.frames
            );
        }
        Command::Recover { zenoh, timeout_s } => recover(&zenoh, timeout_s)?,
        Command::Router { mut zenoh } => {
            zenoh.mode = Some(Mode::Router);
            let session = zenoh.open(Role::Listener)?;
            eprintln!("twin router {} running; Ctrl-C to stop", session.zid());
            while !STOP.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        Command::Record { args } => record_cmd::record(&args, &STOP)?,
        Command::Replay { args } => record_cmd::replay(&args, &STOP)?,
        Command::Viz { args } => record_cmd::viz(&args, &STOP)?,
        Command::Plot { args } => record_cmd::plot(&args)?,
        Command::Ros2 { args } => record_cmd::ros2(&args, &STOP)?,
        Command::Echo { args } => echo(&args)?,
        Command::CalibrateSuit { args } => {
            let p = twin::calibrate::calibrate(&args, &STOP)?;
            println!(
                "the suit's frame: translation {:?} m, rotation (w, x, y, z) {:?}; residual {:.1} mm \
                 over {} poses -> {}",
                p.translation_m,
                p.rotation_wxyz,
                p.residual_mm.unwrap_or(f64::NAN),
                p.poses.unwrap_or(0),
                args.out.display()
            );
        }
        Command::ModelLibrary { out } => {
            twin_fci_server::model_library::write_embedded(&out)
                .with_context(|| format!("could not write {}", out.display()))?;
            println!(
                "wrote the twin's model library for libfranka 0.9 to {} ({} bytes)",
                out.display(),
                twin_fci_server::model_library::EMBEDDED.len()
            );
        }
        Command::Fk {
            q,
            json,
            allow_out_of_bounds,
        } => {
            let q = match q {
                Some(text) => fk::parse_q(&text)?,
                None => Vector7::from(Q_START),
            };
            if !allow_out_of_bounds {
                fk::check_bounds(&q, &JointLimits::panda())?;
            }
            println!("{}", fk::run(&q, json)?);
        }
        Command::Bench { command } => bench(command)?,
        Command::Scenario {
            command: ScenarioCommand::Run { args },
        } => {
            scenario_cmd::run(args.file.as_deref(), args.report.as_ref(), args.quiet)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;
    use std::ffi::OsString;

    /// What the whole command line gives `twin SUBCOMMAND... ARGS`.
    fn parse(subcommand: &[&str], args: Vec<OsString>) -> Command {
        let argv = ["twin"]
            .iter()
            .chain(subcommand)
            .map(OsString::from)
            .chain(args);
        Cli::try_parse_from(argv)
            .unwrap_or_else(|e| panic!("{subcommand:?}: {e}"))
            .command
    }

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    /// Each options struct's `NAME` is its subcommand on the binary's command line, and its
    /// `to_args` there parses back into the same options (lines the tests start `twin` with).
    #[test]
    fn each_options_name_and_line_reach_its_subcommand() {
        macro_rules! through_the_cli {
            ($path:expr, $variant:path, $line:expr) => {{
                let $variant { args } = parse(&$path, $line.iter().map(OsString::from).collect())
                else {
                    panic!("{:?} is not {}", $path, stringify!($variant));
                };
                let $variant { args: back } = parse(&$path, args.to_args()) else {
                    panic!("{:?} is not {}", $path, stringify!($variant));
                };
                assert_eq!(back, args, "{:?}", $path);
            }};
        }
        let none: [&str; 0] = [];
        through_the_cli!([RunArgs::NAME], Command::Run, none);
        through_the_cli!([CompareArgs::NAME], Command::Compare, none);
        through_the_cli!([SimArgs::NAME], Command::Sim, none);
        through_the_cli!(
            [FrankaArgs::NAME],
            Command::Franka,
            ["--robot", "127.0.0.1"]
        );
        through_the_cli!([EchoArgs::NAME], Command::Echo, ["twin/**"]);
        through_the_cli!(
            [twin::calibrate::CalibrateArgs::NAME],
            Command::CalibrateSuit,
            ["--out", "p.toml", "--hands", "right", "--grip", "0,0,0.15"]
        );
        through_the_cli!([RecordArgs::NAME], Command::Record, ["--out", "r.mcap"]);
        through_the_cli!([ReplayArgs::NAME], Command::Replay, ["r.mcap"]);
        through_the_cli!([PlotArgs::NAME], Command::Plot, ["r.json"]);
        through_the_cli!(
            [CompareGuidingArgs::NAME],
            Command::CompareGuiding,
            ["--out", "d"]
        );
        through_the_cli!(
            [ExpectedMotionArgs::NAME],
            Command::ExpectedMotion,
            ["s.toml", "--out", "d"]
        );
        through_the_cli!([CheckArgs::NAME], Command::Check, ["--out", "d", "--", "p"]);
        let Command::Scenario {
            command: ScenarioCommand::Run { args },
        } = parse(&["scenario", ScenarioRunArgs::NAME], vec!["--quiet".into()])
        else {
            panic!("not `twin scenario run`");
        };
        let Command::Scenario {
            command: ScenarioCommand::Run { args: back },
        } = parse(&["scenario", ScenarioRunArgs::NAME], args.to_args())
        else {
            panic!("not `twin scenario run`");
        };
        assert_eq!(back, args);
    }
}
