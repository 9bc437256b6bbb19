//! `twin`: the digital twin's launcher. Each subcommand is a thin shell over the libraries.

mod fk;
mod scenario_cmd;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};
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
    /// Scenarios: the controller against a moving obstacle on an ideal arm.
    Scenario {
        #[command(subcommand)]
        command: ScenarioCommand,
    },
}

#[derive(Subcommand)]
enum ScenarioCommand {
    /// Run a scenario in lockstep (as fast as the CPU allows) and print a summary.
    Run {
        /// Scenario file (TOML); default the embedded data/scenarios/plane-nsbm.toml.
        file: Option<PathBuf>,
        /// Write the JSON report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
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
        Command::Scenario {
            command:
                ScenarioCommand::Run {
                    file,
                    report,
                    quiet,
                },
        } => {
            scenario_cmd::run(file.as_deref(), report.as_ref(), quiet)?;
        }
    }
    Ok(())
}
