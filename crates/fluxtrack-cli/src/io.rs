//! Image folders: listing in natural order, header checks, decoding to grey frames, writing
//! 8-bit grey PNGs, and staging folders that appear only once complete.

use std::cmp::Ordering;
use std::ffi::OsString;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering as AtomicOrdering};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder, ImageReader};
use ndarray::Array2;
use rayon::prelude::*;

use crate::error::{CliError, Result};

/// Set by the signal handler (SIGINT, SIGTERM, SIGHUP); the frame loops stop at the next
/// frame and unwind, so that the staging folders are removed on the way out.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// An error once a termination signal has arrived.
pub fn check_interrupted() -> Result<()> {
    if INTERRUPTED.load(AtomicOrdering::Relaxed) {
        Err(CliError::Interrupted)
    } else {
        Ok(())
    }
}

/// File extensions read as images (compared case-insensitively).
pub const IMAGE_EXTENSIONS: [&str; 6] = ["png", "bmp", "jpg", "jpeg", "tif", "tiff"];

/// Compares two names in natural order: runs of ASCII digits compare by their value
/// (`frame2` < `frame10`), other characters case-insensitively; ties are broken by the
/// number of leading zeros and then byte-wise, so the order is total.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (mut ra, mut rb) = (a, b);
    let mut tie = Ordering::Equal;
    loop {
        let (ta, rest_a) = split_token(ra);
        let (tb, rest_b) = split_token(rb);
        match (ta.is_empty(), tb.is_empty()) {
            (true, true) => break,
            (true, false) => return Ordering::Less,
            (false, true) => return Ordering::Greater,
            (false, false) => {}
        }
        let digits = |t: &str| t.bytes().all(|c| c.is_ascii_digit());
        let ord = if digits(ta) && digits(tb) {
            let (za, zb) = (ta.trim_start_matches('0'), tb.trim_start_matches('0'));
            if tie == Ordering::Equal {
                // More leading zeros first: "01" < "1" only when all else is equal.
                tie = tb.len().cmp(&ta.len());
            }
            za.len().cmp(&zb.len()).then_with(|| za.cmp(zb))
        } else {
            let fold = |t: &str| t.chars().flat_map(char::to_lowercase).collect::<String>();
            fold(ta).cmp(&fold(tb))
        };
        if ord != Ordering::Equal {
            return ord;
        }
        ra = rest_a;
        rb = rest_b;
    }
    tie.then_with(|| a.cmp(b))
}

/// Splits off the leading run of ASCII digits, or of non-digits.
fn split_token(s: &str) -> (&str, &str) {
    let Some(first) = s.bytes().next() else {
        return ("", "");
    };
    let is_digit = first.is_ascii_digit();
    let end = s
        .bytes()
        .position(|c| c.is_ascii_digit() != is_digit)
        .unwrap_or(s.len());
    // Digits are ASCII, so `end` always falls on a char boundary.
    s.split_at(end)
}

/// Lists the images in `dir` (not recursive) in natural order of their file names.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let meta = match fs::metadata(dir) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(CliError::InputMissing(dir.to_path_buf()))
        }
        Err(e) => return Err(CliError::io("cannot read", dir, e)),
    };
    if !meta.is_dir() {
        return Err(CliError::InputNotDir(dir.to_path_buf()));
    }
    let mut files = Vec::new();
    for entry in fs::read_dir(dir).map_err(|e| CliError::io("cannot list", dir, e))? {
        let entry = entry.map_err(|e| CliError::io("cannot list", dir, e))?;
        let path = entry.path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)));
        // Follows symlinks: a link to an image counts, a folder named x.png does not.
        if is_image && path.is_file() {
            files.push(path);
        }
    }
    if files.is_empty() {
        return Err(CliError::NoImages(dir.to_path_buf()));
    }
    files.sort_by(|a, b| natural_cmp(&file_name(a), &file_name(b)));
    Ok(files)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Sample depth of the frames of a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// 8 bits per sample, read as grey `u8`.
    Eight,
    /// 16 bits per sample, read as grey `u16`.
    Sixteen,
}

