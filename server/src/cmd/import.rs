//! `dexrec import`: a leapjs-playback recording → raw-frame MCAP (atomic: nothing on error), a
//! DAPG pickle of any task (`--task`, or the task its keys say) → one episode MCAP per demo in
//! `-o DIR` with its replay check (relocate ones may go into the store instead), or a LeRobot /
//! Minari dataset → demos in the local store, one per episode. A dataset's episodes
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
    let format = args.format.unwrap_or_else(|| detect(&args.file));
    anyhow::ensure!(
        args.task.is_none() || format == ImportFormat::Dapg,
        "--task is for DAPG pickles; {} is not one",
        args.file.display()
    );
    match format {
        ImportFormat::Leapjs => leapjs(args),
        ImportFormat::Dapg => dapg(args),
        f => dataset(args, f),
    }
}

/// A DAPG pickle: every demo as an episode of its task (states replayed in that task's env,
/// the replay check printed per demo), into `-o DIR` as `demo-NNN.mcap`, or, for relocate,
/// into the store.
fn dapg(args: &ImportArgs) -> anyhow::Result<()> {
    let name = args.file.display().to_string();
    let bytes = std::fs::read(&args.file).with_context(|| name.clone())?;
    let demos = recordings::read_dapg_pickle_as(&bytes, args.task).with_context(|| name.clone())?;
    let task = demos.first().map_or(sim::Task::Relocate, |d| d.task());
    let now = SystemClock.wall_us();
    let Some(dir) = &args.output else {
        anyhow::ensure!(
            task == sim::Task::Relocate,
            "{name}: a {task} pickle: give -o DIR for its episode MCAPs (the demo store holds relocate demos)"
        );
        let named: Vec<recordings::ImportedEpisode> =
            demos.into_iter().enumerate().map(|(i, d)| (format!("demos[{i}]"), d, None)).collect();
        let model = AdroitModel::load()?;
        let canonical = capture::demo_file::canonical_dapg(
            &model,
            &named,
            &args.operator,
            DemoMode::Imported,
            now,
            &[SystemTag::Imported, SystemTag::Dapg],
        )
        .with_context(|| format!("{name}: converting its demos"))?;
        let store = capture::store::Store::open(&args.data)?;
        let mut ids = Vec::with_capacity(canonical.len());
        let mut checks = Vec::with_capacity(canonical.len());
        for c in canonical {
            checks.extend(c.replay);
            ids.push(store.insert(c.demo, &c.mcap, "mcap")?.id);
        }
        let summary = serde_json::json!({"input": args.file, "format": "dapg", "task": task, "store": args.data,
            "demos": ids, "replay": checks});
        if args.json {
            println!("{summary}");
        } else {
            println!("{name}: {} relocate demos → demos {ids:?} in {}", ids.len(), args.data.display());
        }
        return Ok(());
    };
    let model = sim::TaskModel::load(task)?;
    let origin = recordings::DapgOrigin {
        operator: args.operator.clone(),
        mode: DemoMode::Imported.to_string(),
        start_wall_time_us: now,
        tags: [SystemTag::Imported, SystemTag::Dapg].iter().map(|t| t.to_string()).collect(),
        software_version: format!("dexrec {}", env!("CARGO_PKG_VERSION")),
    };
    let mut episodes = Vec::with_capacity(demos.len());
    for (i, d) in demos.iter().enumerate() {
        let path = format!("demos[{i}]");
        episodes.push(recordings::episode_from_dapg(&model, d, &origin, &path).with_context(|| name.clone())?);
    }
    std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    let mut files = Vec::with_capacity(episodes.len());
    for (i, (ep, check)) in episodes.iter().enumerate() {
        let file = dir.join(format!("demo-{i:03}.mcap"));
        recordings::write_episode_file(ep, &file, &recordings::WriterOptions::default())?;
        if !args.json {
            println!("{} ({} steps): {}", file.display(), ep.steps.len(), check.describe());
        }
        files.push(file);
    }
    let checks: Vec<&recordings::ReplayCheck> = episodes.iter().map(|(_, c)| c).collect();
    if args.json {
        println!(
            "{}",
            serde_json::json!({"input": args.file, "format": "dapg", "task": task, "output": dir, "episodes": files,
                "replay": checks})
        );
    } else {
        println!("{name}: {} {task} demos → {}", files.len(), dir.display());
    }
    Ok(())
}

/// What `path` is: a directory with `meta/` is LeRobot, any other directory Minari (whose
/// reader says what it lacks), a file leapjs.
fn detect(path: &Path) -> ImportFormat {
    if !path.is_dir() {
        let mut head = [0u8; 1];
        let pickle = std::fs::File::open(path).and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head)).is_ok()
            && head[0] == 0x80;
        if pickle { ImportFormat::Dapg } else { ImportFormat::Leapjs }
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
