//! Framebuffers: the Linux fbdev device and its in-memory twin, behind one [`FbDevice`]
//! trait, and the [`Framebuffer`] screen that drives either the same way.
//!
//! Double buffering is by panning, as fbdev offers it: when the virtual height holds two
//! pictures (or the driver agrees to make it so through `FBIOPUT_VSCREENINFO`) and the
//! driver pans vertically (`ypanstep > 0`), each picture is converted into the hidden half
//! and `FBIOPAN_DISPLAY` shows it (DRM's fbdev emulation waits for the flip: no tearing).
//! Otherwise the picture is converted straight into the visible one.
//!
//! The `framebuffer` crate gives the kernel's structs (`VarScreeninfo`, `FixScreeninfo`,
//! `repr(C)` copies of `linux/fb.h`); the ioctls are declared here with `nix` and the memory
//! mapped with `memmap2`, so every failure keeps its OS error (the crate's own calls flatten
//! them to strings and drop the mmap error).

use std::fs::File;
use std::io;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

use framebuffer::{Bitfield, FixScreeninfo, VarScreeninfo};
use memmap2::{MmapMut, MmapOptions};

use super::layout::{convert, read_back, Field, Fields, FbLayout};
use super::{Canvas, Screen, ScreenError, Unsupported};
use crate::raster::Rgb;

/// `FB_TYPE_PACKED_PIXELS` (linux/fb.h): pixels packed into lines, the only type drawn to.
pub const FB_TYPE_PACKED_PIXELS: u32 = 0;
/// `FB_VISUAL_TRUECOLOR` (linux/fb.h): pixel values are colours, no palette.
pub const FB_VISUAL_TRUECOLOR: u32 = 2;

/// What the kernel says about a framebuffer: the fields of `fb_var_screeninfo` and
/// `fb_fix_screeninfo` the screen uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FbInfo {
    /// Visible width in pixels.
    pub xres: u32,
    /// Visible height in lines.
    pub yres: u32,
    /// Width of the memory's picture area in pixels.
    pub xres_virtual: u32,
    /// Height of the memory's picture area in lines (twice `yres` or more: room to pan).
    pub yres_virtual: u32,
    /// First visible column.
    pub xoffset: u32,
    /// First visible line.
    pub yoffset: u32,
    /// Bits per pixel.
    pub bits_per_pixel: u32,
    /// Non-zero for a grey or FOURCC mode, which this screen does not draw.
    pub grayscale: u32,
    /// Where the channels sit in a pixel value.
    pub fields: Fields,
    /// True when some channel's most significant bit is on the right (not supported).
    pub msb_right: bool,
    /// Bytes from one line to the next.
    pub line_length: u32,
    /// Bytes of framebuffer memory.
    pub smem_len: u32,
    /// Horizontal pan step (0: no horizontal panning).
    pub xpanstep: u16,
    /// Vertical pan step (0: no vertical panning).
    pub ypanstep: u16,
    /// `FB_TYPE_*`.
    pub fb_type: u32,
    /// `FB_VISUAL_*`.
    pub visual: u32,
}

impl FbInfo {
    /// A packed true-colour framebuffer showing all of its memory: no room to pan, a pan
    /// step of one line. The starting point for an in-memory twin.
    pub fn packed(width: u32, height: u32, line_length: u32, bits_per_pixel: u32, fields: Fields) -> Self {
        FbInfo {
            xres: width,
            yres: height,
            xres_virtual: width,
            yres_virtual: height,
            xoffset: 0,
            yoffset: 0,
            bits_per_pixel,
            grayscale: 0,
            fields,
            msb_right: false,
            line_length,
            smem_len: line_length.saturating_mul(height),
            xpanstep: 1,
            ypanstep: 1,
            fb_type: FB_TYPE_PACKED_PIXELS,
            visual: FB_VISUAL_TRUECOLOR,
        }
    }

