//! The eight scenes: who walks, stops or drives where, how they look in IR and RGB, the sun
//! (cast shadows), the cloud and the IR sensor's noise. Everything is in reference coordinates
//! (320 x 240 pixels) and frames (30 frames per second), mapped to the requested frame
//! size by the renderer.

use std::f64::consts::PI;

use super::layout::{value_noise, SIDEWALK_IR};
use super::shapes::{Rect, Shape};
use super::{
    ObjectClass, SceneName, IR_FPN_SIGMA, IR_NOISE_SIGMA, NOISY_IR_FPN_SIGMA, NOISY_IR_NOISE_SIGMA,
    REF_HEIGHT, REF_WIDTH,
};

pub(super) const HALO_REACH: f64 = 7.0;

/// An RGB colour on the 0..255 scale.
pub(super) type Rgb = [f64; 3];

/// A turn: from `start` (frames after the path's origin), the heading changes at `rate`
/// radians per frame for `duration` frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Turn {
    pub start: f64,
    pub rate: f64,
    pub duration: f64,
}

/// A stop: from `start` (frames after the path's origin) the object stands still for
/// `frames` frames (a pedestrian's legs and arms too), then walks on, or back the way it
/// came when `back` is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Stop {
    pub start: f64,
    pub frames: f64,
    pub back: bool,
}

/// A path on the ground: position of the object's foot point at `tau = 0`, heading
/// (radians, 0 = towards +x, y down), constant speed (reference pixels per frame), an
/// optional turn (a circular arc between two straight parts) and an optional stop. A path
/// that turns back after its stop retraces a straight line from the stop (its turn, if
/// any, must end before the stop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Path {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
    pub turn: Option<Turn>,
    pub stop: Option<Stop>,
}

impl Path {
    const fn straight(x: f64, y: f64, heading: f64, speed: f64) -> Path {
        Path {
            x,
            y,
            heading,
            speed,
            turn: None,
            stop: None,
        }
    }

    /// Frames spent walking by `tau` (`tau` itself without a stop; negative before the
    /// origin): the gait's phase and, but for turning back, the position follow it.
    pub fn walked(&self, tau: f64) -> f64 {
        match self.stop {
            Some(s) if tau > s.start => s.start + (tau - s.start - s.frames).max(0.0),
            _ => tau,
        }
    }

    /// Foot point and heading at `tau` frames (negative before the origin).
    pub fn at(&self, tau: f64) -> (f64, f64, f64) {
        let Some(stop) = self.stop.filter(|s| s.back && tau > s.start + s.frames) else {
            return self.along(self.walked(tau));
        };
        let (x, y, h) = self.along(stop.start);
        let back = h + PI;
        let d = self.speed * (tau - stop.start - stop.frames);
        (x + d * back.cos(), y + d * back.sin(), back)
    }

    /// Foot point and heading after walking `tau` frames along the path without stopping.
    fn along(&self, tau: f64) -> (f64, f64, f64) {
        let (v, h) = (self.speed, self.heading);
        let line = |x: f64, y: f64, h: f64, dt: f64| (x + v * dt * h.cos(), y + v * dt * h.sin());
        let Some(turn) = self.turn.filter(|t| tau > t.start) else {
            let (x, y) = line(self.x, self.y, h, tau);
            return (x, y, h);
        };
        let (xs, ys) = line(self.x, self.y, h, turn.start);
        let u = (tau - turn.start).min(turn.duration);
        let h1 = h + turn.rate * u;
        let (xa, ya) = if turn.rate.abs() < 1e-12 {
            line(xs, ys, h, u)
        } else {
            (
                xs + v * (h1.sin() - h.sin()) / turn.rate,
                ys + v * (h.cos() - h1.cos()) / turn.rate,
            )
        };
        let (x, y) = line(xa, ya, h1, tau - turn.start - u);
        (x, y, h1)
    }
}

