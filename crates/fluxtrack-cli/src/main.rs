//! `fluxtrack`: flux tensor motion detection over folders of frames or video files, a
//! self-contained demo
//! on a generated sequence with ground truth, and the generator of synthetic registered
//! IR + RGB sequences.
//!
//! Errors are printed as `error: <message>` on stderr with exit code 1; usage errors found by
//! the argument parser exit with code 2.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fluxtrack::error::{CliError, Result};
use fluxtrack::{demo, in_pool, io, motion, register, synth, track};

/// Moving-object detection in infrared (or any grey) video from stationary cameras, with the
/// flux tensor of Bunyak et al., "Flux Tensor Constrained Geodesic Active Contours with
/// Sensor Fusion for Persistent Object Tracking" (J. Multimedia, 2007).
#[derive(Parser, Debug)]
#[command(name = "fluxtrack", version)]
#[command(after_help = "Examples:\n  \
    fluxtrack track --ir ir/ --rgb rgb/ --out results/ --overlays\n  \
    fluxtrack register --points pairs.csv --out H.txt\n  \
    fluxtrack track --ir ir/ --rgb rgb/ --homography H.txt --roi roi.png --out results/\n  \
    fluxtrack track --ir ir.mp4 --rgb rgb.mp4 --out results/ --overlay-video tracks.mp4\n  \
    fluxtrack track --ir ir/ --out results/ --outputs tracks,events --no-history\n  \
    fluxtrack motion --input frames/ --out results/\n  \
    fluxtrack motion --input frames/ --out results/ --config flux.toml --threshold 6\n  \
    fluxtrack demo --out fluxtrack_demo --frames 120 --size 320x240\n  \
    fluxtrack synth crossing --out crossing --frames 120 --size 320x240 --seed 0")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Tracks moving objects in folders or video files of registered IR (+ RGB) frames.
    ///
    /// Runs the whole system (flux tensor motion detection, fused-edge active contours,
    /// shape split, correspondence-graph tracking with Kalman + watershed group resolution)
    /// and writes OUT/masks/<ir stem>.png (object masks FGR, 0/255; 000001.png ... for a
    /// video), OUT/motion/<ir stem>.png (motion masks FGM, 0/255), OUT/tracks.txt
    /// (MOTChallenge: frame (1-based), id, bb_left, bb_top, bb_width, bb_height, 1, -1,
    /// -1), OUT/events.json (appearance, disappearance, merge, split, stop, start with frame
    /// (1-based, as tracks.txt), image and ids), with --overlays OUT/overlays/<ir
    /// stem>.png, and with --overlay-video an H.264 video of the overlays. IR and RGB frames
    /// are paired in order. Prints frames, fps per stage, objects and events.
    Track(track::TrackArgs),
    /// Motion masks for a folder of frames or a video: OUT/motion/<input stem>.png (or
    /// 000001.png ... for a video), 0/255 8-bit grey.
    ///
    /// Reads every image of the folder in natural order, checks that all have one size and
    /// bit depth before starting (or decodes the video with FFmpeg), runs the streaming
    /// flux tensor detector and writes one
    /// mask per input frame. Nothing is half-written: the masks appear in OUT/motion only
    /// once all are written (replacing an earlier OUT/motion), and nothing is left on error.
    /// Prints a summary line (frames, time, fps) on stdout.
    Motion(motion::MotionArgs),
    /// Runs the whole system on a generated IR + RGB scene with ground truth and writes a
    /// report.
    ///
    /// Generates the scene (--scene, default crossing), runs motion detection,
    /// segmentation and tracking on IR + RGB, and writes DIR/ir/, DIR/rgb/, DIR/motion/
    /// (FGM), DIR/masks/ (FGR), DIR/overlays/ (track overlays), DIR/gt_masks/ (NNNNNN.png
    /// from 000000), DIR/tracks.txt (MOTChallenge), DIR/events.json, DIR/contact_sheet.png
    /// and DIR/report.html with the parameters, the mask scores of FGM and FGR (TP, FP, FN,
    /// recall, precision, F-measure), the tracking scores (MOTA, MOTP, ID switches, FP, FN,
    /// matches), the events and the stage times. Prints the F-measures, MOTA and the
    /// report's path.
    Demo(demo::DemoArgs),
    /// Writes a generated registered IR + RGB scene with its ground truth.
    ///
    /// Scenes: crossing (two people cross: occlusion, merge, split), side_by_side (two
    /// people walk as one blob, then separate), shadows (long moving cast shadows and a
    /// sweeping cloud shadow in RGB), camouflage (one person faint in IR, one in the
    /// background's colour), traffic (vehicles at different speeds and a pedestrian), noisy
    /// (people modestly warmer than the ground, strong IR noise and column pattern), cold
    /// (people hard in IR: torso at the ground's temperature, colder than the ground, a
    /// contrast fading for a while), stop_and_go (people who stand still for 70 to 120
    /// frames: one walks on, one turns back, one stands next to another).
    /// Writes DIR/ir/, DIR/rgb/, DIR/gt_masks/ (CDnet codes 0/50/170/255), named NNNNNN.png
    /// from 000001, DIR/gt/gt.txt (MOTChallenge: frame, id, bb_left, bb_top, bb_width,
    /// bb_height, conf, class, visibility; 1-based frames, 0-based pixel coordinates,
    /// class 1 pedestrian and 3 car as in MOT17) and DIR/seqinfo.ini. Every folder appears
    /// only once complete.
    Synth(synth::SynthArgs),
    /// Estimates the homography from RGB to IR pixel coordinates from point pairs.
    ///
    /// The paper's manual registration: pick the same scene points in a colour and an IR
    /// frame, list them in PAIRS.csv (rgb_x,rgb_y,ir_x,ir_y per line, 0-based pixel
    /// coordinates, at least 4 pairs, no 3 on a line), and get H.txt for `track
    /// --homography`. Normalised DLT, least squares with more than 4 pairs. Prints the
    /// reprojection error (RMS and largest, in IR pixels) and the matrix.
    Register(register::RegisterArgs),
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Track(args) => {
            let summary = in_pool(args.threads, || track::run(&args))?;
            println!("fluxtrack track: {summary}");
        }
        Command::Motion(args) => {
            let summary = in_pool(args.threads, || motion::run(&args))?;
            println!("fluxtrack motion: {summary}");
        }
        Command::Demo(args) => {
            let s = in_pool(args.threads, || demo::run(&args))?;
            let score = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.3}"));
            println!(
                "fluxtrack demo: {} frames of {}x{}, pipeline {:.1} fps; F-measure FGM {}, \
                 FGR {}; MOTA {}",
                s.frames,
                s.size.width,
                s.size.height,
                s.frames as f64 / s.pipeline.as_secs_f64().max(1e-9),
                score(s.fgm.f_measure()),
                score(s.fgr.f_measure()),
                score(s.mot.mota()),
            );
            println!("report: {}", s.report.display());
        }
        Command::Register(args) => {
            let s = register::run(&args)?;
            println!("fluxtrack register: {s}");
        }
        Command::Synth(args) => {
            let s = in_pool(args.threads, || synth::run(&args))?;
            println!("fluxtrack synth: {s}");
        }
    }
    Ok(())
}

/// The first signal asks the run to stop and clean up; a second one ends the process at once
/// (a later run into the same OUT removes what it left).
fn install_signal_handler() {
    let handled = ctrlc::set_handler(|| {
        if io::INTERRUPTED.swap(true, std::sync::atomic::Ordering::Relaxed) {
            std::process::exit(130);
        }
    });
    if let Err(e) = handled {
        eprintln!("warning: cannot handle SIGINT/SIGTERM ({e}); an interrupted run may leave hidden partial folders");
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    install_signal_handler();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ CliError::Interrupted) => {
            eprintln!("error: {e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
