//! Reading MVNX (see the parent module for the layout): one walk over the XML collects the
//! labels and frames, then the 17 instrumented segments' poses, the body from the calibration
//! frame and the raw channels are taken from the lists.

use crate::body::PerSegment;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use quick_xml::events::{BytesStart, Event};

use super::{calibration_body, MvnxError, XmlCause};
use crate::body::Segment;
use crate::imu::{ImuSample, GRAVITY};
use crate::recording::{SuitFrame, SuitRecording};

/// The 17 segments' orientations and positions of one frame.
type Pose17 = (PerSegment<UnitQuaternion<f64>>, PerSegment<Vector3<f64>>);

/// One `<frame>` as read: its attributes and lists.
#[derive(Default)]
struct RawFrame {
    kind: String,
    time: String,
    index: String,
    lists: Vec<(String, String)>,
}

impl RawFrame {
    fn list(&self, name: &str) -> Option<&str> {
        self.lists
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Reads an MVNX file.
pub fn read_file(path: impl AsRef<Path>) -> Result<SuitRecording, MvnxError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| MvnxError::Io {
        path: path.display().to_string(),
        source,
    })?;
    read_str(&text, &path.display().to_string())
}

/// Reads MVNX text; `name` names it in errors and in the recording.
pub fn read_str(text: &str, name: &str) -> Result<SuitRecording, MvnxError> {
    let doc = parse_document(text, name)?;
    let layout = layout(&doc, name)?;
    let normal: Vec<&RawFrame> = doc.frames.iter().filter(|f| f.kind == "normal").collect();
    if normal.is_empty() {
        return Err(missing(name, "frame of type normal"));
    }
    let calib = doc
        .frames
        .iter()
        .find(|f| f.kind == "identity")
        .unwrap_or(normal[0]);
    let (cq, cp) = pose(calib, &layout, name)?;
    let body = calibration_body(&cq, &cp).map_err(|source| MvnxError::Body {
        path: name.into(),
        source,
    })?;
    let (frames, raw) = read_frames(&normal, &layout, name)?;
    check_times(&frames, name)?;
    Ok(SuitRecording {
        rate_hz: layout.rate,
        body,
        frames,
        derived: Vec::new(),
        raw,
        source: format!("{name} (MVNX)"),
        registration: Default::default(),
    })
}

/// What the XML walk collects of a file: whether it has the `<mvnx>` root, the subject's rate,
/// the segments' and sensors' labels in file order, and every frame.
#[derive(Default)]
struct Document {
    saw_root: bool,
    rate: Option<f64>,
    segments: Vec<String>,
    sensors: Vec<String>,
    frames: Vec<RawFrame>,
}

/// The XML walk's state: the document so far, the open elements, and the text of the frame's
/// list being read (a list's text may come in several events).
#[derive(Default)]
struct Walk {
    doc: Document,
    path: Vec<String>,
    text_of: Option<String>,
}

/// The reader of a file held in memory.
type Reader<'a> = quick_xml::Reader<&'a [u8]>;

/// Walks the XML once, keeping what [`Document`] holds; an error names the byte it stopped at.
fn parse_document(text: &str, name: &str) -> Result<Document, MvnxError> {
    let mut r = quick_xml::Reader::from_str(text);
    let mut walk = Walk::default();
    loop {
        let ev = r
            .read_event()
            .map_err(|e| xml_err(&r, name, XmlCause::Parse(e)))?;
        match ev {
            Event::Start(ref e) => walk.open(e, false, &r, name)?,
            Event::Empty(ref e) => walk.open(e, true, &r, name)?,
            Event::Text(t) => {
                if let Some(buf) = walk.text_of.as_mut() {
                    let t = t
                        .unescape()
                        .map_err(|e| xml_err(&r, name, XmlCause::Parse(e)))?;
                    buf.push_str(&t);
                }
            }
            Event::End(_) => walk.close(),
            Event::Eof => {
                if !walk.path.is_empty() {
                    let open = walk.path.join("><");
                    return Err(xml_err(&r, name, XmlCause::Truncated { open }));
                }
                break;
            }
            _ => {}
        }
    }
    Ok(walk.doc)
}

