//! Why a frame did not register, in the photographer's terms, and what to do about it.
//!
//! A frame's report keeps the pipeline's own account (`error`: match counts, correlations,
//! residuals); its [`FailureKind`] says what that means for the picture. When no frame
//! registers, the most common kind over the frames is the one the user is told, with its
//! remedy: the reasons of single frames would be noise, the common one is about the region.

use serde::Serialize;

use super::{FrameReport, Region, RegisterError};

/// What went wrong for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// The focus region of the detail has too few features to find again (a plain wall).
    LittleTexture,
    /// The frame does not show what the detail shows in the region (another scene, a turned
    /// detail, a region the camera moved away from).
    NoMatch,
    /// The region's pattern repeats: several places in the frame fit equally well.
    Repeats,
    /// The feature fit is degenerate (the matches agree on no usable camera motion).
    Inconsistent,
    /// Alignment did not settle, or left a large residual.
    NotAligned,
}

impl FailureKind {
    /// What it means, in a few words.
    pub fn what(self) -> &'static str {
        match self {
            FailureKind::LittleTexture => "the region has too little texture",
            FailureKind::NoMatch => "the frames do not show what the detail shows there",
            FailureKind::Repeats => "the region's pattern repeats, so it fits in several places",
            FailureKind::Inconsistent => "the matches agree on no single camera motion",
            FailureKind::NotAligned => "the frames could not be aligned on the region",
        }
    }

    /// What the user can do.
    pub fn advice(self) -> &'static str {
        match self {
            FailureKind::LittleTexture => "choose a more detailed area",
            FailureKind::NoMatch => "check that the detail image belongs to these frames and is the same way up, or choose another area",
            FailureKind::Repeats => "choose an area with distinctive detail",
            FailureKind::Inconsistent => "choose an area that stayed still while the frames were taken",
            FailureKind::NotAligned => "choose another area, or try --preset accurate",
        }
    }
}

/// A frame's failure: its kind and the pipeline's account.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// What it means.
    pub kind: FailureKind,
    /// The numbers behind it (`2 feature matches, 8 needed; ...`).
    pub detail: String,
}

/// The most common reason `frames` failed (ties go to the earlier [`FailureKind`]), how many
/// failed for it, and the first such frame (0-based) with its own account.
fn most_common(frames: &[FrameReport]) -> (FailureKind, usize, usize, String) {
    let mut counts = std::collections::BTreeMap::new();
    for f in frames {
        if let Some(k) = f.reason {
            *counts.entry(k).or_insert(0usize) += 1;
        }
    }
    // The largest count; among equal counts the smallest kind (max_by_key keeps the last).
    let (kind, count) = counts.iter().rev().max_by_key(|(_, &n)| n).map(|(&k, &n)| (k, n)).unwrap_or((FailureKind::NotAligned, 0));
    let (i, example) = frames.iter().enumerate().find(|(_, f)| f.reason == Some(kind)).map(|(i, f)| (i, f.error.clone().unwrap_or_default())).unwrap_or_default();
    (kind, count, i, example)
}

/// Ok when at least one of `frames` registered; otherwise the error that gives the most
/// common reason over them and its remedy.
pub fn check_registered(frames: &[FrameReport], role: &'static str, region: Region) -> Result<(), RegisterError> {
    if frames.is_empty() || frames.iter().any(|f| f.status == "ok") {
        return Ok(());
    }
    let (kind, count, i, example) = most_common(frames);
    Err(RegisterError::NoneRegistered { role, region, frames: frames.len(), kind, count, example_frame: i + 1, example })
}

/// A warning when some but under a quarter of `frames` registered: the picture is then
/// blurred by those few alone (one frame, not at all), likely not what the user chose the
/// region for; it says the most common reason and its remedy, as [`check_registered`] does.
pub fn few_registered(frames: &[FrameReport], role: &'static str, region: Region) -> Option<String> {
    let ok = frames.iter().filter(|f| f.status == "ok").count();
    if ok == 0 || ok * 4 >= frames.len() {
        return None;
    }
    let (kind, count, _, _) = most_common(frames);
    Some(format!("only {ok} of {} frames registered on the {role} {region}, and the blur is made from those alone; most failed as {} ({count} frames): {}", frames.len(), kind.what(), kind.advice()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn failed(kind: FailureKind, detail: &str) -> FrameReport {
        FrameReport::failed(Failure { kind, detail: detail.into() })
    }

    #[test]
    fn a_few_frames_registered_are_warned_about() {
        let region = Region { x: 1, y: 2, w: 30, h: 40 };
        let ok = FrameReport { status: "ok", ..failed(FailureKind::NoMatch, "") };
        let mut frames = vec![ok.clone(), failed(FailureKind::NoMatch, "a"), failed(FailureKind::LittleTexture, "b"), failed(FailureKind::LittleTexture, "c"), failed(FailureKind::NoMatch, "d")];
        frames[0].reason = None;
        let w = few_registered(&frames, "focus region", region).unwrap();
        assert_eq!(w, "only 1 of 5 frames registered on the focus region 1,2,30,40, and the blur is made from those alone; most failed as the region has too little texture (2 frames): choose a more detailed area");
        frames[1] = frames[0].clone();
        assert_eq!(few_registered(&frames, "focus region", region), None, "2 of 5 is enough to say nothing");
        assert_eq!(few_registered(&frames[2..], "focus region", region), None, "none: check_registered refuses");
    }

    #[test]
    fn the_most_common_reason_is_told_with_its_remedy() {
        let region = Region { x: 1, y: 2, w: 30, h: 40 };
        let frames = [failed(FailureKind::NoMatch, "a"), failed(FailureKind::LittleTexture, "b"), failed(FailureKind::LittleTexture, "c")];
        let e = check_registered(&frames, "focus region", region).unwrap_err();
        let m = e.to_string();
        assert!(matches!(e, RegisterError::NoneRegistered { kind: FailureKind::LittleTexture, count: 2, frames: 3, example_frame: 2, .. }), "{m}");
        assert!(m.contains("too little texture") && m.contains("choose a more detailed area") && m.contains("1,2,30,40") && m.contains("frame 2: b"), "{m}");
        // A tie goes to the earlier kind.
        let e = check_registered(&frames[..2], "--plane region", region).unwrap_err();
        assert!(matches!(e, RegisterError::NoneRegistered { kind: FailureKind::LittleTexture, count: 1, .. }) && e.to_string().starts_with("no frame registered on the --plane region 1,2,30,40"), "{e}");
        let mut ok = failed(FailureKind::NoMatch, "");
        ok.status = "ok";
        check_registered(&[frames[0].clone(), ok], "focus region", region).unwrap();
    }
}
