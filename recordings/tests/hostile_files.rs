//! Files made to crash or balloon a reader: the probes of issue 33 (deep pickles, a memo bomb,
//! an MCAP string claiming 4 GiB, zstd chunks of zeros) and truncations of valid files. Each
//! must give a typed error naming what was exceeded, never a stack overflow or an allocation
//! the size of a forged length.

use std::collections::BTreeMap;

use recordings::pickle::{self, LoadLimits, LoadProblem, MAX_DEPTH};
use recordings::{BoundsProblem, DapgError, EpisodeReader, ReadError, ReadMode, read_dapg_pickle};

const FIXTURE_MCAP: &[u8] = include_bytes!("../fixtures/scripted-relocate.mcap");
const FIXTURE_PICKLE: &[u8] = include_bytes!("fixtures/dapg_tiny_p3.pickle");

/// `\x80\x02` `)` then `\x85` × 50 000 then `.`: tuples nested 50 001 deep.
fn nested_tuples() -> Vec<u8> {
    let mut p = b"\x80\x02)".to_vec();
    p.extend(std::iter::repeat_n(0x85u8, 50_000));
    p.push(b'.');
    p
}

/// `]` × 100 000, `a` × 99 999, `.`: lists nested 100 000 deep.
fn nested_lists() -> Vec<u8> {
    let mut p = vec![b']'; 100_000];
    p.extend(std::iter::repeat_n(b'a', 99_999));
    p.push(b'.');
    p
}

/// Three levels of memo references, 400 each, as a demo's `observations`: 7 KB that expand to
/// 400³ floats (1.5 GB of values).
fn memo_bomb() -> Vec<u8> {
    let mut p = b"\x80\x02]q\x00(".to_vec();
    for _ in 0..400 {
        p.push(b'G');
        p.extend(0.5f64.to_be_bytes());
    }
    p.extend(b"e0");
    for level in 1..3u8 {
        p.extend([b']', b'q', level, b'(']);
        for _ in 0..400 {
            p.extend([b'h', level - 1]);
        }
        p.push(b'e');
        if level < 2 {
            p.push(b'0');
        }
    }
    // [{"observations": memo[2]}]
    let mut out = b"\x80\x02]".to_vec();
    out.extend(b"}X\x0c\x00\x00\x00observations");
    out.extend(&p[2..]);
    out.extend(b"sa.");
    out
}

