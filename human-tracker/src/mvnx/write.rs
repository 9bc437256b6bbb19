//! Writing MVNX 4 from a suit recording (see the parent module for the layout).

use crate::body::PerSegment;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};

use super::{MvnxError, MVN_SEGMENTS};
use crate::body::{BodyModel, Segment};
use crate::imu::{ImuSample, GRAVITY};
use crate::recording::{SuitFrame, SuitRecording};

/// MVN's 22 joints: label, parent segment and point, child segment and point.
const MVN_JOINTS: [(&str, &str, &str); 22] = [
    ("jL5S1", "Pelvis", "L5"),
    ("jL4L3", "L5", "L3"),
    ("jL1T12", "L3", "T12"),
    ("jT9T8", "T12", "T8"),
    ("jT1C7", "T8", "Neck"),
    ("jC1Head", "Neck", "Head"),
    ("jRightT4Shoulder", "T8", "RightShoulder"),
    ("jRightShoulder", "RightShoulder", "RightUpperArm"),
    ("jRightElbow", "RightUpperArm", "RightForeArm"),
    ("jRightWrist", "RightForeArm", "RightHand"),
    ("jLeftT4Shoulder", "T8", "LeftShoulder"),
    ("jLeftShoulder", "LeftShoulder", "LeftUpperArm"),
    ("jLeftElbow", "LeftUpperArm", "LeftForeArm"),
    ("jLeftWrist", "LeftForeArm", "LeftHand"),
    ("jRightHip", "Pelvis", "RightUpperLeg"),
    ("jRightKnee", "RightUpperLeg", "RightLowerLeg"),
    ("jRightAnkle", "RightLowerLeg", "RightFoot"),
    ("jRightBallFoot", "RightFoot", "RightToe"),
    ("jLeftHip", "Pelvis", "LeftUpperLeg"),
    ("jLeftKnee", "LeftUpperLeg", "LeftLowerLeg"),
    ("jLeftAnkle", "LeftLowerLeg", "LeftFoot"),
    ("jLeftBallFoot", "LeftFoot", "LeftToe"),
];

/// Writes `rec` as MVNX 4 text: the 23 segments (the six without a sensor, L5, L3, T12, Neck
/// and the toes, placed along their neighbours), the identity frame from the body model, and
/// per frame the lists MVN writes up to `sensorOrientation` (velocities and accelerations by
/// central differences, angular accelerations zero; foot contacts estimated from the feet's
/// height and speed; the sensor lists where the recording has raw channels). Times are whole
/// milliseconds, as MVNX writes them.
pub fn write_string(rec: &SuitRecording) -> String {
    let mut x = String::with_capacity(4096 + rec.frames.len() * 4096);
    write_header(&mut x, rec);
    write_model(&mut x);
    write_calibration(&mut x, &rec.body);
    let poses: Vec<Pose23> = rec
        .frames
        .iter()
        .map(|f| all_segments(f, &rec.body))
        .collect();
    for k in 0..rec.frames.len() {
        write_frame(&mut x, rec, &poses, k);
    }
    x.push_str("</frames>\n</subject>\n<securityCode code=\"\"/>\n</mvnx>\n");
    x
}

/// The 23 MVN segments' orientations and positions of one frame, in [`MVN_SEGMENTS`] order.
type Pose23 = (Vec<UnitQuaternion<f64>>, Vec<Vector3<f64>>);

