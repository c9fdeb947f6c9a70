//! `fluxsynth`: deterministic synthetic sequences with ground truth, for fluxtrack's demos,
//! tests and benchmarks.
//!
//! [`scene`] renders registered 8-bit IR and 24-bit RGB video of a stationary camera
//! watching a street, with exact per-frame ground truth. The scenes reproduce what the
//! paper (Sections I and VII) says makes real recordings hard: moving cast shadows and
//! cloud shadows in the visible channel, static IR hot spots (lamp posts, lit windows,
//! warm ground), the "halo" of uncooled sensors, low IR signal-to-noise ratio, objects
//! that are not hotter than their surroundings (or colder, or only in part), people
//! walking side by side, people crossing, and people who stop and stand still (the
//! `stop_and_go` scene). [`moving_pattern`] is the older, single-channel stand-in.
//!
//! # Rendering model
//!
//! Everything is designed in a 320 x 240 reference frame at 30 frames per second and
//! mapped to the requested size by scaling x by `width / 320` and y by `height / 240`:
//! positions, sizes and speeds (pixels per frame) all scale with the frame; the timing
//! (in frames) does not. A pixel belongs to a shape when its centre does (no
//! anti-aliasing), so the label image is exact.
//!
//! - **Static background**, the same for every scene and seed: a brick facade with
//!   windows, two lamp posts, grass, a paved sidewalk (where people walk), a curb, a
//!   two-lane road with a dashed centre line, more grass. IR: a smooth temperature field
//!   (about 100 grey levels, slowly varying) plus a per-material offset (road +10, grass
//!   -8 ...) and a faint texture, plus **static hot spots** that never move: lit windows
//!   (+55), lamp heads (+85 with a glow) and poles (+22), and a patch of warm ground on
//!   the grass (up to +20). [`Scene::hot_spots`] marks them. RGB: material colours with
//!   value-noise texture (grass, paving joints, mortar, asphalt).
//! - **Objects**: people (head disc, rounded-box torso, capsule legs and arms that swing
//!   with the gait phase, about 36 x 11 reference pixels) and vehicles (side view: body,
//!   engine hood, cabin with windows, wheels; cars 44 and vans 60 pixels long), on
//!   constant-velocity paths or paths with a gentle turn (a circular arc), at different
//!   speeds. Nearer objects (lower foot point) occlude farther ones. Each scene's
//!   choreography recurs: actor `j`'s instance `k` follows the same path `k * period`
//!   frames later with its own id `1 + j + k * n_actors`, so objects enter and leave
//!   through the frame borders however long the sequence (or are in view at frame 0).
//! - **IR appearance**: an object pixel is the temperature field at the object's centre
//!   plus a per-part contrast (a pedestrian's head about +44, torso +30, legs +27; a
//!   car's hood +55, body +22, windows -12), replacing the background. Around each object
//!   the background gets a **halo**, `-0.35 x contrast x (1 - d/7)^2` at distance `d`
//!   (reference pixels) from the outline: a dark ring around warm objects, a bright one
//!   around cold ones. The sensor adds a static column pattern (fixed-pattern noise,
//!   sigma [`IR_FPN_SIGMA`]) and per-frame noise of sigma [`IR_NOISE_SIGMA`] (low SNR);
//!   the `noisy` scene's sensor is worse ([`NOISY_IR_FPN_SIGMA`],
//!   [`NOISY_IR_NOISE_SIGMA`]). In the `cold` scene one walker's contrast fades for a
//!   stretch of frames that scales with the sequence's length (frames 40 to 100 of 120).
//! - **RGB appearance**: object colours (clothes, skin, paint). **Cast shadows**: with the
//!   sun of a scene, a point `h` pixels above the ground at `(x, foot)` casts its shadow
//!   at `(x + kx h, foot + ky h)`, a darkened, sheared copy of the silhouette on the
//!   ground (RGB only; CDnet code 50). A **cloud shadow** (soft-edged, irregular ellipse,
//!   darkening by up to 45 %) sweeps across the frame in the `shadows` scene (RGB only; it
//!   is background, code 0). Then mild per-frame noise of sigma [`RGB_NOISE_SIGMA`].
//! - **Noise** is a counter-based splitmix64 generator keyed by (seed, frame, pixel,
//!   channel): the same on every platform and thread count.
//!
//! # Ground truth
//!
//! Per frame: [`Scene::labels`], the id of the object seen at each pixel (0 background);
//! [`Scene::cdnet`], the CDnet 2014 codes ([`CDNET_BACKGROUND`], [`CDNET_SHADOW`] on
//! cast-shadow pixels that show no object, [`CDNET_BOUNDARY`] on the pixels that have a
//! 4-neighbour on the other side of an object/non-object boundary, i.e. a band of one
//! pixel on each side of every outline, and [`CDNET_OBJECT`]); and [`Scene::boxes`], the
//! box of each object's visible pixels with its class and visibility (visible pixels over
//! the pixels of its whole silhouette, occluded or outside the frame ones included).
//!
//! The seed changes the noise and, per instance, small variations of colour and IR
//! contrast (not for the camouflaged walkers, nor the `cold` scene's); the background, the
//! paths, the gait and hence the labels do not depend on it.

