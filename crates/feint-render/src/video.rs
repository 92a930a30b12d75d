//! Video files from frames. GIF is written here (the `gif` crate; one
//! palette learnt from the first frame, then each frame stores only the
//! rectangle of pixels that changed, the rest transparent), kept in memory and
//! written atomically at the end. MP4 (H.264) and WebM (VP9) go through
//! `ffmpeg`, fed raw RGB frames on its standard input, into a temporary
//! sibling that is renamed when ffmpeg succeeds.

use crate::Frame;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A video container, chosen by the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gif,
    Mp4,
    Webm,
}

#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("cannot tell the video format of {0}: name it .gif, .mp4 or .webm")]
    UnknownFormat(PathBuf),
    #[error(
        "writing {path} needs ffmpeg, which is not installed (`sudo apt-get install ffmpeg` on Debian or Ubuntu); \
         or write a .gif, which needs nothing"
    )]
    NoFfmpeg { path: PathBuf },
    #[error("{format:?} needs an even width and height; {width}×{height} is not")]
    OddSize { format: Format, width: u32, height: u32 },
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("ffmpeg failed writing {path}: {stderr}")]
    Ffmpeg { path: PathBuf, stderr: String },
    #[error("cannot encode the GIF {path}: {reason}")]
    Gif { path: PathBuf, reason: String },
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, VideoError> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("gif") => Ok(Format::Gif),
            Some("mp4") => Ok(Format::Mp4),
            Some("webm") => Ok(Format::Webm),
            _ => Err(VideoError::UnknownFormat(path.to_path_buf())),
        }
    }

    /// Checks, before any work, that this format can be written: GIF always
    /// can; MP4 and WebM need `ffmpeg` on the PATH.
    pub fn check(self, path: &Path) -> Result<(), VideoError> {
        if self == Format::Gif {
            return Ok(());
        }
        match Command::new("ffmpeg").arg("-version").stdout(Stdio::null()).stderr(Stdio::null()).status() {
            Ok(s) if s.success() => Ok(()),
            _ => Err(VideoError::NoFfmpeg { path: path.to_path_buf() }),
        }
    }
}

/// A video being written.
pub struct VideoWriter {
    path: PathBuf,
    fps: f64,
    inner: Inner,
}

enum Inner {
    Gif(Box<GifState>),
    Ffmpeg(Box<Encoder>),
}

/// An ffmpeg process fed by a writer thread, so that an ffmpeg that stops
/// reading (or never exits) is noticed after `timeout` and killed, instead
/// of blocking feint.
struct Encoder {
    child: Child,
    partial: PathBuf,
    /// Frames to the writer thread; `None` once the input is closed.
    frames: Option<SyncSender<Vec<u8>>>,
    writer: Option<JoinHandle<()>>,
    timeout: Duration,
}

/// The longest ffmpeg may go without taking a frame, or take to finish
/// once its input is closed.
pub const FFMPEG_TIMEOUT: Duration = Duration::from_secs(60);

impl VideoWriter {
    /// Starts a video of `width`×`height` frames at `fps` (ffmpeg, where
    /// needed, from the PATH).
    pub fn create(path: &Path, width: u32, height: u32, fps: f64) -> Result<VideoWriter, VideoError> {
        Self::create_with(path, width, height, fps, Path::new("ffmpeg"), FFMPEG_TIMEOUT)
    }

