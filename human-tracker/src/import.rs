//! BVH to a suit recording: the 17 segments mapped to the skeleton's joints by a preset (or a
//! map file), the stature and the units found from the bone lengths along the body's chains
//! (whatever the rest pose: a standing T-pose, bones along their joints' x axes, anything),
//! each joint's position channels read as replacing or adding to its offset as the file
//! shows, the file's up axis turned to the suit's z, and each segment's orientation and
//! position per frame: what a calibrated suit reports, with the file's rest pose as the
//! calibration pose. The floor is found from the feet and put at z = 0, and the start noted
//! ([`crate::register`]). Segments the source lacks follow their parent segment; a source
//! without a pelvis or a whole limb fails, naming the joints it has and the segments it could
//! not map.

use crate::body::PerSegment;
use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::body::{BodyError, BodyModel, Segment};
use crate::bvh::{Bvh, BvhError, PositionChannels};
use crate::imu::{field, synthesize, SensorNoise};
use crate::preset::Preset;
use crate::recording::{SuitFrame, SuitRecording};
use crate::register::{register, Floor, Origin, Registration};

/// The length unit of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    /// The first of metres, centimetres, millimetres and inches in which the stature from the
    /// bone lengths is a person's (1.0 to 2.4 m).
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
    /// The person's stature (m) in place of the one from the bone lengths.
    pub height: Option<f64>,
    /// Where the floor is (default: found from the feet).
    pub floor: Floor,
    /// Where the person starts (default: the first frame's pelvis over the placement).
    pub origin: Origin,
}

