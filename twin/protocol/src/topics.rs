//! Key expressions, each declared once with the message type it carries.

use std::marker::PhantomData;

use crate::error::PrefixError;
use crate::live::LiveStatus;
use crate::messages::*;
use crate::torque::{JointTorqueCommand, JointTorques};
use crate::Message;

/// The key prefix every node of one twin shares (default `twin`); two twins on one network
/// differ by prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Prefix(String);

/// The prefix of a twin that was given none.
pub const DEFAULT_PREFIX: &str = "twin";

impl Default for Prefix {
    fn default() -> Self {
        Prefix(DEFAULT_PREFIX.into())
    }
}

impl Prefix {
    /// Validates a prefix: non-empty chunks separated by `/`, no wildcard or reserved character.
    pub fn new(s: &str) -> Result<Self, PrefixError> {
        if s.is_empty() {
            return Err(PrefixError::Empty);
        }
        if s.split('/').any(|c| c.is_empty()) {
            return Err(PrefixError::Slashes(s.into()));
        }
        if let Some(c) = s.chars().find(|c| matches!(c, '*' | '$' | '?' | '#' | ' ')) {
            return Err(PrefixError::Reserved(s.into(), c));
        }
        Ok(Prefix(s.into()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The full key of a topic under this prefix.
    pub fn key<M>(&self, topic: &Topic<M>) -> String {
        format!("{}/{}", self.0, topic.name)
    }

    /// The key of one tracked person's body (`prefix/human/capsules/<person>`); the person id
    /// is one key chunk: not empty, no `/`, wildcard or reserved character.
    pub fn person_key(&self, person: &str) -> Result<String, PrefixError> {
        if person.is_empty() || person.len() > twin_types::MAX_PERSON_ID {
            return Err(PrefixError::Person(person.into()));
        }
        if let Some(c) = person
            .chars()
            .find(|c| matches!(c, '/' | '*' | '$' | '?' | '#' | ' '))
        {
            return Err(PrefixError::Reserved(person.into(), c));
        }
        Ok(format!("{}/{}/{person}", self.0, HUMAN_CAPSULES.name))
    }

    /// The key expression matching every tracked person's body.
    pub fn people_key_expr(&self) -> String {
        format!("{}/{}/*", self.0, HUMAN_CAPSULES.name)
    }

    /// The full key of a service under this prefix.
    pub fn service_key<R>(&self, service: &Service<R>) -> String {
        format!("{}/{}", self.0, service.name)
    }
}

/// A published stream of `M` at `prefix/name`.
pub struct Topic<M> {
    pub name: &'static str,
    _m: PhantomData<fn() -> M>,
}

impl<M> Topic<M> {
    pub const fn new(name: &'static str) -> Self {
        Topic {
            name,
            _m: PhantomData,
        }
    }
}

/// A queryable at `prefix/name` whose replies are `R`.
pub struct Service<R> {
    pub name: &'static str,
    _r: PhantomData<fn() -> R>,
}

impl<R> Service<R> {
    pub const fn new(name: &'static str) -> Self {
        Service {
            name,
            _r: PhantomData,
        }
    }
}

/// The topics, listed once: each a typed key (`pub const NAME: Topic<Type>`) and a row of
/// [`all`].
macro_rules! topics {
    ($( $(#[$doc:meta])* $name:ident: $ty:ident = $key:literal; )*) => {
        $( $(#[$doc])* pub const $name: Topic<$ty> = Topic::new($key); )*

        /// Every topic's name and the schema it carries, for help texts and recorders.
        pub fn all() -> [(&'static str, &'static str); [$(stringify!($name)),*].len()] {
            [$( ($name.name, $ty::TYPE) ),*]
        }
    };
}

topics! {
    /// Robot state, every cycle, from the twin (or a robot driver).
    ROBOT_STATE: RobotState = "robot/state";
    /// Joint-velocity commands, from the controller.
    ROBOT_COMMAND: JointVelocityCommand = "robot/command";
    /// Joint-torque commands, from a torque controller: below the command key, so that the robot
    /// follows one controller at a time whichever interface it uses (a motion's first command
    /// chooses it, as libfranka's `Move` does).
    ROBOT_TORQUE_COMMAND: JointTorqueCommand = "robot/command/torque";
    /// The sensed and estimated joint torques of each state, beside it (the dynamic twin, and any
    /// torque motion).
    ROBOT_TORQUES: JointTorques = "robot/torques";
    /// The wrist force/torque sensor, sensor frame.
    ROBOT_WRENCH: Wrench = "robot/wrench";
    /// What the controller did each cycle.
    CONTROLLER_DIAGNOSTICS: Diagnostics = "controller/diagnostics";
    /// Obstacles of the simulated world.
    WORLD_OBSTACLES: Obstacles = "world/obstacles";
    /// The tracked human bodies, one key per person below it (`human/capsules/<person>`, see
    /// [`Prefix::person_key`]).
    HUMAN_CAPSULES: BodyCapsules = "human/capsules";
    /// What the simulated operator's hands do to the handle, each robot state answered.
    OPERATOR_WRENCH: OperatorWrench = "operator/wrench";
    /// What a live tracker did with its stream, once a second.
    LIVE_STATUS: LiveStatus = "human/live/status";
}

/// Clears a reflex error once the robot has stopped (libfranka's `automaticErrorRecovery`).
pub const ROBOT_RECOVER: Service<RecoveryReply> = Service::new("robot/recover");
/// The scenario the twin simulates: nodes started without one fetch it here.
pub const SCENARIO: Service<ScenarioReply> = Service::new("scenario");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_validated() {
        assert_eq!(
            Prefix::new("lab/twin1").unwrap().key(&ROBOT_STATE),
            "lab/twin1/robot/state"
        );
        assert_eq!(Prefix::new(""), Err(PrefixError::Empty));
        assert!(matches!(Prefix::new("a//b"), Err(PrefixError::Slashes(_))));
        assert!(matches!(Prefix::new("/a"), Err(PrefixError::Slashes(_))));
        let p = Prefix::new("lab").unwrap();
        assert_eq!(p.person_key("alice").unwrap(), "lab/human/capsules/alice");
        assert_eq!(p.people_key_expr(), "lab/human/capsules/*");
        assert!(matches!(
            p.person_key("a/b"),
            Err(PrefixError::Reserved(_, '/'))
        ));
        assert!(matches!(p.person_key(""), Err(PrefixError::Person(_))));
        assert!(matches!(
            Prefix::new("a/*"),
            Err(PrefixError::Reserved(_, '*'))
        ));
    }
}