    /// [`create`](Self::create) with another ffmpeg program and timeout.
    pub fn create_with(
        path: &Path,
        width: u32,
        height: u32,
        fps: f64,
        ffmpeg: &Path,
        timeout: Duration,
    ) -> Result<VideoWriter, VideoError> {
        let format = Format::of(path)?;
        let io = |source| VideoError::Io { path: path.to_path_buf(), source };
        let inner = match format {
            Format::Gif => Inner::Gif(Box::new(GifState::new(width, height))),
            Format::Mp4 | Format::Webm => {
                if !width.is_multiple_of(2) || !height.is_multiple_of(2) {
                    return Err(VideoError::OddSize { format, width, height });
                }
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir).map_err(io)?;
                }
                let mut partial = path.as_os_str().to_owned();
                partial.push(".partial");
                let partial = PathBuf::from(partial);
                let codec: &[&str] = match format {
                    Format::Mp4 => &["-f", "mp4", "-c:v", "libx264", "-preset", "veryfast", "-crf", "23"],
                    _ => &["-f", "webm", "-c:v", "libvpx-vp9", "-b:v", "0", "-crf", "34", "-deadline", "realtime"],
                };
                let mut child = Command::new(ffmpeg)
                    .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"])
                    .args(["-s", &format!("{width}x{height}"), "-r", &format!("{fps}"), "-i", "-"])
                    .args(["-pix_fmt", "yuv420p"])
                    .args(codec)
                    .arg(&partial)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .map_err(|_| VideoError::NoFfmpeg { path: path.to_path_buf() })?;
                let mut stdin = child.stdin.take().expect("stdin is piped");
                let (frames, rx) = sync_channel::<Vec<u8>>(2);
                // Ends when the frames end (closing ffmpeg's input) or a write fails (ffmpeg died).
                let writer = std::thread::spawn(move || {
                    while let Ok(frame) = rx.recv() {
                        if stdin.write_all(&frame).is_err() {
                            return;
                        }
                    }
                });
                Inner::Ffmpeg(Box::new(Encoder { child, partial, frames: Some(frames), writer: Some(writer), timeout }))
            }
        };
        Ok(VideoWriter { path: path.to_path_buf(), fps, inner })
    }

    /// Adds `frame`, shown for `count` frame times.
    pub fn push(&mut self, frame: &Frame, count: usize) -> Result<(), VideoError> {
        match &mut self.inner {
            Inner::Gif(state) => {
                let delay = (100.0 * count as f64 / self.fps).round().clamp(1.0, 65535.0) as u16;
                state.push(frame, delay).map_err(|reason| VideoError::Gif { path: self.path.clone(), reason })
            }
            Inner::Ffmpeg(enc) => {
                for _ in 0..count {
                    let tx = enc.frames.as_ref().expect("open until finished");
                    let deadline = Instant::now() + enc.timeout;
                    let mut item = frame.rgb.clone();
                    loop {
                        match tx.try_send(item) {
                            Ok(()) => break,
                            Err(TrySendError::Full(back)) if Instant::now() < deadline => {
                                item = back;
                                std::thread::sleep(Duration::from_millis(2));
                            }
                            Err(TrySendError::Full(_)) => {
                                let stalled =
                                    format!("it took no frame for {:.1} s (killed)", enc.timeout.as_secs_f64());
                                return Err(self.ffmpeg_failed(Some(stalled)));
                            }
                            Err(TrySendError::Disconnected(_)) => return Err(self.ffmpeg_failed(None)),
                        }
                    }
                }
                Ok(())
            }
        }
    }

    /// Finishes the file (renamed into place) and returns its path.
    pub fn finish(mut self) -> Result<PathBuf, VideoError> {
        match &mut self.inner {
            Inner::Gif(state) => {
                let bytes = state.finish().map_err(|reason| VideoError::Gif { path: self.path.clone(), reason })?;
                feint_assets::write_atomic(&self.path, &bytes)
                    .map_err(|source| VideoError::Io { path: self.path.clone(), source })?;
            }
            Inner::Ffmpeg(enc) => {
                drop(enc.frames.take());
                match enc.wait() {
                    Ok(true) => {}
                    Ok(false) => return Err(self.ffmpeg_failed(None)),
                    Err(()) => {
                        let hung = format!("it did not finish within {:.1} s (killed)", enc.timeout.as_secs_f64());
                        return Err(self.ffmpeg_failed(Some(hung)));
                    }
                }
                feint_assets::commit_atomic(&enc.partial, &self.path)
                    .map_err(|source| VideoError::Io { path: self.path.clone(), source })?;
            }
        }
        Ok(self.path.clone())
    }

    /// Stops ffmpeg (killed if `why` says it hung), removes its partial file
    /// and returns the error with its stderr.
    fn ffmpeg_failed(&mut self, why: Option<String>) -> VideoError {
        let Inner::Ffmpeg(enc) = &mut self.inner else { unreachable!("only for ffmpeg") };
        drop(enc.frames.take());
        if why.is_some() || enc.wait().is_err() {
            let _ = enc.child.kill();
            let _ = enc.child.wait();
        }
        if let Some(w) = enc.writer.take() {
            let _ = w.join();
        }
        let mut stderr = String::new();
        if let Some(mut e) = enc.child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut stderr);
        }
        let _ = std::fs::remove_file(&enc.partial);
        let stderr = match why {
            Some(why) => format!("{why}; {}", stderr.trim()).trim_end_matches("; ").to_string(),
            None => stderr.trim().to_string(),
        };
        VideoError::Ffmpeg { path: self.path.clone(), stderr }
    }
}

