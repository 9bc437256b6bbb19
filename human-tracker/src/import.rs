//! BVH to a suit recording: the 17 segments mapped to the skeleton's joints by a preset (or a
//! map file), the units found from the skeleton's height (or given), the file's up axis turned
//! to the suit's z, and each segment's orientation and position per frame: what a calibrated
//! suit reports, with the file's rest pose as the calibration pose. Segments the source lacks
//! follow their parent segment; a source without a pelvis or a whole limb fails, naming the
//! joints it has and the segments it could not map.

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::body::{BodyError, BodyModel, Segment, SEGMENTS};
use crate::bvh::{Bvh, BvhError};
use crate::imu::{field, synthesize, SensorNoise};
use crate::preset::Preset;
use crate::recording::{SuitFrame, SuitRecording};

/// The length unit of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    /// From the rest skeleton's height: 0.5-2.5 is metres, 50-250 centimetres, 500-2500 mm.
    Auto,
    Metres,
    Centimetres,
    Millimetres,
    Inches,
}

impl Units {
    fn scale(self) -> Option<f64> {
        match self {
            Units::Auto => None,
            Units::Metres => Some(1.0),
            Units::Centimetres => Some(0.01),
            Units::Millimetres => Some(0.001),
            Units::Inches => Some(0.0254),
        }
    }
}

/// The file's up axis. Y-up files are taken to face +z (the usual BVH convention: x is then
/// the person's left), Z-up files to face +x (y left); a placement's yaw turns the person
/// anyway.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Up {
    Y,
    Z,
}

impl Up {
    /// The rotation from the file's axes to the suit's (x forward, y left, z up).
    fn to_suit(self) -> Rotation3<f64> {
        match self {
            // suit (x, y, z) = file (z, x, y)
            Up::Y => Rotation3::from_matrix_unchecked(Matrix3::new(
                0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            )),
            Up::Z => Rotation3::identity(),
        }
    }
}

/// How to read a file.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The naming scheme; `None` detects it from the names.
    pub preset: Option<Preset>,
    pub units: Units,
    pub up: Up,
    /// Noise and bias of the synthetic raw channels (default none: the ideal sensors).
    pub noise: SensorNoise,
    /// Inclination of the magnetic field below the horizontal (rad; default 60 degrees).
    pub inclination: f64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            preset: None,
            units: Units::Auto,
            up: Up::Y,
            noise: SensorNoise::none(),
            inclination: 60f64.to_radians(),
        }
    }
}

/// What an import found, for its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    pub preset: &'static str,
    /// Metres per file unit.
    pub scale: f64,
    /// The rest skeleton's height (m).
    pub height_m: f64,
    /// Each measured segment and the joint it came from.
    pub mapped: Vec<(Segment, String)>,
    /// Segments the source lacked (they follow their parent).
    pub derived: Vec<Segment>,
}

/// Why a file could not be imported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    Bvh(#[from] BvhError),
    #[error("{source_name}: the rest skeleton is {height} file units tall, which is no person in metres, centimetres or millimetres; say the unit (--units)")]
    Units { source_name: String, height: f64 },
    #[error("{source_name}: no joint for {missing:?} with the {preset} names; the file has joints {found:?} (choose --preset, or map them with --map)")]
    Unmapped {
        source_name: String,
        preset: &'static str,
        missing: Vec<Segment>,
        found: Vec<String>,
    },
    #[error("{source_name}: {source}")]
    Body {
        source_name: String,
        source: BodyError,
    },
}

/// Segments without which no body can be made: the pelvis and every limb's two long bones.
const REQUIRED: [Segment; 9] = [
    Segment::Pelvis,
    Segment::RightUpperArm,
    Segment::RightForeArm,
    Segment::LeftUpperArm,
    Segment::LeftForeArm,
    Segment::RightUpperLeg,
    Segment::RightLowerLeg,
    Segment::LeftUpperLeg,
    Segment::LeftLowerLeg,
];