impl Depth {
    /// Bits per sample.
    pub fn bits(self) -> u32 {
        match self {
            Depth::Eight => 8,
            Depth::Sixteen => 16,
        }
    }
}

/// Size and depth of an image, from its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Sample depth.
    pub depth: Depth,
}

/// The image reader of `path`, its format guessed from its first bytes.
pub(crate) fn open(path: &Path) -> Result<ImageReader<std::io::BufReader<File>>> {
    ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| CliError::io("cannot read", path, e))
}

fn depth_of(path: &Path, color: image::ColorType) -> Result<Depth> {
    let bytes_per_sample = color.bytes_per_pixel() / color.channel_count().max(1);
    match bytes_per_sample {
        1 => Ok(Depth::Eight),
        2 => Ok(Depth::Sixteen),
        _ => Err(CliError::UnsupportedPixel {
            path: path.to_path_buf(),
            format: format!("{color:?}"),
        }),
    }
}

/// Reads the header of one image (size and depth) without decoding the pixels.
pub fn probe(path: &Path) -> Result<Header> {
    let decoder = open(path)?
        .into_decoder()
        .map_err(|source| CliError::Decode {
            path: path.to_path_buf(),
            source,
        })?;
    let (width, height) = decoder.dimensions();
    let depth = depth_of(path, decoder.color_type())?;
    if width == 0 || height == 0 {
        return Err(CliError::UnsupportedPixel {
            path: path.to_path_buf(),
            format: format!("an empty {width}x{height} image"),
        });
    }
    Ok(Header {
        width,
        height,
        depth,
    })
}

/// Reads every header (in parallel) and checks that all frames share the first frame's size
/// and depth; the error names the first offending file in order.
pub fn check_headers(paths: &[PathBuf]) -> Result<Header> {
    let headers: Vec<Result<Header>> = paths.par_iter().map(|p| probe(p)).collect();
    let mut first: Option<(Header, &PathBuf)> = None;
    for (path, header) in paths.iter().zip(headers) {
        let h = header?;
        let Some((f, first_path)) = first else {
            first = Some((h, path));
            continue;
        };
        if (h.width, h.height) != (f.width, f.height) {
            return Err(CliError::SizeMismatch {
                path: path.clone(),
                first: first_path.clone(),
                width: f.width,
                height: f.height,
                got_width: h.width,
                got_height: h.height,
            });
        }
        if h.depth != f.depth {
            return Err(CliError::DepthMismatch {
                path: path.clone(),
                first: first_path.clone(),
                expected: f.depth.bits(),
                got: h.depth.bits(),
                width: f.width,
                height: f.height,
                got_width: h.width,
                got_height: h.height,
            });
        }
    }
    first
        .map(|(h, _)| h)
        .ok_or_else(|| CliError::Internal("no headers to check".into()))
}

/// An owned grey frame (decoding gives 8- or 16-bit frames only).
pub type Frame = fluxcore::OwnedFrame;

/// Decodes one image to grey (colour is converted with the Rec. 709 luma weights), checking
/// that it has the size and depth its header promised.
pub fn decode(path: &Path, expected: Header) -> Result<Frame> {
    let img = open(path)?.decode().map_err(|source| CliError::Decode {
        path: path.to_path_buf(),
        source,
    })?;
    frame_from(path, img, expected)
}