impl Encoder {
    /// Waits up to the timeout for ffmpeg to exit (its input closed):
    /// whether it succeeded, or `Err` if it is still running.
    fn wait(&mut self) -> Result<bool, ()> {
        let deadline = Instant::now() + self.timeout;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    if let Some(w) = self.writer.take() {
                        let _ = w.join();
                    }
                    return Ok(status.success());
                }
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
                _ => return Err(()),
            }
        }
    }
}

impl Drop for VideoWriter {
    /// An unfinished video (an error while filming) leaves no file behind.
    fn drop(&mut self) {
        if let Inner::Ffmpeg(enc) = &mut self.inner
            && enc.frames.is_some()
        {
            drop(enc.frames.take());
            let _ = enc.child.kill();
            let _ = enc.child.wait();
            if let Some(w) = enc.writer.take() {
                let _ = w.join();
            }
            let _ = std::fs::remove_file(&enc.partial);
        }
    }
}

/// Index of the transparent colour ("unchanged since the last frame").
const TRANSPARENT: u8 = 255;
/// Bits per channel of the colour lookup table.
const LUT_BITS: u32 = 6;

struct GifState {
    width: u32,
    height: u32,
    encoder: Option<gif::Encoder<Vec<u8>>>,
    /// Colour (LUT_BITS per channel) → palette index.
    lut: Vec<u8>,
    /// The previous frame's indices, to find what changed.
    previous: Vec<u8>,
}

impl GifState {
    fn new(width: u32, height: u32) -> GifState {
        GifState { width, height, encoder: None, lut: Vec::new(), previous: Vec::new() }
    }

