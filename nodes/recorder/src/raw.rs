//! Receiving serialized messages without decoding them.
//!
//! [`RawSample`] is a message type for an ordinary ros2-client `Subscription` (so the reader
//! belongs to the node `recorder` and shows in the ROS graph). Its `Deserialize` copies the
//! CDR body byte by byte (cdr-encoding 0.11 reads a tuple without a length prefix, and the
//! end-of-input error ends it) behind a CDR_LE encapsulation header, giving the serialized
//! message as rosbag2 stores it. rustdds has already consumed the 4-byte encapsulation
//! header: it accepts CDR_LE, CDR_BE and PL_CDR_LE there and drops the 2 option bytes, so the
//! header is rebuilt as `00 01 00 00` (every little-endian ROS 2 sender, i.e. every x86 and
//! ARM machine, sends exactly that; a big-endian sender would be stored mislabelled).
//! A payload that is not CDR at all (unknown encapsulation id) is an error item of the
//! stream, counted by the recorder; its bytes are not available.

use std::fmt;

use serde::de::{Deserialize, Deserializer, SeqAccess, Visitor};

/// One serialized message: `00 01 00 00` + the CDR body as received.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawSample(pub Vec<u8>);

impl<'de> Deserialize<'de> for RawSample {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawSample;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("any CDR payload")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawSample, A::Error> {
                let mut out = Vec::with_capacity(128);
                out.extend_from_slice(&kohonav_msgs::CDR_LE);
                while let Ok(Some(b)) = seq.next_element::<u8>() {
                    out.push(b);
                }
                Ok(RawSample(out))
            }
        }
        d.deserialize_tuple(usize::MAX, V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_the_body_behind_a_cdr_le_header() {
        let m = kohonav_msgs::Beacon {
            detail: "hello".into(),
            ..Default::default()
        };
        let bytes = kohonav_msgs::encode(&m);
        let (raw, _) =
            cdr_encoding::from_bytes::<RawSample, byteorder::LittleEndian>(&bytes[4..]).unwrap();
        assert_eq!(raw.0, bytes);
    }
}
