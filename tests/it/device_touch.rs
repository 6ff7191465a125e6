//! Touch through real kernel devices: uinput touchscreens are created, found by `--touch
//! auto` or by path, their events emitted and read back mapped, an overflow of the kernel's
//! queue (SYN_DROPPED) recovered from, and the device's removal reported. These need
//! /dev/uinput and root (the emulated device has both: qemu/device-test runs them there).

use std::path::{Path, PathBuf};
use std::thread::sleep;
use std::time::{Duration, Instant};

use evdev::uinput::VirtualDevice;
use evdev::{
    AbsInfo, AbsoluteAxisCode as A, AttributeSet, EventType, InputEvent, KeyCode, PropType,
    UinputAbsSetup,
};
use painted_aperture::platform::touch::{
    self, Rotation, Touch, TouchError, TouchEvent, TouchKind, TouchSpec,
};

const SCREEN: (usize, usize) = (800, 480);

fn abs(code: A, v: i32) -> InputEvent {
    InputEvent::new(EventType::ABSOLUTE.0, code.0, v)
}

fn key(code: KeyCode, v: i32) -> InputEvent {
    InputEvent::new(EventType::KEY.0, code.0, v)
}

/// A contact in `slot` with tracking `id` at raw (x, y): one multi-touch frame's events.
fn contact(slot: i32, id: i32, x: i32, y: i32) -> [InputEvent; 4] {
    let [px, py] = to(x, y);
    [abs(A::ABS_MT_SLOT, slot), abs(A::ABS_MT_TRACKING_ID, id), px, py]
}

fn to(x: i32, y: i32) -> [InputEvent; 2] {
    [abs(A::ABS_MT_POSITION_X, x), abs(A::ABS_MT_POSITION_Y, y)]
}

fn axis(code: A, min: i32, max: i32) -> UinputAbsSetup {
    UinputAbsSetup::new(code, AbsInfo::new(min, min, max, 0, 0, 0))
}

/// A multi-touch touchscreen on the screen (INPUT_PROP_DIRECT), 10 slots, x -1000..=3095 (a
/// non-zero minimum), y 0..=8191: ranges larger than the screen.
fn touchscreen(name: &str) -> std::io::Result<VirtualDevice> {
    VirtualDevice::builder()?
        .name(name)
        .with_properties(&AttributeSet::from_iter([PropType::DIRECT]))?
        .with_keys(&AttributeSet::from_iter([KeyCode::BTN_TOUCH]))?
        .with_absolute_axis(&axis(A::ABS_MT_SLOT, 0, 9))?
        .with_absolute_axis(&axis(A::ABS_MT_TRACKING_ID, 0, 65535))?
        .with_absolute_axis(&axis(A::ABS_MT_POSITION_X, -1000, 3095))?
        .with_absolute_axis(&axis(A::ABS_MT_POSITION_Y, 0, 8191))?
        .build()
}

/// A tablet like QEMU's virtio tablet: ABS_X/ABS_Y 0..=32767 with BTN_LEFT, not direct.
fn tablet(name: &str) -> std::io::Result<VirtualDevice> {
    VirtualDevice::builder()?
        .name(name)
        .with_keys(&AttributeSet::from_iter([KeyCode::BTN_LEFT]))?
        .with_absolute_axis(&axis(A::ABS_X, 0, 32767))?
        .with_absolute_axis(&axis(A::ABS_Y, 0, 32767))?
        .build()
}

/// The device's /dev/input/event node, once the kernel has made it.
fn node(dev: &mut VirtualDevice) -> PathBuf {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let found = dev.enumerate_dev_nodes_blocking().unwrap().filter_map(Result::ok).next();
        if let Some(p) = found.filter(|p| p.exists()) {
            return p;
        }
        assert!(Instant::now() < deadline, "uinput device got no /dev/input node in 5 s");
        sleep(Duration::from_millis(20));
    }
}

/// Events read until `n` have come, each wait at most 2 s (a hang fails the test).
fn collect(t: &mut dyn Touch, n: usize) -> Vec<TouchEvent> {
    let mut got = Vec::new();
    while got.len() < n {
        match t.wait(2000).unwrap() {
            Some(e) => got.push(e),
            None => panic!("only {} of {n} events in 2 s: {got:?}", got.len()),
        }
    }
    got
}

fn points(events: &[TouchEvent]) -> Vec<(TouchKind, i32, i32)> {
    events.iter().map(|e| (e.kind, e.x, e.y)).collect()
}

/// Whether the checks can run here: under the `device-test` feature a missing /dev/uinput
/// fails them; otherwise they say they skipped.
fn uinput_here() -> bool {
    if Path::new("/dev/uinput").exists() {
        return true;
    }
    if cfg!(feature = "device-test") {
        panic!("device-test needs /dev/uinput (modprobe uinput)");
    }
    eprintln!("skipped: no /dev/uinput here (the emulated device runs this with --features device-test)");
    false
}

