//! `fluxtrack synth`: a generated scene (`fluxsynth`) written as a MOTChallenge-style
//! sequence folder with CDnet-coded masks.
//!
//! Layout of `DIR` (frame files numbered from `000001.png`, as MOTChallenge does):
//! - `ir/NNNNNN.png`: 8-bit grey IR frames;
//! - `rgb/NNNNNN.png`: 24-bit colour frames, registered with the IR;
//! - `gt_masks/NNNNNN.png`: 8-bit CDnet codes (0 background, 50 moving cast shadow, 170
//!   boundary band, 255 object);
//! - `gt/gt.txt`: one line per visible object per frame,
//!   `frame,id,bb_left,bb_top,bb_width,bb_height,conf,class,visibility` with 1-based
//!   frames, the box of the object's visible pixels in 0-based pixel coordinates (the
//!   arrays' own), `conf` = 1, `class` 1 (pedestrian) or 3 (car, vans included) as in
//!   MOT17, and `visibility` the fraction of the object's silhouette that is visible;
//! - `seqinfo.ini`: the `[Sequence]` section of MOTChallenge (`imDir=ir`).
//!
//! Every folder is written under a temporary name and appears only once complete; nothing
//! is created when the arguments are bad.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use fluxsynth::{self as synth, SceneName};
use ndarray::Axis;
use rayon::prelude::*;

use crate::demo::{parse_size, Size};
use crate::error::{CliError, Result};
use crate::io::{self, Staging};

/// The generator's error as a configuration error, reported as it was when the generator
/// was part of `fluxcore` ("invalid configuration: ...").
pub fn synth_error(e: synth::Error) -> CliError {
    CliError::Flux(fluxcore::Error::Config(e.to_string()))
}

/// Options of `fluxtrack synth`.
#[derive(Args, Debug, Clone)]
pub struct SynthArgs {
    /// Scene: crossing, side_by_side, shadows, camouflage, traffic, noisy, cold or
    /// stop_and_go
    #[arg(value_name = "NAME")]
    pub name: String,
    /// Output folder (created if needed): ir/, rgb/, gt_masks/ (NNNNNN.png from
    /// 000001), gt/gt.txt and seqinfo.ini; existing ones are replaced
    #[arg(long, short, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of frames to generate
    #[arg(long, value_name = "N", default_value_t = 120)]
    pub frames: usize,
    /// Frame size, WIDTHxHEIGHT, at least 64x48 (object sizes and speeds scale with it)
    #[arg(long, value_name = "WxH", default_value = "320x240", value_parser = parse_size)]
    pub size: Size,
    /// Seed of the noise and of small colour and contrast variations (the paths and the
    /// labels are the same for every seed)
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (0 = one per core)
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
}

/// What `fluxtrack synth` wrote.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    /// The scene.
    pub name: SceneName,
    /// Frames written.
    pub frames: usize,
    /// Frame size.
    pub size: Size,
    /// Lines of gt/gt.txt.
    pub boxes: usize,
    /// Distinct object ids.
    pub objects: usize,
    /// The sequence folder.
    pub out: PathBuf,
}

impl std::fmt::Display for SynthSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} frames of {}x{}, {} objects, {} boxes; written to {}",
            self.name,
            self.frames,
            self.size.width,
            self.size.height,
            self.objects,
            self.boxes,
            self.out.display()
        )
    }
}

/// The MOTChallenge ground truth of a scene (see the module docs for the columns).
pub fn mot_text(boxes: &[synth::GtBox]) -> String {
    let mut text = String::with_capacity(boxes.len() * 32);
    for b in boxes {
        let _ = writeln!(
            text,
            "{},{},{},{},{},{},1,{},{:.4}",
            b.frame + 1,
            b.id,
            b.x,
            b.y,
            b.w,
            b.h,
            b.class.mot_class(),
            b.visibility
        );
    }
    text
}

