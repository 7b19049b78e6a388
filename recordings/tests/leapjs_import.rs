//! leapjs-playback import: the six vendored recordings (formats 0.1, 1 and the packed 2; one and
//! two hands; a grab and confidence sweep), values read off independently, and clean refusal
//! (nothing written) of corrupt, truncated, empty and foreign inputs.

mod common;

use std::path::Path;

use common::leapjs_dir;
use recordings::hand_model::rotate;
use recordings::{
    FieldProblem, FormatProblem, FrameReader, ImportError, PackedError, import_file_to_mcap, import_leapjs,
    import_leapjs_file,
};
use retarget::linalg::dist;
use retarget::{HandFrame, HandKind, Vec3};

/// Read off the decompressed JSON with Python, independently of this crate (lzstring 1.0.4 in
/// a throwaway venv, then `json`): for each recording, its `metadata.formatVersion`, the number
/// of frames (format 2: without the key map), hands over all frames, right hands, frames with
/// two hands, last − first `timestamp` (µs), and the first frame's `id`.
struct Expected {
    name: &'static str,
    format_version: f64,
    frames: usize,
    hands: usize,
    right_hands: usize,
    two_hand_frames: usize,
    duration_us: i64,
    first_id: u64,
}

const fn row(
    name: &'static str,
    format_version: f64,
    [frames, hands, right_hands, two_hand_frames]: [usize; 4],
    duration_us: i64,
    first_id: u64,
) -> Expected {
    Expected { name, format_version, frames, hands, right_hands, two_hand_frames, duration_us, first_id }
}

const EXPECTED: [Expected; 6] = [
    row("HandSplay-110fps", 1.0, [288, 288, 288, 0], 2648243, 56824),
    row("confidence-demo-eighth-res", 0.1, [135, 135, 135, 0], 9906344, 130830),
    row("confidence2-49fps", 0.1, [171, 303, 132, 132], 3503599, 75360),
    row("grab", 0.1, [374, 374, 374, 0], 3304141, 139225),
    row("pinch-57fps", 2.0, [133, 133, 133, 0], 2350136, 171719),
    row("wave", 0.1, [111, 111, 111, 0], 954000, 148271),
];

fn recording(name: &str) -> std::path::PathBuf {
    leapjs_dir().join(format!("{name}.json.lz"))
}

fn assert_close(a: Vec3, b: Vec3, tol: f64, what: &str) {
    assert!(dist(a, b) <= tol, "{what}: {a:?} vs {b:?}");
}

/// Structural invariants every imported hand must satisfy.
fn check_geometry(f: &HandFrame, name: &str) {
    f.validate().unwrap_or_else(|e| panic!("{name} frame {}: {e}", f.frame_id));
    assert_eq!(f.host_time_us, 0);
    for h in &f.hands {
        let at = format!("{name} frame {} hand {}", f.frame_id, h.id);
        let q = h.palm.orientation;
        assert_close(rotate(q, [0.0, -1.0, 0.0]), h.palm.normal, 1e-9, &format!("{at} orientation vs normal"));
        assert_close(rotate(q, [0.0, 0.0, -1.0]), h.palm.direction, 1e-9, &format!("{at} orientation vs direction"));
        assert!(h.digits[0].bones[0].length_mm() < 1e-9, "{at}: thumb metacarpal has zero length");
        for (di, d) in h.digits.iter().enumerate() {
            for i in 0..3 {
                assert_eq!(d.bones[i].next_joint_mm, d.bones[i + 1].prev_joint_mm, "{at} digit {di}: chain");
            }
            if di > 0 {
                let len = d.bones[0].length_mm();
                assert!((25.0..120.0).contains(&len), "{at} digit {di}: metacarpal {len} mm");
            }
            // Bone rotations point −z along the bone.
            for b in &d.bones[1..] {
                if let Some(dir) = b.direction() {
                    // Format 2's bases are rounded to 6 digits, like its joints.
                    assert_close(rotate(b.rotation, [0.0, 0.0, -1.0]), dir, 1e-4, &format!("{at} digit {di} rotation"));
                }
            }
        }
        assert_close(h.arm.next_joint_mm, h.palm.position_mm, 80.0, &format!("{at}: wrist near palm"));
        assert!((150.0..420.0).contains(&h.arm.length_mm()), "{at}: forearm {}", h.arm.length_mm());
        assert!((50.0..130.0).contains(&h.palm.width_mm), "{at}: palm width {}", h.palm.width_mm);
    }
}

