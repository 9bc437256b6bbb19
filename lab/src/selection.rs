//! What a run or a comparison is about, before any node runs: the scenario (a file or the
//! embedded default), its method, admittance and payload replaced when asked, and its people
//! with their recordings read and checked.

use std::path::{Path, PathBuf};

pub use human_tracker::Placement;
use human_tracker::{load_recording, ImportOptions, LoadError, SuitRecording};
use twin_world::{
    AdmittanceMode, CompensationSpec, Method, PersonSpec, Scenario, DEFAULT_RUN_PERSON,
    DEFAULT_RUN_SCENARIO,
};

use crate::LabError;

/// The shipped person's suit recording, embedded for the default run (no file needed).
pub const EMBEDDED_PERSON: &[u8] = include_bytes!("../../data/humans/test_mocapbank.suit.mcap");

/// A person's recording: the embedded one of the default run, or a file (`.mcap` suit
/// recording, `.bvh` or `.mvnx`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PersonFile {
    /// [`EMBEDDED_PERSON`], read from the binary, not from disk.
    Embedded,
    Path(PathBuf),
}

impl PersonFile {
    /// How reports name the embedded recording.
    pub const EMBEDDED_NAME: &'static str = "<embedded>/test_mocapbank.suit.mcap";
}

impl std::fmt::Display for PersonFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PersonFile::Embedded => f.write_str(Self::EMBEDDED_NAME),
            PersonFile::Path(p) => write!(f, "{}", p.display()),
        }
    }
}

impl From<PathBuf> for PersonFile {
    fn from(p: PathBuf) -> Self {
        PersonFile::Path(p)
    }
}

impl From<&Path> for PersonFile {
    fn from(p: &Path) -> Self {
        PersonFile::Path(p.to_path_buf())
    }
}

/// One person of a run: a recording replayed at `placement`.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonRun {
    pub id: String,
    pub file: PersonFile,
    pub placement: Placement,
    /// When the person walks out of the cell (scenario time, s), if they do.
    pub leave_s: Option<f64>,
}

/// What a run is about: the scenario and what replaces parts of it.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// Scenario file; `None` for the embedded default.
    pub scenario_path: Option<PathBuf>,
    /// People in place of the scenario's (`None`: the scenario's people that name a file).
    pub people: Option<Vec<PersonRun>>,
    /// The method in place of the scenario's.
    pub method: Option<Method>,
    /// The sensor's compensation from this `twin identify-payload` file.
    pub payload: Option<PathBuf>,
    /// The admittance's mode in place of the scenario's.
    pub admittance: Option<AdmittanceMode>,
}

impl Selection {
    /// The scenario of one file, nothing replaced.
    pub fn file(path: impl Into<PathBuf>) -> Self {
        Selection {
            scenario_path: Some(path.into()),
            ..Selection::default()
        }
    }
}

/// The selected scenario (the file, or the embedded default run), its method replaced when
/// asked, with its people and their recordings, every recording read and checked.
pub fn resolve(
    sel: &Selection,
) -> Result<(Scenario, Vec<PersonRun>, Vec<SuitRecording>), LabError> {
    let mut scenario = match &sel.scenario_path {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::from_toml_str(DEFAULT_RUN_SCENARIO, "embedded human-path-nsbm.toml")?,
    };
    if let Some(m) = sel.method {
        scenario = scenario.with_change(|s| s.method = m)?;
    }
    if let Some(p) = &sel.payload {
        scenario.compensation = Some(load_payload(p)?);
    }
    if let Some(m) = sel.admittance {
        match &mut scenario.ee_command {
            twin_world::EeCommand::Admittance { mode, .. } => *mode = m,
            _ => {
                return Err(LabError::NoAdmittance {
                    scenario: scenario.name.clone(),
                })
            }
        }
    }
    let mut people = people_of(sel, &mut scenario);
    if sel.scenario_path.is_none() && sel.people.is_none() {
        for p in &mut people {
            if p.file == PersonFile::Path(PathBuf::from(DEFAULT_RUN_PERSON)) {
                p.file = PersonFile::Embedded;
            }
        }
    }
    let mut recordings = Vec::with_capacity(people.len());
    for p in &people {
        recordings.push(load_person(&p.file).map_err(|source| LabError::Person {
            person: p.id.clone(),
            source: Box::new(source),
        })?);
    }
    Ok((scenario, people, recordings))
}

