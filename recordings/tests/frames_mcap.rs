//! The raw-frame MCAP channel: round trips, truncated-file recovery, and refusal of foreign,
//! garbage and invalid files.

mod common;

use std::collections::BTreeMap;
use std::io::Cursor;

use common::{conforms, sample_frame};
use recordings::schemas::{FRAMES_TOPIC, HAND_FRAME_SCHEMA, HAND_POSES_TOPIC, POSES_IN_FRAME_SCHEMA};
use recordings::{Compression, FlushPolicy, FrameReader, FrameWriter, ReadError, ReadMode, WriteError, WriterOptions};
use retarget::HandFrame;

fn frames(n: u64) -> Vec<HandFrame> {
    (0..n).map(|i| sample_frame(i, (i % 3) as usize)).collect()
}

fn write_to_vec(frames: &[HandFrame], opts: &WriterOptions) -> Vec<u8> {
    let mut w = FrameWriter::new(Cursor::new(Vec::new()), opts).unwrap();
    for f in frames {
        w.write(f).unwrap();
    }
    let (cursor, stats) = w.finish_into_inner().unwrap();
    assert_eq!(stats.messages_by_topic[FRAMES_TOPIC], frames.len() as u64);
    cursor.into_inner()
}

#[test]
fn frames_round_trip_exactly_with_every_compression() {
    let input = frames(50);
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let bytes = write_to_vec(&input, &WriterOptions::new().with_compression(compression));
        let r = FrameReader::from_bytes(&bytes, "mem", ReadMode::Strict).unwrap();
        assert_eq!(r.frames(), &input[..], "{compression:?}");
        assert_eq!(r.schema_version(), 1);
        assert!(r.truncation().is_none());
    }
}

#[test]
fn frames_come_back_in_log_time_order() {
    let mut input = frames(10);
    input.swap(2, 7);
    let bytes = write_to_vec(&input, &WriterOptions::new());
    let out = FrameReader::from_bytes(&bytes, "mem", ReadMode::Strict).unwrap().into_frames();
    let ids: Vec<u64> = out.iter().map(|f| f.frame_id).collect();
    assert_eq!(ids, (1000..1010).collect::<Vec<_>>());
}

#[test]
fn file_round_trip_with_foxglove_poses_on_disk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frames.mcap");
    let input = frames(20);
    let opts = WriterOptions::new().with_foxglove_poses(true).with_flush_policy(FlushPolicy::EveryMessages(7));
    let mut w = FrameWriter::create(&path, &opts).unwrap();
    for f in &input {
        w.write(f).unwrap();
    }
    assert_eq!(w.frames_written(), 20);
    let stats = w.finish().unwrap();
    assert_eq!(stats.messages_by_topic[HAND_POSES_TOPIC], 20);
    assert!(stats.flushes >= 5, "flushes {}", stats.flushes);
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());
    assert_eq!(FrameReader::open(&path).unwrap().frames(), &input[..]);

    // The pose messages follow Foxglove's schema: 28 poses per hand, metres.
    let bytes = std::fs::read(&path).unwrap();
    let schema: serde_json::Value = serde_json::from_str(POSES_IN_FRAME_SCHEMA.text).unwrap();
    let mut seen = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != HAND_POSES_TOPIC {
            continue;
        }
        assert_eq!(m.channel.schema.as_ref().unwrap().name, "foxglove.PosesInFrame");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        conforms(&schema, &v).unwrap();
        let f = &input[seen];
        assert_eq!(v["poses"].as_array().unwrap().len(), 28 * f.hands.len());
        if let Some(h) = f.hands.first() {
            assert_eq!(v["poses"][0]["position"]["x"].as_f64().unwrap(), h.palm.position_mm[0] / 1000.0);
        }
        assert_eq!(v["timestamp"]["sec"], f.host_time_us / 1_000_000);
        seen += 1;
    }
    assert_eq!(seen, 20);
}

#[test]
fn serialized_frames_match_the_published_schema() {
    let schema: serde_json::Value = serde_json::from_str(HAND_FRAME_SCHEMA.text).unwrap();
    for f in frames(6) {
        conforms(&schema, &serde_json::to_value(&f).unwrap()).unwrap();
    }
    // The checker is not vacuous.
    let mut v = serde_json::to_value(sample_frame(1, 1)).unwrap();
    v["hands"][0]["palm"]["extra"] = 1.into();
    assert!(conforms(&schema, &v).unwrap_err().contains("extra"));
    v["hands"][0]["palm"].as_object_mut().unwrap().remove("extra");
    v["hands"][0]["digits"].as_array_mut().unwrap().pop();
    assert!(conforms(&schema, &v).unwrap_err().contains("minItems"));
}