/// [`decode`] for an image already decoded from `path`.
pub(crate) fn frame_from(path: &Path, img: DynamicImage, expected: Header) -> Result<Frame> {
    let depth = depth_of(path, img.color())?;
    let (width, height) = (img.width(), img.height());
    if (width, height, depth) != (expected.width, expected.height, expected.depth) {
        return Err(CliError::Internal(format!(
            "{} decoded as {width}x{height} {}-bit, unlike its header",
            path.display(),
            depth.bits()
        )));
    }
    let shape = (height as usize, width as usize);
    let bad_shape = |e: ndarray::ShapeError| CliError::Internal(format!("{}: {e}", path.display()));
    Ok(match (depth, img) {
        (Depth::Eight, DynamicImage::ImageLuma8(g)) => {
            Frame::U8(Array2::from_shape_vec(shape, g.into_raw()).map_err(bad_shape)?)
        }
        (Depth::Eight, img) => {
            Frame::U8(Array2::from_shape_vec(shape, img.to_luma8().into_raw()).map_err(bad_shape)?)
        }
        (Depth::Sixteen, DynamicImage::ImageLuma16(g)) => {
            Frame::U16(Array2::from_shape_vec(shape, g.into_raw()).map_err(bad_shape)?)
        }
        (Depth::Sixteen, img) => Frame::U16(
            Array2::from_shape_vec(shape, img.to_luma16().into_raw()).map_err(bad_shape)?,
        ),
    })
}

/// Writes an 8-bit grey PNG (fast compression: masks and previews, not archival).
pub fn write_gray8(path: &Path, width: usize, height: usize, pixels: &[u8]) -> Result<()> {
    write_png(path, width, height, pixels, ExtendedColorType::L8)
}

/// Writes a 24-bit colour PNG from interleaved RGB bytes (fast compression).
pub fn write_rgb8(path: &Path, width: usize, height: usize, pixels: &[u8]) -> Result<()> {
    write_png(path, width, height, pixels, ExtendedColorType::Rgb8)
}

fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    pixels: &[u8],
    color: ExtendedColorType,
) -> Result<()> {
    write_png_file(path, width, height, pixels, color).map(drop)
}

/// Writes a PNG of `width x height` `color` pixels (fast compression) and returns the file,
/// written but not yet synced.
pub fn write_png_file(
    path: &Path,
    width: usize,
    height: usize,
    pixels: &[u8],
    color: ExtendedColorType,
) -> Result<File> {
    let file = File::create(path).map_err(|e| CliError::io("cannot create", path, e))?;
    let mut writer = BufWriter::new(file);
    let encoder =
        PngEncoder::new_with_quality(&mut writer, CompressionType::Fast, FilterType::Adaptive);
    let (w, h) = dims_u32(width, height)?;
    encoder
        .write_image(pixels, w, h, color)
        .map_err(|source| CliError::Encode {
            path: path.to_path_buf(),
            source,
        })?;
    // Dropping a BufWriter flushes it and throws the error away: a full disk would pass.
    writer
        .into_inner()
        .map_err(|e| CliError::io("cannot write", path, e.into_error()))
}

/// Writes an 8-bit grey PNG through a temporary sibling, renamed into place when complete.
pub fn write_gray8_atomic(path: &Path, width: usize, height: usize, pixels: &[u8]) -> Result<()> {
    StagedFile::write_with(path, |tmp| write_gray8(tmp, width, height, pixels))?.commit()
}

/// Writes a text file through a temporary sibling, renamed into place when complete.
pub fn write_text_atomic(path: &Path, text: &str) -> Result<()> {
    let staged = StagedFile::write(path, text.as_bytes())?;
    staged.commit()
}

/// A file written and synced under a temporary sibling name (`.NAME.partial-<pid>`), renamed
/// to its name by [`commit`](StagedFile::commit); dropped without a commit, it is removed.
#[derive(Debug)]
pub struct StagedFile {
    tmp: PathBuf,
    path: PathBuf,
    done: bool,
}

impl StagedFile {
    /// Writes `bytes` to the temporary sibling of `path` and syncs it to the disk.
    pub fn write(path: &Path, bytes: &[u8]) -> Result<Self> {
        Self::write_with(path, |tmp| {
            File::create(tmp)
                .and_then(|mut f| f.write_all(bytes))
                .map_err(|e| CliError::io("cannot write", path, e))
        })
    }

