//! `fluxtrack register`: the paper's manual registration (a homography from point pairs
//! picked in both cameras), and the readers of the files `track --homography` and
//! `--roi` take.

use std::path::{Path, PathBuf};

use clap::Args;
use fluxcore::register::{estimate_homography, Homography};
use ndarray::Array2;

use crate::error::{CliError, Result};
use crate::io::{self, Header};

/// Options of `fluxtrack register`.
#[derive(Args, Debug, Clone)]
pub struct RegisterArgs {
    /// CSV of point pairs, one per line: rgb_x,rgb_y,ir_x,ir_y (pixel coordinates, x =
    /// column, y = row, 0-based, pixel centres at integers); an optional header line;
    /// blank lines and lines starting with # are skipped. At least 4 pairs, no 3 on a line
    #[arg(long, value_name = "PAIRS.csv")]
    pub points: PathBuf,
    /// Where the homography goes: three lines of three numbers (RGB to IR), the file
    /// `track --homography` reads; written atomically
    #[arg(long, short, value_name = "H.txt")]
    pub out: PathBuf,
}

/// What a run found, for the summary.
#[derive(Debug, Clone)]
pub struct RegisterSummary {
    /// Point pairs used.
    pub pairs: usize,
    /// Root mean square reprojection error, IR pixels.
    pub rms_error: f64,
    /// Largest reprojection error, IR pixels.
    pub max_error: f64,
    /// The homography.
    pub homography: Homography,
    /// The file written.
    pub out: PathBuf,
}

impl std::fmt::Display for RegisterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} point pairs; reprojection error RMS {:.3} px, max {:.3} px (IR pixels); \
             homography (RGB to IR) in {}:",
            self.pairs,
            self.rms_error,
            self.max_error,
            self.out.display()
        )?;
        write!(f, "{}", self.homography.to_text().trim_end())
    }
}

fn file_error(path: &Path, message: impl Into<String>) -> CliError {
    CliError::InputFile {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| CliError::io("cannot read", path, e))
}

/// `[x, y]` points.
type Points = Vec<[f64; 2]>;

/// The point pairs of a CSV file: `(rgb, ir)` lists.
pub fn read_pairs(path: &Path) -> Result<(Points, Points)> {
    let text = read_text(path)?;
    let (mut rgb, mut ir) = (Vec::new(), Vec::new());
    let mut first = true;
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let numbers: Option<Vec<f64>> = fields.iter().map(|f| f.parse().ok()).collect();
        let header = std::mem::replace(&mut first, false);
        let Some(v) = numbers else {
            if header {
                continue;
            }
            return Err(file_error(
                path,
                format!(
                    "line {}: {line:?} is not four numbers rgb_x,rgb_y,ir_x,ir_y",
                    k + 1
                ),
            ));
        };
        let [rx, ry, ix, iy] = v[..] else {
            return Err(file_error(
                path,
                format!(
                    "line {} holds {} values, expected 4: rgb_x,rgb_y,ir_x,ir_y",
                    k + 1,
                    v.len()
                ),
            ));
        };
        rgb.push([rx, ry]);
        ir.push([ix, iy]);
    }
    Ok((rgb, ir))
}

/// A homography file (three lines of three numbers, RGB to IR).
pub fn read_homography(path: &Path) -> Result<Homography> {
    read_text(path)?
        .parse()
        .map_err(|e: fluxcore::Error| file_error(path, e.to_string()))
}

/// A region-of-interest image of the size of the frames in `frames` (`ir`, their header):
/// nonzero grey values are watched (CDnet's `ROI.bmp`).
pub fn read_roi(path: &Path, ir: Header, frames: &Path) -> Result<Array2<bool>> {
    let header = io::probe(path)?;
    if (header.width, header.height) != (ir.width, ir.height) {
        return Err(CliError::Usage(format!(
            "the ROI mask {} is {}x{} (width x height) but the frames in {} are {}x{}; give \
             a mask of the frames' size",
            path.display(),
            header.width,
            header.height,
            frames.display(),
            ir.width,
            ir.height
        )));
    }
    let roi = match io::decode(path, header)? {
        io::Frame::U8(a) => a.mapv(|v| v != 0),
        io::Frame::U16(a) => a.mapv(|v| v != 0),
        io::Frame::F32(a) => a.mapv(|v| v != 0.0),
    };
    if !roi.iter().any(|&v| v) {
        return Err(file_error(
            path,
            "the ROI mask is all zero, so it watches no pixel (nonzero pixels are watched)",
        ));
    }
    Ok(roi)
}

/// Runs `fluxtrack register`.
pub fn run(args: &RegisterArgs) -> Result<RegisterSummary> {
    let (rgb, ir) = read_pairs(&args.points)?;
    let e = estimate_homography(&rgb, &ir).map_err(|e| {
        file_error(
            &args.points,
            format!("{e} (pairs counted from 1 in file order)"),
        )
    })?;
    let text = format!(
        "# fluxtrack register: RGB pixel (x, y) -> IR pixel, from {} ({} pairs, \
         reprojection RMS {:.3} px, max {:.3} px)\n{}",
        args.points.display(),
        rgb.len(),
        e.rms_error,
        e.max_error,
        e.homography.to_text()
    );
    io::write_text_atomic(&args.out, &text)?;
    Ok(RegisterSummary {
        pairs: rgb.len(),
        rms_error: e.rms_error,
        max_error: e.max_error,
        homography: e.homography,
        out: args.out.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_take_a_header_and_comments() {
        let dir = std::env::temp_dir().join(format!("fluxtrack-pairs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_default();
        let p = dir.join("pairs.csv");
        std::fs::write(
            &p,
            "rgb_x,rgb_y,ir_x,ir_y\n# corner\n1,2,3,4\n\n 5 , 6,7,8\n",
        )
        .unwrap_or_default();
        let (rgb, ir) = read_pairs(&p).unwrap_or_default();
        assert_eq!(rgb, vec![[1.0, 2.0], [5.0, 6.0]]);
        assert_eq!(ir, vec![[3.0, 4.0], [7.0, 8.0]]);
        std::fs::write(&p, "1,2,3\n").unwrap_or_default();
        let err = read_pairs(&p).map(|_| ()).unwrap_err().to_string();
        assert!(err.contains("line 1 holds 3 values"), "{err}");
        std::fs::write(&p, "1,2,3,4\nrgb_x,rgb_y,ir_x,ir_y\n").unwrap_or_default();
        let err = read_pairs(&p).map(|_| ()).unwrap_err().to_string();
        assert!(err.contains("line 2"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap_or_default();
    }
}
