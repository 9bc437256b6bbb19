//! Reading suit recordings from MCAP (see the parent module for the layout): the metadata and
//! body first, then the messages, each frame checked.

use crate::body::PerSegment;
use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{
    mcap_error, FrameJson, ImuJson, McapCause, SuitFileError, FRAMES_TOPIC, IMU_TOPIC, VERSION,
};
use crate::body::{BodyModel, Segment};
use crate::imu::ImuSample;
use crate::recording::{SuitFrame, SuitRecording};
use crate::register::Registration;

/// A cause carried as a [`SuitFileError`]'s source.
type Cause = Box<dyn std::error::Error + Send + Sync>;

/// Reads the suit file `path`.
pub fn read_file(path: impl AsRef<Path>) -> Result<SuitRecording, SuitFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| SuitFileError::Io {
        path: name.clone(),
        source,
    })?;
    read(&bytes, &name)
}

/// Reads a suit recording from MCAP bytes; `name` names it in errors.
pub fn read(bytes: &[u8], name: &str) -> Result<SuitRecording, SuitFileError> {
    let (meta, body) = scan_records(bytes, name)?;
    if meta.get("version").map(String::as_str) != Some(VERSION) {
        return Err(bad(
            name,
            "version",
            format!("{:?}, this build reads {VERSION}", meta.get("version")),
        ));
    }
    let rate_hz: f64 = meta
        .get("rate_hz")
        .and_then(|v| v.parse().ok())
        .filter(|v: &f64| v.is_finite() && *v > 0.0)
        .ok_or_else(|| bad(name, "rate_hz", "missing or not a positive number"))?;
    let body = read_body(body.as_deref(), name)?;
    let derived = parse_segments(meta.get("derived").map_or("", String::as_str))
        .map_err(|m| bad(name, "derived", m))?;
    let (frames, raw) = read_messages(bytes, name)?;
    let registration = registration(&meta, name)?;
    Ok(SuitRecording {
        rate_hz,
        body,
        frames,
        derived,
        raw,
        source: meta.get("source").cloned().unwrap_or_default(),
        registration,
    })
}

/// The error of the metadata `key`.
fn bad(name: &str, key: &'static str, source: impl Into<Cause>) -> SuitFileError {
    SuitFileError::Metadata {
        path: name.into(),
        key,
        source: source.into(),
    }
}

/// The `suit` metadata and the body's bytes.
type Records = (BTreeMap<String, String>, Option<Vec<u8>>);

/// The `suit` metadata (which a suit file must have) and the `body.json` attachment's bytes,
/// once the file's records are known to be bounded.
fn scan_records(bytes: &[u8], name: &str) -> Result<Records, SuitFileError> {
    let mcap_err = |e: mcap::McapError| mcap_error(name, e);
    // a record declaring more than it holds would have the mcap crate allocate for it
    if let Some(stop) = twin_mcap::bounded(bytes).stopped {
        return Err(SuitFileError::Mcap {
            path: name.into(),
            source: McapCause::Bounds(stop),
        });
    }
    let mut meta = None;
    let mut body = None;
    for record in mcap::read::LinearReader::new(bytes).map_err(mcap_err)? {
        match record.map_err(mcap_err)? {
            mcap::records::Record::Metadata(m) if m.name == "suit" => meta = Some(m.metadata),
            mcap::records::Record::Attachment { header, data, .. }
                if header.name == "body.json" =>
            {
                body = Some(data.into_owned())
            }
            _ => {}
        }
    }
    let meta = meta.ok_or(SuitFileError::Missing {
        path: name.into(),
        what: "`suit` metadata",
    })?;
    Ok((meta, body))
}

/// The body model of the `body.json` attachment, checked as [`BodyModel::from_segments`] does.
fn read_body(body: Option<&[u8]>, name: &str) -> Result<BodyModel, SuitFileError> {
    let body: BodyModel = body
        .map(serde_json::from_slice)
        .ok_or(SuitFileError::Missing {
            path: name.into(),
            what: "`body.json` attachment",
        })?
        .map_err(|e| bad(name, "body.json", e))?;
    BodyModel::from_segments(body.height, body.segments).map_err(|e| bad(name, "body.json", e))
}

/// The registration in the metadata; a file written before registration existed has the
/// floor as it was and its start registered on replay.
fn registration(
    meta: &BTreeMap<String, String>,
    name: &str,
) -> Result<Registration, SuitFileError> {
    let number = |key: &'static str| -> Result<f64, SuitFileError> {
        match meta.get(key) {
            None => Ok(0.0),
            Some(v) => v
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(name, key, format!("`{v}` is not a finite number"))),
        }
    };
    Ok(Registration {
        floor_offset_m: number("floor_offset_m")?,
        origin_offset_m: [number("origin_offset_x_m")?, number("origin_offset_y_m")?],
        keep_origin: match meta.get("origin").map(String::as_str) {
            None | Some("start") => false,
            Some("keep") => true,
            Some(other) => {
                return Err(bad(
                    name,
                    "origin",
                    format!("`{other}`: expected start or keep"),
                ))
            }
        },
    })
}