    fn start(&mut self, frame: &Frame) -> Result<(), String> {
        let rgba: Vec<u8> = frame.rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect();
        let quant = color_quant::NeuQuant::new(10, 255, &rgba);
        let mut palette = quant.color_map_rgb();
        palette.resize(256 * 3, 0);
        let levels = 1u32 << LUT_BITS;
        let colours = &palette[..255 * 3];
        self.lut = (0..levels * levels * levels)
            .map(|i| {
                let c = [i >> (2 * LUT_BITS), (i >> LUT_BITS) & (levels - 1), i & (levels - 1)]
                    .map(|v| ((v << (8 - LUT_BITS)) | (v >> (2 * LUT_BITS - 8))) as i32);
                colours
                    .chunks_exact(3)
                    .enumerate()
                    .min_by_key(|(_, p)| (0..3).map(|k| (p[k] as i32 - c[k]).pow(2)).sum::<i32>())
                    .map_or(0, |(j, _)| j as u8)
            })
            .collect();
        let (w, h) = (self.width as u16, self.height as u16);
        let mut encoder = gif::Encoder::new(Vec::new(), w, h, &palette).map_err(|e| e.to_string())?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| e.to_string())?;
        self.encoder = Some(encoder);
        Ok(())
    }

    fn push(&mut self, frame: &Frame, delay: u16) -> Result<(), String> {
        if (frame.width, frame.height) != (self.width, self.height) {
            return Err(format!("a {}×{} frame in a {}×{} video", frame.width, frame.height, self.width, self.height));
        }
        if self.encoder.is_none() {
            self.start(frame)?;
        }
        let shift = 8 - LUT_BITS;
        let indices: Vec<u8> = frame
            .rgb
            .chunks_exact(3)
            .map(|p| {
                let [r, g, b] = [p[0], p[1], p[2]].map(|v| (v >> shift) as usize);
                self.lut[(r << (2 * LUT_BITS)) | (g << LUT_BITS) | b]
            })
            .collect();
        let (w, h) = (self.width as usize, self.height as usize);
        // The rectangle that changed (the whole frame the first time).
        let (mut x0, mut y0, mut x1, mut y1) = (0, 0, w, h);
        if !self.previous.is_empty() {
            (x0, y0, x1, y1) = (w, h, 0, 0);
            for y in 0..h {
                for x in 0..w {
                    if indices[y * w + x] != self.previous[y * w + x] {
                        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                    }
                }
            }
            if x1 == 0 {
                (x0, y0, x1, y1) = (0, 0, 1, 1);
            }
        }
        let mut buffer = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                let same = !self.previous.is_empty() && indices[i] == self.previous[i];
                buffer.push(if same { TRANSPARENT } else { indices[i] });
            }
        }
        let out = gif::Frame {
            left: x0 as u16,
            top: y0 as u16,
            width: (x1 - x0) as u16,
            height: (y1 - y0) as u16,
            buffer: buffer.into(),
            transparent: Some(TRANSPARENT),
            delay,
            dispose: gif::DisposalMethod::Keep,
            ..gif::Frame::default()
        };
        self.encoder.as_mut().expect("started").write_frame(&out).map_err(|e| e.to_string())?;
        self.previous = indices;
        Ok(())
    }

    fn finish(&mut self) -> Result<Vec<u8>, String> {
        let encoder = self.encoder.take().ok_or("the video has no frames")?;
        encoder.into_inner().map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stand-in for ffmpeg: a shell script with `body`.
    fn fake_ffmpeg(dir: &Path, name: &str, body: &str) -> PathBuf {
        use std::os::unix::fs::PermissionsExt;
        let path = dir.join(name);
        std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        path
    }

    #[test]
    fn an_ffmpeg_that_hangs_is_killed_after_the_timeout() {
        let dir = std::env::temp_dir().join(format!("feint-video-hang-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let frame = Frame { width: 160, height: 120, rgb: vec![0; 160 * 120 * 3] };
        let timeout = Duration::from_millis(500);
        let video = dir.join("v.mp4");

        // Reads nothing: the frames back up and the push gives up.
        let stuck = fake_ffmpeg(&dir, "stuck", "exec sleep 30");
        let mut w = VideoWriter::create_with(&video, 160, 120, 30.0, &stuck, timeout).unwrap();
        let start = Instant::now();
        let err = (0..10).find_map(|_| w.push(&frame, 1).err()).expect("a push fails").to_string();
        assert!(err.contains("took no frame for 0.5 s (killed)"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(10), "{:?}", start.elapsed());
        drop(w);

        // Reads everything, then never exits: finishing gives up.
        let lingers = fake_ffmpeg(&dir, "lingers", "cat > /dev/null\nexec sleep 30");
        let mut w = VideoWriter::create_with(&video, 160, 120, 30.0, &lingers, timeout).unwrap();
        w.push(&frame, 3).unwrap();
        let start = Instant::now();
        let err = w.finish().unwrap_err().to_string();
        assert!(err.contains("did not finish within") && err.contains("(killed)"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(10), "{:?}", start.elapsed());
        assert!(!video.exists() && !dir.join("v.mp4.partial").exists(), "nothing left behind");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
