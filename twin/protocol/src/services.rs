//! Replies of the twin's services (queryables).

use serde::{Deserialize, Serialize};

use crate::messages::FrankaError;

message! {
    /// The answer to a recovery request (libfranka's `automaticErrorRecovery`).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct RecoveryReply: "twin.RecoveryReply" / 1, frame "";
    ros2 RECOVERY_REPLY = "twin_msgs/msg/RecoveryReply", "";
    {
        /// The error cleared, or `None` if there was none.
        cleared: coded<FrankaError>,
        recovered: bool,
        /// Why not, when not.
        message: string,
    }
}

message! {
    /// The scenario the twin simulates, as TOML, so a controller (or any node) started without
    /// one runs the twin's, and one started with another is refused.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct ScenarioReply: "twin.ScenarioReply" / 1, frame "";
    ros2 SCENARIO_REPLY = "twin_msgs/msg/ScenarioReply", ": the scenario, TOML";
    {
        /// The scenario's `name`.
        name: string,
        /// The whole scenario, TOML.
        toml: string,
    }
}