fn parse_segments(list: &str) -> Result<Vec<Segment>, String> {
    list.split(',')
        .filter(|s| !s.is_empty())
        .map(|n| {
            Segment::EVERY
                .iter()
                .copied()
                .find(|s| s.mvn_name() == n)
                .ok_or_else(|| format!("`{n}` is not a suit segment"))
        })
        .collect()
}

type Messages = (Vec<SuitFrame>, Option<Vec<PerSegment<ImuSample>>>);

/// The frames and, where the file has them, as many raw channels, each message checked.
fn read_messages(bytes: &[u8], name: &str) -> Result<Messages, SuitFileError> {
    let mut frames = Vec::new();
    let mut raw: Vec<PerSegment<ImuSample>> = Vec::new();
    let stream = mcap::MessageStream::new(bytes).map_err(|e| mcap_error(name, e))?;
    for m in stream {
        let m = m.map_err(|error| SuitFileError::Mcap {
            path: name.into(),
            source: McapCause::AfterFrame {
                frame: frames.len(),
                error,
            },
        })?;
        let frame_err = |frame: usize, field: String, source: Cause| SuitFileError::Frame {
            path: name.into(),
            frame,
            field,
            source,
        };
        match m.channel.topic.as_str() {
            FRAMES_TOPIC => {
                let k = frames.len();
                let j: FrameJson = serde_json::from_slice(&m.data)
                    .map_err(|e| frame_err(k, "(message)".into(), e.into()))?;
                frames.push(frame_of(&j).map_err(|(field, msg)| frame_err(k, field, msg.into()))?);
            }
            IMU_TOPIC => {
                let k = raw.len();
                let j: ImuJson = serde_json::from_slice(&m.data)
                    .map_err(|e| frame_err(k, "imu".into(), e.into()))?;
                raw.push(imu_of(&j).map_err(|(field, msg)| frame_err(k, field, msg.into()))?);
            }
            _ => {}
        }
    }
    if frames.is_empty() {
        return Err(SuitFileError::Missing {
            path: name.into(),
            what: "frame on /suit/frames",
        });
    }
    let raw = (!raw.is_empty()).then_some(raw);
    if raw.as_ref().is_some_and(|r| r.len() != frames.len()) {
        return Err(SuitFileError::Frame {
            path: name.into(),
            frame: raw.as_ref().map_or(0, |r| r.len()),
            field: "imu".into(),
            source: format!(
                "{} frames have raw channels of {}",
                raw.map_or(0, |r| r.len()),
                frames.len()
            )
            .into(),
        });
    }
    Ok((frames, raw))
}

/// A frame checked: 17 finite unit quaternions and positions.
fn frame_of(j: &FrameJson) -> Result<SuitFrame, (String, String)> {
    if !j.time_s.is_finite() {
        return Err(("time_s".into(), "not a finite number".into()));
    }
    for (field, n) in [
        ("orientations", j.orientations.len()),
        ("positions", j.positions.len()),
    ] {
        if n != Segment::COUNT {
            return Err((
                field.into(),
                format!("{n} entries, the suit has 17 segments"),
            ));
        }
    }
    let mut orientations = [UnitQuaternion::identity(); Segment::COUNT];
    let mut positions = [Vector3::zeros(); Segment::COUNT];
    for i in 0..Segment::COUNT {
        let [w, x, y, z] = j.orientations[i].map(|v| v.unwrap_or(f64::NAN));
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !(n.is_finite() && (n - 1.0).abs() < 1e-6) {
            return Err((
                format!("orientations[{i}] ({})", Segment::EVERY[i].mvn_name()),
                format!("not a unit quaternion (norm {n})"),
            ));
        }
        orientations[i] = UnitQuaternion::new_normalize(q);
        let p = Vector3::from(j.positions[i].map(|v| v.unwrap_or(f64::NAN)));
        if !p.iter().all(|v| v.is_finite()) {
            return Err((
                format!("positions[{i}] ({})", Segment::EVERY[i].mvn_name()),
                "not finite".into(),
            ));
        }
        positions[i] = p;
    }
    Ok(SuitFrame {
        time_s: j.time_s,
        orientations,
        positions,
    })
}

/// A raw-channel message checked: 17 finite samples of each channel.
fn imu_of(j: &ImuJson) -> Result<PerSegment<ImuSample>, (String, String)> {
    let mut out = [ImuSample::default(); Segment::COUNT];
    for (field, v) in [("acc", &j.acc), ("gyro", &j.gyro), ("mag", &j.mag)] {
        if v.len() != Segment::COUNT {
            return Err((
                field.into(),
                format!("{} entries, the suit has 17 sensors", v.len()),
            ));
        }
        for (i, x) in v.iter().enumerate() {
            if !x.iter().all(|c| c.is_finite()) {
                return Err((format!("{field}[{i}]"), "not finite".into()));
            }
            let x = Vector3::from(*x);
            match field {
                "acc" => out[i].acc = x,
                "gyro" => out[i].gyro = x,
                _ => out[i].mag = x,
            }
        }
    }
    Ok(out)
}
