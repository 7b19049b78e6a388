//! Hostile uploads against a real daemon (issue 33): the probes that crashed or ballooned it
//! (deep pickles, a memo bomb, a quadratic dict, an MCAP string claiming 4 GiB, zstd chunks of
//! zeros), truncations of a valid episode MCAP and DAPG pickle, random bytes, and seeded
//! mutations of both. Each answer must be a 4xx (or 201 for a mutation that is still a valid
//! demo) with a JSON `{"error"}` body, within 5 s, costing under 300 MB of peak resident memory
//! above what the daemon held before; the daemon stays healthy, its loop keeps ticking, and a
//! demo saved first is byte-identical at the end.

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::proc::Resident;
use common::{Daemon, TOKEN};
use serde_json::Value;

/// Peak resident memory one upload may cost above the daemon's resident size before it.
const PEAK_ABOVE_IDLE_BYTES: u64 = 300 << 20;
/// The longest an answer may take (the bound).
const ANSWER_WITHIN: Duration = Duration::from_secs(5);
/// Seeded mutations of each valid file.
const MUTATIONS: usize = 60;

/// A small deterministic generator (xorshift64*), so a failing case can be replayed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// One mutation of `valid`: a bit flip, a byte inserted or deleted, or a length-sized field
/// overwritten with a large or random value.
fn mutate(valid: &[u8], rng: &mut Rng) -> (String, Vec<u8>) {
    let mut b = valid.to_vec();
    let at = rng.below(b.len());
    match rng.below(4) {
        0 => {
            let bit = rng.below(8);
            b[at] ^= 1 << bit;
            (format!("bit {bit} of byte {at} flipped"), b)
        }
        1 => {
            let v = rng.next() as u8;
            b.insert(at, v);
            (format!("byte {v:#04x} inserted at {at}"), b)
        }
        2 => {
            b.remove(at);
            (format!("byte {at} deleted"), b)
        }
        _ => {
            let width = if rng.below(2) == 0 { 4 } else { 8 };
            let value: u64 = match rng.below(3) {
                0 => u64::MAX,
                1 => 0x7fff_ffff,
                _ => rng.next(),
            };
            let end = (at + width).min(b.len());
            let n = end - at;
            b[at..end].copy_from_slice(&value.to_le_bytes()[..n]);
            (format!("{width}-byte length at {at} set to {value:#x}"), b)
        }
    }
}

fn nested_tuples() -> Vec<u8> {
    let mut p = b"\x80\x02)".to_vec();
    p.extend(std::iter::repeat_n(0x85u8, 50_000));
    p.push(b'.');
    p
}

fn nested_lists() -> Vec<u8> {
    let mut p = vec![b']'; 100_000];
    p.extend(std::iter::repeat_n(b'a', 99_999));
    p.push(b'.');
    // An upload must start with the PROTO byte to be taken for a pickle.
    let mut with_proto = b"\x80\x02".to_vec();
    with_proto.extend(p);
    with_proto
}

/// Three levels of memo references (400 each) as a demo's `observations`.
fn memo_bomb() -> Vec<u8> {
    let mut out = b"\x80\x02]}X\x0c\x00\x00\x00observations]q\x00(".to_vec();
    for _ in 0..400 {
        out.push(b'G');
        out.extend(0.5f64.to_be_bytes());
    }
    out.extend(b"e0");
    for level in 1..3u8 {
        out.extend([b']', b'q', level, b'(']);
        for _ in 0..400 {
            out.extend([b'h', level - 1]);
        }
        out.push(b'e');
        if level < 2 {
            out.push(b'0');
        }
    }
    out.extend(b"sa.");
    out
}

/// A dict of `n` keys, one `SETITEM` each, in a list.
fn big_dict(n: usize) -> Vec<u8> {
    let mut p = b"\x80\x02]}".to_vec();
    for i in 0..n {
        let k = format!("k{i}");
        p.push(0x8c);
        p.push(k.len() as u8);
        p.extend(k.as_bytes());
        p.extend(b"K\x01s");
    }
    p.extend(b"a.");
    p
}

/// Magic, a Header, a Schema whose name claims ff ff ff ff bytes with two left, magic.
fn huge_schema_name() -> Vec<u8> {
    let mut f = b"\x89MCAP0\r\n".to_vec();
    for (op, body) in [(0x01u8, vec![0u8; 8]), (0x03, vec![1, 0, 0xff, 0xff, 0xff, 0xff, b'a', b'b'])] {
        f.push(op);
        f.extend((body.len() as u64).to_le_bytes());
        f.extend(body);
    }
    f.extend(b"\x89MCAP0\r\n");
    f
}

/// `chunks` zstd chunks each holding one message of `zeros` zero bytes.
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

/// When the loop's latest tick started (µs on the daemon's clock): it advances while the loop
/// ticks (`stats.ticks` counts a window of the last ticks and stops at its size).
fn ticks(d: &Daemon) -> u64 {
    d.get_json("/api/status")["state_host_us"].as_u64().expect("state_host_us")
}