/// How an object defeats one modality (used for the per-instance jitter and by the tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Camouflage {
    /// Visible in both.
    None,
    /// IR contrast near zero or inverted; strong colour contrast.
    IrFaint,
    /// Colour matching the background; strong IR contrast.
    ColourMatched,
    /// Only modestly warmer than the background (the `noisy` scene's walkers); normal
    /// colours.
    IrLow,
    /// IR contrast split by a torso at the ground's temperature, inverted, or fading for a
    /// while (the `cold` scene); strong colours.
    IrIrregular,
}

impl Camouflage {
    /// Whether the instances get the seed's small variations of colour and IR contrast:
    /// not where a test relies on the exact contrasts.
    pub fn jittered(self) -> bool {
        matches!(self, Camouflage::None | Camouflage::IrLow)
    }
}

/// IR contrasts of a person's parts over the ambient temperature, grey levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PersonIr {
    pub head: f64,
    pub torso: f64,
    pub arms: f64,
    pub legs: f64,
}

/// A pedestrian's look.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PersonLook {
    pub skin: Rgb,
    pub shirt: Rgb,
    pub trousers: Rgb,
    pub ir: PersonIr,
    pub camouflage: Camouflage,
}

/// A vehicle's look and size (side view).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct VehicleLook {
    /// Half length of the body, reference pixels.
    pub half_len: f64,
    /// Half height of the cabin (a van's is taller).
    pub cabin: f64,
    pub paint: Rgb,
    /// IR contrasts of body, engine hood, cabin, windows and wheels.
    pub ir: [f64; 5],
}

/// What an actor is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Look {
    Person(PersonLook),
    Vehicle(VehicleLook),
}

/// One recurring object of a scene: instance `k` (k = 0, 1, ...) follows `path` shifted by
/// `k * period` frames and gets the id `1 + index + k * n_actors`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Actor {
    pub path: Path,
    pub look: Look,
    pub period: usize,
}

/// Direct sunlight: a point `h` pixels above the ground at `(x, foot)` casts its shadow at
/// `(x + kx h, foot + ky h)`; shadowed ground keeps `dark` of each RGB channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Sun {
    pub kx: f64,
    pub ky: f64,
    pub dark: Rgb,
}

/// A cloud shadow: a soft-edged ellipse darkening RGB by up to `depth`, drifting along x
/// at `speed` (wrapping around), its edge made irregular by value noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Cloud {
    pub x: f64,
    pub y: f64,
    pub rx: f64,
    pub ry: f64,
    pub speed: f64,
    pub depth: f64,
    /// Half width of the soft edge, as a fraction of the radii.
    pub soft: f64,
}

impl Cloud {
    /// Fraction of the light left at `(x, y)` in frame `t`: `1 - depth` inside, 1 outside.
    pub fn light(&self, x: f64, y: f64, t: f64) -> f64 {
        let margin = self.rx * (1.0 + self.soft) + 20.0;
        let span = REF_WIDTH + 2.0 * margin;
        let cx = -margin + (self.x + margin + self.speed * t).rem_euclid(span);
        let d = ((x - cx) / self.rx).hypot((y - self.y) / self.ry)
            + 0.12 * value_noise(x / 35.0, y / 35.0, 0xc10d);
        let (e0, e1) = (1.0 + self.soft, 1.0 - self.soft);
        let s = ((d - e0) / (e1 - e0)).clamp(0.0, 1.0);
        1.0 - self.depth * s * s * (3.0 - 2.0 * s)
    }
}

/// The IR sensor's noise: per-frame noise and a static per-column offset (fixed-pattern
/// noise), both standard deviations in grey levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Sensor {
    pub noise: f64,
    pub fpn: f64,
}

impl Sensor {
    /// Every scene's but `noisy`'s.
    pub const NORMAL: Sensor = Sensor {
        noise: IR_NOISE_SIGMA,
        fpn: IR_FPN_SIGMA,
    };
}

/// Sequence length the fade's frames are given for; it scales with the sequence.
const FADE_FRAMES: f64 = 120.0;

