//! Which joint of a motion-capture skeleton stands for each suit segment: the naming schemes of
//! the common exporters, detected from the names, or a user's own mapping file.
//!
//! Names are compared without case and without a namespace or rig prefix (`mixamorig:`,
//! `mixamorig1:`, `DEF-`, `ORG-`, anything up to a `:`), so `mixamorig:LeftArm`, `LeftArm` and
//! `leftarm` are the same joint. Each segment lists candidates in order of preference: the
//! first present wins.

use crate::body::PerSegment;
use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::body::Segment;

/// A naming scheme.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Preset {
    /// mocapbank and similar optical exports: `Hips, Chest, Chest2, LeftCollar, LeftShoulder,
    /// LeftElbow, LeftWrist, LeftHip, LeftKnee, LeftAnkle, Neck, Head`.
    Mocapbank,
    /// CMU's BVH conversion and Mixamo (`mixamorig:` prefix): `Hips, Spine, Spine1, Spine2,
    /// Neck, Head, LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftUpLeg, LeftLeg, LeftFoot`.
    Cmu,
    /// Blender Rigify: `pelvis`/`spine`, `spine.001`..`spine.006`, `neck`, `head`/`face`,
    /// `shoulder.L`, `upper_arm.L`, `forearm.L`, `hand.L`, `thigh.L`, `shin.L`, `foot.L`.
    Rigify,
    /// A user's map: suit segment -> source joint.
    Map(BTreeMap<Segment, String>),
}

/// Why a mapping file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read the joint map {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("joint map {source_name}: {message} (keys are suit segments in snake case, e.g. left_upper_arm = \"LeftArm\")")]
    Parse {
        source_name: String,
        message: String,
    },
}

impl Preset {
    /// The built-in schemes, in detection order.
    pub const BUILT_IN: [Preset; 3] = [Preset::Mocapbank, Preset::Cmu, Preset::Rigify];

    /// The preset's name on the command line (`mocapbank`, `cmu`, `mixamo`, `rigify`).
    pub fn from_name(name: &str) -> Option<Preset> {
        match name.to_ascii_lowercase().as_str() {
            "mocapbank" => Some(Preset::Mocapbank),
            "cmu" | "mixamo" => Some(Preset::Cmu),
            "rigify" | "blender" => Some(Preset::Rigify),
            _ => None,
        }
    }

    /// A name for summaries.
    pub fn name(&self) -> &'static str {
        match self {
            Preset::Mocapbank => "mocapbank",
            Preset::Cmu => "cmu/mixamo",
            Preset::Rigify => "rigify",
            Preset::Map(_) => "map file",
        }
    }

    /// Reads a mapping file (TOML: `left_upper_arm = "LeftArm"`, one line per segment).
    pub fn from_map_file(path: impl AsRef<Path>) -> Result<Preset, MapError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_map_str(&text, &path.display().to_string())
    }

    /// Parses a mapping (see [`Preset::from_map_file`]).
    pub fn from_map_str(text: &str, source_name: &str) -> Result<Preset, MapError> {
        #[derive(Deserialize)]
        #[serde(transparent)]
        struct Map(BTreeMap<Segment, String>);
        let map: Map = toml::from_str(text).map_err(|e| MapError::Parse {
            source_name: source_name.into(),
            message: e.message().to_string(),
        })?;
        Ok(Preset::Map(map.0))
    }

    /// Candidate joint names for `segment`, most preferred first.
    pub fn candidates(&self, segment: Segment) -> Vec<String> {
        use Segment::*;
        let sided = |right: bool, l: &[&str], r: &[&str]| -> Vec<String> {
            (if right { r } else { l })
                .iter()
                .map(|s| s.to_string())
                .collect()
        };
        let side = |s: Segment| {
            matches!(
                s,
                RightShoulder
                    | RightUpperArm
                    | RightForeArm
                    | RightHand
                    | RightUpperLeg
                    | RightLowerLeg
                    | RightFoot
            )
        };
        let right = side(segment);
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        match self {
            Preset::Map(m) => m.get(&segment).cloned().into_iter().collect(),
            Preset::Mocapbank => match segment {
                Pelvis => names(&["Hips", "Hip", "Pelvis"]),
                T8 => names(&["Chest2", "Chest", "Spine1", "Spine"]),
                Head => names(&["Head"]),
                RightShoulder | LeftShoulder => sided(right, &["LeftCollar"], &["RightCollar"]),
                RightUpperArm | LeftUpperArm => sided(right, &["LeftShoulder"], &["RightShoulder"]),
                RightForeArm | LeftForeArm => sided(right, &["LeftElbow"], &["RightElbow"]),
                RightHand | LeftHand => sided(right, &["LeftWrist"], &["RightWrist"]),
                RightUpperLeg | LeftUpperLeg => sided(right, &["LeftHip"], &["RightHip"]),
                RightLowerLeg | LeftLowerLeg => sided(right, &["LeftKnee"], &["RightKnee"]),
                RightFoot | LeftFoot => sided(right, &["LeftAnkle"], &["RightAnkle"]),
            },
            Preset::Cmu => match segment {
                Pelvis => names(&["Hips"]),
                T8 => names(&["Spine2", "Spine1", "Spine"]),
                Head => names(&["Head"]),
                RightShoulder | LeftShoulder => sided(right, &["LeftShoulder"], &["RightShoulder"]),
                RightUpperArm | LeftUpperArm => sided(right, &["LeftArm"], &["RightArm"]),
                RightForeArm | LeftForeArm => sided(right, &["LeftForeArm"], &["RightForeArm"]),
                RightHand | LeftHand => sided(right, &["LeftHand"], &["RightHand"]),
                RightUpperLeg | LeftUpperLeg => sided(right, &["LeftUpLeg"], &["RightUpLeg"]),
                RightLowerLeg | LeftLowerLeg => sided(right, &["LeftLeg"], &["RightLeg"]),
                RightFoot | LeftFoot => sided(right, &["LeftFoot"], &["RightFoot"]),
            },
            Preset::Rigify => match segment {
                Pelvis => names(&["pelvis", "spine", "hips"]),
                T8 => names(&["spine.003", "spine.002", "chest", "spine.001"]),
                Head => names(&["head", "spine.006", "face"]),
                RightShoulder | LeftShoulder => sided(right, &["shoulder.L"], &["shoulder.R"]),
                RightUpperArm | LeftUpperArm => sided(right, &["upper_arm.L"], &["upper_arm.R"]),
                RightForeArm | LeftForeArm => sided(right, &["forearm.L"], &["forearm.R"]),
                RightHand | LeftHand => sided(right, &["hand.L"], &["hand.R"]),
                RightUpperLeg | LeftUpperLeg => sided(right, &["thigh.L"], &["thigh.R"]),
                RightLowerLeg | LeftLowerLeg => sided(right, &["shin.L"], &["shin.R"]),
                RightFoot | LeftFoot => sided(right, &["foot.L"], &["foot.R"]),
            },
        }
    }

    /// The joint (index into `names`) for each segment, where one of its candidates is present.
    pub fn map(&self, names: &[String]) -> PerSegment<Option<usize>> {
        let keys: Vec<String> = names.iter().map(|n| normalise(n)).collect();
        Segment::EVERY.map(|s| {
            self.candidates(s).iter().find_map(|c| {
                let c = normalise(c);
                keys.iter().position(|k| *k == c)
            })
        })
    }

    /// The built-in preset that maps the most segments of `names` (the first on a tie).
    pub fn detect(names: &[String]) -> Preset {
        let mut best = (0, Preset::Mocapbank);
        for p in Self::BUILT_IN {
            let n = p.map(names).iter().flatten().count();
            if n > best.0 {
                best = (n, p);
            }
        }
        best.1
    }
}

