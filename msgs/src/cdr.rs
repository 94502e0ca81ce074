//! Serialized messages: plain CDR (XCDR1) with the 4-byte encapsulation
//! header, as ROS 2 puts them on the wire and in bags.

use byteorder::{BigEndian, LittleEndian};
use serde::{Serialize, de::DeserializeOwned};

/// Encapsulation header of a little-endian CDR payload (what [`encode`] writes).
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of a big-endian CDR payload (accepted by [`decode`]).
pub const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// The most trailing bytes [`decode`] accepts after a message: padding to a
/// multiple of 4, which DDS implementations may add (and announce in the
/// header's options field).
const MAX_TRAILING_PADDING: usize = 3;

/// Why a serialized message could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("serialized message too short: {0} bytes, the CDR encapsulation header alone is 4")]
    TooShort(usize),
    #[error(
        "unsupported CDR encapsulation {:#06x}: only CDR_BE (0x0000) and CDR_LE (0x0001) are plain CDR",
        u16::from_be_bytes(*.0)
    )]
    UnsupportedEncapsulation([u8; 2]),
    #[error("malformed CDR body: {0}")]
    Cdr(#[from] cdr_encoding::Error),
    #[error("{0} bytes left over after the message (more than alignment padding)")]
    TrailingBytes(usize),
}

/// Serialize `msg` as little-endian CDR behind the header `00 01 00 00`.
pub fn try_encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, Error> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&CDR_LE);
    // Alignment counts from the end of the header: the serializer counts its
    // own bytes, not the vector's.
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut out, msg)?;
    Ok(out)
}

/// [`try_encode`] for the types of this crate, which always serialize.
///
/// # Panics
/// If `T`'s `Serialize` implementation fails, which no type here does (a
/// `Vec` or `String` longer than `u32::MAX` would be cut by CDR itself).
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    try_encode(msg).expect("CDR serialization of a message type cannot fail")
}

/// Deserialize a serialized message (header + CDR body). Accepts either byte
/// order, ignores the header's options field, and allows up to 3 trailing
/// padding bytes. Never panics, whatever the input.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, Error> {
    let Some((header, body)) = bytes.split_first_chunk::<4>() else {
        return Err(Error::TooShort(bytes.len()));
    };
    let (msg, used) = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body)?,
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body)?,
        other => return Err(Error::UnsupportedEncapsulation(other)),
    };
    let left_over = body.len().saturating_sub(used);
    if left_over > MAX_TRAILING_PADDING {
        return Err(Error::TrailingBytes(left_over));
    }
    Ok(msg)
}
