//! The bag reader on MCAP files made here with the `mcap` writer, on damaged copies of them, and
//! on inputs the fuzzer found.

use std::collections::BTreeMap;

use kohonav::bag::{Bag, info, read_records};
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Outcome, RosMessage, SensorReading, encode};

fn header(frame: &str) -> Header {
    Header {
        frame_id: frame.into(),
        ..Default::default()
    }
}

/// A small ros2-profile MCAP: 3 steps of readings and outcomes, zstd chunks of `chunk` bytes.
fn small_bag(chunk: Option<u64>) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(chunk)
            .create(&mut out)
            .unwrap();
        let sensor_schema = w
            .add_schema(
                SensorReading::TYPE_NAME,
                "ros2msg",
                SensorReading::schema_text().as_bytes(),
            )
            .unwrap();
        let outcome_schema = w
            .add_schema(
                Outcome::TYPE_NAME,
                "ros2msg",
                Outcome::schema_text().as_bytes(),
            )
            .unwrap();
        let mut channels = BTreeMap::new();
        for name in ["left", "ahead", "right"] {
            let id = w
                .add_channel(
                    sensor_schema,
                    &format!("/robot/sensors/{name}"),
                    "cdr",
                    &BTreeMap::new(),
                )
                .unwrap();
            channels.insert(name, id);
        }
        let outcome = w
            .add_channel(outcome_schema, "/robot/outcome", "cdr", &BTreeMap::new())
            .unwrap();
        let mut seq = 0;
        for step in 0..3u64 {
            for name in ["left", "ahead", "right"] {
                let m = SensorReading {
                    header: header(name),
                    step,
                    kind: SensorReading::WALL,
                    distance: 2.0,
                    max_range: 40.0,
                };
                seq += 1;
                let h = mcap::records::MessageHeader {
                    channel_id: channels[name],
                    sequence: seq,
                    log_time: step * 1000,
                    publish_time: step * 1000,
                };
                w.write_to_known_channel(&h, &encode(&m)).unwrap();
            }
            let result = if step == 1 {
                Outcome::CAPTURE
            } else {
                Outcome::NOTHING
            };
            let o = Outcome {
                header: header(""),
                step,
                result,
                targets_remaining: 1,
            };
            seq += 1;
            let h = mcap::records::MessageHeader {
                channel_id: outcome,
                sequence: seq,
                log_time: step * 1000 + 1,
                publish_time: 0,
            };
            w.write_to_known_channel(&h, &encode(&o)).unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn reads_every_message_of_a_written_bag() {
    for chunk in [None, Some(64)] {
        let bytes = small_bag(chunk);
        let bag = Bag::from_bytes("small.mcap".into(), &bytes).unwrap();
        assert_eq!(bag.records.len(), 12);
        assert_eq!(bag.on("/robot/outcome").count(), 3);
        assert!(bag.records.iter().all(|r| !r.type_name.is_empty()));
        let read = read_records(&bytes);
        assert!(read.footer && read.problem.is_none());
        if chunk.is_some() {
            assert!(read.chunks > 1, "small chunks: {}", read.chunks);
        }
    }
    let dir = std::env::temp_dir().join(format!("kohonav-bagreader-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("small.mcap");
    std::fs::write(&path, small_bag(Some(64))).unwrap();
    let i = info(&path, None).unwrap();
    assert_eq!((i.messages, i.captures, i.collisions), (12, 1, 0));
    assert_eq!(i.steps_per_target, vec![2]);
    assert_eq!(i.topics.len(), 4);
    std::fs::remove_dir_all(&dir).ok();
}

/// Per chunk of an uncut bag, from its summary: (end offset of the chunk record, messages in it).
/// The message counts come from the message indexes the chunk index points at (a chunk index
/// itself has no count); the statistics record must agree that every message is in a chunk.
fn chunk_ends_and_counts(bytes: &[u8]) -> Vec<(usize, usize)> {
    let summary = mcap::read::Summary::read(bytes)
        .expect("the uncut bag's summary reads")
        .expect("the uncut bag has a summary");
    let mut chunks: Vec<(usize, usize)> = summary
        .chunk_indexes
        .iter()
        .map(|ci| {
            // A chunk of schemas and channels only has no message index (the mcap crate calls
            // that a bad index); the statistics check below catches a chunk of unindexed messages.
            if ci.message_index_offsets.is_empty() {
                return ((ci.chunk_start_offset + ci.chunk_length) as usize, 0);
            }
            let messages: usize = summary
                .read_message_indexes(bytes, ci)
                .expect("message indexes of a chunk")
                .values()
                .map(Vec::len)
                .sum();
            ((ci.chunk_start_offset + ci.chunk_length) as usize, messages)
        })
        .collect();
    chunks.sort();
    let in_chunks: usize = chunks.iter().map(|&(_, n)| n).sum();
    let stats = summary.stats.expect("the uncut bag has statistics");
    assert_eq!(
        stats.message_count as usize, in_chunks,
        "every message of the uncut bag is in an indexed chunk"
    );
    assert_eq!(stats.chunk_count as usize, chunks.len());
    chunks
}

#[test]
fn truncated_bags_fail_clearly_and_keep_what_was_whole() {
    let bytes = small_bag(Some(64));
    let whole = read_records(&bytes);
    assert_eq!(whole.records.len(), 12);
    let chunks = chunk_ends_and_counts(&bytes);
    assert!(chunks.len() > 2, "small chunks: {chunks:?}");
    let mut intermediate = 0;
    for cut in 0..bytes.len() {
        let err = Bag::from_bytes("cut.mcap".into(), &bytes[..cut])
            .unwrap_err()
            .to_string();
        if cut < mcap::MAGIC.len() {
            assert!(err.contains("not an MCAP file"), "cut at {cut}: {err}");
        } else {
            assert!(
                err.contains("truncated") || err.contains("damaged"),
                "cut at {cut}: {err}"
            );
        }
        // The tolerant reader keeps the messages of every chunk that ends at or before the cut
        // (all of them in this bag are in chunks), and nothing of a chunk the cut goes through.
        let whole_chunks: Vec<usize> = chunks
            .iter()
            .filter(|&&(end, _)| end <= cut)
            .map(|&(_, n)| n)
            .collect();
        let expected: usize = whole_chunks.iter().sum();
        let read = read_records(&bytes[..cut]);
        assert!(!read.footer, "cut at {cut}");
        assert_eq!(
            read.records.len(),
            expected,
            "cut at {cut} of {}: messages kept (chunks {chunks:?})",
            bytes.len()
        );
        assert_eq!(read.chunks, whole_chunks.len(), "cut at {cut}: chunks read");
        // They are the first messages of the uncut bag, unchanged.
        for (got, want) in read.records.iter().zip(&whole.records) {
            assert_eq!(
                (&got.topic, &got.type_name, got.log_time, &got.data),
                (&want.topic, &want.type_name, want.log_time, &want.data),
                "cut at {cut}"
            );
        }
        if 0 < expected && expected < 12 {
            intermediate += 1;
        }
    }
    assert!(intermediate > 0, "some cuts keep part of the bag");
}

#[test]
fn inputs_the_fuzzer_found_are_errors_not_panics() {
    // mcap 0.26's MessageStream panics on this (a record length that overflows usize).
    let crash = include_bytes!("fixtures/fuzz-mcap-record-length-overflow.bin");
    assert!(Bag::from_bytes("crash.mcap".into(), crash).is_err());
    // A header record whose string claims 4 GB: mcap 0.26 allocates the claimed length before
    // it checks that the record holds it (an out-of-memory under the fuzzer's 2 GB limit, a
    // short-lived 4 GB reservation elsewhere); the read still ends in an error.
    let huge = include_bytes!("fixtures/fuzz-mcap-huge-string-length.bin");
    assert!(Bag::from_bytes("huge.mcap".into(), huge).is_err());
    // An attachment record shorter than its own header (mcap 0.26's parser slices past it).
    let short = include_bytes!("fixtures/fuzz-mcap-short-attachment.bin");
    assert!(Bag::from_bytes("short.mcap".into(), short).is_err());
    // A chunk record claiming an absurd length.
    let junk: Vec<u8> = mcap::MAGIC
        .iter()
        .copied()
        .chain([0x06, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f])
        .collect();
    assert!(Bag::from_bytes("junk.mcap".into(), &junk).is_err());
}
