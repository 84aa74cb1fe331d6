//! Animated GIF output that plays in real time and stays small.
//!
//! One palette for the whole run (NeuQuant over frames from across the run, with the pixels of
//! small features such as the trail and the goal marker weighted up, 255 colours, index 255
//! kept for transparency: see [`PaletteTraining`]), a cached RGB → index lookup, and per frame only the rectangle that changed,
//! with unchanged pixels inside it transparent. That is ~1 ms per 640×480 frame instead of
//! ~28 ms for a per-frame quantizer, and a tenth of the size.

use std::borrow::Cow;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use color_quant::NeuQuant;
use tempfile::NamedTempFile;

use super::sink::{FrameSink, Preview};
use crate::Error;

const TRANSPARENT: u8 = 255;
/// Bits kept per channel in the lookup key (6: error ≤ 2 levels, ~45 dB).
const LUT_BITS: u32 = 6;
const UNSET: u16 = u16::MAX;
/// NeuQuant learns from every n-th pixel of its training set.
const NEUQUANT_SAMPLING: i32 = 10;

/// Shortest GIF delay browsers honour (cs); 0 and 1 cs are played as 10 cs.
pub(crate) const MIN_DELAY_CS: f64 = 2.0;

/// Which rendered frames go into the GIF, and for how long each shows (centiseconds).
///
/// GIF delays are whole centiseconds and browsers play delays under 2 cs as 10 cs, so 60 Hz
/// frames cannot be shown faithfully. Every `stride`-th frame is kept, the smallest stride
/// whose frames last at least 2 cs (2 at 60 Hz: 30 fps), with delays rounded cumulatively
/// (3, 4, 3, 3, 4, 3, … cs at 30 fps) so the total equals the run's duration exactly; a
/// remainder under 2 cs at the end is added to the last frame kept.
pub fn schedule(frame_count: usize, render_fps: f64, duration: f64) -> Vec<(usize, u16)> {
    let stride = ((MIN_DELAY_CS / 100.0 * render_fps - 1e-9).ceil() as usize).max(1);
    let picked: Vec<usize> = (0..frame_count).step_by(stride).collect();
    let cs = |t: f64| (t * 100.0).round() as i64;
    let mut frames: Vec<(usize, u16)> = picked
        .iter()
        .enumerate()
        .map(|(j, &k)| {
            let start = k as f64 / render_fps;
            let end = picked
                .get(j + 1)
                .map_or(duration, |&next| next as f64 / render_fps);
            (k, (cs(end) - cs(start)).clamp(0, u16::MAX as i64) as u16)
        })
        .collect();
    // The run's remainder after the last kept frame can be shorter than 2 cs, which browsers
    // would play as 10: it goes to the frame before instead (or, alone, is made playable).
    let min = MIN_DELAY_CS as u16;
    if let [.., (_, before), (_, last)] = frames.as_mut_slice() {
        if *last < min {
            *before += *last;
            frames.pop();
        }
    }
    if let [(_, only)] = frames.as_mut_slice() {
        *only = (*only).max(min);
    }
    frames
}

/// Writes an animated GIF frame by frame; the file appears under its name on [`finish`].
///
/// [`finish`]: GifWriter::finish
pub struct GifWriter {
    path: PathBuf,
    width: u16,
    height: u16,
    training: PaletteTraining,
    state: Option<Encoding>,
}

/// What the run's one palette is learnt from, besides the first frame.
///
/// A palette learnt from the first frame alone misses what appears later: the trail has no
/// segment yet in frame 0, so its cyan would map to the nearest grey. Frames from across the
/// run cover the scene; small features (a 3-pixel trail, a translucent marker, the text) are
/// a few hundred pixels of a million, too few for the quantizer to spend an entry on, so their
/// pixels are repeated until they make up an eighth of the training set.
#[derive(Debug, Clone, Default)]
pub struct PaletteTraining {
    /// RGBA pixels of whole frames.
    frames: Vec<u8>,
    /// RGBA pixels of small features.
    features: Vec<u8>,
}

/// Share of the training set given to small features.
const FEATURE_SHARE: usize = 8;

