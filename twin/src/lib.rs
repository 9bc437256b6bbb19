//! The digital twin: the simulated Panda ([`sim`], pure), its zenoh node ([`sim_node`]), and
//! the launcher's runs ([`run`]) and tools ([`echo`]). The `twin` binary is a thin command
//! line over these.

pub mod bench;
pub mod echo;
pub mod run;
pub mod sim;
pub mod sim_node;
