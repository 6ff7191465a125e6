//! `session.json`, version 1. Unknown fields are kept out (`deny_unknown_fields` would make
//! old builds refuse newer minor additions, so it is not used); the version number is what
//! says whether this build can read a session.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::SessionError;

/// The `format` field of every session.
pub const FORMAT_NAME: &str = "painted-aperture-session";
/// The session version this build reads and writes.
pub const VERSION: u32 = 1;

/// How the frames were taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Taken when the touch point entered a spot on the viewfinder's rings.
    Spots,
    /// Taken as fast as possible while the camera circled.
    Stream,
    /// Made from a folder of images by `aperture import`.
    Import,
}

/// The whole index file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionFile {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// Always [`VERSION`] for sessions this build writes.
    pub version: u32,
    /// How the frames were taken.
    pub mode: Mode,
    /// Free-form facts about the camera or the importer (model, exposure, source folder).
    #[serde(default)]
    pub device: Map<String, Value>,
    /// The sharp full-resolution still.
    pub detail: DetailEntry,
    /// The frames, in capture order.
    pub frames: Vec<FrameEntry>,
    /// False until the capture finished; a crash leaves it false.
    pub complete: bool,
}

/// The detail still.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetailEntry {
    /// Path relative to the session folder.
    pub file: String,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// The file it was imported from, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// One frame. Capture fills the timing and touch fields; import fills `source`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameEntry {
    /// Path relative to the session folder (set by the writer).
    #[serde(default)]
    pub file: String,
    /// The file it was imported from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Milliseconds since the detail still.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_ms: Option<u64>,
    /// Index of the SPOTS spot that triggered it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spot: Option<u32>,
    /// Touch position (screen pixels) when it was taken.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub touch: Option<[f64; 2]>,
    /// Sharpness score (STREAM rejects blurred frames by it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sharpness: Option<f64>,
}

/// Parses an index, checking the format name and version before the rest, so an old or
/// foreign file gets that error and not a confusing field error.
pub(super) fn parse(text: &str, path: &Path) -> Result<SessionFile, SessionError> {
    let json = |source| SessionError::Json { path: path.to_owned(), source };
    let value: Value = serde_json::from_str(text).map_err(json)?;
    let format = value.get("format");
    if format.and_then(Value::as_str) != Some(FORMAT_NAME) {
        let found = format.map_or("missing".to_owned(), Value::to_string);
        return Err(SessionError::NotASession { path: path.to_owned(), found });
    }
    match value.get("version") {
        Some(v) if v.as_u64() == Some(VERSION as u64) => {}
        v => {
            let found = v.map_or("missing".to_owned(), Value::to_string);
            return Err(SessionError::Version { path: path.to_owned(), found });
        }
    }
    // Parse the text again (not the Value) so shape errors carry a line and column.
    serde_json::from_str(text).map_err(json)
}