    fn from_kernel(var: &VarScreeninfo, fix: &FixScreeninfo) -> Self {
        let field = |b: &Bitfield| Field::new(b.offset, b.length);
        FbInfo {
            xres: var.xres,
            yres: var.yres,
            xres_virtual: var.xres_virtual,
            yres_virtual: var.yres_virtual,
            xoffset: var.xoffset,
            yoffset: var.yoffset,
            bits_per_pixel: var.bits_per_pixel,
            grayscale: var.grayscale,
            fields: Fields { red: field(&var.red), green: field(&var.green), blue: field(&var.blue), transp: field(&var.transp) },
            msb_right: [&var.red, &var.green, &var.blue].iter().any(|b| b.msb_right != 0),
            line_length: fix.line_length,
            smem_len: fix.smem_len,
            xpanstep: fix.xpanstep,
            ypanstep: fix.ypanstep,
            fb_type: fix.fb_type,
            visual: fix.visual,
        }
    }

    /// The layout of the visible picture, checked.
    pub fn layout(&self) -> Result<FbLayout, Unsupported> {
        if self.fb_type != FB_TYPE_PACKED_PIXELS || self.visual != FB_VISUAL_TRUECOLOR || self.grayscale != 0 || self.msb_right {
            return Err(Unsupported::Kind { fb_type: self.fb_type, visual: self.visual, grayscale: self.grayscale, msb_right: self.msb_right });
        }
        FbLayout::new(self.xres as usize, self.yres as usize, self.line_length as usize, self.bits_per_pixel, self.fields)
    }

    /// The line where the second picture starts when the device can pan between two: the
    /// first multiple of the pan step at or after `yres`, if two pictures fit the virtual
    /// height and the visible columns fit the virtual width.
    fn back_line(&self) -> Option<u32> {
        if self.ypanstep == 0 || self.yres == 0 {
            return None;
        }
        let back = self.yres.checked_next_multiple_of(self.ypanstep as u32)?;
        let fits = back.checked_add(self.yres).is_some_and(|end| end <= self.yres_virtual);
        (fits && self.xoffset.saturating_add(self.xres) <= self.xres_virtual).then_some(back)
    }
}

/// A framebuffer's memory and controls: the fbdev device ([`Fbdev`]) or its in-memory twin
/// ([`MemoryFb`]). [`Framebuffer`] runs the same code over either.
pub trait FbDevice {
    /// Names the device in errors (its path, or `memory`).
    fn name(&self) -> &Path;
    /// The current geometry and layout.
    fn info(&self) -> &FbInfo;
    /// Asks for a virtual height of `yres_virtual` lines (`FBIOPUT_VSCREENINFO`); on success
    /// [`FbDevice::info`] says what the device made of it. Drivers may refuse.
    fn set_yres_virtual(&mut self, yres_virtual: u32) -> io::Result<()>;
    /// Maps the memory, once the geometry is settled: `smem_len` bytes.
    fn map(&mut self) -> Result<(), ScreenError>;
    /// The mapped memory (empty before [`FbDevice::map`]).
    fn memory(&self) -> &[u8];
    /// The mapped memory, writable.
    fn memory_mut(&mut self) -> &mut [u8];
    /// Shows the picture whose top-left pixel is at (`xoffset`, `yoffset`) (`FBIOPAN_DISPLAY`).
    fn pan(&mut self, xoffset: u32, yoffset: u32) -> Result<(), ScreenError>;
}

/// A screen on a framebuffer: the canvas is converted into the device's layout on
/// [`Screen::present`], double-buffered by panning where the device allows it.
pub struct Framebuffer<D: FbDevice> {
    dev: D,
    layout: FbLayout,
    canvas: Canvas,
    /// Top-left pixel (column, line) of each picture buffer: one, or two to pan between.
    buffers: Vec<(usize, usize)>,
    /// The buffer on screen.
    shown: usize,
}

impl<D: FbDevice> std::fmt::Debug for Framebuffer<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Framebuffer").field("device", &self.dev.name()).field("layout", &self.layout).field("buffers", &self.buffers).field("shown", &self.shown).finish()
    }
}

