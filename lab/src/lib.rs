//! The twin's experiments as a library, without zenoh: what the launcher's commands and the
//! tests both call.
//!
//! - [`selection`]: the scenario and people a run is about, every recording read and checked.
//! - [`ideal`]: the scenario runner on the ideal arm, people and the operator in the loop
//!   (lockstep by construction: one thread, no messages).
//! - [`compare`]: the redundancy resolution methods side by side (`twin compare`).
//! - [`compare_guiding`]: the thesis's guiding comparison (`twin compare-guiding`, Figures
//!   2.65-2.67).
//! - [`expected`]: a guiding run's measured motion against its desired dynamics' promise
//!   (`twin expected-motion`, Figures 2.7-2.10 and 2.15-2.31).
//! - [`identify`]: the payload beyond the wrist sensor (`twin identify-payload`).
//!
//! Every failure is a [`LabError`].

pub mod compare;
pub mod compare_guiding;
mod error;
pub mod expected;
pub mod ideal;
pub mod identify;
pub mod selection;
mod table;

pub use error::LabError;
pub use selection::{
    load_payload, load_person, resolve, PersonFile, PersonRun, Placement, Selection,
    EMBEDDED_PERSON,
};
pub use table::Table;
