//! `dexrec import`: a leapjs-playback recording → raw-frame MCAP (atomic: nothing on error), or
//! a LeRobot / Minari dataset → demos in the local store, one per episode. A dataset's episodes
//! are all read, checked and converted (states replayed from each initial state, as for an
//! uploaded DAPG pickle) before the first is stored.

use protocol::{DemoMode, SystemTag};
use std::path::Path;

use anyhow::Context;
use clock::{Clock, SystemClock};
use sim::AdroitModel;

use crate::cli::{ImportArgs, ImportFormat};

/// Runs the command.
pub fn run(args: &ImportArgs) -> anyhow::Result<()> {
    match args.format.unwrap_or_else(|| detect(&args.file)) {
        ImportFormat::Leapjs => leapjs(args),
        f => dataset(args, f),
    }
}

/// What `path` is: a directory with `meta/` is LeRobot, any other directory Minari (whose
/// reader says what it lacks), a file leapjs.
fn detect(path: &Path) -> ImportFormat {
    if !path.is_dir() {
        ImportFormat::Leapjs
    } else if path.join("meta").is_dir() {
        ImportFormat::Lerobot
    } else {
        ImportFormat::Minari
    }
}

fn dataset(args: &ImportArgs, format: ImportFormat) -> anyhow::Result<()> {
    anyhow::ensure!(args.output.is_none(), "-o is for leapjs recordings; datasets go into the store at --data");
    let model = AdroitModel::load()?;
    let (demos, tag) = match format {
        ImportFormat::Lerobot => (recordings::lerobot::read_lerobot(&model, &args.file)?, SystemTag::Lerobot),
        _ => (recordings::minari::read_minari(&args.file)?, SystemTag::Minari),
    };
    let now = SystemClock.wall_us();
    let canonical = capture::demo_file::canonical_dapg(
        &model,
        &demos,
        &args.operator,
        DemoMode::Imported,
        now,
        &[SystemTag::Imported, tag],
    )
    .with_context(|| format!("{}: converting its episodes", args.file.display()))?;
    let store = capture::store::Store::open(&args.data)?;
    let mut ids = Vec::with_capacity(canonical.len());
    for c in canonical {
        ids.push(store.insert(c.demo, &c.mcap, "mcap")?.id);
    }
    let summary = serde_json::json!({"input": args.file, "format": tag.to_string(), "store": args.data, "demos": ids});
    if args.json {
        println!("{summary}");
    } else {
        println!("{}: {} episodes → demos {:?} in {}", args.file.display(), ids.len(), ids, args.data.display());
    }
    Ok(())
}

fn leapjs(args: &ImportArgs) -> anyhow::Result<()> {
    let output = args.output.as_ref().context("-o OUT.mcap: where the imported frames go")?;
    let s = recordings::import_file_to_mcap(&args.file, output)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "input": args.file, "output": output, "format_version": s.format_version, "frames": s.frames,
                "hands": s.hands, "right_hands": s.right_hands, "two_hand_frames": s.two_hand_frames,
                "duration_us": s.duration_us, "bytes": s.bytes,
            })
        );
    } else {
        println!(
            "{} → {}: {} frames ({} with two hands), {:.2} s, format {}",
            args.file.display(),
            output.display(),
            s.frames,
            s.two_hand_frames,
            s.duration_us as f64 / 1e6,
            s.format_version
        );
    }
    Ok(())
}