#[test]
fn uinput_touchscreen_is_found_mapped_resynced_and_its_removal_reported() {
    if !uinput_here() {
        return;
    }
    // The tablet first, so it has the lower event number: auto must still prefer the
    // direct touchscreen.
    let mut pad = tablet("painted-aperture test tablet").unwrap();
    let mut dev = touchscreen("painted-aperture test touchscreen").unwrap();
    let (pad_node, path) = (node(&mut pad), node(&mut dev));
    let start = Instant::now();
    let mut t = match touch::open(&TouchSpec::Auto, SCREEN, Rotation::R90, start) {
        Ok(t) if t.describe().contains("painted-aperture test touchscreen") => t,
        // A machine with its own direct touchscreen before ours (not the emulated device,
        // where that would be a failure): go on with ours by path.
        Ok(t) if !cfg!(feature = "device-test") => {
            eprintln!("note: auto chose {} here; testing {} by path", t.describe(), path.display());
            touch::open(&TouchSpec::Device(path.clone()), SCREEN, Rotation::R90, start).unwrap()
        }
        Ok(t) => panic!("auto chose {}, not the test touchscreen {}", t.describe(), path.display()),
        Err(e) => panic!("auto found nothing: {e}"),
    };
    assert!(t.describe().starts_with(&path.display().to_string()), "{}", t.describe());
    assert!(t.describe().contains("multi-touch, 10 slots, x -1000..3095, y 0..8191"), "{}", t.describe());

    // Down at the panel's origin, a second finger (ignored), a move to the far corner, up.
    let before_ms = start.elapsed().as_millis() as u64;
    dev.emit(&contact(0, 1, -1000, 0)).unwrap();
    dev.emit(&contact(1, 2, 500, 500)).unwrap();
    dev.emit(&[abs(A::ABS_MT_SLOT, 0)]).unwrap();
    dev.emit(&to(3095, 8191)).unwrap();
    dev.emit(&[abs(A::ABS_MT_TRACKING_ID, -1)]).unwrap();
    let got = collect(t.as_mut(), 3);
    let after_ms = start.elapsed().as_millis() as u64;
    // At 90 degrees the panel's origin is the screen's top-right, its far corner the
    // bottom-left (Rotation's table).
    let want = [(TouchKind::Down, 799, 0), (TouchKind::Move, 0, 479), (TouchKind::Up, 0, 479)];
    assert_eq!(points(&got), want);
    for e in &got {
        assert!((before_ms..=after_ms).contains(&e.t_ms), "{e:?} outside {before_ms}..={after_ms} ms");
    }
    assert!(got.windows(2).all(|w| w[0].t_ms <= w[1].t_ms));
    // Nothing else pending (the second finger, still down, stays ignored).
    assert_eq!(t.poll(u64::MAX).unwrap(), []);
    dev.emit(&[abs(A::ABS_MT_SLOT, 1), abs(A::ABS_MT_TRACKING_ID, -1)]).unwrap();

    // Overflow the kernel's queue for this reader (it holds a few hundred events at most):
    // a touch and many moves emitted unread. After the SYN_DROPPED the state read back has
    // the finger at its last place, still down; the lift then comes as usual.
    dev.emit(&contact(0, 3, 0, 0)).unwrap();
    for i in 0..2000 {
        dev.emit(&to(i % 1000, i % 3000)).unwrap();
    }
    dev.emit(&to(-1000, 8191)).unwrap();
    let mut events = Vec::new();
    while let Some(e) = t.wait(300).unwrap() {
        events.push(e);
    }
    // 2002 frames unread: fewer events read means the kernel dropped some (SYN_DROPPED).
    eprintln!("{} events read back after 2002 frames emitted unread", events.len());
    assert!(events.len() < 2000, "the kernel's queue did not overflow: no resync was exercised");
    // The down was dropped with the rest (the state read back shows a finger new to the
    // decoder) or read before the drop; either way it comes first, the finger is followed to
    // its last place, and nothing lifted it.
    let head = &events[..events.len().min(5)];
    assert_eq!(events.first().map(|e| e.kind), Some(TouchKind::Down), "{head:?}");
    assert!(events[1..].iter().all(|e| e.kind == TouchKind::Move), "{head:?}");
    let last = events.last().unwrap();
    assert_eq!((last.x, last.y), (0, 0));
    dev.emit(&[abs(A::ABS_MT_TRACKING_ID, -1)]).unwrap();
    assert_eq!(points(&collect(t.as_mut(), 1)), [(TouchKind::Up, 0, 0)]);

    // The tablet by path, at 180 degrees: a quarter along raw x, at the top of raw y.
    let mut p = touch::open(&TouchSpec::Device(pad_node.clone()), SCREEN, Rotation::R180, start).unwrap();
    assert!(p.describe().contains("single-touch, BTN_LEFT, x 0..32767, y 0..32767"), "{}", p.describe());
    pad.emit(&[abs(A::ABS_X, 8192), abs(A::ABS_Y, 0)]).unwrap(); // hovering: nothing
    pad.emit(&[key(KeyCode::BTN_LEFT, 1)]).unwrap();
    pad.emit(&[key(KeyCode::BTN_LEFT, 0)]).unwrap();
    let want = [(TouchKind::Down, 599, 479), (TouchKind::Up, 599, 479)];
    assert_eq!(points(&collect(p.as_mut(), 2)), want);

    // A second reader cannot have a grabbed device.
    match touch::open(&TouchSpec::Device(path.clone()), SCREEN, Rotation::R0, start) {
        Err(e @ TouchError::Busy { .. }) => assert_eq!(
            e.to_string(),
            format!("touchscreen {} is held by another program (it grabbed the device)", path.display())
        ),
        other => panic!("a grabbed device opened again: {:?}", other.map(|t| t.describe())),
    }

    // The device goes away: a clear error at once, from wait and from poll, never a hang.
    drop(dev);
    let waited = Instant::now();
    let e = t.wait(5000).unwrap_err();
    assert!(waited.elapsed() < Duration::from_secs(2), "the removal took {:?} to notice", waited.elapsed());
    assert_eq!(e.to_string(), format!("touchscreen {} disappeared", path.display()));
    assert!(matches!(t.poll(u64::MAX), Err(TouchError::Gone { .. })));
    drop(pad);
    assert!(matches!(p.poll(u64::MAX), Err(TouchError::Gone { .. })));
}
