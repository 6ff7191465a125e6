//! What a damaged `session.json` still says, for `aperture check --repair`.
//!
//! The checked parser ([`super::format::parse`]) refuses an index at its first fault; a
//! repair wants every field that is still readable: the mode, the device facts, the detail
//! entry and each frame's metadata. So the index is read as plain JSON and each field is taken
//! alone where it has its right type, the others left out ([`salvage`]).
//!
//! An index cut short (a copy that stopped, a damaged disk) is not JSON, but everything before
//! the cut is: [`close_cut`] finds the last point where a whole value ends and closes the
//! containers still open there, so the frames listed before the cut keep their metadata. A
//! number or a literal at the very end counts only when something follows it (`12` may be
//! what is left of `1234`), so nothing kept is part of a value.

use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::{Map, Value};

use super::{FrameEntry, Mode, FORMAT_NAME};

/// What a damaged index still says. Every field is `None` (or empty) where it is missing or
/// of the wrong type.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Salvaged {
    /// The version field, when it is a number.
    pub version: Option<u64>,
    /// How the frames were taken.
    pub mode: Option<Mode>,
    /// The device facts.
    pub device: Option<Map<String, Value>>,
    /// The detail entry's file.
    pub detail_file: Option<String>,
    /// The detail entry's width and height, when both are readable.
    pub detail_size: Option<(usize, usize)>,
    /// The file the detail was imported from.
    pub detail_source: Option<String>,
    /// How the detail's source file was turned upright, if the index said.
    pub detail_turned: Option<String>,
    /// The frame entries that name a file, each with its 0-based place in the index.
    pub frames: Vec<(usize, FrameEntry)>,
    /// Whether the session is marked complete.
    pub complete: Option<bool>,
}

/// Deepest nesting followed when closing a cut index: a session index nests four levels;
/// the limit keeps a hostile file's cost linear.
const MAX_DEPTH: usize = 32;

/// Reads what `bytes` (an index, maybe damaged) still says: nothing unless it is JSON (or JSON
/// cut short) whose `format` is ours.
pub(super) fn salvage(bytes: &[u8]) -> Salvaged {
    let bytes = bytes.strip_prefix(super::format::BOM).unwrap_or(bytes);
    let value = match serde_json::from_slice::<Value>(bytes) {
        Ok(v) => Some(v),
        Err(e) if e.is_eof() => close_cut(bytes).and_then(|closed| serde_json::from_slice(&closed).ok()),
        Err(_) => None,
    };
    let Some(v) = value.filter(|v| v.get("format").and_then(Value::as_str) == Some(FORMAT_NAME)) else { return Salvaged::default() };
    let detail = v.get("detail");
    let detail_field = |name: &str| detail.and_then(|d| field::<usize>(d, name));
    let frames = v.get("frames").and_then(Value::as_array).map_or(&[][..], Vec::as_slice);
    Salvaged {
        version: v.get("version").and_then(Value::as_u64),
        mode: field(&v, "mode"),
        device: field(&v, "device"),
        detail_file: detail.and_then(|d| field(d, "file")),
        detail_size: detail_field("width").zip(detail_field("height")),
        detail_source: detail.and_then(|d| field(d, "source")),
        detail_turned: detail.and_then(|d| field(d, "turned")),
        frames: frames.iter().enumerate().filter(|(_, f)| f.get("file").is_some_and(Value::is_string)).filter_map(|(i, f)| frame_entry(f).map(|e| (i, e))).collect(),
        complete: field(&v, "complete"),
    }
}

/// Field `name` of object `v`, when it has type `T`.
fn field<T: DeserializeOwned>(v: &Value, name: &str) -> Option<T> {
    v.get(name).and_then(|f| T::deserialize(f).ok())
}

/// A frame entry of the fields that have their right type (the others left out).
fn frame_entry(v: &Value) -> Option<FrameEntry> {
    let fields = v.as_object()?;
    let fits = |name: &String, value: &Value| FrameEntry::deserialize(&Value::Object(Map::from_iter([(name.clone(), value.clone())]))).is_ok();
    let kept: Map<String, Value> = fields.iter().filter(|(n, v)| fits(n, v)).map(|(n, v)| (n.clone(), v.clone())).collect();
    FrameEntry::deserialize(&Value::Object(kept)).ok()
}

