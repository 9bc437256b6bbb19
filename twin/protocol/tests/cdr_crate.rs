//! The hand-written codec against the `cdr` crate (serde): the same bytes, both ways.

mod mirror;

use mirror::{sample_state, MirrorState};
use twin_protocol::{decode, encode, RobotState};

#[test]
fn our_bytes_are_the_cdr_crates_bytes() {
    let s = sample_state();
    let mut ours = Vec::new();
    encode(&s, &mut ours);
    let theirs = cdr::serialize::<_, _, cdr::CdrLe>(&MirrorState::of(&s), cdr::Infinite).unwrap();
    assert_eq!(ours, theirs);
    let back: MirrorState = cdr::deserialize(&ours).unwrap();
    assert_eq!(back, MirrorState::of(&s));
    assert_eq!(decode::<RobotState>(None, &theirs).unwrap(), s);
}
