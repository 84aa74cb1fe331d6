//! What receives a run's frames: one [`FrameSink`] per format. The render loop draws each
//! frame once and hands it, in order, to every sink on a thread of the sink's own; a format
//! is one type that implements the trait, and one line where the run lists its sinks.

use std::path::{Path, PathBuf};

use crate::Error;

/// A receiver of a run's frames (RGB, rows top first, all of one size), one after another in
/// order, on its own thread.
///
/// A sink's output appears under its final name only in [`FrameSink::finish`], called once
/// every frame arrived; a sink dropped unfinished (an interrupt, an error elsewhere) leaves
/// nothing behind under that name.
pub trait FrameSink: Send {
    /// Its name, by which the run's timings key it: `png`, `gif`, `mp4`.
    fn name(&self) -> &'static str;

    /// Before the frames are drawn in order: a sink that must see some first (the GIF's
    /// palette) draws them through `preview`. The default looks at none.
    fn prepare(&mut self, _preview: &mut dyn Preview) -> Result<(), Error> {
        Ok(())
    }

    /// Takes frame `index` (0-based, in order).
    fn add(&mut self, index: usize, rgb: &[u8]) -> Result<(), Error>;

    /// Every frame arrived: completes the output under its final name.
    fn finish(self: Box<Self>) -> Result<(), Error>;

    /// A handle that stops the sink from another thread while [`FrameSink::add`] may be
    /// blocked (an encoder process that stopped reading), so that a run cut short ends;
    /// `None` for a sink that never blocks.
    fn stopper(&self) -> Option<Box<dyn FnOnce() + Send>> {
        None
    }
}

/// A run's frames as a sink may look at them before the render loop draws them in order.
pub trait Preview {
    /// How many frames the run has.
    fn count(&self) -> usize;

    /// Frame `k` as the run draws it into `decorated`, and into `plain` the same scene alone:
    /// no trail, no text and no goal marker.
    fn draw(&mut self, k: usize, decorated: &mut Vec<u8>, plain: &mut Vec<u8>)
        -> Result<(), Error>;
}

/// The PNG frames: frame `k` as `frames/NNNNN.png` in the run folder, each written atomically.
pub(crate) struct PngFrames {
    dir: PathBuf,
    width: u32,
    height: u32,
}

impl PngFrames {
    /// Frames of `width`×`height` into `run_dir/frames`, made if needed. An earlier run's frames
    /// there (with `--overwrite`) are removed first, so that a shorter run does not leave them
    /// mixed in with its own; only files named like frames are.
    pub fn new(run_dir: &Path, width: u32, height: u32) -> Result<PngFrames, Error> {
        let dir = run_dir.join("frames");
        std::fs::create_dir_all(&dir)
            .map_err(|e| Error::Output(format!("cannot create {}: {e}", dir.display())))?;
        remove_old_frames(&dir)?;
        Ok(PngFrames { dir, width, height })
    }
}

impl FrameSink for PngFrames {
    fn name(&self) -> &'static str {
        "png"
    }

    fn add(&mut self, index: usize, rgb: &[u8]) -> Result<(), Error> {
        let path = self.dir.join(format!("{index:05}.png"));
        super::write_png(&path, rgb, self.width, self.height)
    }

    fn finish(self: Box<Self>) -> Result<(), Error> {
        Ok(())
    }
}

/// Removes the files named like frames (`NNNNN.png`) in `frames_dir`.
fn remove_old_frames(frames_dir: &Path) -> Result<(), Error> {
    let entries = std::fs::read_dir(frames_dir)
        .map_err(|e| Error::Output(format!("cannot read {}: {e}", frames_dir.display())))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let is_frame = name.len() == 9
            && name.ends_with(".png")
            && name[..5].bytes().all(|b| b.is_ascii_digit());
        if is_frame {
            std::fs::remove_file(entry.path()).map_err(|e| {
                Error::Output(format!("cannot replace {}: {e}", entry.path().display()))
            })?;
        }
    }
    Ok(())
}
