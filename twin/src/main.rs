//! `twin`: the digital twin's launcher. Each subcommand is a thin shell over the libraries.

mod fk;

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
    }
    Ok(())
}