/// Waits (bounded) for a tick after the one that started at `last`; returns its start.
fn next_tick(d: &Daemon, last: u64, after: &str) -> u64 {
    let t = Instant::now();
    loop {
        let now = ticks(d);
        if now > last {
            return now;
        }
        assert!(t.elapsed() < ANSWER_WITHIN, "the loop stopped ticking after {after}: still at {last} µs");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Uploads `bytes` and checks the answer, its time and what it cost; returns the status.
fn probe(d: &Daemon, mem: Resident, what: &str, bytes: &[u8], may_be_valid: bool) -> u16 {
    let ((code, body, took), peak) = mem.peak_above(|| {
        let t = Instant::now();
        let r = ureq::post(&d.url("/api/demos"))
            .set("Authorization", &format!("Bearer {TOKEN}"))
            .set("Content-Type", "application/octet-stream")
            .timeout(Duration::from_secs(60))
            .send_bytes(bytes);
        let (code, body) = common::status_body(r);
        (code, body, t.elapsed())
    });
    let text = String::from_utf8_lossy(&body);
    if !may_be_valid {
        eprintln!("{what}: {code} in {took:?}, peak +{} KB", peak >> 10);
    }
    assert!(took < ANSWER_WITHIN, "{what}: answered in {took:?}");
    assert!(peak < PEAK_ABOVE_IDLE_BYTES, "{what}: peak resident {} MB above idle", peak >> 20);
    if code == 201 && may_be_valid {
        return code;
    }
    assert!((400..500).contains(&code), "{what}: got {code}: {text}");
    let json: Value =
        serde_json::from_slice(&body).unwrap_or_else(|e| panic!("{what}: {code} body not JSON ({e}): {text}"));
    assert!(json["error"].as_str().is_some_and(|e| !e.is_empty()), "{what}: no error text: {json}");
    code
}

#[test]
fn hostile_uploads_are_refused_cheaply_and_leave_the_daemon_and_its_demos_intact() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(dir.path(), &[]);
    let mem = Resident::of(d.child.id());

    // A demo saved first: the bundled expert's episode, uploaded.
    let ep_path = dir.path().join("expert.mcap");
    let init = sim::InitSpace::Restrictive.sample_n(1, 5).remove(0);
    common::episodes::expert_episode(&ep_path, &init, 60);
    let (code, body) = d.upload(&std::fs::read(&ep_path).unwrap());
    assert_eq!(code, 201, "{body}");
    let id = body["demos"][0]["id"].as_i64().unwrap();
    let saved = d.download(&format!("/api/demos/{id}/file?format=mcap"));
    assert_eq!(saved.status, 200);
    let valid_mcap = saved.bytes.clone();
    let valid_pickle = d.download(&format!("/api/demos/{id}/file?format=dapg")).bytes;
    assert!(recordings::read_dapg_pickle(&valid_pickle).is_ok());

    let mut cases: Vec<(String, Vec<u8>, bool)> = vec![
        ("pickle: 50 000 nested tuples".into(), nested_tuples(), false),
        ("pickle: 100 000 nested lists".into(), nested_lists(), false),
        ("100 000 nested lists without PROTO".into(), nested_lists()[2..].to_vec(), false),
        ("pickle: three levels of 400 memo references".into(), memo_bomb(), false),
        ("pickle: a dict of 80 000 keys".into(), big_dict(80_000), false),
        ("mcap: a schema name of ff ff ff ff bytes".into(), huge_schema_name(), false),
        ("mcap: 16 zstd chunks of 50 MB of zeros".into(), zstd_zeros(16, 50_000_000), false),
    ];
    for (name, valid) in [("mcap", &valid_mcap), ("pickle", &valid_pickle)] {
        let step = (valid.len() / 25).max(1);
        for n in (1..valid.len()).step_by(step).chain([1, 2, 8, 9, valid.len() - 1]) {
            cases.push((format!("{name} cut to {n} bytes"), valid[..n].to_vec(), false));
        }
    }
    let mut rng = Rng(0x5eed_0033);
    for n in [1, 16, 1000, 60_000] {
        cases.push((format!("{n} random bytes"), rng.bytes(n), false));
        let mut as_pickle = b"\x80\x02".to_vec();
        as_pickle.extend(rng.bytes(n));
        cases.push((format!("PROTO and {n} random bytes"), as_pickle, false));
        let mut as_mcap = b"\x89MCAP0\r\n".to_vec();
        as_mcap.extend(rng.bytes(n));
        cases.push((format!("MCAP magic and {n} random bytes"), as_mcap, false));
    }
    for (name, valid) in [("mcap", &valid_mcap), ("pickle", &valid_pickle)] {
        for _ in 0..MUTATIONS {
            let (how, bytes) = mutate(valid, &mut rng);
            cases.push((format!("{name}: {how}"), bytes, true));
        }
    }

    let mut last_ticks = ticks(&d);
    let mut accepted = 0;
    for (i, (what, bytes, may_be_valid)) in cases.iter().enumerate() {
        if probe(&d, mem, what, bytes, *may_be_valid) == 201 {
            accepted += 1;
        }
        if i % 10 == 9 || i < 6 {
            assert_eq!(common::status_body(ureq::get(&d.url("/api/health")).call()).0, 200, "after {what}");
            last_ticks = next_tick(&d, last_ticks, what);
        }
    }
    eprintln!("{} cases, {accepted} mutations still valid and stored", cases.len());

    assert_eq!(common::status_body(ureq::get(&d.url("/api/health")).call()).0, 200);
    let after = d.download(&format!("/api/demos/{id}/file?format=mcap"));
    assert_eq!(after.status, 200);
    assert!(after.bytes == saved.bytes, "the demo saved first changed");
    let demos = d.get_json("/api/demos");
    assert_eq!(demos.as_array().unwrap().len(), 1 + accepted, "only valid uploads were stored");
}