mod error;
mod figures;
mod layout;
mod pattern;
mod render;
mod scenes;
mod shapes;

use std::fmt;
use std::str::FromStr;

use ndarray::{Array2, Array3, Array4, Axis};
use rayon::prelude::*;

pub use error::{Error, Result};
pub use pattern::moving_pattern;

/// Reference frame size the scenes are designed for (`320 x 240`).
const REF_WIDTH: f64 = 320.0;
const REF_HEIGHT: f64 = 240.0;

/// Frame rate the speeds are designed for, frames per second.
pub const FRAME_RATE: u32 = 30;
/// Standard deviation of the per-frame IR sensor noise, grey levels (every scene but
/// [`SceneName::Noisy`]).
pub const IR_NOISE_SIGMA: f64 = 3.5;
/// Standard deviation of the IR sensor's static column offsets (fixed-pattern noise),
/// grey levels (every scene but [`SceneName::Noisy`]).
pub const IR_FPN_SIGMA: f64 = 1.0;
/// Standard deviation of the per-frame IR noise of [`SceneName::Noisy`].
pub const NOISY_IR_NOISE_SIGMA: f64 = 8.0;
/// Standard deviation of the static column offsets of [`SceneName::Noisy`]: the same
/// pattern as the other scenes', four times as strong.
pub const NOISY_IR_FPN_SIGMA: f64 = 4.0;
/// Standard deviation of the per-frame RGB noise, per channel.
pub const RGB_NOISE_SIGMA: f64 = 1.5;
/// Smallest frame width [`scene`] accepts.
pub const MIN_WIDTH: usize = 64;
/// Smallest frame height [`scene`] accepts.
pub const MIN_HEIGHT: usize = 48;
/// Largest frame side [`scene`] accepts.
pub const MAX_SIDE: usize = 8192;
/// Largest sequence [`scene`] renders, `frames x height x width` (2^28 pixels: about
/// 2.4 GB of output at 9 bytes per pixel).
pub const MAX_PIXELS: usize = 1 << 28;

/// CDnet code of background pixels.
pub const CDNET_BACKGROUND: u8 = 0;
/// CDnet code of moving cast-shadow pixels.
pub const CDNET_SHADOW: u8 = 50;
/// CDnet code of the band along object boundaries (ignored when scoring).
pub const CDNET_BOUNDARY: u8 = 170;
/// CDnet code of object pixels.
pub const CDNET_OBJECT: u8 = 255;