    /// Lets `write` create the temporary sibling of `path`, then syncs it to the disk.
    pub fn write_with(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<Self> {
        let staged = StagedFile {
            tmp: partial_sibling(path),
            path: path.to_path_buf(),
            done: false,
        };
        write(&staged.tmp)?;
        File::open(&staged.tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| CliError::io("cannot write", path, e))?;
        Ok(staged)
    }

    /// The staged file of `path` for a writer that fills [`tmp_path`](Self::tmp_path)
    /// itself (another process, over a whole run); [`sync`](Self::sync) it before the
    /// commit.
    pub fn reserve(path: &Path) -> Self {
        StagedFile {
            tmp: partial_sibling(path),
            path: path.to_path_buf(),
            done: false,
        }
    }

    /// The temporary sibling the file is written to.
    pub fn tmp_path(&self) -> &Path {
        &self.tmp
    }

    /// Syncs the written file to the disk (a missing one is an error).
    pub fn sync(&self) -> Result<()> {
        File::open(&self.tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| CliError::io("cannot write", &self.path, e))
    }

    /// Renames the file into place.
    pub fn commit(mut self) -> Result<()> {
        fs::rename(&self.tmp, &self.path)
            .map_err(|e| CliError::io("cannot write", &self.path, e))?;
        self.done = true;
        Ok(())
    }
}

impl Drop for StagedFile {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_file(&self.tmp);
            if let Some(out) = self.path.parent() {
                remove_out_if_created_and_empty(out);
            }
        }
    }
}

/// A file written piece by piece under the temporary sibling name of a [`StagedFile`] (for
/// results streamed while a run goes on); [`finish`](StagedWriter::finish) flushes and syncs
/// it and gives the staged file to commit. Dropped unfinished, the temporary file is removed.
#[derive(Debug)]
pub struct StagedWriter {
    // Dropped before `staged`, which then removes the file.
    out: BufWriter<File>,
    staged: StagedFile,
}

impl StagedWriter {
    /// Creates the temporary sibling of `path` (its folder must exist).
    pub fn create(path: &Path) -> Result<Self> {
        let staged = StagedFile {
            tmp: partial_sibling(path),
            path: path.to_path_buf(),
            done: false,
        };
        let file = File::create(&staged.tmp).map_err(|e| CliError::io("cannot write", path, e))?;
        Ok(StagedWriter {
            out: BufWriter::new(file),
            staged,
        })
    }

    /// Appends `bytes`.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        self.out
            .write_all(bytes)
            .map_err(|e| CliError::io("cannot write", &self.staged.path, e))
    }

    /// Flushes and syncs the file; commit the result to rename it into place.
    pub fn finish(self) -> Result<StagedFile> {
        let StagedWriter { out, staged } = self;
        let file = out
            .into_inner()
            .map_err(|e| CliError::io("cannot write", &staged.path, e.into_error()))?;
        file.sync_all()
            .map_err(|e| CliError::io("cannot write", &staged.path, e))?;
        Ok(staged)
    }
}

fn partial_sibling(path: &Path) -> PathBuf {
    let mut name = OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(format!(".partial-{}", std::process::id()));
    path.with_file_name(name)
}

fn dims_u32(width: usize, height: usize) -> Result<(u32, u32)> {
    match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(CliError::Usage(format!(
            "image size {width}x{height} is too large for PNG"
        ))),
    }
}

/// A folder `OUT/NAME` built under a temporary name (`OUT/.NAME.partial-<pid>`) and moved
/// into place by [`commit`](Staging::commit) only when complete. Dropped without a commit,
/// it removes the temporary folder (and `OUT`, if it created `OUT` and `OUT` is empty), so a
/// failed run leaves nothing half-written; an existing `OUT/NAME` is replaced only at commit.
#[derive(Debug)]
pub struct Staging {
    out: PathBuf,
    name: String,
    tmp: PathBuf,
    done: bool,
}

