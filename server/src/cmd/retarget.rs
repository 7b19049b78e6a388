//! `dexrec retarget`: frames of an MCAP recording → one JSON line per frame with the 30
//! normalised actions (and, with `--joints`, named joint targets).

use std::io::Write;

use recordings::{FrameReader, ReadMode};
use retarget::{LeftHand, Retargeter};
use serde_json::json;

use crate::cli::RetargetArgs;

/// Runs the command.
pub fn run(args: &RetargetArgs) -> anyhow::Result<()> {
    let frames = FrameReader::open_with(&args.file, ReadMode::Strict)?.into_frames();
    let model = sim::AdroitModel::load()?;
    let mut r = Retargeter::new(sim::limits_from_model(&model)?);
    if args.no_filter {
        r = r.without_filter();
    }
    if args.mirror_left {
        r = r.with_left_hand(LeftHand::Mirror);
    }
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for f in &frames {
        let o = r.update(f);
        let mut line = json!({
            "frame_id": f.frame_id,
            "time_us": f.device_time_us,
            "status": o.status,
            "action": o.action.to_vec(),
        });
        if args.joints {
            let joints: serde_json::Map<String, serde_json::Value> =
                o.targets.named().map(|(n, v)| (n.to_string(), json!(v))).collect();
            line["joints"] = serde_json::Value::Object(joints);
        }
        writeln!(out, "{line}")?;
    }
    out.flush()?;
    Ok(())
}