/// The named scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum SceneName {
    /// Two people walking towards each other on (nearly) the same line: occlusion, merge
    /// and split around frame 62; a third person walks on the grass. The demo's default.
    #[default]
    Crossing,
    /// Two people walking shoulder to shoulder (one blob); from frame 50 one turns
    /// towards the camera and they separate.
    SideBySide,
    /// Two people and a car with long moving cast shadows, and a cloud shadow sweeping
    /// across most of the frame (RGB only): the paper's Fig. 6 difficulty.
    Shadows,
    /// One person with near-zero / inverted IR contrast but strong colours, and one
    /// dressed in the grass's colour but warm in IR.
    Camouflage,
    /// Cars and a van at different speeds in two lanes, and a pedestrian.
    Traffic,
    /// Three walkers only modestly warmer than the ground, seen by a noisy IR sensor
    /// (per-frame noise [`NOISY_IR_NOISE_SIGMA`], column pattern [`NOISY_IR_FPN_SIGMA`]);
    /// normal colours.
    Noisy,
    /// Three walkers hard to see in IR, plain in colour: one with a torso at the ground's
    /// temperature (warm head and legs), one colder than the ground, and one whose IR
    /// contrast fades to 5 % in frames 40 to 100 of 120 (scaled with the sequence's
    /// length) and returns.
    Cold,
    /// Three walkers who stand still for 70 to 120 frames (legs too): one walks on after
    /// its stop (frames 40-110), one turns back (frames 45-145), one stops next to the
    /// first (frames 65-185). The frames are absolute: run 240 frames to see every stop end.
    StopAndGo,
}

impl SceneName {
    /// Every scene, in a fixed order.
    pub const ALL: [SceneName; 8] = [
        SceneName::Crossing,
        SceneName::SideBySide,
        SceneName::Shadows,
        SceneName::Camouflage,
        SceneName::Traffic,
        SceneName::Noisy,
        SceneName::Cold,
        SceneName::StopAndGo,
    ];

    /// The scene's name: lowercase, as parsed by [`FromStr`].
    pub fn as_str(self) -> &'static str {
        match self {
            SceneName::Crossing => "crossing",
            SceneName::SideBySide => "side_by_side",
            SceneName::Shadows => "shadows",
            SceneName::Camouflage => "camouflage",
            SceneName::Traffic => "traffic",
            SceneName::Noisy => "noisy",
            SceneName::Cold => "cold",
            SceneName::StopAndGo => "stop_and_go",
        }
    }

    /// A one-line description of the scene.
    pub fn description(self) -> &'static str {
        match self {
            SceneName::Crossing => {
                "two people walk towards each other on one line (occlusion, merge, split \
                 around frame 62); a third walks on the grass"
            }
            SceneName::SideBySide => {
                "two people walk shoulder to shoulder as one blob; from frame 50 one turns \
                 towards the camera and they separate"
            }
            SceneName::Shadows => {
                "two people and a car with long moving cast shadows, and a cloud shadow \
                 sweeping across most of the frame (RGB only)"
            }
            SceneName::Camouflage => {
                "one person with near-zero IR contrast but strong colours, one in the \
                 grass's colour but warm in IR"
            }
            SceneName::Traffic => {
                "cars and a van at different speeds in two lanes, and a pedestrian"
            }
            SceneName::Noisy => {
                "three people only modestly warmer than the ground, seen by a noisy IR sensor \
                 (noise sigma 8, column pattern sigma 4)"
            }
            SceneName::Cold => {
                "three people hard to see in IR: a torso at the ground's temperature, one \
                 colder than the ground, one fading to 5 % contrast in frames 40-100 of 120"
            }
            SceneName::StopAndGo => {
                "three people stand still for a while: one in frames 40-110 then walks on, one \
                 in frames 45-145 then turns back, one next to the first in frames 65-185"
            }
        }
    }

    fn names() -> String {
        SceneName::ALL.map(SceneName::as_str).join(", ")
    }
}

impl fmt::Display for SceneName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for SceneName {
    type Err = Error;