/// Imports `bvh` (named `source_name` in errors and in the recording).
pub fn import_bvh(
    bvh: &Bvh,
    source_name: &str,
    options: &ImportOptions,
) -> Result<(SuitRecording, ImportSummary), ImportError> {
    let names: Vec<String> = bvh.joints.iter().map(|j| j.name.clone()).collect();
    let preset = options
        .preset
        .clone()
        .unwrap_or_else(|| Preset::detect(&names));
    let map = preset.map(&names);
    let missing: Vec<Segment> = REQUIRED
        .iter()
        .copied()
        .filter(|s| map[s.index()].is_none())
        .collect();
    if !missing.is_empty() {
        return Err(ImportError::Unmapped {
            source_name: source_name.into(),
            preset: preset.name(),
            missing,
            found: names,
        });
    }
    let to_suit = options.up.to_suit();
    let rest = bvh.rest_points();
    let up = |p: &Vector3<f64>| (to_suit * p).z;
    let (lo, hi) = rest.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(up(p)), hi.max(up(p)))
    });
    let span = hi - lo;
    let scale = match options.units.scale() {
        Some(s) => s,
        None if (0.5..=2.5).contains(&span) => 1.0,
        None if (50.0..=250.0).contains(&span) => 0.01,
        None if (500.0..=2500.0).contains(&span) => 0.001,
        None => {
            return Err(ImportError::Units {
                source_name: source_name.into(),
                height: span,
            })
        }
    };
    let height = span * scale;
    let body_err = |source| ImportError::Body {
        source_name: source_name.into(),
        source,
    };
    let table = BodyModel::from_height(height).map_err(body_err)?;
    let to_m = |p: Vector3<f64>| to_suit * p * scale;
    // the joints' origins with every channel zero
    let rest_origins = bvh.rest_origins();
    let joint_rest = |j: usize| to_m(rest_origins[j]);
    let body = skeleton_body(bvh, &map, &table, &joint_rest, &to_m, height).map_err(body_err)?;

    let conj = UnitQuaternion::from_rotation_matrix(&to_suit);
    let mut poses = vec![Isometry3::identity(); bvh.joints.len()];
    let mut frames = Vec::with_capacity(bvh.frames());
    for f in 0..bvh.frames() {
        bvh.poses_into(f, &mut poses);
        let mut orientations = [UnitQuaternion::identity(); 17];
        let mut positions = [Vector3::zeros(); 17];
        for s in SEGMENTS {
            let i = s.index();
            match (map[i], s.parent()) {
                (Some(j), _) => {
                    orientations[i] = conj * poses[j].rotation * conj.inverse();
                    positions[i] = to_m(poses[j].translation.vector);
                }
                (None, Some(p)) => {
                    let pi = p.index();
                    orientations[i] = orientations[pi];
                    positions[i] =
                        positions[pi] + orientations[pi] * body.segments[i].origin_in_parent;
                }
                (None, None) => unreachable!("the pelvis is required"),
            }
        }
        frames.push(SuitFrame {
            time_s: f as f64 * bvh.frame_time,
            orientations,
            positions,
        });
    }
    let derived: Vec<Segment> = SEGMENTS
        .iter()
        .copied()
        .filter(|s| map[s.index()].is_none())
        .collect();
    let summary = ImportSummary {
        preset: preset.name(),
        scale,
        height_m: height,
        mapped: SEGMENTS
            .iter()
            .filter_map(|s| map[s.index()].map(|j| (*s, bvh.joints[j].name.clone())))
            .collect(),
        derived: derived.clone(),
    };
    let raw = synthesize(&body, &frames, &field(options.inclination), &options.noise);
    let recording = SuitRecording {
        rate_hz: 1.0 / bvh.frame_time,
        body,
        frames,
        derived,
        raw: Some(raw),
        source: format!("{source_name} (BVH)"),
    };
    Ok((recording, summary))
}

/// The body's geometry from the skeleton's rest pose: segment origins at their joints,
/// capsules to the next segment's joint (or the End Site), radii from the height's table.
fn skeleton_body(
    bvh: &Bvh,
    map: &[Option<usize>; 17],
    table: &BodyModel,
    joint_rest: &dyn Fn(usize) -> Vector3<f64>,
    to_m: &dyn Fn(Vector3<f64>) -> Vector3<f64>,
    height: f64,
) -> Result<BodyModel, BodyError> {
    // rest origins in the suit frame; derived segments sit at their parent's far end
    let mut origin = [Vector3::zeros(); 17];
    let mut segments = table.segments;
    for s in SEGMENTS {
        let i = s.index();
        let end = |j: usize| -> Option<Vector3<f64>> {
            let joint = &bvh.joints[j];
            if let Some(e) = joint.end_site {
                return Some(joint_rest(j) + to_m(Vector3::from(e)));
            }
            let child = bvh.joints.iter().position(|c| c.parent == Some(j))?;
            Some(joint_rest(child))
        };
        origin[i] = match (map[i], s.parent()) {
            (Some(j), _) => joint_rest(j),
            (None, Some(p)) => origin[p.index()] + segments[p.index()].b,
            (None, None) => unreachable!("the pelvis is required"),
        };
        let g = &mut segments[i];
        g.origin_in_parent = match s.parent() {
            Some(p) => origin[i] - origin[p.index()],
            None => origin[i],
        };
        let far = s
            .distal()
            .and_then(|d| map[d.index()].map(joint_rest))
            .or_else(|| map[i].and_then(end));
        if s == Segment::Pelvis {
            // across the hip joints
            let hip = |s: Segment| map[s.index()].map(joint_rest);
            if let (Some(r), Some(l)) = (hip(Segment::RightUpperLeg), hip(Segment::LeftUpperLeg)) {
                g.a = r - origin[i];
                g.b = l - origin[i];
            }
        } else if let Some(far) = far {
            g.a = Vector3::zeros();
            g.b = far - origin[i];
        }
        // otherwise the table's capsule (a derived hand, foot or head keeps its table shape)
    }
    BodyModel::from_segments(height, segments)
}
