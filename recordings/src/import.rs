//! Importing leapjs-playback files: read, convert ([`crate::leapjs`]), and write the raw-frame
//! MCAP atomically (a temporary file beside the output, renamed on success), so a corrupt,
//! truncated, empty or foreign input writes nothing.

use std::io::BufWriter;
use std::path::Path;

use retarget::HandKind;

use crate::error::{ImportError, WriteError};
use crate::frames::FrameWriter;
use crate::leapjs::{LeapjsRecording, parse_leapjs};
use crate::sink::WriterOptions;
use crashsafe::AtomicFile;

/// What an import converted.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    /// `metadata.formatVersion` of the input.
    pub format_version: f64,
    /// Frames written.
    pub frames: usize,
    /// Hands over all frames.
    pub hands: usize,
    /// Right hands over all frames.
    pub right_hands: usize,
    /// Frames holding two or more hands.
    pub two_hand_frames: usize,
    /// Last minus first device timestamp, µs.
    pub duration_us: i64,
    /// Output size in bytes (0 when nothing was written).
    pub bytes: u64,
}

impl ImportSummary {
    /// Counts over a decoded recording.
    pub fn of(recording: &LeapjsRecording) -> Self {
        let f = &recording.frames;
        let duration_us = match (f.first(), f.last()) {
            (Some(a), Some(b)) => b.device_time_us - a.device_time_us,
            _ => 0,
        };
        ImportSummary {
            format_version: recording.format_version,
            frames: f.len(),
            hands: f.iter().map(|x| x.hands.len()).sum(),
            right_hands: f.iter().flat_map(|x| &x.hands).filter(|h| h.kind == HandKind::Right).count(),
            two_hand_frames: f.iter().filter(|x| x.hands.len() >= 2).count(),
            duration_us,
            bytes: 0,
        }
    }
}

/// Reads and converts a `.json.lz` or `.json` leapjs-playback file.
pub fn import_leapjs_file(path: impl AsRef<Path>) -> Result<LeapjsRecording, ImportError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io { file: file.clone(), source })?;
    parse_leapjs(&bytes, &file)
}

/// `dexrec import`: converts `input` to a raw-frame MCAP at `output` with default
/// [`WriterOptions`]. On any error nothing is left at `output`.
pub fn import_file_to_mcap(input: impl AsRef<Path>, output: impl AsRef<Path>) -> Result<ImportSummary, ImportError> {
    import_file_to_mcap_with(input, output, &WriterOptions::default())
}

/// Like [`import_file_to_mcap`] with explicit writer options (e.g. Foxglove poses).
pub fn import_file_to_mcap_with(
    input: impl AsRef<Path>,
    output: impl AsRef<Path>,
    opts: &WriterOptions,
) -> Result<ImportSummary, ImportError> {
    let input_name = input.as_ref().display().to_string();
    let recording = import_leapjs_file(input)?;
    let mut summary = ImportSummary::of(&recording);
    let output = output.as_ref();
    let target = output.display().to_string();
    let write_err = |source: WriteError| ImportError::Write { file: input_name.clone(), source };
    let io_err = |source| write_err(WriteError::Io { target: target.clone(), source });

    let mut out = AtomicFile::for_path(output).map_err(io_err)?;
    let mut writer = FrameWriter::with_name(BufWriter::new(out.file()), target.clone(), opts).map_err(write_err)?;
    for frame in &recording.frames {
        writer.write(frame).map_err(write_err)?;
    }
    let (buffered, stats) = writer.finish_into_inner().map_err(write_err)?;
    buffered.into_inner().map_err(|e| io_err(e.into_error()))?;
    out.commit_to(output).map_err(io_err)?;
    summary.bytes = stats.bytes;
    Ok(summary)
}