/// A stretch of frames in which one actor's IR contrast over the ground fades to `level`
/// (clothing that has taken the ground's temperature, or a sensor recalibrating), then
/// returns. The frames are those of a [`FADE_FRAMES`]-frame sequence, scaled to the
/// rendered one: the fade falls at the same point of a sequence of any length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fade {
    /// Index of the actor (all its instances fade).
    pub actor: usize,
    /// First and last frame at `level`.
    pub from: f64,
    pub to: f64,
    /// Frames of the linear ramps down before `from` and up after `to`.
    pub ramp: f64,
    /// What remains of the contrast over the ground.
    pub level: f64,
    /// IR offset of the ground over the temperature field, which the contrast fades to.
    pub ground: f64,
}

impl Fade {
    /// The fraction of the contrast kept in frame `t` of `n_frames`.
    pub fn gain(&self, t: usize, n_frames: usize) -> f64 {
        let k = n_frames as f64 / FADE_FRAMES;
        let (from, to, ramp) = (self.from * k, self.to * k, (self.ramp * k).max(1e-9));
        let t = t as f64;
        let depth = if t < from {
            1.0 - (from - t) / ramp
        } else if t > to {
            1.0 - (t - to) / ramp
        } else {
            1.0
        };
        1.0 - depth.clamp(0.0, 1.0) * (1.0 - self.level)
    }
}

/// A scene: its actors, sunlight, cloud, IR sensor and IR fade.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SceneSpec {
    pub actors: Vec<Actor>,
    pub sun: Option<Sun>,
    pub cloud: Option<Cloud>,
    pub sensor: Sensor,
    pub fade: Option<Fade>,
}

/// One part of a body: a shape, its IR contrast over the body's ambient level, its colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Part {
    pub shape: Shape,
    pub ir: f64,
    pub rgb: Rgb,
}

/// An object instance in one frame, in reference coordinates.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Body {
    pub id: u32,
    pub class: ObjectClass,
    /// Painted in order: a later part covers an earlier one.
    pub parts: Vec<Part>,
    pub bounds: Rect,
    /// Row of the lowest point (feet, wheels): the depth order and the shadow's origin.
    pub foot: f64,
    /// Ambient IR level the part contrasts are added to.
    pub base_ir: f64,
    /// Amplitude of the halo (grey levels subtracted next to the outline).
    pub halo: f64,
}

impl Body {
    /// Signed distance to the body's outline.
    pub fn sdf(&self, x: f64, y: f64) -> f64 {
        self.parts
            .iter()
            .map(|p| p.shape.sdf(x, y))
            .fold(f64::INFINITY, f64::min)
    }

    /// The topmost part covering `(x, y)`.
    pub fn part_at(&self, x: f64, y: f64) -> Option<&Part> {
        self.parts.iter().rev().find(|p| p.shape.sdf(x, y) <= 0.0)
    }

    /// Moves the parts' IR contrasts towards `ground` (`gain` 1 keeps them, 0 puts the body
    /// at the ground's level) and scales the halo alike.
    pub fn fade_ir(&mut self, ground: f64, gain: f64) {
        for p in &mut self.parts {
            p.ir = ground + gain * (p.ir - ground);
        }
        self.halo *= gain;
    }

    /// Where this body can change pixels: itself, its halo and its cast shadow.
    pub fn reach(&self, sun: Option<Sun>) -> Rect {
        let mut r = self.bounds.expand(HALO_REACH);
        if let Some(s) = sun {
            r = r.union(shadow_bounds(self, s));
        }
        r
    }
}

/// Where a body's cast shadow can fall.
pub(super) fn shadow_bounds(b: &Body, sun: Sun) -> Rect {
    let h = (b.foot - b.bounds.y0).max(0.0);
    Rect {
        x0: b.bounds.x0 + (sun.kx * h).min(0.0),
        x1: b.bounds.x1 + (sun.kx * h).max(0.0),
        y0: b.foot + (sun.ky * h).min(0.0) - 1.0,
        y1: b.foot + (sun.ky * h).max(0.0) + 1.0,
    }
}

/// Whether the ground point `(x, y)` lies in the body's cast shadow.
pub(super) fn in_shadow(b: &Body, sun: Sun, x: f64, y: f64) -> bool {
    let h = (y - b.foot) / sun.ky;
    if !(0.0..=b.foot - b.bounds.y0).contains(&h) {
        return false;
    }
    b.sdf(x - sun.kx * h, b.foot - h) <= 0.0
}