impl<D: FbDevice> Framebuffer<D> {
    /// Takes over a framebuffer: checks its layout, sets up panning when the device allows
    /// it (asking for a doubled virtual height when it has less; a refusal means drawing
    /// directly), and maps its memory.
    pub fn new(mut dev: D) -> Result<Self, ScreenError> {
        let unsupported = |dev: &D, problem| ScreenError::Unsupported { path: dev.name().to_owned(), problem };
        dev.info().layout().map_err(|p| unsupported(&dev, p))?;
        let info = dev.info();
        if info.back_line().is_none() && info.ypanstep > 0 {
            if let Some(twice) = info.yres.checked_mul(2).filter(|&t| t > info.yres_virtual) {
                // A refusal is an answer, not a failure: the screen then draws directly.
                let _ = dev.set_yres_virtual(twice);
            }
        }
        let info = dev.info().clone();
        let layout = info.layout().map_err(|p| unsupported(&dev, p))?;
        let buffers = match info.back_line() {
            Some(back) => vec![(info.xoffset as usize, 0), (info.xoffset as usize, back as usize)],
            None => vec![(info.xoffset as usize, info.yoffset as usize)],
        };
        let shown = buffers.iter().position(|&(_, y)| y == info.yoffset as usize).unwrap_or(0);
        for &origin in &buffers {
            let needed = layout.bytes_needed(origin).unwrap_or(usize::MAX);
            if needed > info.smem_len as usize {
                return Err(unsupported(&dev, Unsupported::Memory { len: info.smem_len as usize, needed }));
            }
        }
        dev.map()?;
        let canvas = Canvas::new(layout.width(), layout.height());
        Ok(Framebuffer { dev, layout, canvas, buffers, shown })
    }

    /// The device's layout.
    pub fn layout(&self) -> &FbLayout {
        &self.layout
    }

    /// True when pictures are shown by panning between two buffers.
    pub fn double_buffered(&self) -> bool {
        self.buffers.len() == 2
    }

    /// Top-left pixel (column, line) of the picture on screen.
    pub fn shown_origin(&self) -> (usize, usize) {
        self.buffers[self.shown]
    }

    /// The picture on screen, read back from the framebuffer memory.
    pub fn shown(&self) -> Rgb {
        read_back(&self.layout, self.dev.memory(), self.shown_origin())
    }

    /// The device.
    pub fn device(&self) -> &D {
        &self.dev
    }
}

impl<D: FbDevice> Screen for Framebuffer<D> {
    fn size(&self) -> (usize, usize) {
        (self.layout.width(), self.layout.height())
    }

    fn canvas(&mut self) -> &mut Canvas {
        &mut self.canvas
    }

    fn present(&mut self) -> Result<(), ScreenError> {
        let next = (self.shown + 1) % self.buffers.len();
        let origin = self.buffers[next];
        convert(&self.canvas, &self.layout, self.dev.memory_mut(), origin);
        if self.double_buffered() {
            self.dev.pan(origin.0 as u32, origin.1 as u32)?;
        }
        self.shown = next;
        Ok(())
    }
}

/// The fbdev ioctls. They predate the `_IOR`/`_IOW` number encoding, so they are the plain
/// numbers of linux/fb.h (nix's `_bad` macros); `FBIOPUT_VSCREENINFO` and `FBIOPAN_DISPLAY`
/// write the adjusted settings back, hence read-write.
mod sys {
    use framebuffer::{FixScreeninfo, VarScreeninfo};
    const FBIOGET_VSCREENINFO: u32 = 0x4600;
    const FBIOPUT_VSCREENINFO: u32 = 0x4601;
    const FBIOGET_FSCREENINFO: u32 = 0x4602;
    const FBIOPAN_DISPLAY: u32 = 0x4606;
    nix::ioctl_read_bad!(get_vscreeninfo, FBIOGET_VSCREENINFO, VarScreeninfo);
    nix::ioctl_readwrite_bad!(put_vscreeninfo, FBIOPUT_VSCREENINFO, VarScreeninfo);
    nix::ioctl_read_bad!(get_fscreeninfo, FBIOGET_FSCREENINFO, FixScreeninfo);
    nix::ioctl_readwrite_bad!(pan_display, FBIOPAN_DISPLAY, VarScreeninfo);
}