/// The `seqinfo.ini` of a sequence.
fn seqinfo(name: SceneName, frames: usize, size: Size) -> String {
    format!(
        "[Sequence]\nname={name}\nimDir=ir\nframeRate={}\nseqLength={frames}\n\
         imWidth={}\nimHeight={}\nimExt=.png\n",
        synth::FRAME_RATE,
        size.width,
        size.height
    )
}

/// Runs `fluxtrack synth`.
pub fn run(args: &SynthArgs) -> Result<SynthSummary> {
    let name: SceneName = args.name.parse().map_err(synth_error)?;
    let Size { width, height } = args.size;
    let n = args.frames;
    if n == 0 {
        return Err(CliError::Usage("--frames must be at least 1".into()));
    }
    let scene = synth::scene(name, n, height, width, args.seed).map_err(synth_error)?;

    // Declared in this order so that they are dropped (cleaned up on error) in reverse:
    // the first one, which may have created OUT, removes it last.
    let out = &args.out;
    let ir_dir = Staging::create(out, "ir")?;
    let rgb_dir = Staging::create(out, "rgb")?;
    let mask_dir = Staging::create(out, "gt_masks")?;
    let gt_dir = Staging::create(out, "gt")?;
    (0..n).into_par_iter().try_for_each(|t| -> Result<()> {
        io::check_interrupted()?;
        let file = format!("{:06}.png", t + 1);
        let plane = |a: ndarray::ArrayView2<'_, u8>| a.iter().copied().collect::<Vec<u8>>();
        let ir = plane(scene.ir.index_axis(Axis(0), t));
        io::write_gray8(&ir_dir.path().join(&file), width, height, &ir)?;
        let rgb: Vec<u8> = scene.rgb.index_axis(Axis(0), t).iter().copied().collect();
        io::write_rgb8(&rgb_dir.path().join(&file), width, height, &rgb)?;
        let mask = plane(scene.cdnet.index_axis(Axis(0), t));
        io::write_gray8(&mask_dir.path().join(&file), width, height, &mask)?;
        Ok(())
    })?;
    let gt_file = gt_dir.path().join("gt.txt");
    std::fs::write(&gt_file, mot_text(&scene.boxes))
        .map_err(|e| CliError::io("cannot write", &gt_file, e))?;

    gt_dir.commit()?;
    mask_dir.commit()?;
    rgb_dir.commit()?;
    ir_dir.commit()?;
    io::write_text_atomic(&out.join("seqinfo.ini"), &seqinfo(name, n, args.size))?;

    let mut ids: Vec<u32> = scene.boxes.iter().map(|b| b.id).collect();
    ids.sort_unstable();
    ids.dedup();
    Ok(SynthSummary {
        name,
        frames: n,
        size: args.size,
        boxes: scene.boxes.len(),
        objects: ids.len(),
        out: out.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxsynth::{GtBox, ObjectClass};

    #[test]
    fn mot_lines_are_one_based_with_mot17_classes() {
        let b = GtBox {
            frame: 0,
            id: 4,
            x: 10,
            y: 20,
            w: 5,
            h: 12,
            class: ObjectClass::Vehicle,
            visibility: 0.5,
        };
        assert_eq!(mot_text(&[b]), "1,4,10,20,5,12,1,3,0.5000\n");
        let p = GtBox {
            class: ObjectClass::Person,
            frame: 9,
            ..b
        };
        assert!(mot_text(&[p]).starts_with("10,4,"));
        assert!(mot_text(&[p]).contains(",1,1,"));
    }

    #[test]
    fn seqinfo_has_the_mot_keys() {
        let s = seqinfo(
            SceneName::Crossing,
            8,
            Size {
                width: 96,
                height: 72,
            },
        );
        for line in [
            "[Sequence]",
            "name=crossing",
            "imDir=ir",
            "frameRate=30",
            "seqLength=8",
            "imWidth=96",
            "imHeight=72",
            "imExt=.png",
        ] {
            assert!(s.lines().any(|l| l == line), "{line} missing from {s}");
        }
    }
}