impl Staging {
    /// Creates `OUT` if needed and the temporary folder. `OUT` must be a folder if it exists.
    pub fn create(out: &Path, name: &str) -> Result<Self> {
        create_out(out)?;
        let tmp = out.join(format!(".{name}.partial-{}", std::process::id()));
        if tmp.exists() {
            // Left over from an earlier process with our pid that was killed.
            fs::remove_dir_all(&tmp).map_err(|e| CliError::io("cannot remove", &tmp, e))?;
        }
        let staging = Staging {
            out: out.to_path_buf(),
            name: name.to_string(),
            tmp,
            done: false,
        };
        fs::create_dir(&staging.tmp).map_err(|e| CliError::io("cannot create", &staging.tmp, e))?;
        Ok(staging)
    }

    /// The temporary folder to write into.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Where the folder will be once committed.
    pub fn final_path(&self) -> PathBuf {
        self.out.join(&self.name)
    }

    /// Moves the temporary folder to `OUT/NAME`, replacing what was there.
    pub fn commit(self) -> Result<PathBuf> {
        sync_folder(&self.tmp)?;
        self.rename_into_place()
    }

    /// Like [`commit`](Staging::commit), for a folder whose files were each synced already
    /// (as they were written): only the folder itself is synced.
    pub fn commit_synced(self) -> Result<PathBuf> {
        sync_dir(&self.tmp)?;
        self.rename_into_place()
    }

    fn rename_into_place(mut self) -> Result<PathBuf> {
        let target = self.final_path();
        if fs::symlink_metadata(&target).is_ok() {
            let old = self
                .out
                .join(format!(".{}.old-{}", self.name, std::process::id()));
            fs::rename(&target, &old).map_err(|e| CliError::io("cannot replace", &target, e))?;
            if let Err(e) = fs::rename(&self.tmp, &target) {
                let _ = fs::rename(&old, &target);
                return Err(CliError::io("cannot create", &target, e));
            }
            let removed = if old.is_dir() {
                fs::remove_dir_all(&old)
            } else {
                fs::remove_file(&old)
            };
            if let Err(e) = removed {
                eprintln!(
                    "warning: cannot remove the previous {} (moved to {}): {e}",
                    target.display(),
                    old.display()
                );
            }
        } else {
            fs::rename(&self.tmp, &target)
                .map_err(|e| CliError::io("cannot create", &target, e))?;
        }
        self.done = true;
        Ok(target)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.tmp);
            remove_out_if_created_and_empty(&self.out);
        }
    }
}

/// Appends the 0/255 bytes of a mask (255 where `set`) to `px`, from a slice when the view
/// is contiguous: its loop is vectorised; the general iterator's is not.
pub fn extend_mask_bytes<T: Copy>(
    px: &mut Vec<u8>,
    mask: ndarray::ArrayView2<'_, T>,
    set: impl Fn(T) -> bool,
) {
    match mask.as_slice() {
        Some(values) => px.extend(values.iter().map(|&v| u8::from(set(v)) * 255)),
        None => px.extend(mask.iter().map(|&v| u8::from(set(v)) * 255)),
    }
}

/// Creates the output folder `out` if needed (a failed run removes it again once empty)
/// and removes what killed runs left in it. `out` must be a folder if it exists.
pub fn create_out(out: &Path) -> Result<()> {
    match fs::metadata(out) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(CliError::OutNotDir(out.to_path_buf())),
        Err(_) => {
            fs::create_dir_all(out).map_err(|e| CliError::io("cannot create", out, e))?;
            if let Ok(mut created) = CREATED_OUT.lock() {
                created.push(out.to_path_buf());
            }
        }
    }
    remove_stale_partials(out)
}

