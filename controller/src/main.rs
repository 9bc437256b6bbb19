//! `controller`: the controller node. Connects to the twin (or a robot driver) over zenoh and
//! answers every robot state with a joint-velocity command.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "controller",
    version,
    about = "Admittance and null-space controller node"
)]
struct Cli {
    #[command(flatten)]
    args: controller::node::ControllerArgs,
}

fn main() {
    let cli = Cli::parse();
    match controller::node::main_with(&cli.args) {
        Ok(stats) => eprintln!(
            "controller: {} commands, {} stale states refused, {} invalid samples",
            stats.commands, stats.stale_states, stats.invalid_samples
        ),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    }
}