impl ImportOptions {
    /// The defaults, as a constant (for `..ImportOptions::DEFAULT` in constants).
    pub const DEFAULT: ImportOptions = ImportOptions {
        preset: None,
        units: Units::Auto,
        up: Up::Y,
        noise: SensorNoise::NONE,
        inclination: 60.0 * (std::f64::consts::PI / 180.0),
        height: None,
        floor: Floor::Auto,
        origin: Origin::Start,
    };
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What an import found, for its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    pub preset: &'static str,
    /// Metres per file unit.
    pub scale: f64,
    /// The person's stature (m): from the bone lengths, or as given.
    pub height_m: f64,
    /// The stature the bone lengths give (m), whether or not it was used.
    pub chain_height_m: f64,
    /// How each joint with position channels was read, and why.
    pub positions: Vec<(String, PositionChannels, &'static str)>,
    /// How the suit frame was registered: the floor's shift, the start's offset.
    pub registration: Registration,
    /// Each measured segment and the joint it came from.
    pub mapped: Vec<(Segment, String)>,
    /// Segments the source lacked (they follow their parent).
    pub derived: Vec<Segment>,
}

/// Why a file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    Bvh(#[from] BvhError),
    #[error("{source_name}: the bone lengths along the legs, spine and head make a person {height} file units tall, which is no person in metres, centimetres, millimetres or inches; say the unit (--units) or the stature (--height)")]
    Units { source_name: String, height: f64 },
    #[error("{source_name}: no joint for {missing:?} with the {preset} names; the file has joints {found:?} (choose --preset, or map them with --map)")]
    Unmapped {
        source_name: String,
        preset: &'static str,
        missing: Vec<Segment>,
        found: Vec<String>,
    },
    #[error("{source_name}")]
    Body {
        source_name: String,
        #[source]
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
    let positions = position_conventions(bvh, &(to_suit.inverse() * Vector3::z()));
    let chain = chain_stature(bvh, &map, &positions);
    let scale = match options.units.scale() {
        Some(s) => s,
        None => [1.0, 0.01, 0.001, 0.0254]
            .into_iter()
            .find(|s| (1.0..=2.4).contains(&(chain * s)))
            .ok_or_else(|| ImportError::Units {
                source_name: source_name.into(),
                height: chain,
            })?,
    };
    let height = options.height.unwrap_or(chain * scale);
    let body_err = |source| ImportError::Body {
        source_name: source_name.into(),
        source,
    };
    let table = BodyModel::from_height(height).map_err(body_err)?;
    let to_m = |p: Vector3<f64>| to_suit * p * scale;
    let conventions: Vec<PositionChannels> = positions.iter().map(|(_, c, _)| *c).collect();
    // the joints' origins with every rotation zero: a child whose position channels replace
    // its offset stands where its first frame puts it
    let rest_origins = rest_origins(bvh, &conventions);
    let joint_rest = |j: usize| to_m(rest_origins[j]);
    let body = skeleton_body(bvh, &map, &table, &joint_rest, &to_m, height).map_err(body_err)?;

    let conj = UnitQuaternion::from_rotation_matrix(&to_suit);
    let mut poses = vec![Isometry3::identity(); bvh.joints.len()];
    let mut frames = Vec::with_capacity(bvh.frames());
    for f in 0..bvh.frames() {
        bvh.poses_with(f, &conventions, &mut poses);
        let mut orientations = [UnitQuaternion::identity(); Segment::COUNT];
        let mut positions = [Vector3::zeros(); Segment::COUNT];
        for s in Segment::EVERY {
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
    let derived: Vec<Segment> = Segment::EVERY
        .iter()
        .copied()
        .filter(|s| map[s.index()].is_none())
        .collect();
    let raw = synthesize(&body, &frames, &field(options.inclination), &options.noise);
    let mut recording = SuitRecording {
        rate_hz: 1.0 / bvh.frame_time,
        body,
        frames,
        derived: derived.clone(),
        raw: Some(raw),
        source: format!("{source_name} (BVH)"),
        registration: Registration::default(),
    };
    let registration = register(&mut recording, options.floor, options.origin);
    let summary = ImportSummary {
        preset: preset.name(),
        scale,
        height_m: height,
        chain_height_m: chain * scale,
        positions: positions
            .into_iter()
            .filter(|(j, _, _)| bvh.joints[*j].has_positions())
            .map(|(j, c, why)| (bvh.joints[j].name.clone(), c, why))
            .collect(),
        registration,
        mapped: Segment::EVERY
            .iter()
            .filter_map(|s| map[s.index()].map(|j| (*s, bvh.joints[j].name.clone())))
            .collect(),
        derived,
    };
    Ok((recording, summary))
}

/// Every joint's origin with the rotations zero (file frame): offsets, or a child's first-frame
/// positions where they replace its offset.
fn rest_origins(bvh: &Bvh, conventions: &[PositionChannels]) -> Vec<Vector3<f64>> {
    let mut origins: Vec<Vector3<f64>> = Vec::with_capacity(bvh.joints.len());
    for (j, joint) in bvh.joints.iter().enumerate() {
        let own = match joint.parent {
            Some(_)
                if joint.has_positions()
                    && bvh.frames() > 0
                    && conventions[j] == PositionChannels::ReplaceOffset =>
            {
                joint.positions_in(bvh.frame(0))
            }
            _ => Vector3::from(joint.offset),
        };
        let base = joint.parent.map_or(Vector3::zeros(), |p| origins[p]);
        origins.push(base + own);
    }
    origins
}

/// Within this fraction of the offset's length, position channels equal the offset.
const SAME_AS_OFFSET: f64 = 1e-3;

/// How each joint's position channels read (joint index, convention, why), for every joint
/// (those without position channels: replace, immaterial). A joint whose first-frame
/// positions equal its OFFSET replaces it (the exporter wrote the translation whole); a root
/// whose OFFSET stands up (`up`, file axes) while its channels' height stays small beside it
/// adds to it (the exporter wrote motion around the rest height, as Blender does); a child
/// joint otherwise takes the reading that keeps its bone nearer the OFFSET's length.
fn position_conventions(
    bvh: &Bvh,
    up: &Vector3<f64>,
) -> Vec<(usize, PositionChannels, &'static str)> {
    let frames = bvh.frames();
    bvh.joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let o = Vector3::from(joint.offset);
            let l = o.norm();
            let (conv, why) = if !joint.has_positions() || frames == 0 {
                (PositionChannels::ReplaceOffset, "no position channels")
            } else if l < 1e-9 {
                (
                    PositionChannels::ReplaceOffset,
                    "a zero offset: both readings agree",
                )
            } else if (joint.positions_in(bvh.frame(0)) - o).norm() <= SAME_AS_OFFSET * l {
                (
                    PositionChannels::ReplaceOffset,
                    "its first frame's positions equal its offset",
                )
            } else {
                // every tenth frame is plenty to see which reading keeps the bone
                let picks: Vec<Vector3<f64>> = (0..frames)
                    .step_by((frames / 64).max(1))
                    .map(|f| joint.positions_in(bvh.frame(f)))
                    .collect();
                let med = |v: Vec<f64>| {
                    let mut v = v;
                    v.sort_by(f64::total_cmp);
                    v[v.len() / 2]
                };
                let replace = med(picks.iter().map(|p| p.norm()).collect());
                let add = med(picks.iter().map(|p| (o + p).norm()).collect());
                if joint.parent.is_none() {
                    let rest_height = o.dot(up);
                    let height = med(picks.iter().map(|p| p.dot(up)).collect());
                    if rest_height.abs() > 0.5 * l && height.abs() < 0.5 * rest_height.abs() {
                        (
                            PositionChannels::AddToOffset,
                            "its offset holds the rest height, its channels the motion around it",
                        )
                    } else {
                        (
                            PositionChannels::ReplaceOffset,
                            "its channels hold its height, not motion around its offset",
                        )
                    }
                } else if (add - l).abs() < (replace - l).abs() {
                    (
                        PositionChannels::AddToOffset,
                        "added to its offset, its bone keeps its length",
                    )
                } else {
                    (
                        PositionChannels::ReplaceOffset,
                        "in place of its offset, its bone keeps its length",
                    )
                }
            };
            (j, conv, why)
        })
        .collect()
}

/// The ankle's height as a fraction of stature (Drillis and Contini, as tabulated by Winter,
/// section 4.1): what stands below the shank.
const ANKLE_HEIGHT: f64 = 0.039;

/// Thigh plus shank as a fraction of stature (Drillis and Contini: 0.245 + 0.246).
const LEG: f64 = 0.491;

/// The stature in file units from the bone lengths along the chains, independent of the rest
/// pose: the legs (hip to knee to ankle, both sides averaged), the spine from the pelvis to
/// the head and the head to its top, and the ankle's height below; from the legs alone by
/// their tabulated fraction when the skeleton has no head.
fn chain_stature(
    bvh: &Bvh,
    map: &PerSegment<Option<usize>>,
    positions: &[(usize, PositionChannels, &'static str)],
) -> f64 {
    // each joint's bone: its translation in its parent, as its channels read at frame 0
    let bone = |j: usize| -> f64 {
        let joint = &bvh.joints[j];
        if !joint.has_positions() || bvh.frames() == 0 {
            return Vector3::from(joint.offset).norm();
        }
        let p = joint.positions_in(bvh.frame(0));
        match positions[j].1 {
            PositionChannels::ReplaceOffset => p.norm(),
            PositionChannels::AddToOffset => (Vector3::from(joint.offset) + p).norm(),
        }
    };
    // from joint `from` down to its descendant `to` along the hierarchy
    let path = |from: usize, to: usize| -> Option<f64> {
        let mut len = 0.0;
        let mut j = to;
        while j != from {
            len += bone(j);
            j = bvh.joints[j].parent?;
        }
        Some(len)
    };
    // a chain's end past its last joint: its End Site, else its first child
    let tip = |j: usize| -> f64 {
        if let Some(e) = bvh.joints[j].end_site {
            return Vector3::from(e).norm();
        }
        bvh.joints
            .iter()
            .position(|c| c.parent == Some(j))
            .map_or(0.0, bone)
    };
    let seg = |s: Segment| map[s.index()];
    let leg = |upper: Segment, lower: Segment, foot: Segment| -> Option<f64> {
        let (u, l) = (seg(upper)?, seg(lower)?);
        let shank = match seg(foot) {
            Some(f) => path(l, f)?,
            None => tip(l),
        };
        Some(path(u, l)? + shank)
    };
    let legs: Vec<f64> = [
        leg(
            Segment::LeftUpperLeg,
            Segment::LeftLowerLeg,
            Segment::LeftFoot,
        ),
        leg(
            Segment::RightUpperLeg,
            Segment::RightLowerLeg,
            Segment::RightFoot,
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    let leg = legs.iter().sum::<f64>() / legs.len().max(1) as f64;
    let trunk = seg(Segment::Pelvis)
        .zip(seg(Segment::Head))
        .and_then(|(p, h)| Some(path(p, h)? + tip(h)));
    match trunk {
        Some(trunk) => (leg + trunk) / (1.0 - ANKLE_HEIGHT),
        None => leg / LEG,
    }
}

/// The body's geometry from the skeleton's rest pose: segment origins at their joints,
/// capsules to the next segment's joint (or the End Site), radii from the height's table.
fn skeleton_body(
    bvh: &Bvh,
    map: &PerSegment<Option<usize>>,
    table: &BodyModel,
    joint_rest: &dyn Fn(usize) -> Vector3<f64>,
    to_m: &dyn Fn(Vector3<f64>) -> Vector3<f64>,
    height: f64,
) -> Result<BodyModel, BodyError> {
    // rest origins in the suit frame; derived segments sit at their parent's far end
    let mut origin = [Vector3::zeros(); Segment::COUNT];
    let mut segments = table.segments;
    for s in Segment::EVERY {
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
