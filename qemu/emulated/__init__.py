"""The emulated ARM device: its boot image (image.py), booting and driving it (guest.py) and
checking what its screen shows (screen.py). Used by qemu/device-run, qemu/device-test and
cross/release; standard library only, so a fresh machine needs nothing beyond cross/setup."""
