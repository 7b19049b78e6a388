//! `dexrec import`: leapjs-playback recording → raw-frame MCAP (atomic: nothing on error).

use crate::cli::ImportArgs;

/// Runs the command.
pub fn run(args: &ImportArgs) -> anyhow::Result<()> {
    let s = recordings::import_file_to_mcap(&args.file, &args.output)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "input": args.file, "output": args.output, "format_version": s.format_version, "frames": s.frames,
                "hands": s.hands, "right_hands": s.right_hands, "two_hand_frames": s.two_hand_frames,
                "duration_us": s.duration_us, "bytes": s.bytes,
            })
        );
    } else {
        println!(
            "{} → {}: {} frames ({} with two hands), {:.2} s, format {}",
            args.file.display(),
            args.output.display(),
            s.frames,
            s.two_hand_frames,
            s.duration_us as f64 / 1e6,
            s.format_version
        );
    }
    Ok(())
}