#[test]
fn deep_pickles_are_refused_at_the_depth_limit_with_their_offset() {
    let e = pickle::load(&nested_tuples()).unwrap_err();
    assert_eq!(e.reason, LoadProblem::TooDeep { max_depth: MAX_DEPTH });
    // `)` is one deep; the k-th TUPLE1 (at byte 2 + k) makes k + 1.
    assert_eq!(e.offset, 2 + MAX_DEPTH as usize);
    let e = pickle::load(&nested_lists()).unwrap_err();
    assert_eq!(e.reason, LoadProblem::TooDeep { max_depth: MAX_DEPTH });
    // The k-th APPEND (at byte 100 000 + k - 1) makes a list k + 1 deep.
    assert_eq!(e.offset, 100_000 + MAX_DEPTH as usize - 1);
    assert!(e.to_string().contains("deeper than 100 levels"), "{e}");
    // Through the DAPG reader, as an upload goes.
    let e = read_dapg_pickle(&nested_lists()).unwrap_err();
    assert!(matches!(e, DapgError::Pickle { reason: LoadProblem::TooDeep { .. }, .. }), "{e}");
    // Exactly at the limit loads, and that value drops (and reads) on a small stack.
    let mut at_limit = b"\x80\x02)".to_vec();
    at_limit.extend(std::iter::repeat_n(0x85u8, MAX_DEPTH as usize - 1));
    at_limit.push(b'.');
    let bytes = at_limit.clone();
    std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || {
            let v = pickle::load(&bytes).unwrap();
            assert_eq!(v.type_name(), "tuple");
            assert!(pickle::to_ndarray(&v).is_err());
            drop(v);
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn a_memo_bomb_stops_at_the_budget() {
    let bomb = memo_bomb();
    assert!(bomb.len() < 8_000, "{}", bomb.len());
    let e = pickle::load(&bomb).unwrap_err();
    let budget = LoadLimits::for_input(bomb.len()).budget_bytes;
    assert_eq!(budget, 64 << 20);
    assert_eq!(e.reason, LoadProblem::OverBudget { budget_bytes: budget });
    // It stops at a reference to the 400 × 400 level: past the first two levels.
    assert!(e.offset > 400 * 9 + 400 * 2, "{}", e.offset);
    assert_eq!(bomb[e.offset], b'h');
    let e = read_dapg_pickle(&bomb).unwrap_err();
    assert!(e.to_string().contains("memo references count as copies"), "{e}");
    // Without the budget the machine itself builds it (its references share); the budget is
    // for what walks the result.
    let unlimited = pickle::load_with(&bomb, LoadLimits { max_depth: MAX_DEPTH, budget_bytes: u64::MAX }).unwrap();
    let demo = &unlimited.items().unwrap()[0];
    assert_eq!(demo.get("observations").unwrap().items().unwrap().len(), 400);
}

#[test]
fn cycles_and_changes_to_held_containers_are_refused() {
    // A list appended to itself.
    let e = pickle::load(b"\x80\x02]q\x00h\x00a.").unwrap_err();
    assert_eq!(e.reason, LoadProblem::SharedChange("list".into()));
    assert_eq!(e.offset, 7);
    // A list changed after a tuple took it.
    let e = pickle::load(b"\x80\x02]q\x00\x85h\x00K\x01a.").unwrap_err();
    assert_eq!(e.reason, LoadProblem::SharedChange("list".into()));
    // A list shared by two dicts (built first, referenced twice) is data and loads.
    let v = pickle::load(b"\x80\x02](]q\x00K\x01a0}X\x01\x00\x00\x00ah\x00s}X\x01\x00\x00\x00bh\x00se.").unwrap();
    assert_eq!(v.items().unwrap().len(), 2);
}

#[test]
fn dict_keys_replace_and_the_last_value_wins() {
    let v = pickle::load(b"\x80\x02}(X\x01\x00\x00\x00aK\x01X\x01\x00\x00\x00aK\x02X\x01\x00\x00\x00bK\x03u.").unwrap();
    assert_eq!(v.keys(), vec!["a", "b"]);
    assert!(matches!(v.get("a"), Some(pickle::Value::Int(2))));
    // DICT from a mark dedups too.
    let v = pickle::load(b"(X\x01\x00\x00\x00aK\x01X\x01\x00\x00\x00aK\x02d.").unwrap();
    assert_eq!(v.keys(), vec!["a"]);
    assert!(matches!(v.get("a"), Some(pickle::Value::Int(2))));
}

#[test]
fn every_truncation_of_a_valid_pickle_is_a_typed_error() {
    for n in 0..FIXTURE_PICKLE.len() {
        assert!(read_dapg_pickle(&FIXTURE_PICKLE[..n]).is_err(), "cut at {n} read");
    }
    assert!(read_dapg_pickle(FIXTURE_PICKLE).is_ok());
}

/// An MCAP of the magic, a Header record and `records`, then the magic.
fn mcap_of(records: &[(u8, Vec<u8>)]) -> Vec<u8> {
    let mut f = mcap::MAGIC.to_vec();
    let mut all = vec![(0x01u8, vec![0u8; 8])];
    all.extend(records.iter().cloned());
    for (op, body) in all {
        f.push(op);
        f.extend((body.len() as u64).to_le_bytes());
        f.extend(body);
    }
    f.extend(mcap::MAGIC);
    f
}

#[test]
fn an_mcap_string_claiming_4_gib_is_refused_before_parsing() {
    // Schema id 1, name length ff ff ff ff, two bytes.
    let probe = mcap_of(&[(0x03, vec![1, 0, 0xff, 0xff, 0xff, 0xff, b'a', b'b'])]);
    assert!(probe.len() < 64, "{}", probe.len());
    for mode in [ReadMode::Strict, ReadMode::Recover] {
        match EpisodeReader::from_bytes(&probe, "probe.mcap", mode) {
            Err(ReadError::Bounds { reason, .. }) => assert_eq!(
                reason,
                BoundsProblem::FieldLength { record: "Schema", index: 1, field: "name", claimed: 0xffff_ffff, left: 2 }
            ),
            // Recovery keeps what came before (nothing) and then lacks the channels.
            Err(ReadError::NoChannel { .. }) if mode == ReadMode::Recover => {}
            other => panic!("{mode:?}: {other:?}"),
        }
    }
}

/// An MCAP of `chunks` zstd chunks, each one message of `zeros` zero bytes.
fn zstd_zeros(chunks: usize, zeros: usize) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(1))
        .create(&mut out)
        .unwrap();
    let schema = w.add_schema("dexrec.EpisodeStep", "jsonschema", b"{}").unwrap();
    let channel = w.add_channel(schema, "/episode/steps", "json", &BTreeMap::new()).unwrap();
    let data = vec![0u8; zeros];
    for i in 0..chunks {
        let header =
            mcap::records::MessageHeader { channel_id: channel, sequence: i as u32, log_time: 0, publish_time: 0 };
        w.write_to_known_channel(&header, &data).unwrap();
        w.flush().unwrap();
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

#[test]
fn zstd_chunks_past_the_budget_are_refused_before_decompressing() {
    // The probe: 16 chunks of 50 MB of zeros (about 30 KB of file).
    let bomb = zstd_zeros(16, 50_000_000);
    assert!(bomb.len() < 64 << 10, "{}", bomb.len());
    let e = EpisodeReader::from_bytes(&bomb, "bomb.mcap", ReadMode::Recover).unwrap_err();
    let ReadError::Bounds { reason: BoundsProblem::Decompressed { total, budget, .. }, .. } = e else {
        panic!("{e:?}")
    };
    assert_eq!(budget, 16 << 20);
    assert!(total > budget && total < 51_000_000, "the first chunk goes over: {total}");
    // Four chunks of 5 MB: the fourth goes over the 16 MiB a small file may decompress to.
    let e = EpisodeReader::from_bytes(&zstd_zeros(16, 5_000_000), "bomb.mcap", ReadMode::Strict).unwrap_err();
    let ReadError::Bounds { reason: BoundsProblem::Decompressed { total, .. }, .. } = e else { panic!("{e:?}") };
    assert!(total > 20_000_000 && total < 21_000_000, "{total}");
    // Under the budget the chunks decompress, and the zeros are then refused as messages.
    let e = EpisodeReader::from_bytes(&zstd_zeros(2, 1000), "small.mcap", ReadMode::Strict).unwrap_err();
    assert!(!matches!(e, ReadError::Bounds { .. }), "{e:?}");
}

#[test]
fn every_truncation_of_a_valid_episode_is_an_error_or_a_recovery() {
    assert!(EpisodeReader::from_bytes(FIXTURE_MCAP, "fixture", ReadMode::Strict).is_ok());
    let step = (FIXTURE_MCAP.len() / 300).max(1);
    for n in (0..FIXTURE_MCAP.len()).step_by(step).chain([8, 9, 17, FIXTURE_MCAP.len() - 1]) {
        let cut = &FIXTURE_MCAP[..n];
        assert!(EpisodeReader::from_bytes(cut, "cut", ReadMode::Strict).is_err(), "cut at {n} read strictly");
        // Recovery either keeps a prefix or says why not; it never panics.
        let _ = EpisodeReader::from_bytes(cut, "cut", ReadMode::Recover);
    }
}