#[test]
fn every_vendored_recording_imports_with_the_counts_read_off_independently() {
    let on_disk = std::fs::read_dir(leapjs_dir())
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "lz"))
        .count();
    assert_eq!(on_disk, EXPECTED.len(), "every vendored recording is in the table");
    for Expected { name, format_version, frames, hands, right_hands, two_hand_frames, duration_us, first_id } in
        EXPECTED
    {
        let r = import_leapjs_file(recording(name)).unwrap_or_else(|e| panic!("{e}"));
        let f = &r.frames;
        assert_eq!(f.len(), frames, "{name} frames");
        assert_eq!(f.iter().map(|x| x.hands.len()).sum::<usize>(), hands, "{name} hands");
        let right = f.iter().flat_map(|x| &x.hands).filter(|h| h.kind == HandKind::Right).count();
        assert_eq!(right, right_hands, "{name} right hands");
        assert_eq!(f.iter().filter(|x| x.hands.len() == 2).count(), two_hand_frames, "{name} two-hand frames");
        assert_eq!(f[f.len() - 1].device_time_us - f[0].device_time_us, duration_us, "{name} duration");
        assert_eq!(f[0].frame_id, first_id, "{name} first id");
        assert!(f.windows(2).all(|w| w[1].device_time_us > w[0].device_time_us), "{name} time order");
        for frame in f {
            check_geometry(frame, name);
        }
        assert_eq!(r.format_version, format_version, "{name} formatVersion");
    }
}

#[test]
fn object_format_values_come_through_unchanged() {
    // grab.json (format 0.1) frames[0], read off with Python: hand 12 (right), pointables 120
    // (thumb), 121.
    let r = import_leapjs_file(recording("grab")).unwrap();
    let h = &r.frames[0].hands[0];
    assert_eq!((h.id, h.kind), (12, HandKind::Right));
    assert_eq!(r.frames[0].device_time_us, 12_439_534_551);
    assert_eq!(h.palm.position_mm, [70.998, 185.083, 12.2664]);
    assert_eq!(h.palm.stabilized_position_mm, [62.3014, 180.818, 15.1865]);
    assert_eq!(h.palm.velocity_mm_s, [34.1876, 30.4741, -5.80419]);
    assert_eq!((h.confidence, h.grab_strength, h.pinch_strength), (0.988509, 0.0, 0.0));
    assert_eq!(h.visible_time_us, 3_971_890);
    let thumb = &h.digits[0];
    assert_eq!(thumb.bones[0].prev_joint_mm, [53.3249, 144.191, 53.2631]);
    assert_eq!(thumb.bones[0].next_joint_mm, [53.3249, 144.191, 53.2631]);
    assert_eq!(thumb.bones[1].next_joint_mm, [17.5858, 154.148, 33.5763]);
    assert_eq!(thumb.bones[3].next_joint_mm, [-31.1417, 164.36, 12.3743]);
    assert_eq!(thumb.bones[2].width_mm, 19.6875);
    assert!(thumb.is_extended);
    let index = &h.digits[1];
    assert_eq!(index.bones[1].prev_joint_mm, [42.8462, 197.269, 8.75262]);
    assert_eq!(index.bones[1].next_joint_mm, [37.0016, 226.43, -23.0951]);
    assert_eq!(index.bones[3].next_joint_mm, [30.8469, 253.886, -58.2497]);
    assert_eq!(index.bones[0].width_mm, 18.8055);
    // Leap's normal and direction are orthogonal to 1e-6, so the stored ones barely move.
    assert_close(h.palm.normal, [-0.131365, -0.683878, -0.717673], 1e-5, "normal");
    assert_close(h.palm.direction, [-0.147258, 0.729377, -0.668075], 1e-6, "direction");
}