impl Walk {
    /// An element opens (`empty`: and closes at once): the root, the subject's rate, a
    /// segment's or sensor's label, a frame's attributes, or one of a frame's lists.
    fn open(
        &mut self,
        e: &BytesStart,
        empty: bool,
        r: &Reader,
        name: &str,
    ) -> Result<(), MvnxError> {
        let tag = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        let attr = |key: &str| attribute(e, key, r, name);
        let parent = self.path.last().map(String::as_str);
        let doc = &mut self.doc;
        match (parent, tag.as_str()) {
            (None, "mvnx") => doc.saw_root = true,
            (Some("mvnx"), "subject") => {
                if let Some(fr) = attr("frameRate")? {
                    doc.rate = fr.trim().parse().ok();
                }
            }
            (Some("segments"), "segment") => {
                doc.segments.push(attr("label")?.unwrap_or_default());
            }
            (Some("sensors"), "sensor") => {
                doc.sensors.push(attr("label")?.unwrap_or_default());
            }
            (Some("frames"), "frame") => doc.frames.push(RawFrame {
                kind: attr("type")?.unwrap_or_else(|| "normal".into()),
                time: attr("time")?.unwrap_or_default(),
                index: attr("index")?.unwrap_or_default(),
                lists: Vec::new(),
            }),
            (Some("frame"), _) => self.text_of = Some(String::new()),
            _ => {}
        }
        if !empty {
            self.path.push(tag);
        } else if let (Some("frame"), Some(t)) = (parent, self.text_of.take()) {
            if let Some(f) = self.doc.frames.last_mut() {
                f.lists.push((tag, t));
            }
        }
        Ok(())
    }

    /// An element closes: a frame's list ends with its text.
    fn close(&mut self) {
        let tag = self.path.pop().unwrap_or_default();
        if self.path.last().map(String::as_str) == Some("frame") {
            if let (Some(t), Some(f)) = (self.text_of.take(), self.doc.frames.last_mut()) {
                f.lists.push((tag, t));
            }
        }
    }
}

/// The unescaped value of the attribute `key` of `e` (`None`: it has none).
fn attribute(
    e: &BytesStart,
    key: &str,
    r: &Reader,
    name: &str,
) -> Result<Option<String>, MvnxError> {
    for a in e.attributes() {
        let a = a.map_err(|err| xml_err(r, name, XmlCause::Attribute(err)))?;
        if a.key.local_name().as_ref() == key.as_bytes() {
            let v = a
                .unescape_value()
                .map_err(|err| xml_err(r, name, XmlCause::Parse(err)))?;
            return Ok(Some(v.into_owned()));
        }
    }
    Ok(None)
}

/// The XML error at the reader's position.
fn xml_err(r: &Reader, name: &str, source: XmlCause) -> MvnxError {
    MvnxError::Xml {
        path: name.into(),
        position: r.buffer_position(),
        source,
    }
}

/// The error of a file that lacks `what`.
fn missing(name: &str, what: &str) -> MvnxError {
    MvnxError::Missing {
        path: name.into(),
        what: what.into(),
    }
}

/// Where the file's lists hold what the recording needs: the subject's rate, the 17
/// instrumented segments among the file's segments (each must be there) and among its sensors
/// (a missing one means no raw channels), and the lists' lengths.
struct Layout {
    rate: f64,
    seg_index: Vec<usize>,
    sensor_index: Vec<Option<usize>>,
    nseg: usize,
    nsens: usize,
}