/// A warm pedestrian: clearly visible in IR.
const WARM: PersonIr = PersonIr {
    head: 44.0,
    torso: 30.0,
    arms: 33.0,
    legs: 27.0,
};
const SKIN: Rgb = [200.0, 160.0, 130.0];

const fn walker(shirt: Rgb, trousers: Rgb) -> Look {
    dressed(shirt, trousers, WARM, Camouflage::None)
}

const fn dressed(shirt: Rgb, trousers: Rgb, ir: PersonIr, camouflage: Camouflage) -> Look {
    Look::Person(PersonLook {
        skin: SKIN,
        shirt,
        trousers,
        ir,
        camouflage,
    })
}

/// A pedestrian only modestly warmer than the ground (the `noisy` scene): about a third of
/// [`WARM`]'s contrast over the sidewalk.
const MODEST: PersonIr = PersonIr {
    head: 18.0,
    torso: 12.0,
    arms: 13.0,
    legs: 11.0,
};

/// Car (`van = false`) or van: body, hood, cabin, windows, wheels contrasts in IR.
const fn car(paint: Rgb, van: bool) -> Look {
    Look::Vehicle(VehicleLook {
        half_len: if van { 30.0 } else { 22.0 },
        cabin: if van { 7.0 } else { 4.5 },
        paint,
        ir: [22.0, 55.0, 16.0, -12.0, 34.0],
    })
}

const RIGHT: f64 = 0.0;
const LEFT: f64 = PI;