/// A cut-off JSON text made whole: the longest prefix that ends after a whole value, with
/// the brackets still open there closed. `None` when there is no such point, or the text
/// nests deeper than [`MAX_DEPTH`]. One pass; it does not check the JSON (the caller parses
/// the result), only finds where values end.
pub(super) fn close_cut(text: &[u8]) -> Option<Vec<u8>> {
    // The closing bracket of each open container, outermost first.
    let mut open: Vec<u8> = Vec::new();
    // In an object, whether the next string is a key (after `{` or `,`) or a value (after `:`).
    let mut key_next = false;
    let mut best: Option<(usize, Vec<u8>)> = None;
    let mut i = 0;
    while i < text.len() {
        let ended = match text[i] {
            b'{' | b'[' => {
                open.push(if text[i] == b'{' { b'}' } else { b']' });
                if open.len() > MAX_DEPTH {
                    return None;
                }
                key_next = text[i] == b'{';
                i += 1;
                true // an empty container is a whole value
            }
            b'}' | b']' => {
                open.pop()?;
                i += 1;
                key_next = false;
                true
            }
            b',' => {
                key_next = open.last() == Some(&b'}');
                i += 1;
                false
            }
            b':' => {
                key_next = false;
                i += 1;
                false
            }
            b'"' => {
                let is_key = key_next;
                i += 1;
                while i < text.len() && text[i] != b'"' {
                    i += if text[i] == b'\\' { 2 } else { 1 };
                }
                if i >= text.len() {
                    break; // cut inside the string
                }
                i += 1;
                !is_key
            }
            c if c.is_ascii_whitespace() => {
                i += 1;
                false
            }
            _ => {
                // A number or a literal: whole only when something follows it.
                while i < text.len() && !matches!(text[i], b',' | b'}' | b']' | b':' | b'"' | b'{' | b'[') && !text[i].is_ascii_whitespace() {
                    i += 1;
                }
                i < text.len()
            }
        };
        if ended {
            best = Some((i, open.iter().rev().copied().collect()));
        }
    }
    let (end, closers) = best?;
    let mut out = text[..end].to_vec();
    out.extend_from_slice(&closers);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn closed(text: &str) -> Option<String> {
        close_cut(text.as_bytes()).map(|b| String::from_utf8(b).unwrap())
    }

    #[test]
    fn a_cut_text_is_closed_after_its_last_whole_value() {
        assert_eq!(closed(r#"{"a": [1, 2"#).as_deref(), Some(r#"{"a": [1]}"#));
        assert_eq!(closed(r#"{"a": [1, 23]"#).as_deref(), Some(r#"{"a": [1, 23]}"#));
        assert_eq!(closed(r#"{"a": "x\"y", "b"#).as_deref(), Some(r#"{"a": "x\"y"}"#));
        assert_eq!(closed(r#"{"a": {"#).as_deref(), Some(r#"{"a": {}}"#));
        assert_eq!(closed(r#"{"a": tru"#).as_deref(), Some(r#"{}"#));
        assert_eq!(closed(r#"{"a": "cut"#).as_deref(), Some(r#"{}"#));
        assert_eq!(closed(""), None);
        assert_eq!(closed(&"[".repeat(MAX_DEPTH + 1)), None);
    }

    #[test]
    fn every_cut_of_an_index_parses_and_keeps_only_whole_fields() {
        let full = r#"{"format": "painted-aperture-session", "version": 1, "mode": "stream",
            "device": {"camera": "vimc"}, "detail": {"file": "detail.ppm", "width": 64, "height": 48},
            "frames": [{"file": "frames/0001.ppm", "t_ms": 1234, "sharpness": 0.75},
                       {"file": "frames/0002.ppm", "t_ms": 1267, "touch": [10.5, 20.0]}], "complete": false}"#;
        let whole = salvage(full.as_bytes());
        assert_eq!((whole.mode, whole.detail_size, whole.complete, whole.frames.len()), (Some(Mode::Stream), Some((64, 48)), Some(false), 2));
        for cut in 0..full.len() {
            let s = salvage(&full.as_bytes()[..cut]);
            // Whatever is kept is what the whole index says.
            for (i, f) in &s.frames {
                let w = &whole.frames[*i].1;
                assert_eq!(f.file, w.file, "cut {cut}");
                assert!(f.t_ms.is_none() || f.t_ms == w.t_ms, "cut {cut}: {f:?}");
                assert!(f.sharpness.is_none() || f.sharpness == w.sharpness, "cut {cut}: {f:?}");
                assert!(f.touch.is_none() || f.touch == w.touch, "cut {cut}: {f:?}");
            }
            assert!(s.detail_size.is_none() || s.detail_size == whole.detail_size, "cut {cut}");
            assert!(s.version.is_none() || s.version == Some(1), "cut {cut}");
        }
        // Cut just before the end: everything but `complete`.
        let s = salvage(&full.as_bytes()[..full.len() - 8]);
        assert_eq!((s.frames.len(), s.complete, s.device.is_some()), (2, None, true));
        assert_eq!(s.frames, whole.frames, "every frame's metadata");
    }

    #[test]
    fn fields_of_the_wrong_type_are_left_out_alone() {
        let text = r#"{"format": "painted-aperture-session", "mode": "paint", "frames":
            [{"file": "frames/0001.png", "t_ms": "soon", "spot": 3}, {"t_ms": 5}, 7], "complete": true}"#;
        let s = salvage(text.as_bytes());
        assert_eq!(s.mode, None);
        assert_eq!(s.frames, [(0, FrameEntry { file: "frames/0001.png".into(), spot: Some(3), ..Default::default() })]);
        assert_eq!(salvage(br#"{"format": "other", "frames": [{"file": "x"}]}"#), Salvaged::default());
        assert_eq!(salvage(b"\x00garbage{"), Salvaged::default());
    }
}