/// A joint name without case and without a namespace or rig prefix.
pub fn normalise(name: &str) -> String {
    let base = name.rsplit(':').next().unwrap_or(name);
    let base = ["DEF-", "ORG-", "MCH-"]
        .iter()
        .find_map(|p| base.strip_prefix(p))
        .unwrap_or(base);
    base.to_ascii_lowercase()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn presets_are_detected_from_the_names() {
        let mixamo = names(&[
            "mixamorig:Hips",
            "mixamorig:Spine",
            "mixamorig:Spine1",
            "mixamorig:Spine2",
            "mixamorig:Neck",
            "mixamorig:Head",
            "mixamorig:LeftShoulder",
            "mixamorig:LeftArm",
            "mixamorig:LeftForeArm",
            "mixamorig:LeftHand",
            "mixamorig:RightShoulder",
            "mixamorig:RightArm",
            "mixamorig:RightForeArm",
            "mixamorig:RightHand",
            "mixamorig:LeftUpLeg",
            "mixamorig:LeftLeg",
            "mixamorig:LeftFoot",
            "mixamorig:RightUpLeg",
            "mixamorig:RightLeg",
            "mixamorig:RightFoot",
        ]);
        assert_eq!(Preset::detect(&mixamo), Preset::Cmu);
        let m = Preset::Cmu.map(&mixamo);
        assert_eq!(m[Segment::T8.index()], Some(3));
        assert_eq!(m[Segment::LeftUpperArm.index()], Some(7));
        let rigify = names(&[
            "DEF-spine",
            "DEF-spine.001",
            "DEF-spine.003",
            "DEF-head",
            "DEF-shoulder.L",
            "DEF-upper_arm.L",
            "DEF-forearm.L",
            "DEF-hand.L",
            "DEF-thigh.L",
            "DEF-shin.L",
            "DEF-foot.L",
        ]);
        assert_eq!(Preset::detect(&rigify), Preset::Rigify);
        assert_eq!(Preset::Rigify.map(&rigify)[Segment::T8.index()], Some(2));
    }

    #[test]
    fn a_map_file_names_its_segments_and_refuses_unknown_ones() {
        let p = Preset::from_map_str("pelvis = \"root\"\nleft_upper_arm = \"arm_l\"", "m").unwrap();
        let m = p.map(&names(&["root", "arm_l"]));
        assert_eq!(m[Segment::Pelvis.index()], Some(0));
        assert_eq!(m[Segment::LeftUpperArm.index()], Some(1));
        let e = Preset::from_map_str("left_elbow_thing = \"x\"", "m.toml").unwrap_err();
        assert!(e.to_string().contains("m.toml"), "{e}");
    }
}