    /// Parses a scene name (exact, lowercase); the error lists the valid names.
    fn from_str(s: &str) -> Result<Self> {
        SceneName::ALL
            .into_iter()
            .find(|n| n.as_str() == s)
            .ok_or_else(|| Error::UnknownScene {
                name: s.to_string(),
            })
    }
}

/// What an object is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectClass {
    /// A pedestrian.
    Person,
    /// A car or a van.
    Vehicle,
}

impl ObjectClass {
    /// The MOTChallenge (MOT17) class number: 1 pedestrian, 3 car.
    pub fn mot_class(self) -> u8 {
        match self {
            ObjectClass::Person => 1,
            ObjectClass::Vehicle => 3,
        }
    }

    /// `"person"` or `"vehicle"`.
    pub fn as_str(self) -> &'static str {
        match self {
            ObjectClass::Person => "person",
            ObjectClass::Vehicle => "vehicle",
        }
    }
}

/// The ground truth of one object in one frame where it is visible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtBox {
    /// Frame index, 0-based.
    pub frame: usize,
    /// Object id, 1-based (the value of its pixels in [`Scene::labels`]).
    pub id: u32,
    /// Left column of the object's visible pixels (0-based).
    pub x: usize,
    /// Top row of the object's visible pixels (0-based).
    pub y: usize,
    /// Width of the box of the visible pixels (at least 1).
    pub w: usize,
    /// Height of the box of the visible pixels (at least 1).
    pub h: usize,
    /// What the object is.
    pub class: ObjectClass,
    /// Visible pixels over the pixels of the whole silhouette (occluded parts and parts
    /// outside the frame count as hidden), in `(0, 1]`.
    pub visibility: f32,
}

/// A rendered scene: registered IR and RGB video and its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Which scene.
    pub name: SceneName,
    /// 8-bit IR video, `frames x height x width`.
    pub ir: Array3<u8>,
    /// 24-bit colour video, `frames x height x width x 3`, channels in RGB order.
    pub rgb: Array4<u8>,
    /// Id of the object seen at each pixel (the nearest one), 0 for background;
    /// `frames x height x width`.
    pub labels: Array3<u32>,
    /// CDnet 2014 codes ([`CDNET_BACKGROUND`], [`CDNET_SHADOW`], [`CDNET_BOUNDARY`],
    /// [`CDNET_OBJECT`]), `frames x height x width`.
    pub cdnet: Array3<u8>,
    /// One box per visible object per frame, by frame then id.
    pub boxes: Vec<GtBox>,
    /// Static IR hot spots (lamp posts, lit windows, warm ground), `height x width`.
    pub hot_spots: Array2<bool>,
}

/// Renders `n_frames` frames of the scene `name` at `height x width` for `seed`.
///
/// Deterministic: the same arguments give the same scene on every platform and thread
/// count. Frames are rendered in parallel on the current rayon pool.
///
/// # Example
///
/// ```
/// use fluxsynth::{scene, SceneName, CDNET_OBJECT};
///
/// let s = scene(SceneName::Crossing, 4, 120, 160, 0)?;
/// assert_eq!(s.ir.dim(), (4, 120, 160));
/// assert_eq!(s.rgb.dim(), (4, 120, 160, 3));
/// // A box bounds the visible pixels of its object, whose labels carry its id.
/// let b = s.boxes[0];
/// let inside = |y, x| s.labels[[b.frame, y, x]] == b.id;
/// assert!((b.y..b.y + b.h).any(|y| (b.x..b.x + b.w).any(|x| inside(y, x))));
/// assert!(s.cdnet.iter().any(|&c| c == CDNET_OBJECT));
/// // The same arguments give the same scene.
/// assert_eq!(s, scene(SceneName::Crossing, 4, 120, 160, 0)?);
/// # Ok::<(), fluxsynth::Error>(())
/// ```
///
/// # Errors
/// [`Error::NoFrames`] when `n_frames` is 0, [`Error::TooSmall`] when the frame is smaller
/// than [`MIN_WIDTH`] x [`MIN_HEIGHT`], [`Error::TooLarge`] when it has a side over
/// [`MAX_SIDE`], [`Error::TooManyPixels`] when the sequence has more than [`MAX_PIXELS`]
/// pixels.
pub fn scene(
    name: SceneName,
    n_frames: usize,
    height: usize,
    width: usize,
    seed: u64,
) -> Result<Scene> {
    render_scene(name, n_frames, height, width, seed, render::Layers::ALL)
}