/// `FB_ACTIVATE_VBL` (linux/fb.h): apply a pan at the next vertical blank.
const FB_ACTIVATE_VBL: u32 = 16;

/// A Linux framebuffer device (`/dev/fbN`), opened read-write, its memory mapped shared.
pub struct Fbdev {
    path: PathBuf,
    file: File,
    var: VarScreeninfo,
    info: FbInfo,
    map: Option<MmapMut>,
}

impl std::fmt::Debug for Fbdev {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fbdev").field("path", &self.path).field("info", &self.info).field("mapped", &self.map.is_some()).finish()
    }
}

impl Fbdev {
    /// Opens `path` and reads its settings.
    pub fn open(path: &Path) -> Result<Self, ScreenError> {
        let file = File::options().read(true).write(true).open(path).map_err(|source| match source.kind() {
            io::ErrorKind::NotFound => ScreenError::NoDevice { path: path.to_owned(), source },
            _ => ScreenError::Open { path: path.to_owned(), source },
        })?;
        let not_fb = |e: nix::Error| ScreenError::NotFramebuffer { path: path.to_owned(), source: e.into() };
        let fix = read_fix(&file).map_err(not_fb)?;
        let var = read_var(&file).map_err(not_fb)?;
        let info = FbInfo::from_kernel(&var, &fix);
        Ok(Fbdev { path: path.to_owned(), file, var, info, map: None })
    }

    fn reread(&mut self) -> nix::Result<()> {
        self.var = read_var(&self.file)?;
        self.info = FbInfo::from_kernel(&self.var, &read_fix(&self.file)?);
        Ok(())
    }
}

fn read_var(file: &File) -> nix::Result<VarScreeninfo> {
    let mut var = VarScreeninfo::default();
    // SAFETY: the fd is open for the call; `var` is a repr(C) copy of fb_var_screeninfo,
    // which this ioctl fills (and nothing else).
    unsafe { sys::get_vscreeninfo(file.as_raw_fd(), &mut var) }?;
    Ok(var)
}

fn read_fix(file: &File) -> nix::Result<FixScreeninfo> {
    let mut fix = FixScreeninfo::default();
    // SAFETY: as read_var, for fb_fix_screeninfo.
    unsafe { sys::get_fscreeninfo(file.as_raw_fd(), &mut fix) }?;
    Ok(fix)
}

impl FbDevice for Fbdev {
    fn name(&self) -> &Path {
        &self.path
    }

    fn info(&self) -> &FbInfo {
        &self.info
    }

    fn set_yres_virtual(&mut self, yres_virtual: u32) -> io::Result<()> {
        assert!(self.map.is_none(), "the geometry changes before the memory is mapped");
        let mut var = self.var.clone();
        var.yres_virtual = yres_virtual;
        var.activate = 0; // FB_ACTIVATE_NOW
        // SAFETY: the fd is open; `var` is a valid fb_var_screeninfo the kernel reads and
        // writes back adjusted.
        unsafe { sys::put_vscreeninfo(self.file.as_raw_fd(), &mut var) }?;
        self.reread()?;
        Ok(())
    }

    fn map(&mut self) -> Result<(), ScreenError> {
        let len = self.info.smem_len as usize;
        // SAFETY: a shared mapping of device memory: any byte pattern is a valid [u8], and
        // other writers (a console the user did not unbind) can only change what is shown.
        let map = unsafe { MmapOptions::new().len(len).map_mut(&self.file) };
        self.map = Some(map.map_err(|source| ScreenError::Map { path: self.path.clone(), len, source })?);
        Ok(())
    }

    fn memory(&self) -> &[u8] {
        self.map.as_deref().unwrap_or(&[])
    }