/// The specification of a named scene.
pub(super) fn spec(name: SceneName) -> SceneSpec {
    let low_sun = Sun {
        kx: 0.45,
        ky: 0.18,
        dark: [0.55, 0.58, 0.66],
    };
    match name {
        SceneName::Crossing => SceneSpec {
            actors: vec![
                // Two walkers on (nearly) one line towards each other; they meet around
                // frame 62: the nearer (lower) one occludes the other, the blobs merge and
                // split again.
                Actor {
                    path: Path::straight(95.0, 150.0, RIGHT, 1.1),
                    look: walker([40.0, 70.0, 160.0], [45.0, 45.0, 55.0]),
                    period: 260,
                },
                Actor {
                    path: Path::straight(225.0, 146.0, LEFT, 1.0),
                    look: walker([220.0, 130.0, 40.0], [60.0, 60.0, 80.0]),
                    period: 260,
                },
                // Someone farther away on the grass, drifting towards the camera.
                Actor {
                    path: Path {
                        turn: Some(Turn {
                            start: 60.0,
                            rate: -0.003,
                            duration: 80.0,
                        }),
                        ..Path::straight(210.0, 94.0, LEFT, 1.0)
                    },
                    look: walker([150.0, 40.0, 120.0], [50.0, 50.0, 50.0]),
                    period: 260,
                },
            ],
            sun: Some(low_sun),
            cloud: None,
            sensor: Sensor::NORMAL,
            fade: None,
        },
        SceneName::SideBySide => SceneSpec {
            actors: vec![
                // Two walkers shoulder to shoulder (one blob); around frame 50 the nearer
                // one turns towards the camera and crosses the road, the blobs separate.
                Actor {
                    path: Path {
                        turn: Some(Turn {
                            start: 50.0,
                            rate: 0.028,
                            duration: 25.0,
                        }),
                        ..Path::straight(70.0, 150.0, RIGHT, 1.0)
                    },
                    look: walker([30.0, 120.0, 140.0], [40.0, 40.0, 60.0]),
                    period: 300,
                },
                Actor {
                    path: Path::straight(79.0, 147.0, RIGHT, 1.0),
                    look: walker([200.0, 200.0, 190.0], [70.0, 55.0, 45.0]),
                    period: 300,
                },
            ],
            sun: Some(low_sun),
            cloud: None,
            sensor: Sensor::NORMAL,
            fade: None,
        },
        SceneName::Shadows => SceneSpec {
            actors: vec![
                Actor {
                    path: Path::straight(60.0, 140.0, RIGHT, 1.2),
                    look: walker([60.0, 90.0, 60.0], [40.0, 40.0, 45.0]),
                    period: 260,
                },
                Actor {
                    path: Path::straight(250.0, 160.0, LEFT, 0.9),
                    look: walker([180.0, 60.0, 60.0], [50.0, 50.0, 70.0]),
                    period: 380,
                },
                Actor {
                    path: Path::straight(380.0, 222.0, LEFT, 2.4),
                    look: car([200.0, 200.0, 205.0], false),
                    period: 220,
                },
            ],
            // Evening sun: long shadows down and to the right.
            sun: Some(Sun {
                kx: 1.4,
                ky: 0.65,
                dark: [0.45, 0.5, 0.6],
            }),
            cloud: Some(Cloud {
                x: -120.0,
                y: 130.0,
                rx: 150.0,
                ry: 120.0,
                speed: 2.0,
                depth: 0.45,
                soft: 0.35,
            }),
            sensor: Sensor::NORMAL,
            fade: None,
        },
        SceneName::Camouflage => SceneSpec {
            actors: vec![
                // Red jacket, blue trousers, but at the ambient temperature (insulated
                // clothing): near-zero and partly inverted IR contrast.
                Actor {
                    path: Path::straight(40.0, 152.0, RIGHT, 1.0),
                    look: Look::Person(PersonLook {
                        skin: SKIN,
                        shirt: [210.0, 40.0, 35.0],
                        trousers: [40.0, 60.0, 170.0],
                        ir: PersonIr {
                            head: 3.0,
                            torso: -4.0,
                            arms: -3.0,
                            legs: -2.0,
                        },
                        camouflage: Camouflage::IrFaint,
                    }),
                    period: 340,
                },
                // Dressed in the grass's green, walking on the grass: warm in IR.
                Actor {
                    path: Path::straight(260.0, 93.0, LEFT, 0.9),
                    look: Look::Person(PersonLook {
                        skin: [74.0, 114.0, 50.0],
                        shirt: [70.0, 118.0, 48.0],
                        trousers: [68.0, 112.0, 47.0],
                        ir: WARM,
                        camouflage: Camouflage::ColourMatched,
                    }),
                    period: 340,
                },
            ],
            // Overcast: no cast shadow gives the green walker away.
            sun: None,
            cloud: None,
            sensor: Sensor::NORMAL,
            fade: None,
        },
        SceneName::Traffic => SceneSpec {
            actors: vec![
                Actor {
                    path: Path::straight(40.0, 197.0, RIGHT, 2.0),
                    look: car([170.0, 30.0, 30.0], false),
                    period: 200,
                },
                Actor {
                    path: Path::straight(300.0, 226.0, LEFT, 3.0),
                    look: car([30.0, 60.0, 150.0], false),
                    period: 150,
                },
                Actor {
                    path: Path::straight(-20.0, 197.0, RIGHT, 1.2),
                    look: car([225.0, 225.0, 220.0], true),
                    period: 400,
                },
                Actor {
                    path: Path::straight(280.0, 150.0, LEFT, 0.8),
                    look: walker([90.0, 90.0, 100.0], [40.0, 40.0, 40.0]),
                    period: 460,
                },
            ],
            sun: Some(Sun {
                kx: 0.5,
                ky: 0.2,
                dark: [0.55, 0.58, 0.66],
            }),
            cloud: None,
            sensor: Sensor::NORMAL,
            fade: None,
        },
        SceneName::Noisy => noisy(low_sun),
        SceneName::Cold => cold(),
        SceneName::StopAndGo => stop_and_go(low_sun),
    }
}