#[test]
fn truncated_file_recovers_whole_chunks_only() {
    let input = frames(60);
    // Flush every 10 frames, no size-triggered chunks: chunks hold frames 0-9, 10-19, ...
    let opts = WriterOptions::new().with_chunk_size_bytes(None).with_flush_policy(FlushPolicy::EveryMessages(10));
    let bytes = write_to_vec(&input, &opts);

    // Strict reading refuses a truncated file and names the problem.
    let cut = &bytes[..bytes.len() * 2 / 3];
    let err = FrameReader::from_bytes(cut, "cut.mcap", ReadMode::Strict).unwrap_err();
    assert!(matches!(err, ReadError::Corrupt { .. }), "{err}");
    assert!(err.to_string().contains("cut.mcap") && err.to_string().contains("truncated"), "{err}");

    let mut last = 0;
    for len in (40..bytes.len()).step_by(97).chain([bytes.len() - 1]) {
        let r = match FrameReader::from_bytes(&bytes[..len], "cut.mcap", ReadMode::Recover) {
            Ok(r) => r,
            // Cut inside the first chunk, which holds the channel records: nothing to recover.
            Err(ReadError::NoChannel { .. }) => {
                assert_eq!(last, 0, "cut at {len}: the channel vanished after frames were recovered");
                continue;
            }
            Err(e) => panic!("cut at {len}: {e}"),
        };
        let got = r.frames();
        assert_eq!(got.len() % 10, 0, "cut at {len}: {} frames is not whole chunks", got.len());
        assert_eq!(got, &input[..got.len()], "cut at {len}: not a prefix");
        assert!(got.len() >= last, "more bytes never give fewer frames");
        last = got.len();
        assert!(r.truncation().is_some(), "cut at {len} is reported");
    }
    assert_eq!(last, 60, "a file cut inside its summary still has every frame");
}

#[test]
fn crash_after_flush_leaves_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let input = frames(30);
    let mut w = FrameWriter::create(&path, &WriterOptions::new().with_flush_policy(FlushPolicy::Manual)).unwrap();
    for f in &input[..25] {
        w.write(f).unwrap();
    }
    w.flush().unwrap();
    for f in &input[25..] {
        w.write(f).unwrap();
    }
    // "Crash": copy the file as it is on disk while the writer is still open.
    let snapshot = std::fs::read(&path).unwrap();
    drop(w);
    let r = FrameReader::from_bytes(&snapshot, "snapshot", ReadMode::Recover).unwrap();
    assert_eq!(r.frames(), &input[..25]);
    // Dropping the writer still completes the file (mcap's Drop), without reporting errors.
    assert_eq!(FrameReader::open(&path).unwrap().frames().len(), 30);
}

#[test]
fn interval_flush_uses_record_time_and_maybe_flush() {
    let mut w = FrameWriter::new(
        Cursor::new(Vec::new()),
        &WriterOptions::new().with_chunk_size_bytes(None).with_flush_policy(FlushPolicy::Interval { us: 50_000 }),
    )
    .unwrap();
    // Frames are 10 ms apart in host time: a flush every 5 frames.
    for f in frames(22) {
        w.write(&f).unwrap();
    }
    assert!(!w.maybe_flush(1_250_000 - 1).unwrap(), "less than 50 ms since the flush at 1.20 s");
    assert!(w.maybe_flush(1_250_000).unwrap());
    assert!(!w.maybe_flush(1_400_000).unwrap(), "nothing new to flush");
    let stats = w.finish().unwrap();
    assert_eq!(stats.flushes, 5, "4 by record time + 1 by maybe_flush");
}