    fn memory_mut(&mut self) -> &mut [u8] {
        self.map.as_deref_mut().unwrap_or(&mut [])
    }

    fn pan(&mut self, xoffset: u32, yoffset: u32) -> Result<(), ScreenError> {
        let mut var = self.var.clone();
        (var.xoffset, var.yoffset, var.activate) = (xoffset, yoffset, FB_ACTIVATE_VBL);
        // SAFETY: as set_yres_virtual.
        unsafe { sys::pan_display(self.file.as_raw_fd(), &mut var) }.map_err(|e| ScreenError::Pan { path: self.path.clone(), yoffset, source: e.into() })?;
        (self.var.xoffset, self.var.yoffset) = (xoffset, yoffset);
        (self.info.xoffset, self.info.yoffset) = (xoffset, yoffset);
        Ok(())
    }
}

/// The in-memory twin of a framebuffer: a `Vec<u8>` with the fbdev layout its [`FbInfo`]
/// describes, a pan that moves `yoffset` under the kernel's checks, and (when built
/// [`MemoryFb::resizable`]) a driver that grants a larger virtual height.
#[derive(Debug, Clone)]
pub struct MemoryFb {
    info: FbInfo,
    data: Vec<u8>,
    resizable: bool,
    pans: usize,
}

/// The name an in-memory framebuffer has in errors.
const MEMORY: &str = "memory";

impl MemoryFb {
    /// A framebuffer with these settings, its `smem_len` bytes zero.
    pub fn new(info: FbInfo) -> Self {
        let data = vec![0; info.smem_len as usize];
        MemoryFb { info, data, resizable: false, pans: 0 }
    }

    /// Whether the driver grants a request for a larger virtual height (growing the
    /// memory), as drivers with spare video memory do. Default: no.
    #[must_use]
    pub fn resizable(mut self, yes: bool) -> Self {
        self.resizable = yes;
        self
    }

    /// How many times the display was panned.
    pub fn pans(&self) -> usize {
        self.pans
    }
}

impl FbDevice for MemoryFb {
    fn name(&self) -> &Path {
        Path::new(MEMORY)
    }

    fn info(&self) -> &FbInfo {
        &self.info
    }

    fn set_yres_virtual(&mut self, yres_virtual: u32) -> io::Result<()> {
        let len = self.info.line_length.checked_mul(yres_virtual).filter(|_| self.resizable && yres_virtual >= self.info.yres);
        let len = len.ok_or(io::Error::from(io::ErrorKind::InvalidInput))?;
        self.info.yres_virtual = yres_virtual;
        self.info.smem_len = len;
        self.data.resize(len as usize, 0);
        Ok(())
    }

    fn map(&mut self) -> Result<(), ScreenError> {
        Ok(())
    }

    fn memory(&self) -> &[u8] {
        &self.data
    }

    fn memory_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The checks of the kernel's `fb_pan_display`: inside the virtual area, on the pan step.
    fn pan(&mut self, xoffset: u32, yoffset: u32) -> Result<(), ScreenError> {
        let i = &self.info;
        let inside = xoffset.checked_add(i.xres).is_some_and(|e| e <= i.xres_virtual) && yoffset.checked_add(i.yres).is_some_and(|e| e <= i.yres_virtual);
        let on_step = |v: u32, cur: u32, step: u16| if step == 0 { v == cur } else { v.is_multiple_of(step as u32) };
        if !inside || !on_step(xoffset, i.xoffset, i.xpanstep) || !on_step(yoffset, i.yoffset, i.ypanstep) {
            return Err(ScreenError::Pan { path: PathBuf::from(MEMORY), yoffset, source: io::Error::from(io::ErrorKind::InvalidInput) });
        }
        (self.info.xoffset, self.info.yoffset) = (xoffset, yoffset);
        self.pans += 1;
        Ok(())
    }
}

/// A framebuffer screen in memory: for tests and benchmarks.
pub type MemoryFramebuffer = Framebuffer<MemoryFb>;