/// Three walkers on the sidewalk who stand still for a while (legs and arms too): the first
/// stops in frames 40 to 110 and walks on, the second stops in frames 45 to 145 and walks
/// back the way it came, the third stops in frames 65 to 185 next to the first (about two
/// pixels between their silhouettes, one blob in a coarse mask) and walks on.
fn stop_and_go(sun: Sun) -> SceneSpec {
    let stop = |start: f64, frames: f64, back: bool| {
        Some(Stop {
            start,
            frames,
            back,
        })
    };
    SceneSpec {
        actors: vec![
            Actor {
                path: Path {
                    stop: stop(40.0, 70.0, false),
                    ..Path::straight(40.0, 150.0, RIGHT, 1.1)
                },
                look: walker([40.0, 70.0, 160.0], [45.0, 45.0, 55.0]),
                period: 360,
            },
            Actor {
                path: Path {
                    stop: stop(45.0, 100.0, true),
                    ..Path::straight(280.0, 140.0, LEFT, 1.0)
                },
                look: walker([220.0, 130.0, 40.0], [60.0, 60.0, 80.0]),
                period: 300,
            },
            Actor {
                path: Path {
                    stop: stop(65.0, 120.0, false),
                    ..Path::straight(-10.0, 152.0, RIGHT, 1.2)
                },
                look: walker([150.0, 40.0, 120.0], [50.0, 50.0, 50.0]),
                period: 420,
            },
        ],
        sun: Some(sun),
        cloud: None,
        sensor: Sensor::NORMAL,
        fade: None,
    }
}

/// Three walkers only modestly warmer than the sidewalk, seen by a noisy IR sensor with a
/// strong column pattern; normal colours. Their feet are low enough (rows 138 to 162)
/// that the whole body is over the sidewalk, and they do not meet before frame 120: the
/// scene is about the SNR, not occlusion.
fn noisy(sun: Sun) -> SceneSpec {
    SceneSpec {
        actors: vec![
            Actor {
                path: Path::straight(40.0, 150.0, RIGHT, 1.0),
                look: dressed(
                    [40.0, 70.0, 160.0],
                    [45.0, 45.0, 55.0],
                    MODEST,
                    Camouflage::IrLow,
                ),
                period: 340,
            },
            Actor {
                path: Path::straight(290.0, 138.0, LEFT, 0.9),
                look: dressed(
                    [220.0, 130.0, 40.0],
                    [60.0, 60.0, 80.0],
                    MODEST,
                    Camouflage::IrLow,
                ),
                period: 380,
            },
            Actor {
                path: Path::straight(-20.0, 162.0, RIGHT, 1.3),
                look: dressed(
                    [150.0, 40.0, 120.0],
                    [50.0, 50.0, 50.0],
                    MODEST,
                    Camouflage::IrLow,
                ),
                period: 280,
            },
        ],
        sun: Some(sun),
        cloud: None,
        sensor: Sensor {
            noise: NOISY_IR_NOISE_SIGMA,
            fpn: NOISY_IR_FPN_SIGMA,
        },
        fade: None,
    }
}

/// Three walkers that are hard in IR and plain in colour (overcast, bright clothes on the
/// light sidewalk): one whose torso and arms are at the sidewalk's temperature (warm head
/// and legs: the IR blob splits in two), one colder than the ground, and one whose contrast
/// fades to 5 % in frames 40 to 100 (of 120, scaled with the sequence) and returns.
fn cold() -> SceneSpec {
    let irregular = Camouflage::IrIrregular;
    SceneSpec {
        actors: vec![
            Actor {
                path: Path::straight(30.0, 150.0, RIGHT, 1.0),
                look: dressed(
                    [200.0, 40.0, 40.0],
                    [40.0, 40.0, 60.0],
                    PersonIr {
                        head: 44.0,
                        torso: SIDEWALK_IR,
                        arms: SIDEWALK_IR,
                        legs: 27.0,
                    },
                    irregular,
                ),
                period: 315,
            },
            Actor {
                path: Path::straight(290.0, 136.0, LEFT, 0.9),
                look: dressed(
                    [230.0, 190.0, 30.0],
                    [30.0, 50.0, 140.0],
                    PersonIr {
                        head: -10.0,
                        torso: -18.0,
                        arms: -16.0,
                        legs: -15.0,
                    },
                    irregular,
                ),
                period: 380,
            },
            Actor {
                path: Path::straight(-10.0, 160.0, RIGHT, 1.1),
                look: dressed([40.0, 150.0, 60.0], [50.0, 40.0, 30.0], WARM, irregular),
                period: 340,
            },
        ],
        sun: None,
        cloud: None,
        sensor: Sensor::NORMAL,
        fade: Some(Fade {
            actor: 2,
            from: 40.0,
            to: 100.0,
            ramp: 8.0,
            level: 0.05,
            ground: SIDEWALK_IR,
        }),
    }
}