/// The XML declaration, the writer's version, and the opening `<subject>` with the rate.
fn write_header(x: &mut String, rec: &SuitRecording) {
    let _ = writeln!(
        x,
        r#"<?xml version="1.0" encoding="UTF-8" standalone="yes"?>"#
    );
    let _ = writeln!(x, r#"<mvnx version="4">"#);
    let _ = writeln!(
        x,
        r#"<mvn version="2022.0.0" build="twin human-tracker {}"/>"#,
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(x, "<comment>{}</comment>", escape(&rec.source));
    let _ = writeln!(
        x,
        r##"<subject label="{}" torsoColor="#ea6852" frameRate="{}" segmentCount="23" recDate="" originalFilename="{}" configuration="FullBody" userScenario="noLevel" processingQuality="HD">"##,
        escape(&rec.source),
        rec.rate_hz,
        escape(&rec.source)
    );
}

/// The subject's model, the same for every recording: its 23 segments, 17 sensors and 22
/// joints, then the opening `<frames>`.
fn write_model(x: &mut String) {
    x.push_str("<comment></comment>\n<segments>\n");
    for (i, label) in MVN_SEGMENTS.iter().enumerate() {
        let _ = writeln!(
            x,
            r#"<segment label="{label}" id="{}"><points><point label="pOrigin"><pos_b>0 0 0</pos_b></point></points></segment>"#,
            i + 1
        );
    }
    x.push_str("</segments>\n<sensors>\n");
    for s in Segment::EVERY {
        let _ = writeln!(x, r#"<sensor label="{}"/>"#, s.mvn_name());
    }
    x.push_str("</sensors>\n<joints>\n");
    for (label, a, b) in MVN_JOINTS {
        let _ = writeln!(
            x,
            "<joint label=\"{label}\"><connector1>{a}/{label}</connector1><connector2>{b}/{label}</connector2></joint>"
        );
    }
    x.push_str("</joints>\n<ergonomicJointAngles></ergonomicJointAngles>\n<footContactDefinition></footContactDefinition>\n");
    x.push_str("<frames segmentCount=\"23\" sensorCount=\"17\" jointCount=\"22\">\n");
}

/// The calibration frames (identity, tpose, tpose-isb), each the body model's identity pose.
fn write_calibration(x: &mut String, body: &BodyModel) {
    let rest = SuitFrame::from_orientations(
        body,
        0.0,
        body.rest_root(),
        [UnitQuaternion::identity(); Segment::COUNT],
    );
    let (rq, rp) = all_segments(&rest, body);
    for kind in ["identity", "tpose", "tpose-isb"] {
        let _ = write!(x, r#"<frame time="0" type="{kind}">"#);
        list(x, "orientation", rq.iter().flat_map(quat));
        list(x, "position", vectors(&rp));
        x.push_str("</frame>\n");
    }
}

/// Frame `k` of `rec` as a normal frame: its pose, rates and foot contacts, and its sensor
/// lists where the recording has raw channels.
fn write_frame(x: &mut String, rec: &SuitRecording, poses: &[Pose23], k: usize) {
    let f = &rec.frames[k];
    let (q, p) = &poses[k];
    let raw = rec.raw.as_ref().and_then(|r| r.get(k));
    let m = motion(rec, poses, k);
    let ms = (f.time_s * 1000.0).round() as i64;
    let _ = write!(
        x,
        r#"<frame time="{ms}" index="{k}" tc="{}" ms="{ms}" type="normal">"#,
        timecode(f.time_s, rec.rate_hz)
    );
    list(x, "orientation", q.iter().flat_map(quat));
    list(x, "position", vectors(p));
    list(x, "velocity", vectors(&m.vel));
    list(x, "acceleration", vectors(&m.acc));
    list(x, "angularVelocity", vectors(&m.omega));
    list(x, "angularAcceleration", (0..69).map(|_| 0.0));
    list(x, "footContacts", foot_contacts(f, &m.vel).into_iter());
    if let Some(raw) = raw {
        write_sensors(x, f, raw);
    }
    x.push_str("</frame>\n");
}

/// The 23 segments' rates in a frame (global frame).
struct Motion {
    vel: Vec<Vector3<f64>>,
    acc: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
}

/// Frame `k`'s velocities and accelerations by central differences (one-sided at the ends,
/// accelerations zero for fewer than three frames), and its angular rates: the measured ones
/// where the recording has raw channels (exact round trip), else by central differences.
fn motion(rec: &SuitRecording, poses: &[Pose23], k: usize) -> Motion {
    let n = poses.len();
    let dt = 1.0 / rec.rate_hz;
    let at = |k: isize| &poses[k.clamp(0, n as isize - 1) as usize];
    let f = &rec.frames[k];
    let k_i = k as isize;
    let (_, p) = &poses[k];
    let (qa, pa) = at(k_i - 1);
    let (qb, pb) = at(k_i + 1);
    let span = if k == 0 || k + 1 == n { dt } else { 2.0 * dt };
    let vel: Vec<Vector3<f64>> = (0..23).map(|i| (pb[i] - pa[i]) / span).collect();
    let acc: Vec<Vector3<f64>> = (0..23)
        .map(|i| {
            if n < 3 {
                Vector3::zeros()
            } else {
                (pb[i] - 2.0 * p[i] + pa[i]) / (dt * dt)
            }
        })
        .collect();
    let raw = rec.raw.as_ref().and_then(|r| r.get(k));
    let omega: Vec<Vector3<f64>> = (0..23)
        .map(|i| {
            let measured = Segment::EVERY
                .iter()
                .position(|s| s.mvn_name() == MVN_SEGMENTS[i])
                .and_then(|s| raw.map(|r| f.orientations[s] * r[s].gyro));
            measured.unwrap_or_else(|| {
                twin_model::rotation_log(&(qb[i] * qa[i].inverse()).to_rotation_matrix()) / span
            })
        })
        .collect();
    Motion { vel, acc, omega }
}

/// A frame's sensor lists from its raw channels: free acceleration (global frame, gravity
/// removed), the field as measured, and each sensor's orientation (its segment's).
fn write_sensors(x: &mut String, f: &SuitFrame, raw: &PerSegment<ImuSample>) {
    let seg = |s: usize| f.orientations[s];
    list(
        x,
        "sensorFreeAcceleration",
        (0..Segment::COUNT).flat_map(|s| {
            let a = seg(s) * raw[s].acc - Vector3::new(0.0, 0.0, GRAVITY);
            [a.x, a.y, a.z]
        }),
    );
    list(
        x,
        "sensorMagneticField",
        (0..Segment::COUNT).flat_map(|s| [raw[s].mag.x, raw[s].mag.y, raw[s].mag.z]),
    );
    list(
        x,
        "sensorOrientation",
        (0..Segment::COUNT).flat_map(|s| quat(&seg(s))),
    );
}

/// Writes `rec` as an MVNX file.
pub fn write_file(rec: &SuitRecording, path: impl AsRef<Path>) -> Result<(), MvnxError> {
    let path = path.as_ref();
    std::fs::write(path, write_string(rec)).map_err(|source| MvnxError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The vectors' components one after the other.
fn vectors(v: &[Vector3<f64>]) -> impl Iterator<Item = f64> + '_ {
    v.iter().flat_map(|v| v.iter().copied())
}

fn list(x: &mut String, tag: &str, values: impl Iterator<Item = f64>) {
    let _ = write!(x, "<{tag}>");
    for (i, v) in values.enumerate() {
        if i > 0 {
            x.push(' ');
        }
        let _ = write!(x, "{v}");
    }
    let _ = write!(x, "</{tag}>");
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn timecode(t: f64, rate: f64) -> String {
    let whole = t.max(0.0).floor() as u64;
    let frame = ((t - whole as f64) * rate).round() as u64;
    format!(
        "{:02}:{:02}:{:02}:{:02}",
        whole / 3600,
        (whole / 60) % 60,
        whole % 60,
        frame
    )
}

/// The 23 MVN segments of a frame: the 17 measured, the spine's L5, L3, T12 along pelvis to
/// T8, the neck between T8 and head, the toes at the foot capsule's far end.
fn all_segments(f: &SuitFrame, body: &BodyModel) -> (Vec<UnitQuaternion<f64>>, Vec<Vector3<f64>>) {
    use Segment::*;
    let (q, p) = (&f.orientations, &f.positions);
    let mut oq = Vec::with_capacity(23);
    let mut op = Vec::with_capacity(23);
    let lerp = |a: Segment, b: Segment, t: f64| p[a.index()] * (1.0 - t) + p[b.index()] * t;
    let toe = |s: Segment| p[s.index()] + q[s.index()] * body.segments[s.index()].b;
    for label in MVN_SEGMENTS {
        let (rot, pos) = match label {
            "L5" => (q[Pelvis.index()], lerp(Pelvis, T8, 0.25)),
            "L3" => (q[Pelvis.index()], lerp(Pelvis, T8, 0.5)),
            "T12" => (q[T8.index()], lerp(Pelvis, T8, 0.75)),
            "Neck" => (q[T8.index()], lerp(T8, Head, 0.75)),
            "RightToe" => (q[RightFoot.index()], toe(RightFoot)),
            "LeftToe" => (q[LeftFoot.index()], toe(LeftFoot)),
            other => {
                let s = Segment::EVERY
                    .iter()
                    .find(|s| s.mvn_name() == other)
                    .copied()
                    .unwrap_or(Pelvis);
                (q[s.index()], p[s.index()])
            }
        };
        oq.push(rot);
        op.push(pos);
    }
    (oq, op)
}

/// Heel and toe contacts (left heel, left toe, right heel, right toe; 1 or 0): a foot within
/// 5 cm of the lower foot's height and slower than 0.3 m/s.
fn foot_contacts(f: &SuitFrame, vel: &[Vector3<f64>]) -> [f64; 4] {
    let (l, r) = (Segment::LeftFoot.index(), Segment::RightFoot.index());
    let low = f.positions[l].z.min(f.positions[r].z);
    // the feet's indices among the 23: LeftFoot 21, RightFoot 17
    let on = |s: usize, v: usize| {
        f64::from(u8::from(
            f.positions[s].z < low + 0.05 && vel[v].norm() < 0.3,
        ))
    };
    let (lc, rc) = (on(l, 21), on(r, 17));
    [lc, lc, rc, rc]
}