/// The OUT folders this process created: a failed run removes them once they are empty,
/// whichever of its staging folders is dropped last.
static CREATED_OUT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn remove_out_if_created_and_empty(out: &Path) {
    let created = CREATED_OUT
        .lock()
        .map(|c| c.iter().any(|p| p == out))
        .unwrap_or(false);
    if created {
        // Only succeeds when empty: never removes anything but what we created.
        let _ = fs::remove_dir(out);
    }
}

/// Syncs every file of `dir` (not recursive) and `dir` itself to the disk, so that a
/// deferred write error (a full disk, an I/O error) shows before the folder is published.
fn sync_folder(dir: &Path) -> Result<()> {
    let files: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(|e| CliError::io("cannot list", dir, e))?
        .map(|e| e.map(|e| e.path()))
        .collect::<std::io::Result<_>>()
        .map_err(|e| CliError::io("cannot list", dir, e))?;
    files.par_iter().try_for_each(|f| {
        File::open(f)
            .and_then(|f| f.sync_all())
            .map_err(|e| CliError::io("cannot write", f, e))
    })?;
    sync_dir(dir)
}

fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| CliError::io("cannot write", dir, e))
}

/// The pid in a staging name `.NAME.partial-<pid>` or `.NAME.old-<pid>`.
fn staging_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (_, pid) = rest
        .rsplit_once(".partial-")
        .or_else(|| rest.rsplit_once(".old-"))?;
    pid.parse().ok()
}

/// Removes the staging folders and files that processes which no longer run left in `out`
/// (killed, or a machine that went down). Processes are looked up in /proc; where there is
/// no /proc nothing is removed.
pub fn remove_stale_partials(out: &Path) -> Result<()> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return Ok(());
    }
    let Ok(entries) = fs::read_dir(out) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(staging_pid) else {
            continue;
        };
        if proc.join(pid.to_string()).exists() {
            continue;
        }
        let path = entry.path();
        let removed = if path.is_dir() {
            fs::remove_dir_all(&path)
        } else {
            fs::remove_file(&path)
        };
        removed.map_err(|e| CliError::io("cannot remove the stale", &path, e))?;
    }
    Ok(())
}

/// `path` made absolute with every symlink resolved; the part that does not exist yet is
/// appended to its nearest existing ancestor, resolved.
fn resolve(path: &Path) -> Result<PathBuf> {
    let abs = std::path::absolute(path).map_err(|e| CliError::io("cannot resolve", path, e))?;
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = fs::canonicalize(existing) {
            return Ok(rest.iter().rev().fold(real, |p: PathBuf, c| p.join(c)));
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                existing = parent;
            }
            _ => return Ok(abs),
        }
    }
}

