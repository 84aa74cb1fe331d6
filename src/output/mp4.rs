//! MP4 output: raw RGB frames piped to Debian's `ffmpeg`, H.264 yuv420p at an exact rate.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use crate::Error;

/// An `ffmpeg` process encoding frames; the file appears under its name on [`finish`].
///
/// The frames go in through its [`Mp4Feed`], which another thread may own: the process stays
/// with its creator, which can stop it at any moment (an interrupt) even while the feeding
/// thread is blocked writing to an encoder that no longer reads.
///
/// [`finish`]: Mp4Writer::finish
pub struct Mp4Writer {
    path: PathBuf,
    partial: PathBuf,
    /// The encoder, until [`Mp4Writer::finish`] or [`Mp4Writer::stop`] waits for it.
    child: Option<Child>,
}

/// The pipe that takes an [`Mp4Writer`]'s frames.
pub struct Mp4Feed {
    path: PathBuf,
    stdin: ChildStdin,
}

impl Mp4Writer {
    /// Starts `ffmpeg` for `width`×`height` RGB frames at `fps` frames per second.
    pub fn new(
        path: &Path,
        width: u32,
        height: u32,
        fps: f64,
    ) -> Result<(Mp4Writer, Mp4Feed), Error> {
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
        let feed = Mp4Feed {
            path: path.to_path_buf(),
            stdin,
        };
        let writer = Mp4Writer {
            path: path.to_path_buf(),
            partial,
            child: Some(child),
        };
        Ok((writer, feed))
    }

    /// Kills the encoder and removes its unfinished file; a thread blocked feeding it then
    /// gets an error. Done by [`Drop`] too.
    pub fn stop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = std::fs::remove_file(&self.partial);
    }

    /// Closes `feed`, waits for `ffmpeg` and moves the file under its name.
    pub fn finish(mut self, feed: Mp4Feed) -> Result<(), Error> {
        drop(feed);
        let child = self.child.take().expect("running until finish");
        let output = child.wait_with_output();
        let output = output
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
}

impl Mp4Feed {
    /// Sends one RGB frame (top row first).
    pub fn add_frame(&mut self, rgb: &[u8]) -> Result<(), Error> {
        self.stdin.write_all(rgb).map_err(|e| {
            Error::Output(format!(
                "ffmpeg stopped taking frames for {}: {e}",
                self.path.display()
            ))
        })
    }
}

impl Drop for Mp4Writer {
    fn drop(&mut self) {
        // Unfinished (an error elsewhere, an interrupt): stop ffmpeg, leave nothing behind.
        self.stop();
    }
}