#[test]
fn a_recording_without_confidence_imports_it_as_one() {
    // Leap 2.0.0 recordings (leapjs-playback's brian.json) have no `confidence`: the same
    // recording as wave.json with the field removed from every hand.
    let json = plain_json("wave");
    let mut doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mut removed = 0;
    for f in doc["frames"].as_array_mut().unwrap() {
        for h in f["hands"].as_array_mut().unwrap() {
            removed += h.as_object_mut().unwrap().remove("confidence").is_some() as usize;
        }
    }
    assert_eq!(removed, 111, "wave has one hand in each of its 111 frames");
    let with = import_leapjs(json.as_bytes()).unwrap();
    assert!(with.iter().flat_map(|f| &f.hands).any(|h| h.confidence < 1.0), "wave's own confidences vary");
    let without = import_leapjs(doc.to_string().as_bytes()).unwrap();
    assert!(without.iter().flat_map(|f| &f.hands).all(|h| h.confidence == 1.0));
    assert_eq!(without.len(), with.len());
}

/// The decompressed JSON text of a vendored recording.
fn plain_json(name: &str) -> String {
    let lz = std::fs::read_to_string(recording(name)).unwrap();
    String::from_utf16(&lz_str::decompress_from_base64(&lz).unwrap()).unwrap()
}

#[test]
fn two_hand_recordings_keep_both_hands() {
    let r = import_leapjs_file(recording("confidence2-49fps")).unwrap();
    let two: Vec<&HandFrame> = r.frames.iter().filter(|f| f.hands.len() == 2).collect();
    assert_eq!(two.len(), 132);
    for f in two {
        let kinds: Vec<HandKind> = f.hands.iter().map(|h| h.kind).collect();
        assert!(kinds.contains(&HandKind::Left) && kinds.contains(&HandKind::Right), "frame {}", f.frame_id);
        assert!(f.primary_hand(false).is_some_and(|h| h.kind == HandKind::Right));
        // The two hands are different hands, far apart.
        assert!(dist(f.hands[0].palm.position_mm, f.hands[1].palm.position_mm) > 50.0);
    }
    // A left hand's thumb lies on the +x side of its palm frame (mirror of the right hand):
    // x = normal × direction points from the thumb to the little finger for a right hand.
    for h in r.frames.iter().flat_map(|f| &f.hands) {
        let q = h.palm.orientation;
        let x = rotate(q, [1.0, 0.0, 0.0]);
        let thumb = h.digits[0].bones[1].prev_joint_mm;
        let pinky = h.digits[4].bones[1].prev_joint_mm;
        let side = (0..3).map(|i| (pinky[i] - thumb[i]) * x[i]).sum::<f64>();
        match h.kind {
            HandKind::Right => assert!(side > 0.0),
            HandKind::Left => assert!(side < 0.0),
        }
    }
}

#[test]
fn packed_format_2_uses_carp_btip_and_bases() {
    // pinch-57fps frames[1] (the first frame after the key map), pointable 871 (index), read
    // off with Python.
    let r = import_leapjs_file(recording("pinch-57fps")).unwrap();
    assert_eq!(r.format_version, 2.0);
    let f = &r.frames[0];
    assert_eq!((f.frame_id, f.device_time_us), (171719, 11_086_766_568));
    let h = &f.hands[0];
    assert_eq!((h.id, h.kind, h.confidence, h.visible_time_us), (87, HandKind::Right, 1.0, 0));
    let index = &h.digits[1];
    assert_eq!(index.bones[0].prev_joint_mm, [34.3492, 146.189, 60.604], "carpPosition");
    assert_eq!(index.bones[0].next_joint_mm, [16.3391, 189.788, 7.17147], "mcpPosition");
    assert_eq!(index.bones[1].next_joint_mm, [8.19123, 213.282, -26.2072], "pipPosition");
    assert_eq!(index.bones[3].next_joint_mm, [-3.69838, 221.984, -62.9775], "btipPosition");
    // Proximal bone basis rows x [0.928119 -0.157425 -0.337362], z [0.195754 -0.56444 0.801928].
    let q = index.bones[1].rotation;
    assert_close(rotate(q, [0.0, 0.0, 1.0]), [0.195754, -0.56444, 0.801928], 1e-5, "zBasis");
    assert_close(rotate(q, [1.0, 0.0, 0.0]), [0.928119, -0.157425, -0.337362], 1e-5, "xBasis");
    // No width in format 2: the documented defaults.
    assert_eq!(index.bones[2].width_mm, recordings::hand_model::DEFAULT_DIGIT_WIDTHS_MM[1]);
    // No timeVisible: time since the hand first appeared.
    let last = r.frames.last().unwrap();
    assert_eq!(last.hands[0].visible_time_us, 2_350_136);
}