impl PaletteTraining {
    /// Adds a whole frame (RGB, 3 bytes per pixel).
    pub(crate) fn add_frame(&mut self, rgb: &[u8]) {
        self.frames
            .extend(rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]));
    }

    /// Adds the pixels where `decorated` differs from `plain`, the same frame drawn without
    /// its decorations.
    pub(crate) fn add_features(&mut self, decorated: &[u8], plain: &[u8]) {
        assert_eq!(decorated.len(), plain.len(), "frames of one size");
        for (d, p) in decorated.chunks_exact(3).zip(plain.chunks_exact(3)) {
            if d != p {
                self.features.extend([d[0], d[1], d[2], 255]);
            }
        }
    }

    /// The training set: the frames, then the features repeated to their share.
    fn pixels(&self) -> Cow<'_, [u8]> {
        if self.features.is_empty() {
            return Cow::Borrowed(&self.frames);
        }
        let wanted = self.frames.len() / (FEATURE_SHARE - 1);
        let repeats = wanted.div_ceil(self.features.len()).max(1);
        let mut all = Vec::with_capacity(self.frames.len() + repeats * self.features.len());
        all.extend_from_slice(&self.frames);
        for _ in 0..repeats {
            all.extend_from_slice(&self.features);
        }
        Cow::Owned(all)
    }
}

struct Encoding {
    encoder: gif::Encoder<BufWriter<NamedTempFile>>,
    quant: NeuQuant,
    lut: Vec<u16>,
    previous: Vec<u8>,
    current: Vec<u8>,
}

impl GifWriter {
    /// Prepares a GIF of `width`×`height` at `path`.
    pub fn new(path: &Path, width: u32, height: u32) -> Result<GifWriter, Error> {
        let (w, h) = (u16::try_from(width), u16::try_from(height));
        match (w, h) {
            (Ok(width), Ok(height)) => Ok(GifWriter {
                path: path.to_path_buf(),
                width,
                height,
                training: PaletteTraining::default(),
                state: None,
            }),
            _ => Err(crate::limits::Invalid::refused(
                "--size",
                format!("GIF frames are at most 65535 pixels wide and high, not {width}x{height}"),
            )
            .into()),
        }
    }

    fn error(&self, e: impl std::fmt::Display) -> Error {
        Error::Output(format!("cannot write {}: {e}", self.path.display()))
    }

    /// Appends an RGB frame (top row first) shown for `delay_cs` centiseconds.
    pub(crate) fn add_frame(&mut self, rgb: &[u8], delay_cs: u16) -> Result<(), Error> {
        let pixels = self.width as usize * self.height as usize;
        assert_eq!(rgb.len(), 3 * pixels, "frame size does not match the GIF");
        if self.state.is_none() {
            self.state = Some(self.start(rgb)?);
        }
        let (width, height) = (self.width as usize, self.height as usize);
        let state = self.state.as_mut().expect("started above");
        for (dst, px) in state.current.iter_mut().zip(rgb.chunks_exact(3)) {
            *dst = lookup(&state.quant, &mut state.lut, px);
        }
        let first = state.is_first();
        let frame = if first {
            gif::Frame {
                width: width as u16,
                height: height as u16,
                buffer: Cow::Borrowed(&state.current),
                delay: delay_cs,
                dispose: gif::DisposalMethod::Keep,
                ..gif::Frame::default()
            }
        } else {
            changed_rect_frame(&state.previous, &state.current, width, height, delay_cs)
        };
        let result = state.encoder.write_frame(&frame);
        drop(frame);
        result.map_err(|e| Error::Output(format!("cannot write {}: {e}", self.path.display())))?;
        if state.previous.is_empty() {
            state.previous = vec![0; pixels];
        }
        std::mem::swap(&mut state.previous, &mut state.current);
        Ok(())
    }

    fn start(&mut self, first_rgb: &[u8]) -> Result<Encoding, Error> {
        let mut training = std::mem::take(&mut self.training);
        training.add_frame(first_rgb);
        let quant = NeuQuant::new(NEUQUANT_SAMPLING, 255, &training.pixels());
        let mut palette = quant.color_map_rgb();
        palette.resize(256 * 3, 0);
        let tmp = super::partial_file_for(&self.path).map_err(|e| self.error(e))?;
        let mut encoder = gif::Encoder::new(BufWriter::new(tmp), self.width, self.height, &palette)
            .map_err(|e| self.error(e))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| self.error(e))?;
        let pixels = self.width as usize * self.height as usize;
        Ok(Encoding {
            encoder,
            quant,
            lut: vec![UNSET; 1 << (3 * LUT_BITS)],
            previous: Vec::new(),
            current: vec![0; pixels],
        })
    }

    /// Completes the file and moves it under its final name.
    pub fn finish(mut self) -> Result<(), Error> {
        let Some(state) = self.state.take() else {
            return Err(Error::Output(format!(
                "no frames for {}",
                self.path.display()
            )));
        };
        let writer = state.encoder.into_inner().map_err(|e| self.error(e))?;
        let mut tmp = writer.into_inner().map_err(|e| self.error(e.error()))?;
        tmp.flush().map_err(|e| self.error(e))?;
        tmp.persist(&self.path).map_err(|e| self.error(e.error))?;
        Ok(())
    }
}