/// The [`Layout`] of a walked file, or what it lacks: the root, a rate, the segments.
fn layout(doc: &Document, name: &str) -> Result<Layout, MvnxError> {
    if !doc.saw_root {
        return Err(missing(name, "<mvnx> root element"));
    }
    let rate = doc
        .rate
        .filter(|r| r.is_finite() && *r > 0.0)
        .ok_or_else(|| missing(name, "valid subject frameRate"))?;
    if doc.segments.is_empty() {
        return Err(missing(name, "<segments>"));
    }
    // the 17 instrumented segments, by label
    let seg_index: Vec<Option<usize>> = Segment::EVERY
        .iter()
        .map(|s| doc.segments.iter().position(|l| l == s.mvn_name()))
        .collect();
    let absent: Vec<&'static str> = Segment::EVERY
        .iter()
        .zip(&seg_index)
        .filter(|(_, i)| i.is_none())
        .map(|(s, _)| s.mvn_name())
        .collect();
    if !absent.is_empty() {
        return Err(MvnxError::Segments {
            path: name.into(),
            missing: absent,
            found: doc.segments.clone(),
        });
    }
    Ok(Layout {
        rate,
        seg_index: seg_index.into_iter().flatten().collect(),
        sensor_index: Segment::EVERY
            .iter()
            .map(|s| doc.sensors.iter().position(|l| l == s.mvn_name()))
            .collect(),
        nseg: doc.segments.len(),
        nsens: doc.sensors.len(),
    })
}

/// The 17 segments' orientations (checked unit quaternions) and positions in a frame.
fn pose(f: &RawFrame, layout: &Layout, name: &str) -> Result<Pose17, MvnxError> {
    let label = frame_label(f);
    let q = numbers(f, "orientation", layout.nseg * 4, name, &label)?;
    let p = numbers(f, "position", layout.nseg * 3, name, &label)?;
    let mut orientations = [UnitQuaternion::identity(); Segment::COUNT];
    let mut positions = [Vector3::zeros(); Segment::COUNT];
    for (i, &k) in layout.seg_index.iter().enumerate() {
        let raw = Quaternion::new(q[4 * k], q[4 * k + 1], q[4 * k + 2], q[4 * k + 3]);
        orientations[i] = unit(raw, name, &label, "orientation", Segment::EVERY[i])?;
        positions[i] = Vector3::new(p[3 * k], p[3 * k + 1], p[3 * k + 2]);
    }
    Ok((orientations, positions))
}

/// A recording's frames and, where it has them, their raw channels.
type Frames = (Vec<SuitFrame>, Option<Vec<PerSegment<ImuSample>>>);

/// The normal frames as suit frames, times from the first, and their raw channels where
/// every sensor is in the file and the first frame has the lists they come from.
fn read_frames(normal: &[&RawFrame], layout: &Layout, name: &str) -> Result<Frames, MvnxError> {
    let has_raw = layout.sensor_index.iter().all(Option::is_some)
        && [
            "sensorFreeAcceleration",
            "sensorMagneticField",
            "angularVelocity",
        ]
        .iter()
        .all(|l| normal[0].list(l).is_some());
    let mut out_frames = Vec::with_capacity(normal.len());
    let mut raw = has_raw.then(|| Vec::with_capacity(normal.len()));
    let t0 = frame_time(normal[0], layout.rate, 0, name)?;
    for (k, f) in normal.iter().enumerate() {
        let (orientations, positions) = pose(f, layout, name)?;
        let time_s = frame_time(f, layout.rate, k, name)? - t0;
        out_frames.push(SuitFrame {
            time_s,
            orientations,
            positions,
        });
        if let Some(raw) = raw.as_mut() {
            raw.push(raw_samples(f, &orientations, layout, name)?);
        }
    }
    Ok((out_frames, raw))
}