#[test]
fn plain_json_imports_like_the_lz_file() {
    let dir = tempfile::tempdir().unwrap();
    let json = plain_json("wave");
    let plain = dir.path().join("wave.json");
    std::fs::write(&plain, &json).unwrap();
    let a = import_leapjs_file(recording("wave")).unwrap();
    let b = import_leapjs_file(&plain).unwrap();
    assert_eq!(a, b);
    assert_eq!(import_leapjs(json.as_bytes()).unwrap(), a.frames);
}

#[test]
fn import_to_mcap_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("confidence2-49fps.mcap");
    let summary = import_file_to_mcap(recording("confidence2-49fps"), &out).unwrap();
    assert_eq!((summary.frames, summary.hands, summary.right_hands, summary.two_hand_frames), (171, 303, 132, 132));
    assert_eq!(summary.duration_us, 3_503_599);
    assert_eq!(summary.bytes, std::fs::metadata(&out).unwrap().len());
    let back = FrameReader::open(&out).unwrap();
    assert_eq!(back.frames(), &import_leapjs_file(recording("confidence2-49fps")).unwrap().frames[..]);
    assert_eq!(names_in(dir.path()), vec!["confidence2-49fps.mcap"], "no temporary file left");
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// Imports `bytes` as file `name`; asserts it fails, that nothing but the input is left in the
/// directory, and returns the error.
fn refused(name: &str, bytes: &[u8]) -> ImportError {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join(name);
    std::fs::write(&input, bytes).unwrap();
    let err = import_file_to_mcap(&input, dir.path().join("out.mcap")).unwrap_err();
    assert_eq!(names_in(dir.path()), vec![name.to_string()], "{name}: output written despite {err}");
    assert!(err.to_string().contains(&input.display().to_string()), "error names the file: {err}");
    err
}