/// The same sequence as [`scene`] without its objects (and hence without their halos and
/// cast shadows): the same background, cloud and noise, all-zero labels, no boxes. Where
/// it differs from [`scene`]'s video, an object (or its halo or shadow) is.
///
/// # Errors
/// As [`scene`].
pub fn scene_background(
    name: SceneName,
    n_frames: usize,
    height: usize,
    width: usize,
    seed: u64,
) -> Result<Scene> {
    let layers = render::Layers {
        objects: false,
        shadows: false,
        cloud: true,
    };
    render_scene(name, n_frames, height, width, seed, layers)
}

fn check_size(n_frames: usize, height: usize, width: usize) -> Result<()> {
    if n_frames == 0 {
        return Err(Error::NoFrames);
    }
    if width < MIN_WIDTH || height < MIN_HEIGHT {
        return Err(Error::TooSmall { width, height });
    }
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(Error::TooLarge { width, height });
    }
    match n_frames
        .checked_mul(height)
        .and_then(|v| v.checked_mul(width))
    {
        Some(px) if px <= MAX_PIXELS => Ok(()),
        _ => Err(Error::TooManyPixels {
            n_frames,
            width,
            height,
        }),
    }
}

fn render_scene(
    name: SceneName,
    n_frames: usize,
    height: usize,
    width: usize,
    seed: u64,
    layers: render::Layers,
) -> Result<Scene> {
    check_size(n_frames, height, width)?;
    let spec = scenes::spec(name);
    let bg = layout::background(height, width);
    // Column non-uniformity of the IR sensor: static, the same for every seed.
    let fpn_sigma = spec.sensor.fpn as f32;
    let fpn: Vec<f32> = (0..width)
        .map(|c| {
            let bits = splitmix64(0xf1ed_0000 ^ c as u64);
            let sum: f32 = (0..4)
                .map(|k| ((bits >> (16 * k)) & 0xffff) as f32 / 65536.0 - 0.5)
                .sum();
            sum * 3f32.sqrt() * fpn_sigma
        })
        .collect();
    let renderer = render::Renderer {
        spec: &spec,
        bg: &bg,
        fpn,
        n_frames,
        height,
        width,
        seed,
        layers,
    };
    let mut ir = Array3::<u8>::zeros((n_frames, height, width));
    let mut rgb = Array4::<u8>::zeros((n_frames, height, width, 3));
    let mut labels = Array3::<u32>::zeros((n_frames, height, width));
    let mut cdnet = Array3::<u8>::zeros((n_frames, height, width));
    let per_frame: Vec<Vec<GtBox>> = ir
        .axis_iter_mut(Axis(0))
        .into_par_iter()
        .zip(rgb.axis_iter_mut(Axis(0)))
        .zip(labels.axis_iter_mut(Axis(0)))
        .zip(cdnet.axis_iter_mut(Axis(0)))
        .enumerate()
        .map(|(t, (((ir, rgb), lab), cd))| renderer.frame(t, ir, rgb, lab, cd))
        .collect();
    Ok(Scene {
        name,
        ir,
        rgb,
        labels,
        cdnet,
        boxes: per_frame.into_iter().flatten().collect(),
        hot_spots: bg.hot,
    })
}

/// splitmix64 finaliser: a tiny, well-mixed, deterministic 64-bit hash / PRNG step.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests;
