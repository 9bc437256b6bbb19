//! Writing suit recordings as MCAP (see the parent module for the layout).

use crate::body::PerSegment;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use mcap::McapError;
use nalgebra::Vector3;

use super::{mcap_error, FrameJson, ImuJson, SuitFileError, FRAMES_TOPIC, IMU_TOPIC, VERSION};
use crate::body::Segment;
use crate::imu::ImuSample;
use crate::recording::{SuitFrame, SuitRecording};

const FRAME_SCHEMA: &str = r#"{"title":"twin.SuitFrame","type":"object","properties":{"time_s":{"type":"number"},"orientations":{"type":"array","items":{"type":"array","items":{"type":"number"},"minItems":4,"maxItems":4},"minItems":17,"maxItems":17,"description":"w x y z per segment, suit frame"},"positions":{"type":"array","items":{"type":"array","items":{"type":"number"},"minItems":3,"maxItems":3},"minItems":17,"maxItems":17,"description":"m, suit frame"}},"required":["time_s","orientations","positions"]}"#;
const IMU_SCHEMA: &str = r#"{"title":"twin.SuitImu","type":"object","properties":{"time_s":{"type":"number"},"acc":{"type":"array","description":"m/s^2, sensor axes"},"gyro":{"type":"array","description":"rad/s, sensor axes"},"mag":{"type":"array","description":"unit field, sensor axes"}},"required":["time_s","acc","gyro","mag"]}"#;

fn names(list: &[Segment]) -> String {
    list.iter()
        .map(|s| s.mvn_name())
        .collect::<Vec<_>>()
        .join(",")
}

/// Writes `rec` as MCAP to `out`.
pub fn write<W: Write + Seek>(
    rec: &SuitRecording,
    out: W,
    name: &str,
) -> Result<(), SuitFileError> {
    let err = |e: McapError| mcap_error(name, e);
    let mut w = mcap::WriteOptions::new()
        .profile("")
        .create(out)
        .map_err(err)?;
    w.write_metadata(&mcap::records::Metadata {
        name: "suit".into(),
        metadata: metadata(rec),
    })
    .map_err(err)?;
    // serde_json's error as the io::Error it converts to (the same message, the error inside)
    let body = serde_json::to_vec(&rec.body).map_err(|e| SuitFileError::Io {
        path: name.into(),
        source: e.into(),
    })?;
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "body.json".into(),
        media_type: "application/json".into(),
        data: body.into(),
    })
    .map_err(err)?;
    let (frames, imu) = add_channels(&mut w, rec.raw.is_some()).map_err(err)?;
    for (k, f) in rec.frames.iter().enumerate() {
        let raw = imu.zip(rec.raw.as_ref()).map(|(ch, raw)| (ch, &raw[k]));
        write_frame(&mut w, k, f, frames, raw).map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(())
}

/// The `suit` metadata of `rec` (see the module doc).
fn metadata(rec: &SuitRecording) -> BTreeMap<String, String> {
    [
        ("format", "twin.suit".to_string()),
        ("version", VERSION.into()),
        ("rate_hz", rec.rate_hz.to_string()),
        ("height_m", rec.body.height.to_string()),
        ("segments", names(&Segment::EVERY)),
        ("derived", names(&rec.derived)),
        ("source", rec.source.clone()),
        (
            "floor_offset_m",
            rec.registration.floor_offset_m.to_string(),
        ),
        (
            "origin_offset_x_m",
            rec.registration.origin_offset_m[0].to_string(),
        ),
        (
            "origin_offset_y_m",
            rec.registration.origin_offset_m[1].to_string(),
        ),
        (
            "origin",
            if rec.registration.keep_origin {
                "keep"
            } else {
                "start"
            }
            .into(),
        ),
        (
            "frame",
            "suit frame: x forward, y left, z up, origin on the floor; m; quaternions w x y z"
                .into(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// The frames' channel and, with `raw`, the raw channels' (each with its schema).
fn add_channels<W: Write + Seek>(
    w: &mut mcap::Writer<W>,
    raw: bool,
) -> Result<(u16, Option<u16>), McapError> {
    let schema = w.add_schema("twin.SuitFrame", "jsonschema", FRAME_SCHEMA.as_bytes())?;
    let frames = w.add_channel(schema, FRAMES_TOPIC, "json", &BTreeMap::new())?;
    let imu = if raw {
        let s = w.add_schema("twin.SuitImu", "jsonschema", IMU_SCHEMA.as_bytes())?;
        Some(w.add_channel(s, IMU_TOPIC, "json", &BTreeMap::new())?)
    } else {
        None
    };
    Ok((frames, imu))
}

/// Frame `k` on the `frames` channel and, where given, its raw channels on theirs, logged at
/// the frame's time.
fn write_frame<W: Write + Seek>(
    w: &mut mcap::Writer<W>,
    k: usize,
    f: &SuitFrame,
    frames: u16,
    raw: Option<(u16, &PerSegment<ImuSample>)>,
) -> Result<(), McapError> {
    let time = (f.time_s.max(0.0) * 1e9).round() as u64;
    let header = |channel_id| mcap::records::MessageHeader {
        channel_id,
        sequence: k as u32,
        log_time: time,
        publish_time: time,
    };
    let json = FrameJson {
        time_s: f.time_s,
        orientations: f
            .orientations
            .iter()
            .map(|q| [q.w, q.i, q.j, q.k].map(Some))
            .collect(),
        positions: f
            .positions
            .iter()
            .map(|p| [p.x, p.y, p.z].map(Some))
            .collect(),
    };
    let bytes = serde_json::to_vec(&json).unwrap_or_default();
    w.write_to_known_channel(&header(frames), &bytes)?;
    if let Some((ch, s)) = raw {
        let v = |f: fn(&ImuSample) -> Vector3<f64>| s.iter().map(|x| f(x).into()).collect();
        let json = ImuJson {
            time_s: f.time_s,
            acc: v(|x| x.acc),
            gyro: v(|x| x.gyro),
            mag: v(|x| x.mag),
        };
        let bytes = serde_json::to_vec(&json).unwrap_or_default();
        w.write_to_known_channel(&header(ch), &bytes)?;
    }
    Ok(())
}

/// Writes `rec` to the file `path`.
pub fn write_file(rec: &SuitRecording, path: impl AsRef<Path>) -> Result<(), SuitFileError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let file = std::fs::File::create(path).map_err(|source| SuitFileError::Io {
        path: name.clone(),
        source,
    })?;
    write(rec, std::io::BufWriter::new(file), &name)
}