#[test]
fn bad_inputs_give_clear_errors_and_write_nothing() {
    let lz = std::fs::read(recording("wave")).unwrap();

    assert!(matches!(refused("empty.json.lz", b""), ImportError::Empty { .. }));
    assert!(matches!(refused("blank.json", b"  \n"), ImportError::Empty { .. }));

    let e = refused("truncated.json.lz", &lz[..lz.len() / 2]);
    assert!(matches!(e, ImportError::Format { .. }) && e.to_string().contains("truncated"), "{e}");

    let mut corrupt = lz.clone();
    for b in corrupt[1000..1100].iter_mut() {
        *b = if *b == b'A' { b'B' } else { b'A' };
    }
    assert!(matches!(refused("corrupt.json.lz", &corrupt), ImportError::Format { .. } | ImportError::Frame { .. }));

    let e = refused("image.png", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR");
    assert!(e.to_string().contains("neither JSON nor LZ-string base64"), "{e}");

    let mcap = {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.mcap");
        import_file_to_mcap(recording("wave"), &p).unwrap();
        std::fs::read(p).unwrap()
    };
    assert!(refused("already.mcap", &mcap).to_string().contains("this is an MCAP file"));

    assert!(refused("other.json", br#"{"a": 1}"#).to_string().contains("no `frames` array"));
    assert!(refused("nothing.json", br#"{"metadata": {}, "frames": []}"#).to_string().contains("no frames"));
    assert!(refused("cut.json", br#"{"metadata": {}, "frames": [{"id": 1,"#).to_string().contains("not JSON"));

    // A frame whose hand lacks palmNormal: the frame and field are named.
    let frame = |extra: &str| {
        format!(
            r#"{{"id": 5, "timestamp": 100, "hands": [{{"id": 3, "type": "right", "palmPosition": [0, 200, 0],
                "direction": [0, 0, -1] {extra}}}], "pointables": []}}"#
        )
    };
    let doc = format!(
        r#"{{"metadata": {{"formatVersion": 1}}, "frames": [{}, {}]}}"#,
        frame(r#", "palmNormal": [0, -1, 0]"#),
        frame("")
    );
    let e = refused("fields.json", doc.as_bytes());
    assert!(matches!(e, ImportError::Frame { frame_index: 0, frame_id: Some(5), .. }), "{e}");
    assert!(e.to_string().contains("hand 3 has no thumb pointable"), "{e}");
    let ImportError::Frame { reason, .. } = &e else { panic!("{e}") };
    assert_eq!(reason.at, "hands[0]");
    assert_eq!(reason.problem, FieldProblem::NoPointable { hand: 3, finger: "thumb" });
    // A real recording with one field removed from frames[3].
    let json = String::from_utf16(&lz_str::decompress_from_base64(std::str::from_utf8(&lz).unwrap()).unwrap()).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    doc["frames"][3]["hands"][0].as_object_mut().unwrap().remove("palmNormal");
    let e = refused("fields2.json", doc.to_string().as_bytes());
    assert!(matches!(e, ImportError::Frame { frame_index: 3, .. }), "{e}");
    assert!(e.to_string().contains("hands[0]: missing `palmNormal`"), "{e}");
    let ImportError::Frame { reason, .. } = &e else { panic!("{e}") };
    assert_eq!(reason.problem, FieldProblem::Missing { key: "palmNormal".into() });
    doc["frames"][3]["hands"][0]["palmNormal"] = serde_json::json!([0.0, f64::MAX, 0.0]);
    doc["frames"][5]["pointables"][2]["tipPosition"] = serde_json::json!([1.0, "x", 2.0]);
    let e = refused("fields3.json", doc.to_string().as_bytes());
    assert!(e.to_string().contains("frame 3"), "{e}");
    // A string inside a vector: the path and the value found.
    doc["frames"][3]["hands"][0]["palmNormal"] = serde_json::json!([0.0, -1.0, 0.0]);
    let e = refused("fields4.json", doc.to_string().as_bytes());
    let ImportError::Frame { frame_index: 5, reason, .. } = &e else { panic!("{e}") };
    assert_eq!(
        reason.problem,
        FieldProblem::Type { expected: "a number", found: "\"x\"".into() },
        "the wrong value is carried: {e}"
    );
}

#[test]
fn refusals_carry_what_was_found() {
    let e = import_leapjs(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap_err();
    let ImportError::Format { reason, .. } = &e else { panic!("{e}") };
    assert!(
        matches!(reason, FormatProblem::NotText { byte: 0x89, position: 0, head } if head[..4] == *b"\x89PNG"),
        "{reason:?}"
    );
    assert!(e.to_string().contains("(byte 0x89 at 0; the file starts 89 50 4e 47 0d 0a 1a 0a)"), "{e}");

    // Format 2: a hand record with one value where the key map has two keys.
    let doc = br#"{"metadata": {"formatVersion": 2},
        "frames": [["id", "timestamp", {"hands": [["id", "type"]]}], [1, 100, [[3]]]]}"#;
    let e = import_leapjs(doc).unwrap_err();
    let ImportError::Frame { frame_index: 1, frame_id: None, reason, .. } = &e else { panic!("{e}") };
    let length = PackedError::Length { values: 1, keys: 2 };
    let expected = PackedError::Item { key: "hands".into(), index: 0, reason: Box::new(length) };
    assert_eq!(reason.problem, FieldProblem::Packed(expected));
    assert!(e.to_string().ends_with("frame 1: hands[0]: packed record has 1 values but the key map has 2 keys"), "{e}");
}