#[test]
fn invalid_frames_are_refused_and_the_writer_stays_usable() {
    let mut w = FrameWriter::new(Cursor::new(Vec::new()), &WriterOptions::new()).unwrap();
    let mut bad = sample_frame(3, 1);
    bad.hands[0].confidence = f64::NAN;
    let err = w.write(&bad).unwrap_err();
    assert!(matches!(err, WriteError::Invalid { .. }));
    assert!(err.to_string().contains("frame 1003") && err.to_string().contains("confidence"), "{err}");
    w.write(&sample_frame(4, 1)).unwrap();
    let (c, stats) = w.finish_into_inner().unwrap();
    assert_eq!(stats.messages, 1);
    assert_eq!(FrameReader::from_bytes(c.get_ref(), "m", ReadMode::Strict).unwrap().frames().len(), 1);
}

fn foreign_mcap(topic: &str, schema_name: &str, data: &[u8]) -> Vec<u8> {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = w.add_schema(schema_name, "jsonschema", b"{}").unwrap();
    let ch = w.add_channel(schema, topic, "json", &BTreeMap::new()).unwrap();
    let header = mcap::records::MessageHeader { channel_id: ch, sequence: 1, log_time: 5, publish_time: 5 };
    w.write_to_known_channel(&header, data).unwrap();
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn foreign_mcap_is_refused_naming_its_channels() {
    let bytes = foreign_mcap("/camera/image", "sensor_msgs/Image", b"{}");
    let err = FrameReader::from_bytes(&bytes, "other.mcap", ReadMode::Strict).unwrap_err();
    assert_eq!(err.to_string(), "other.mcap: no /leap/frames channel; channels are: /camera/image (sensor_msgs/Image)");
}

#[test]
fn unknown_schema_versions_and_bad_messages_are_refused() {
    let frame = serde_json::to_vec(&sample_frame(0, 1)).unwrap();
    let newer = foreign_mcap(FRAMES_TOPIC, "dexrec.HandFrame.v2", &frame);
    let err = FrameReader::from_bytes(&newer, "new.mcap", ReadMode::Strict).unwrap_err();
    assert!(matches!(err, ReadError::Schema { .. }) && err.to_string().contains("newer"), "{err}");

    let other = foreign_mcap(FRAMES_TOPIC, "my.Frame", &frame);
    assert!(FrameReader::from_bytes(&other, "o", ReadMode::Strict).unwrap_err().to_string().contains("my.Frame"));

    let garbage = foreign_mcap(FRAMES_TOPIC, HAND_FRAME_SCHEMA.name, b"{\"frame_id\": 1}");
    let err = FrameReader::from_bytes(&garbage, "g.mcap", ReadMode::Recover).unwrap_err();
    assert!(err.to_string().starts_with("g.mcap: /leap/frames message 0: not a HandFrame"), "{err}");

    let mut v = serde_json::to_value(sample_frame(0, 1)).unwrap();
    v["hands"][0]["grab_strength"] = 1.5.into();
    let invalid = foreign_mcap(FRAMES_TOPIC, HAND_FRAME_SCHEMA.name, &serde_json::to_vec(&v).unwrap());
    let err = FrameReader::from_bytes(&invalid, "i.mcap", ReadMode::Strict).unwrap_err();
    assert!(err.to_string().contains("hands[0].grab_strength: 1.5 is outside [0, 1]"), "{err}");
}

#[test]
fn garbage_and_empty_files_are_not_mcap() {
    for (bytes, needle) in
        [(&b""[..], "empty"), (&b"{\"frames\": []}"[..], "7b 22 66 72"), (&b"\x89MC"[..], "cut inside the MCAP magic")]
    {
        let err = FrameReader::from_bytes(bytes, "x.bin", ReadMode::Recover).unwrap_err();
        assert!(matches!(err, ReadError::NotMcap { .. }), "{err}");
        assert!(err.to_string().starts_with("x.bin: not an MCAP file") && err.to_string().contains(needle), "{err}");
    }
    // Magic followed by noise: damaged right away; recovery finds no channel.
    let mut noise = mcap::MAGIC.to_vec();
    noise.extend((0..500u32).map(|i| (i * 7919 % 251) as u8));
    assert!(matches!(FrameReader::from_bytes(&noise, "n", ReadMode::Strict), Err(ReadError::Corrupt { .. })));
    assert!(matches!(FrameReader::from_bytes(&noise, "n", ReadMode::Recover), Err(ReadError::NoChannel { .. })));
    let missing = FrameReader::open("/nonexistent/dir/f.mcap").unwrap_err();
    assert!(matches!(missing, ReadError::Io { .. }) && missing.to_string().contains("/nonexistent/dir/f.mcap"));
}