/// Refuses an output folder that is, contains or is inside one of the input folders (after
/// resolving symlinks): the outputs would overwrite or mix with the inputs.
pub fn check_output_apart(out: &Path, inputs: &[&Path]) -> Result<()> {
    let out_real = resolve(out)?;
    for input in inputs {
        let in_real = resolve(input)?;
        if out_real.starts_with(&in_real) || in_real.starts_with(&out_real) {
            return Err(CliError::OutputOverlapsInput {
                out: out.to_path_buf(),
                input: input.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Decodes one colour image to 8-bit RGB (grey is replicated, 16-bit scaled to 8 bits),
/// checking that it has `width x height` pixels.
pub fn decode_rgb(path: &Path, width: u32, height: u32) -> Result<ndarray::Array3<u8>> {
    let img = open(path)?.decode().map_err(|source| CliError::Decode {
        path: path.to_path_buf(),
        source,
    })?;
    rgb_from(path, img, width, height)
}

/// [`decode_rgb`] for an image already decoded from `path`.
pub(crate) fn rgb_from(
    path: &Path,
    img: DynamicImage,
    width: u32,
    height: u32,
) -> Result<ndarray::Array3<u8>> {
    if (img.width(), img.height()) != (width, height) {
        return Err(CliError::Internal(format!(
            "{} decoded as {}x{}, unlike its header",
            path.display(),
            img.width(),
            img.height()
        )));
    }
    let shape = (height as usize, width as usize, 3);
    ndarray::Array3::from_shape_vec(shape, img.to_rgb8().into_raw())
        .map_err(|e| CliError::Internal(format!("{}: {e}", path.display())))
}

/// Frames per second of `frames` frames done in `d` (infinite for a zero duration).
pub fn fps(frames: usize, d: std::time::Duration) -> f64 {
    let s = d.as_secs_f64();
    if s > 0.0 {
        frames as f64 / s
    } else {
        f64::INFINITY
    }
}

/// Output file names `<stem>.png`, one per input; two inputs with one stem are an error
/// naming both and the output (`folder/<stem>.png`) they would both write.
pub fn output_names(inputs: &[PathBuf], folder: &str) -> Result<Vec<OsString>> {
    let mut seen: std::collections::HashMap<OsString, &PathBuf> = Default::default();
    let mut names = Vec::with_capacity(inputs.len());
    for path in inputs {
        let mut name = path.file_stem().unwrap_or_default().to_os_string();
        name.push(".png");
        if let Some(first) = seen.insert(name.clone(), path) {
            return Err(CliError::StemClash {
                first: first.clone(),
                second: path.clone(),
                output: format!("{folder}/{}", name.to_string_lossy()),
            });
        }
        names.push(name);
    }
    Ok(names)
}

/// A progress bar on stderr labelled `what` (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    let template =
        format!("{{spinner}} {what} [{{bar:40}}] {{pos}}/{{len}} frames {{per_sec}} eta {{eta}}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(names: &[&str]) -> Vec<String> {
        let mut v: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        v.sort_by(|a, b| natural_cmp(a, b));
        v
    }

    #[test]
    fn natural_order() {
        assert_eq!(
            sorted(&["f10.png", "f2.png", "f1.png", "f01.png", "F3.png", "e.png"]),
            ["e.png", "f01.png", "f1.png", "f2.png", "F3.png", "f10.png"]
        );
        assert_eq!(
            sorted(&["a2b10", "a2b9", "a10b1", "a", "a2"]),
            ["a", "a2", "a2b9", "a2b10", "a10b1"]
        );
        assert_eq!(
            sorted(&["frame_000010.png", "frame_000002.png"]),
            ["frame_000002.png", "frame_000010.png"]
        );
        // Huge numbers do not overflow.
        assert_eq!(
            natural_cmp("x99999999999999999999999", "x100000000000000000000000"),
            Ordering::Less
        );
        assert_eq!(natural_cmp("same", "same"), Ordering::Equal);
        assert_eq!(natural_cmp("é2", "é10"), Ordering::Less);
    }

    #[test]
    fn staging_is_removed_unless_committed() -> std::result::Result<(), Box<dyn std::error::Error>>
    {
        let dir = tempfile::tempdir()?;
        let out = dir.path().join("new_out");
        {
            let s = Staging::create(&out, "motion")?;
            fs::write(s.path().join("a.png"), b"x")?;
        }
        assert!(!out.exists(), "OUT created by us and left empty is removed");
        let s = Staging::create(&out, "motion")?;
        fs::write(s.path().join("a.png"), b"x")?;
        let target = s.commit()?;
        assert!(target.join("a.png").exists());
        // Replacing an existing folder.
        let s = Staging::create(&out, "motion")?;
        fs::write(s.path().join("b.png"), b"y")?;
        s.commit()?;
        assert!(!target.join("a.png").exists());
        assert!(target.join("b.png").exists());
        let leftovers: Vec<_> = fs::read_dir(&out)?.collect();
        assert_eq!(leftovers.len(), 1);
        Ok(())
    }
}