/// A frame's raw channels in segment axes: specific force R^T (a_free + g up), the angular
/// rate R^T w, and the field R^T R_sensor m (R_sensor = R without `sensorOrientation`).
fn raw_samples(
    f: &RawFrame,
    orientations: &PerSegment<UnitQuaternion<f64>>,
    layout: &Layout,
    name: &str,
) -> Result<PerSegment<ImuSample>, MvnxError> {
    let (nseg, nsens) = (layout.nseg, layout.nsens);
    let label = frame_label(f);
    let acc = numbers(f, "sensorFreeAcceleration", nsens * 3, name, &label)?;
    let mag = numbers(f, "sensorMagneticField", nsens * 3, name, &label)?;
    let w = numbers(f, "angularVelocity", nseg * 3, name, &label)?;
    let sensor_q = match f.list("sensorOrientation") {
        Some(_) => Some(numbers(f, "sensorOrientation", nsens * 4, name, &label)?),
        None => None,
    };
    let mut samples = [ImuSample::default(); Segment::COUNT];
    for i in 0..Segment::COUNT {
        let s = layout.sensor_index[i].unwrap_or(0);
        let k = layout.seg_index[i];
        let rt = orientations[i].inverse();
        let v3 = |v: &[f64], j: usize| Vector3::new(v[3 * j], v[3 * j + 1], v[3 * j + 2]);
        let m_sensor = v3(&mag, s);
        let m_global = match &sensor_q {
            Some(sq) => {
                let raw = Quaternion::new(sq[4 * s], sq[4 * s + 1], sq[4 * s + 2], sq[4 * s + 3]);
                unit(raw, name, &label, "sensorOrientation", Segment::EVERY[i])? * m_sensor
            }
            None => orientations[i] * m_sensor,
        };
        samples[i] = ImuSample {
            acc: rt * (v3(&acc, s) + Vector3::new(0.0, 0.0, GRAVITY)),
            gyro: rt * v3(&w, k),
            mag: rt * m_global,
        };
    }
    Ok(samples)
}

/// Refuses frames whose times do not increase.
fn check_times(frames: &[SuitFrame], name: &str) -> Result<(), MvnxError> {
    for w in frames.windows(2) {
        if w[1].time_s <= w[0].time_s {
            return Err(MvnxError::Frame {
                path: name.into(),
                frame: format!("at {} s", w[1].time_s),
                field: "time".into(),
                message: "frame times must increase".into(),
            });
        }
    }
    Ok(())
}

fn frame_label(f: &RawFrame) -> String {
    if f.index.is_empty() {
        format!("{} (time {})", f.kind, f.time)
    } else {
        f.index.clone()
    }
}

/// A frame's time (s): MVNX's `time` attribute is milliseconds from the start; without it the
/// frame's position at the subject's rate.
fn frame_time(f: &RawFrame, rate: f64, k: usize, name: &str) -> Result<f64, MvnxError> {
    if f.time.trim().is_empty() {
        return Ok(k as f64 / rate);
    }
    match f.time.trim().parse::<f64>() {
        Ok(ms) if ms.is_finite() => Ok(ms / 1000.0),
        _ => Err(MvnxError::Frame {
            path: name.into(),
            frame: frame_label(f),
            field: "time".into(),
            message: format!("`{}` is not a number of milliseconds", f.time),
        }),
    }
}

fn numbers(
    f: &RawFrame,
    field: &str,
    expected: usize,
    name: &str,
    label: &str,
) -> Result<Vec<f64>, MvnxError> {
    let err = |message: String| MvnxError::Frame {
        path: name.into(),
        frame: label.into(),
        field: field.into(),
        message,
    };
    let text = f.list(field).ok_or_else(|| err("missing".into()))?;
    let mut v = Vec::with_capacity(expected);
    for (i, tok) in text.split_ascii_whitespace().enumerate() {
        match tok.parse::<f64>() {
            Ok(x) if x.is_finite() => v.push(x),
            _ => return Err(err(format!("value {i} `{tok}` is not a finite number"))),
        }
    }
    if v.len() != expected {
        return Err(err(format!("{} values, expected {expected}", v.len())));
    }
    Ok(v)
}

fn unit(
    q: Quaternion<f64>,
    name: &str,
    label: &str,
    field: &str,
    segment: Segment,
) -> Result<UnitQuaternion<f64>, MvnxError> {
    let n = q.norm();
    if (n - 1.0).abs() > 1e-3 {
        return Err(MvnxError::Frame {
            path: name.into(),
            frame: label.into(),
            field: format!("{field} of {}", segment.mvn_name()),
            message: format!("not a unit quaternion (norm {n})"),
        });
    }
    Ok(UnitQuaternion::new_normalize(q))
}
