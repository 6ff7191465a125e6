//! The touch.log parser on arbitrary bytes: an error naming a line or events, never a panic;
//! parsed events are on the screen and in time order, and written back they parse the same.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use painted_aperture::platform::touch::{parse_log, TouchKind};

fuzz_target!(|bytes: &[u8]| {
    let screen = (800, 480);
    let Ok(events) = parse_log(Path::new("touch.log"), bytes, screen) else { return };
    assert!(events.windows(2).all(|w| w[0].t_ms <= w[1].t_ms));
    assert!(events.iter().all(|e| (0..800).contains(&e.x) && (0..480).contains(&e.y)));
    let text: String = events
        .iter()
        .map(|e| {
            let kind = match e.kind {
                TouchKind::Down => "down",
                TouchKind::Move => "move",
                TouchKind::Up => "up",
            };
            format!("{} {kind} {} {}\n", e.t_ms, e.x, e.y)
        })
        .collect();
    assert_eq!(parse_log(Path::new("touch.log"), text.as_bytes(), screen).unwrap(), events);
});
