//! `decode` returns an error, and never panics, on truncated, corrupted or
//! random input.

use std::path::Path;

use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Beacon, Error, Move, Outcome, RosMessage, SensorReading, decode, encode};

/// xorshift64*: deterministic test bytes without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn byte(&mut self) -> u8 {
        (self.next() >> 56) as u8
    }
}

fn golden_files() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "cdr"))
        .collect();
    files.sort();
    files.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// Tries every type on `bytes`; only the absence of a panic is checked.
fn decode_all(bytes: &[u8]) {
    let _ = decode::<Time>(bytes);
    let _ = decode::<Header>(bytes);
    let _ = decode::<PoseStamped>(bytes);
    let _ = decode::<PoseArray>(bytes);
    let _ = decode::<OccupancyGrid>(bytes);
    let _ = decode::<SensorReading>(bytes);
    let _ = decode::<Move>(bytes);
    let _ = decode::<Outcome>(bytes);
    let _ = decode::<Beacon>(bytes);
}

#[test]
fn truncated_messages_are_errors() {
    fn truncations<T: RosMessage + std::fmt::Debug>(full: &[u8]) {
        assert!(decode::<T>(full).is_ok(), "{}", T::TYPE_NAME);
        for len in 0..full.len() {
            let r = decode::<T>(&full[..len]);
            assert!(r.is_err(), "{} cut to {len}: {r:?}", T::TYPE_NAME);
        }
    }
    let reading = SensorReading::empty(Time::new(1, 2), "left", 3, 40.0);
    truncations::<SensorReading>(&encode(&reading));
    let beacon = Beacon {
        reason: Beacon::FAULT,
        detail: "x".repeat(9),
        ..Beacon::default()
    };
    truncations::<Beacon>(&encode(&beacon));
    let grid = OccupancyGrid {
        data: vec![-1; 7],
        ..OccupancyGrid::default()
    };
    truncations::<OccupancyGrid>(&encode(&grid));
    truncations::<Move>(&encode(&Move::default()));
    truncations::<Outcome>(&encode(&Outcome::default()));
    truncations::<PoseArray>(&encode(&PoseArray {
        poses: vec![Default::default(); 2],
        ..PoseArray::default()
    }));
    for file in golden_files() {
        for len in 0..file.len() {
            decode_all(&file[..len]);
        }
    }
}

#[test]
fn specific_errors() {
    assert!(matches!(decode::<Move>(&[0, 1]), Err(Error::TooShort(2))));
    let mut bytes = encode(&Move::default());
    bytes[1] = 0x07; // not plain CDR
    assert!(matches!(
        decode::<Move>(&bytes),
        Err(Error::UnsupportedEncapsulation([0x00, 0x07]))
    ));
    let mut bytes = encode(&Move::default());
    bytes.extend_from_slice(&[0; 4]);
    assert!(matches!(
        decode::<Move>(&bytes),
        Err(Error::TrailingBytes(4))
    ));
    // A string whose length runs past the end.
    let mut bytes = encode(&Header::new(Time::default(), "ab"));
    bytes[12] = 0xff;
    assert!(matches!(decode::<Header>(&bytes), Err(Error::Cdr(_))));
    // Invalid UTF-8 in a string.
    let mut bytes = encode(&Header::new(Time::default(), "ab"));
    bytes[16] = 0xff;
    assert!(matches!(decode::<Header>(&bytes), Err(Error::Cdr(_))));
    // A sequence claiming u32::MAX elements: an error, without a huge allocation.
    let mut bytes = encode(&OccupancyGrid::default());
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(decode::<OccupancyGrid>(&bytes).is_err());
    let mut bytes = encode(&PoseArray::default());
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(decode::<PoseArray>(&bytes).is_err());
    // Error messages say what is wrong.
    assert_eq!(
        decode::<Move>(&[0xde, 0xad, 0, 0, 0])
            .unwrap_err()
            .to_string(),
        "unsupported CDR encapsulation 0xdead: only CDR_BE (0x0000) and CDR_LE (0x0001) are plain CDR"
    );
}

#[test]
fn corrupted_and_random_bytes_never_panic() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for file in golden_files() {
        for _ in 0..300 {
            let mut bytes = file.clone();
            for _ in 0..1 + rng.next() % 4 {
                let i = (rng.next() % bytes.len() as u64) as usize;
                bytes[i] = rng.byte();
            }
            decode_all(&bytes);
        }
    }
    for _ in 0..3000 {
        let len = (rng.next() % 200) as usize;
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.byte()).collect();
        if len >= 2 && rng.next().is_multiple_of(2) {
            bytes[..2].copy_from_slice(&[0, 1]); // get past the header check
        }
        decode_all(&bytes);
    }
}