/// A compensation file (`twin identify-payload`'s output).
pub fn load_payload(path: &Path) -> Result<CompensationSpec, LabError> {
    let text = std::fs::read_to_string(path).map_err(|source| LabError::Io {
        path: path.to_path_buf(),
        what: "reading the payload file",
        source,
    })?;
    Ok(CompensationSpec::from_toml_str(
        &text,
        &path.display().to_string(),
    )?)
}

/// A person's recording: the embedded one, or a file by its extension (the recording's own
/// error: [`resolve`] names the person with it).
pub fn load_person(file: &PersonFile) -> Result<SuitRecording, LoadError> {
    match file {
        PersonFile::Embedded => Ok(human_tracker::suit_file::read(
            EMBEDDED_PERSON,
            PersonFile::EMBEDDED_NAME,
        )?),
        PersonFile::Path(p) => load_recording(p, &ImportOptions::default()),
    }
}

/// The run's people: the selection's or the scenario's (files relative to the scenario file),
/// and the scenario with exactly those people (what the twin serves).
fn people_of(sel: &Selection, scenario: &mut Scenario) -> Vec<PersonRun> {
    let people = match &sel.people {
        Some(p) => p.clone(),
        None => {
            let base = sel
                .scenario_path
                .as_deref()
                .and_then(|p| p.parent())
                .map(PathBuf::from)
                .unwrap_or_default();
            scenario
                .people
                .iter()
                .filter_map(|p| {
                    Some(PersonRun {
                        id: p.id.clone(),
                        file: base.join(p.file.as_ref()?).into(),
                        placement: Placement {
                            at: p.at,
                            yaw_deg: p.yaw_deg,
                        },
                        leave_s: p.leave_s,
                    })
                })
                .collect()
        }
    };
    if sel.people.is_some() {
        scenario.people = people
            .iter()
            .map(|p| PersonSpec {
                id: p.id.clone(),
                file: Some(p.file.to_string()),
                at: p.placement.at,
                yaw_deg: p.placement.yaw_deg,
                leave_s: p.leave_s,
            })
            .collect();
    }
    people
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_run_replays_the_embedded_person_and_names_it_as_reports_always_have() {
        let (scenario, people, recordings) = resolve(&Selection::default()).unwrap();
        assert_eq!(scenario.name, "human-path-nsbm");
        assert_eq!(people.len(), 1);
        assert_eq!(people[0].file, PersonFile::Embedded);
        assert_eq!(
            people[0].file.to_string(),
            "<embedded>/test_mocapbank.suit.mcap"
        );
        assert!(!recordings[0].frames.is_empty());
    }

    #[test]
    fn a_missing_person_file_names_the_person_and_the_file() {
        let sel = Selection {
            people: Some(vec![PersonRun {
                id: "visitor".into(),
                file: PathBuf::from("/nonexistent/visitor.bvh").into(),
                placement: Placement::default(),
                leave_s: None,
            }]),
            ..Selection::default()
        };
        let e = twin_types::Chain(&resolve(&sel).unwrap_err()).to_string();
        assert!(
            e.contains("visitor") && e.contains("/nonexistent/visitor.bvh"),
            "{e}"
        );
    }

    #[test]
    fn an_admittance_mode_on_a_scenario_without_admittance_is_refused_by_name() {
        let sel = Selection {
            admittance: Some(AdmittanceMode::Full),
            ..Selection::default()
        };
        let e = resolve(&sel).unwrap_err().to_string();
        assert!(
            e.contains("human-path-nsbm") && e.contains("admittance"),
            "{e}"
        );
    }
}