/// The run's GIF as a [`FrameSink`]: the frames [`schedule`] keeps, each with its delay, in
/// one palette learnt before the first frame ([`PaletteTraining`]).
pub(crate) struct GifSink {
    writer: GifWriter,
    /// Per frame: its delay (cs), for the frames the GIF keeps.
    delays: Vec<Option<u16>>,
}

impl GifSink {
    /// The GIF at `path` of `frames` frames of `width`×`height`, rendered at `fps` over a run of
    /// `duration` (s).
    pub fn new(
        path: &Path,
        (width, height): (u32, u32),
        frames: usize,
        fps: f64,
        duration: f64,
    ) -> Result<GifSink, Error> {
        let mut delays = vec![None; frames];
        for (k, delay) in schedule(frames, fps, duration) {
            delays[k] = Some(delay);
        }
        Ok(GifSink {
            writer: GifWriter::new(path, width, height)?,
            delays,
        })
    }
}

impl FrameSink for GifSink {
    fn name(&self) -> &'static str {
        "gif"
    }

    /// The palette's training set: frames a third, two thirds and all the way through the
    /// run, each drawn with and without its decorations and the goal marker, so that the
    /// trail, the marker and the text get colours of their own; and frame 0's decorations
    /// (the whole frame is added by the writer), whose marker is lit from where the goal
    /// starts, unlike any later one.
    fn prepare(&mut self, preview: &mut dyn Preview) -> Result<(), Error> {
        let mut training = PaletteTraining::default();
        let n = preview.count();
        let mut picks = vec![0, n / 3, 2 * n / 3, n.saturating_sub(1)];
        picks.retain(|&k| k < n);
        picks.dedup();
        let (mut decorated, mut plain) = (Vec::new(), Vec::new());
        for k in picks {
            preview.draw(k, &mut decorated, &mut plain)?;
            if k > 0 {
                training.add_frame(&decorated);
            }
            training.add_features(&decorated, &plain);
        }
        self.writer.training = training;
        Ok(())
    }

    fn add(&mut self, index: usize, rgb: &[u8]) -> Result<(), Error> {
        match self.delays.get(index).copied().flatten() {
            Some(delay) => self.writer.add_frame(rgb, delay),
            None => Ok(()),
        }
    }

    fn finish(self: Box<Self>) -> Result<(), Error> {
        self.writer.finish()
    }
}

/// A decoded animation: every frame composited onto the canvas as a viewer shows it.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// Canvas width and height (pixels).
    pub size: (u16, u16),
    /// RGB canvases, top row first, one per GIF frame.
    pub frames: Vec<Vec<u8>>,
    /// Delay of each frame (centiseconds).
    pub delays: Vec<u16>,
}

/// Decodes a GIF, compositing each frame's rectangle (transparent pixels keep the previous
/// frame), for checks of what a browser will show.
pub fn decode(path: &Path) -> Result<Decoded, Error> {
    let bad = |e: &dyn std::fmt::Display| {
        Error::Output(format!("{} does not decode: {e}", path.display()))
    };
    let file = std::fs::File::open(path).map_err(|e| bad(&e))?;
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(file).map_err(|e| bad(&e))?;
    let (w, h) = (decoder.width(), decoder.height());
    let mut canvas = vec![0u8; 3 * w as usize * h as usize];
    let (mut frames, mut delays) = (Vec::new(), Vec::new());
    while let Some(f) = decoder.read_next_frame().map_err(|e| bad(&e))? {
        let (left, top, fw) = (f.left as usize, f.top as usize, f.width as usize);
        if left + fw > w as usize || top + f.height as usize > h as usize {
            return Err(bad(&"a frame lies outside the canvas"));
        }
        for (y, row) in f.buffer.chunks_exact(4 * fw).enumerate() {
            for (x, px) in row.chunks_exact(4).enumerate() {
                if px[3] != 0 {
                    let dst = 3 * ((top + y) * w as usize + left + x);
                    canvas[dst..dst + 3].copy_from_slice(&px[..3]);
                }
            }
        }
        frames.push(canvas.clone());
        delays.push(f.delay);
    }
    Ok(Decoded {
        size: (w, h),
        frames,
        delays,
    })
}

