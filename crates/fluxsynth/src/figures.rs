//! The bodies of the actors at an instant: a pedestrian's parts posed by the gait phase, a
//! vehicle's parts, and the small per-instance variations of colour and IR contrast.

use std::f64::consts::TAU;

use super::layout::air;
use super::scenes::{Actor, Body, Look, Part, PersonIr, PersonLook, Rgb, VehicleLook};
use super::shapes::{Rect, Shape};
use super::{splitmix64, ObjectClass};

/// Distance walked per gait cycle (two steps), reference pixels.
const STRIDE: f64 = 14.0;
/// Horizontal swing of a foot and of a hand about the hip / shoulder.
const LEG_SWING: f64 = 3.8;
const ARM_SWING: f64 = 2.8;
/// Halo: a ring of `-HALO_FRACTION x contrast` fading to 0 over `HALO_REACH` pixels.
const HALO_FRACTION: f64 = 0.35;

/// Deterministic per-instance variation.
struct Jitter(u64);

impl Jitter {
    fn new(seed: u64, actor: usize, cycle: usize) -> Self {
        Jitter(splitmix64(
            seed ^ splitmix64(((actor as u64) << 40) ^ cycle as u64 ^ 0x000b_1ec7),
        ))
    }

    /// Uniform in `[-1, 1)`.
    fn next(&mut self) -> f64 {
        self.0 = splitmix64(self.0);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn colour(&mut self, c: Rgb, by: f64) -> Rgb {
        [
            (c[0] + by * self.next()).clamp(0.0, 255.0),
            (c[1] + by * self.next()).clamp(0.0, 255.0),
            (c[2] + by * self.next()).clamp(0.0, 255.0),
        ]
    }
}

impl Actor {
    /// The instance of cycle `cycle` at `tau` frames after its path's origin.
    pub fn body(&self, tau: f64, id: u32, seed: u64, index: usize, cycle: usize) -> Body {
        let (x, foot, heading) = self.path.at(tau);
        let mut j = Jitter::new(seed, index, cycle);
        match self.look {
            Look::Person(look) => {
                let look = jitter_person(look, &mut j);
                // The gait's phase offset is the actor's, not the seed's: labels stay seed-free.
                // The phase follows the frames walked: limbs stand still during a stop.
                let phase =
                    TAU * (self.path.speed * self.path.walked(tau) / STRIDE + 0.37 * index as f64);
                person(id, x, foot, heading, phase, &look)
            }
            Look::Vehicle(look) => {
                let mut look = look;
                look.paint = j.colour(look.paint, 10.0);
                let gain = 1.0 + 0.1 * j.next();
                look.ir = look.ir.map(|v| v * gain);
                vehicle(id, x, foot, heading, &look)
            }
        }
    }
}

fn jitter_person(mut look: PersonLook, j: &mut Jitter) -> PersonLook {
    if !look.camouflage.jittered() {
        return look;
    }
    look.shirt = j.colour(look.shirt, 25.0);
    look.trousers = j.colour(look.trousers, 15.0);
    let gain = 1.0 + 0.12 * j.next();
    let ir = look.ir;
    look.ir = PersonIr {
        head: ir.head * gain,
        torso: ir.torso * gain,
        arms: ir.arms * gain,
        legs: ir.legs * gain,
    };
    look
}

/// A pedestrian of about 36 x 11 reference pixels: two legs and two arms (capsules) that
/// swing with the gait phase, a torso (rounded box), a head (disc).
fn person(id: u32, cx: f64, foot: f64, heading: f64, phase: f64, look: &PersonLook) -> Body {
    // Swing shows sideways on when walking across the view, hardly when walking along it.
    let across = heading.cos().abs();
    let leg = LEG_SWING * across * phase.sin();
    let arm = ARM_SWING * across * phase.sin();
    let ir = look.ir;
    let limb = |ax: f64, ay: f64, bx: f64, by: f64, r: f64, ir: f64, rgb: Rgb| Part {
        shape: Shape::Capsule { ax, ay, bx, by, r },
        ir,
        rgb,
    };
    let parts = vec![
        limb(
            cx - 1.2,
            foot - 15.0,
            cx - 1.2 + leg,
            foot - 1.8,
            1.8,
            ir.legs,
            look.trousers,
        ),
        limb(
            cx + 1.2,
            foot - 15.0,
            cx + 1.2 - leg,
            foot - 1.8,
            1.8,
            ir.legs,
            look.trousers,
        ),
        Part {
            shape: Shape::RoundBox {
                cx,
                cy: foot - 22.0,
                hx: 4.3,
                hy: 7.5,
                r: 2.0,
            },
            ir: ir.torso,
            rgb: look.shirt,
        },
        limb(
            cx - 3.6,
            foot - 27.5,
            cx - 3.6 - arm,
            foot - 16.5,
            1.4,
            ir.arms,
            look.shirt,
        ),
        limb(
            cx + 3.6,
            foot - 27.5,
            cx + 3.6 + arm,
            foot - 16.5,
            1.4,
            ir.arms,
            look.shirt,
        ),
        Part {
            shape: Shape::Circle {
                cx,
                cy: foot - 32.5,
                r: 3.3,
            },
            ir: ir.head,
            rgb: look.skin,
        },
    ];
    assemble(
        id,
        ObjectClass::Person,
        parts,
        foot,
        air(cx, foot - 18.0),
        HALO_FRACTION * ir.torso,
    )
}

/// A car or van seen from the side, facing its direction of travel: body, engine hood
/// (the hottest part in IR), cabin with windows, two wheels.
fn vehicle(id: u32, cx: f64, foot: f64, heading: f64, look: &VehicleLook) -> Body {
    let d = if heading.cos() >= 0.0 { 1.0 } else { -1.0 };
    let l = look.half_len;
    let [body_ir, hood_ir, cabin_ir, window_ir, wheel_ir] = look.ir;
    let rbox = |cx: f64, cy: f64, hx: f64, hy: f64, r: f64, ir: f64, rgb: Rgb| Part {
        shape: Shape::RoundBox { cx, cy, hx, hy, r },
        ir,
        rgb,
    };
    let cabin_y = foot - 12.5 - look.cabin;
    let wheel = |x: f64| Part {
        shape: Shape::Circle {
            cx: x,
            cy: foot - 3.4,
            r: 3.4,
        },
        ir: wheel_ir,
        rgb: [25.0, 25.0, 28.0],
    };
    let parts = vec![
        rbox(cx, foot - 8.5, l, 5.5, 2.5, body_ir, look.paint),
        rbox(
            cx + d * 0.72 * l,
            foot - 8.5,
            0.28 * l,
            5.0,
            2.0,
            hood_ir,
            look.paint,
        ),
        rbox(
            cx - d * 0.15 * l,
            cabin_y,
            0.5 * l,
            look.cabin,
            3.0,
            cabin_ir,
            look.paint,
        ),
        rbox(
            cx - d * 0.15 * l,
            cabin_y,
            0.5 * l - 1.8,
            look.cabin - 1.4,
            1.5,
            window_ir,
            [40.0, 50.0, 62.0],
        ),
        wheel(cx - 0.62 * l),
        wheel(cx + 0.62 * l),
    ];
    assemble(
        id,
        ObjectClass::Vehicle,
        parts,
        foot,
        air(cx, foot - 10.0),
        HALO_FRACTION * body_ir,
    )
}

fn assemble(
    id: u32,
    class: ObjectClass,
    parts: Vec<Part>,
    foot: f64,
    base_ir: f64,
    halo: f64,
) -> Body {
    let bounds = parts
        .iter()
        .fold(Rect::EMPTY, |r, p| r.union(p.shape.bounds()));
    Body {
        id,
        class,
        parts,
        bounds,
        foot,
        base_ir,
        halo,
    }
}
