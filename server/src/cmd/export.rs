//! `dexrec export`: episodes (files, or the demos of a store) as a hand_dapg demo pickle
//! (`--format dapg`), a LeRobot v3.0 dataset (`lerobot`) or a Minari dataset (`minari`).
//! Nothing is written unless every episode converts; a dataset is of one task, read from the
//! episodes (`--task` only checks it).

use anyhow::Context;
use recordings::{Episode, EpisodeReader, ReadMode, read_demo_file, write_dapg_pickle_file};
use sim::AdroitModel;

use crate::cli::{ExportArgs, ExportFormat};

/// Runs the command.
pub fn run(args: &ExportArgs) -> anyhow::Result<()> {
    match args.format {
        ExportFormat::Dapg => dapg(args),
        ExportFormat::Lerobot | ExportFormat::Minari => dataset(args),
    }
}

fn dapg(args: &ExportArgs) -> anyhow::Result<()> {
    let mut demos = Vec::new();
    if args.store.is_some() || !args.demos.is_empty() {
        let model = AdroitModel::load()?;
        for (name, ep) in store_episodes(args, &model)? {
            demos.push(recordings::DapgDemo::from_episode(&ep).with_context(|| name.clone())?);
        }
    } else {
        anyhow::ensure!(!args.episodes.is_empty(), "give episode files, or --store DIR (and --demos IDS)");
        for p in &args.episodes {
            demos.extend(read_demo_file(p).with_context(|| format!("reading {}", p.display()))?);
        }
    }
    let bytes = write_dapg_pickle_file(&demos, &args.output)?;
    let steps: usize = demos.iter().map(|d| d.len()).sum();
    tracing::info!(demos = demos.len(), steps, bytes, "wrote {}", args.output.display());
    if args.json {
        println!("{}", serde_json::json!({"path": args.output, "demos": demos.len(), "steps": steps, "bytes": bytes}));
    }
    Ok(())
}

/// The demos of `--store` (all, or `--demos`), read back and checked, as episodes named
/// `demo N`.
fn store_episodes(args: &ExportArgs, model: &AdroitModel) -> anyhow::Result<Vec<(String, Episode)>> {
    let dir = args.store.clone().unwrap_or_else(|| "data".into());
    anyhow::ensure!(
        dir.join("index.sqlite").exists(),
        "{}: no demo store here (index.sqlite is missing); give the --data dir of `dexrec serve`",
        dir.display()
    );
    let store = capture::store::Store::open(&dir)?;
    let mut records = store.list()?;
    records.sort_by_key(|r| r.id);
    if !args.demos.is_empty() {
        for id in &args.demos {
            anyhow::ensure!(records.iter().any(|r| r.id == *id), "{}: there is no demo {id}", dir.display());
        }
        records.retain(|r| args.demos.contains(&r.id));
    }
    anyhow::ensure!(!records.is_empty(), "{}: no demos to export", dir.display());
    let mut out = Vec::with_capacity(records.len());
    for rec in records {
        let name = format!("demo {}", rec.id);
        let stored = store.read_verified(&rec)?.map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        let (bytes, file) = capture::demo_file::served(model, &rec, stored, capture::demo_file::DemoFormat::Mcap)?;
        let ep = EpisodeReader::from_bytes(&bytes, &file, ReadMode::Recover).with_context(|| name.clone())?;
        out.push((name, ep));
    }
    Ok(out)
}

/// The task an episode is of, from its meta.
fn episode_task(ep: &Episode) -> sim::Task {
    ep.meta.task
}

fn dataset(args: &ExportArgs) -> anyhow::Result<()> {
    let model = AdroitModel::load()?;
    let episodes = if args.store.is_some() || !args.demos.is_empty() {
        store_episodes(args, &model)?
    } else {
        anyhow::ensure!(!args.episodes.is_empty(), "give episode MCAP files, or --store DIR (and --demos IDS)");
        let mut out = Vec::with_capacity(args.episodes.len());
        for p in &args.episodes {
            let ep = EpisodeReader::open_with(p, ReadMode::Strict)
                .with_context(|| format!("{}: not an episode MCAP (record one with `dexrec serve`)", p.display()))?;
            out.push((p.display().to_string(), ep));
        }
        out
    };
    let task = recordings::tabular::common_task(
        &args.output.display().to_string(),
        episodes.iter().map(|(name, ep)| (name.as_str(), episode_task(ep))),
    )?;
    if let Some(asked) = args.task {
        anyhow::ensure!(asked == task, "--task {asked}, but the episodes are {task} episodes");
    }
    let task_model = if task == sim::Task::Relocate { model.task_model().clone() } else { sim::TaskModel::load(task)? };
    let summary = match args.format {
        ExportFormat::Lerobot => {
            let mut opts = recordings::lerobot::LeRobotOptions::for_task(task);
            if let Some(text) = &args.task_text {
                opts.task_text = text.clone();
            }
            serde_json::to_value(recordings::lerobot::write_lerobot(&task_model, &episodes, &args.output, &opts)?)?
        }
        ExportFormat::Minari => {
            let mut opts = recordings::minari::MinariOptions::for_task(task);
            if let Some(id) = &args.dataset_id {
                opts.dataset_id = id.clone();
            }
            serde_json::to_value(recordings::minari::write_minari(&task_model, &episodes, &args.output, &opts)?)?
        }
        ExportFormat::Dapg => return dapg(args),
    };
    if args.json {
        println!("{summary}");
    } else {
        println!("wrote {}: {summary}", args.output.display());
    }
    Ok(())
}
