# Sourced by qemu/bench-arm and qemu/bench-render (from the repository root).
#   bench_setup SESSION_DIR HOST_BENCH_ARGS...
# renders the synthetic capture natively (the host build's bench, once; HOST_BENCH_ARGS name
# SESSION_DIR with --session), builds the device binary, and sets $bin (the device binary),
# $session (SESSION_DIR) and $frames (the capture's frame count).
DEVICE=thumbv7neon-unknown-linux-gnueabihf
bench_setup() {
    local dir=$1
    shift
    session=$dir
    cargo run --locked --release --quiet -- "$@" >/dev/null
    cargo build --locked --release --quiet --target "$DEVICE"
    bin="target/$DEVICE/release/aperture"
    frames=$(python3 -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["frames"]))' "$dir/session.json")
    qemu/count >/dev/null # builds the plugin on first use
}
# count ARGS...: the instructions of one run of the device binary with ARGS.
count() { qemu/count "$bin" "$@" 2>&1 >/dev/null | awk '/^insns:/ { print $2 }'; }
