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
    /// How that file was turned to be upright (its EXIF orientation), if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turned: Option<String>,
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
    /// How that file was turned to be upright (its EXIF orientation), if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turned: Option<String>,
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

/// Largest index read: a few MB is tens of thousands of frames; anything larger is not a
/// session index, and reading it (or a device such as `/dev/zero`) would only fill memory.
pub const MAX_INDEX: u64 = 4 << 20;

/// The UTF-8 byte-order mark some editors put first; JSON allows a parser to ignore it
/// (RFC 8259, 8.1), and a user who saved the index from one should not be refused.
pub(super) const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Parses an index: the format name and version first, so an old or foreign file gets that
/// error and not a confusing field error; then every required field by name (serde would
/// name only the first missing one, and takes `"version": "1"` for a version it cannot
/// read); then the shape, with serde's line and column.
pub(super) fn parse(bytes: &[u8], path: &Path) -> Result<SessionFile, SessionError> {
    let bytes = bytes.strip_prefix(BOM).unwrap_or(bytes);
    let json = |source| SessionError::Json { path: path.to_owned(), source };
    let value: Value = serde_json::from_slice(bytes).map_err(json)?;
    let format = value.get("format");
    if format.and_then(Value::as_str) != Some(FORMAT_NAME) {
        let found = format.map_or("missing".to_owned(), Value::to_string);
        return Err(SessionError::NotASession { path: path.to_owned(), found });
    }
    let field = |field: String, problem: String| SessionError::Field { path: path.to_owned(), field, problem };
    match value.get("version") {
        Some(v) if v.as_u64() == Some(VERSION as u64) => {}
        Some(Value::Number(n)) => return Err(SessionError::Version { path: path.to_owned(), found: n.to_string() }),
        Some(v) => return Err(field("\"version\"".into(), format!("is {}, not a number (this build reads version {VERSION})", describe(v)))),
        None => return Err(field("\"version\"".into(), format!("is missing (this build reads version {VERSION})"))),
    }
    let need = |v: &Value, name: &str, what: &str| match v.get(name) {
        Some(_) => Ok(()),
        None => Err(field(format!("\"{name}\""), format!("is missing ({what})"))),
    };
    need(&value, "mode", "how the frames were taken: \"spots\", \"stream\" or \"import\"")?;
    need(&value, "detail", "the detail image's file, width and height")?;
    need(&value, "frames", "the list of frames")?;
    need(&value, "complete", "true once the capture finished")?;
    if let Some(d) = value.get("detail").filter(|d| d.is_object()) {
        if let Some(name) = ["file", "width", "height"].into_iter().find(|n| d.get(n).is_none()) {
            return Err(field(format!("\"detail.{name}\""), "is missing".into()));
        }
    }
    if let Some(frames) = value.get("frames").and_then(Value::as_array) {
        for (i, f) in frames.iter().enumerate() {
            if f.is_object() && f.get("file").is_none() {
                return Err(field(format!("frame {}", i + 1), "has no \"file\"".into()));
            }
        }
    }
    // Parse the text again (not the Value) so shape errors carry a line and column.
    serde_json::from_slice(bytes).map_err(json)
}

/// A JSON value in words, for messages: `the string "1"`, `null`.
fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("the string {s:?}"),
        Value::Null => "null".into(),
        other => other.to_string(),
    }
}

/// What an index says without checking its files: enough to know whose folder it is.
#[derive(Debug, Clone, Deserialize)]
pub(super) struct Peek {
    /// How the frames were taken.
    pub mode: Mode,
    /// Whether the capture finished.
    pub complete: bool,
    /// The frames listed.
    #[serde(default)]
    pub frames: Vec<Value>,
}

/// The index's mode, completeness and frames when it is one of ours, however broken the rest.
pub(super) fn peek(bytes: &[u8]) -> Option<Peek> {
    let bytes = bytes.strip_prefix(BOM).unwrap_or(bytes);
    let value: Value = serde_json::from_slice(bytes).ok()?;
    if value.get("format").and_then(Value::as_str) != Some(FORMAT_NAME) {
        return None;
    }
    serde_json::from_value(value).ok()
}