impl Encoding {
    fn is_first(&self) -> bool {
        self.previous.is_empty()
    }
}

fn lookup(quant: &NeuQuant, lut: &mut [u16], px: &[u8]) -> u8 {
    let shift = 8 - LUT_BITS;
    let key = ((px[0] as usize >> shift) << (2 * LUT_BITS))
        | ((px[1] as usize >> shift) << LUT_BITS)
        | (px[2] as usize >> shift);
    let cached = lut[key];
    if cached != UNSET {
        return cached as u8;
    }
    // Centre of the key's bucket, so every colour in it maps to the same nearest entry.
    let half = 1u8 << (shift - 1);
    let centre = |c: u8| ((c >> shift) << shift) | half;
    let centre = [centre(px[0]), centre(px[1]), centre(px[2]), 255];
    let index = quant.index_of(&centre) as u8;
    lut[key] = index as u16;
    index
}

/// A frame covering only the bounding box of pixels that changed, unchanged ones transparent.
fn changed_rect_frame(
    previous: &[u8],
    current: &[u8],
    width: usize,
    height: usize,
    delay: u16,
) -> gif::Frame<'static> {
    let (mut x0, mut y0, mut x1, mut y1) = (width, height, 0, 0);
    for y in 0..height {
        let row = y * width;
        let (a, b) = (&previous[row..row + width], &current[row..row + width]);
        if let Some(first) = a.iter().zip(b).position(|(p, c)| p != c) {
            let last = width
                - 1
                - a.iter()
                    .rev()
                    .zip(b.iter().rev())
                    .position(|(p, c)| p != c)
                    .unwrap_or(0);
            x0 = x0.min(first);
            x1 = x1.max(last);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        // Nothing changed: one transparent pixel keeps the timing.
        return gif::Frame {
            width: 1,
            height: 1,
            buffer: Cow::Owned(vec![TRANSPARENT]),
            transparent: Some(TRANSPARENT),
            delay,
            dispose: gif::DisposalMethod::Keep,
            ..gif::Frame::default()
        };
    }
    let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
    let mut buffer = Vec::with_capacity(w * h);
    for y in y0..=y1 {
        let row = y * width;
        for x in x0..=x1 {
            let c = current[row + x];
            buffer.push(if c == previous[row + x] {
                TRANSPARENT
            } else {
                c
            });
        }
    }
    gif::Frame {
        left: x0 as u16,
        top: y0 as u16,
        width: w as u16,
        height: h as u16,
        buffer: Cow::Owned(buffer),
        transparent: Some(TRANSPARENT),
        delay,
        dispose: gif::DisposalMethod::Keep,
        ..gif::Frame::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_keeps_the_total_duration_and_playable_delays() {
        for (fps, duration, frames_expected) in [
            (60.0, 4.0, 120),
            (50.0, 4.0, 200),
            (30.0, 4.0, 120),
            (24.0, 4.0, 96),
            (120.0, 4.0, 160),
            (60.0, 4.01, 120),
            (60.0, 4.02, 121),
            (60.0, 1.0 / 60.0, 1),
        ] {
            let n = crate::sim::frame_count(duration, fps);
            let s = schedule(n, fps, duration);
            assert_eq!(s.len(), frames_expected, "{fps} Hz");
            let total: u32 = s.iter().map(|(_, d)| *d as u32).sum();
            let exact = (duration * 100.0).round() as u32;
            assert!(
                total.abs_diff(exact) <= 1,
                "{fps} Hz, {duration} s: {total} cs"
            );
            // Every delay is playable, the last included.
            assert!(s.iter().all(|(_, d)| *d >= 2), "{fps} Hz: {s:?}");
        }
        let s = schedule(240, 60.0, 4.0);
        assert_eq!(s[1].0, 2);
        let delays: Vec<u16> = s.iter().map(|(_, d)| *d).collect();
        assert_eq!(delays[..6], [3, 4, 3, 3, 4, 3], "as docs/outputs.md says");
    }
}