/// The reference frame.
pub(super) const FRAME: Rect = Rect {
    x0: 0.0,
    y0: 0.0,
    x1: REF_WIDTH,
    y1: REF_HEIGHT,
};

/// Every instance that can change a pixel of frame `t`, farthest first (by foot row, then
/// id).
pub(super) fn bodies(spec: &SceneSpec, t: usize, seed: u64) -> Vec<Body> {
    let n = spec.actors.len();
    let mut out = Vec::new();
    for (j, actor) in spec.actors.iter().enumerate() {
        let p = actor.period.max(1);
        // Instance k lives at tau = t - k p; every path leaves the frame within p frames of
        // its origin (checked by the tests), so k < t / p cannot show.
        let first = t / p;
        for k in first..first + 4 {
            let tau = t as f64 - (k * p) as f64;
            let id = 1 + j + k * n;
            let Ok(id) = u32::try_from(id) else { continue };
            let b = actor.body(tau, id, seed, j, k);
            if b.reach(spec.sun).intersects(FRAME) {
                out.push(b);
            }
        }
    }
    out.sort_by(|a, b| a.foot.total_cmp(&b.foot).then(a.id.cmp(&b.id)));
    out
}

/// Applies the scene's IR fade of frame `t` (of `n_frames`) to the bodies of that frame.
pub(super) fn fade(spec: &SceneSpec, objects: &mut [Body], t: usize, n_frames: usize) {
    let Some(f) = spec.fade else { return };
    let gain = f.gain(t, n_frames);
    if gain == 1.0 {
        return;
    }
    let n = spec.actors.len().max(1);
    for b in objects.iter_mut() {
        if (b.id as usize).wrapping_sub(1) % n == f.actor {
            b.fade_ir(f.ground, gain);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_turns_smoothly() {
        let p = Path {
            turn: Some(Turn {
                start: 10.0,
                rate: 0.02,
                duration: 30.0,
            }),
            ..Path::straight(0.0, 0.0, 0.0, 1.0)
        };
        let mut prev = p.at(-5.0);
        assert!((prev.0 + 5.0).abs() < 1e-12);
        for i in 1..=1500 {
            let cur = p.at(-5.0 + 0.1 * i as f64);
            let step = (cur.0 - prev.0).hypot(cur.1 - prev.1);
            assert!(step <= 0.1 + 1e-9, "step {step} at {i}");
            prev = cur;
        }
        let (_, _, h) = p.at(100.0);
        assert!((h - 0.6).abs() < 1e-12);
        // Unit speed along the arc: 1 px per frame.
        let (a, b) = (p.at(20.0), p.at(21.0));
        assert!(((a.0 - b.0).hypot(a.1 - b.1) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn suns_cast_shadows_off_the_ground_line() {
        for name in SceneName::ALL {
            if let Some(sun) = spec(name).sun {
                assert!(sun.ky.abs() >= 0.1, "{name}: shadows need |ky| >= 0.1");
                assert!(sun.dark.iter().all(|&d| d > 0.2 && d < 0.8));
            }
        }
    }

    #[test]
    fn cloud_light_is_soft_and_bounded() {
        let Some(cloud) = spec(SceneName::Shadows).cloud else {
            panic!("the shadows scene has a cloud")
        };
        let mut seen_dark = false;
        for t in [0.0, 60.0, 120.0] {
            for x in (0..320).step_by(8) {
                let l = cloud.light(x as f64, 130.0, t);
                assert!((1.0 - cloud.depth - 1e-9..=1.0).contains(&l));
                seen_dark |= l < 1.0 - 0.9 * cloud.depth;
            }
        }
        assert!(seen_dark);
    }
}
