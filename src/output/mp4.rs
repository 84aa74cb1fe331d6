//! MP4 output: raw RGB frames piped to Debian's `ffmpeg`, H.264 yuv420p at an exact rate.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::{Arc, Mutex};

use super::sink::FrameSink;
use crate::Error;

/// An `ffmpeg` process encoding frames; the file appears under its name on
/// [`FrameSink::finish`].
///
/// The sink feeds the process on its own thread; the process can be stopped from any other
/// at any moment ([`FrameSink::stopper`], an interrupt), even while that thread is blocked
/// writing to an encoder that no longer reads.
pub(crate) struct Mp4Writer {
    path: PathBuf,
    partial: PathBuf,
    /// The encoder, until [`FrameSink::finish`] waits for it or a stop kills it.
    child: Arc<Mutex<Option<Child>>>,
    /// Its input, until [`FrameSink::finish`] closes it.
    stdin: Option<ChildStdin>,
}

impl Mp4Writer {
    /// Starts `ffmpeg` for `width`×`height` RGB frames at `fps` frames per second.
    pub fn new(path: &Path, width: u32, height: u32, fps: f64) -> Result<Mp4Writer, Error> {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let partial = dir.join(format!(".simrun-{}.partial.mp4", std::process::id()));
        use std::os::unix::process::CommandExt;
        let mut child = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
            .args([
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
                &format!("{width}x{height}"),
            ])
            .args(["-framerate", &format!("{fps}"), "-i", "-"])
            // yuv420p needs even sides; pad odd ones by a pixel.
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .args([
                "-c:v", "libx264", "-preset", "veryfast", "-crf", "20", "-pix_fmt", "yuv420p",
            ])
            .args([
                "-r",
                &format!("{fps}"),
                "-movflags",
                "+faststart",
                "-f",
                "mp4",
            ])
            .arg(&partial)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            // Its own process group: a terminal's Ctrl-C reaches simrun only, which stops
            // ffmpeg itself, instead of killing the encoder under a run that keeps its frames.
            .process_group(0)
            .spawn()
            .map_err(|e| {
                Error::Setup(format!(
                    "cannot start ffmpeg for --mp4 ({e}): install Debian's ffmpeg"
                ))
            })?;
        let stdin = child.stdin.take().expect("stdin was piped");
        Ok(Mp4Writer {
            path: path.to_path_buf(),
            partial,
            child: Arc::new(Mutex::new(Some(child))),
            stdin: Some(stdin),
        })
    }
}

/// Kills the encoder (if it still runs) and removes its unfinished file.
fn stop(child: &Mutex<Option<Child>>, partial: &Path) {
    let taken = child.lock().map(|mut c| c.take()).unwrap_or(None);
    if let Some(mut child) = taken {
        let _ = child.kill();
        let _ = child.wait();
    }
    let _ = std::fs::remove_file(partial);
}

impl FrameSink for Mp4Writer {
    fn name(&self) -> &'static str {
        "mp4"
    }

    fn add(&mut self, _index: usize, rgb: &[u8]) -> Result<(), Error> {
        let stdin = self.stdin.as_mut().expect("open until finish");
        stdin.write_all(rgb).map_err(|e| {
            Error::Output(format!(
                "ffmpeg stopped taking frames for {}: {e}",
                self.path.display()
            ))
        })
    }

    /// Closes the input, waits for `ffmpeg` and moves the file under its name.
    fn finish(mut self: Box<Self>) -> Result<(), Error> {
        drop(self.stdin.take());
        let child = self.child.lock().map(|mut c| c.take()).unwrap_or(None);
        let Some(child) = child else {
            return Err(Error::Output(format!(
                "ffmpeg for {} was stopped",
                self.path.display()
            )));
        };
        let output = child
            .wait_with_output()
            .map_err(|e| Error::Output(format!("ffmpeg for {}: {e}", self.path.display())))?;
        if !output.status.success() {
            let why = String::from_utf8_lossy(&output.stderr);
            let why = why
                .lines()
                .next()
                .unwrap_or("no message")
                .trim()
                .to_string();
            return Err(Error::Output(format!(
                "ffmpeg failed writing {}: {why}",
                self.path.display()
            )));
        }
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| Error::Output(format!("cannot write {}: {e}", self.path.display())))
    }

    fn stopper(&self) -> Option<Box<dyn FnOnce() + Send>> {
        let (child, partial) = (self.child.clone(), self.partial.clone());
        Some(Box::new(move || stop(&child, &partial)))
    }
}

impl Drop for Mp4Writer {
    fn drop(&mut self) {
        // Unfinished (an error elsewhere, an interrupt): stop ffmpeg, leave nothing behind.
        // After a finish the process is gone and its file renamed: nothing left to do.
        drop(self.stdin.take());
        stop(&self.child, &self.partial);
    }
}
