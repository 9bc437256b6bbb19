//! Suit recordings in MCAP: written and read back unchanged; truncated, corrupt or wrong files
//! and a frame with a NaN or a non-unit quaternion give an error naming the file, the frame and
//! the field.

use human_tracker::suit_file::{self, SuitFileError};
use human_tracker::{import_bvh, Bvh, ImportOptions, SuitRecording};

fn shipped() -> SuitRecording {
    let bvh = Bvh::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/humans/test_mocapbank.bvh"
    ))
    .unwrap();
    import_bvh(&bvh, "test_mocapbank.bvh", &SHIPPED_OPTIONS)
        .unwrap()
        .0
}

/// How the shipped suit recording was imported: with the stature the importer measured before
/// it read stature from the bone lengths (the rest pose's height, 1.6726 m; the bones give
/// 1.675 m), so that the shipped person, and every figure measured with them, stays as it was.
const SHIPPED_OPTIONS: ImportOptions = ImportOptions {
    height: Some(1.6725990000000002),
    ..ImportOptions::DEFAULT
};

fn bytes_of(rec: &SuitRecording) -> Vec<u8> {
    let mut buf = std::io::Cursor::new(Vec::new());
    suit_file::write(rec, &mut buf, "memory").unwrap();
    buf.into_inner()
}

#[test]
fn a_recording_round_trips_through_mcap() {
    let rec = shipped();
    let path = std::env::temp_dir().join(format!("suit-{}.mcap", std::process::id()));
    suit_file::write_file(&rec, &path).unwrap();
    let back = suit_file::read_file(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(back.frames.len(), rec.frames.len());
    assert_eq!(back.rate_hz, rec.rate_hz);
    assert_eq!(back.body, rec.body);
    assert_eq!(back.derived, rec.derived);
    assert_eq!(back.source, rec.source);
    for (a, b) in rec.frames.iter().zip(&back.frames) {
        assert_eq!(a.time_s, b.time_s);
        for i in 0..17 {
            assert!((a.positions[i] - b.positions[i]).norm() < 1e-12);
            assert!(a.orientations[i].angle_to(&b.orientations[i]) < 1e-9);
        }
    }
    let (ra, rb) = (rec.raw.as_ref().unwrap(), back.raw.as_ref().unwrap());
    assert_eq!(ra.len(), rb.len());
    assert!((ra[100][5].acc - rb[100][5].acc).norm() < 1e-12);
}

#[test]
fn bad_files_are_named_with_frame_and_field() {
    let rec = shipped();
    let bytes = bytes_of(&rec);
    // cut short: an MCAP error naming the file
    let e = suit_file::read(&bytes[..bytes.len() / 2], "cut.mcap").unwrap_err();
    assert!(matches!(e, SuitFileError::Mcap { .. }), "{e}");
    assert!(e.to_string().contains("cut.mcap"), "{e}");
    // garbage and a file that is no suit recording
    assert!(matches!(
        suit_file::read(b"not an mcap file at all", "junk.mcap"),
        Err(SuitFileError::Mcap { .. })
    ));
    // a NaN position in frame 3, a non-unit quaternion in frame 7
    let mut bad = rec.clone();
    bad.frames[3].positions[4].x = f64::NAN;
    match suit_file::read(&bytes_of(&bad), "nan.mcap") {
        Err(SuitFileError::Frame { frame, field, .. }) => {
            assert_eq!(frame, 3);
            assert!(field.contains("positions[4]"), "{field}");
        }
        other => panic!("{other:?}"),
    }
    let mut bad = rec.clone();
    bad.frames[7].orientations[2] =
        nalgebra::Unit::new_unchecked(nalgebra::Quaternion::new(2.0, 0.0, 0.0, 0.0));
    let e = suit_file::read(&bytes_of(&bad), "scaled.mcap").unwrap_err();
    assert!(
        e.to_string().contains("frame 7") && e.to_string().contains("orientations[2] (Head)"),
        "{e}"
    );
}

/// The shipped suit recording is the import of the shipped BVH: re-import after a change to the
/// importer or the layout and ship the new file (`human-tracker import
/// data/humans/test_mocapbank.bvh --height 1.6725990000000002 --out
/// data/humans/test_mocapbank.suit.mcap`).
#[test]
fn the_shipped_suit_recording_is_the_import_of_the_shipped_capture() {
    let file = suit_file::read_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/humans/test_mocapbank.suit.mcap"
    ))
    .unwrap();
    let fresh = shipped();
    assert_eq!(file.frames.len(), fresh.frames.len());
    assert_eq!(file.body, fresh.body);
    assert_eq!(file.derived, fresh.derived);
    assert_eq!(file.registration, fresh.registration);
    for (a, b) in file.frames.iter().zip(&fresh.frames) {
        assert_eq!(a.positions, b.positions);
        for i in 0..17 {
            assert!(a.orientations[i].angle_to(&b.orientations[i]) < 1e-12);
        }
    }
}
