//! The static background shared by every scene: a building facade with windows, two lamp
//! posts, grass, a paved sidewalk, a curb, a two-lane road and more grass, in reference
//! coordinates (320 x 240), rendered once per frame size in both modalities.

use ndarray::Array2;

use super::{splitmix64, REF_HEIGHT, REF_WIDTH};

/// Bottom edge of the facade (top band of the frame).
pub(super) const FACADE_END: f64 = 52.0;
/// Top and bottom of the sidewalk, where people walk.
pub(super) const SIDEWALK: (f64, f64) = (100.0, 165.0);
/// Top and bottom of the road (two lanes).
pub(super) const ROAD: (f64, f64) = (170.0, 230.0);
/// IR offset of the sidewalk over the temperature field, grey levels (what a walker at the
/// ground's temperature shows).
pub(super) const SIDEWALK_IR: f64 = 2.0;
/// Centre line of the road (dashed).
const ROAD_CENTRE: f64 = 199.0;

/// Window grid of the facade: columns at `WINDOW_X0 + i * WINDOW_STEP`, two rows.
const WINDOW_X0: f64 = 12.0;
const WINDOW_STEP: f64 = 40.0;
const WINDOW_W: f64 = 18.0;
const WINDOW_ROWS: [(f64, f64); 2] = [(8.0, 20.0), (28.0, 40.0)];
/// Lit (hot) windows, as (column, row).
const HOT_WINDOWS: [(i32, usize); 3] = [(1, 0), (4, 1), (6, 0)];
/// Lamp posts: column of the pole, top of the lamp head, foot of the pole.
const LAMP_X: [f64; 2] = [36.0, 284.0];
const LAMP_TOP: f64 = 30.0;
const LAMP_FOOT: f64 = 108.0;
/// Warm ground (sun-warmed soil on the grass): centre and radii of a soft ellipse.
const WARM_GROUND: (f64, f64, f64, f64) = (150.0, 78.0, 48.0, 13.0);

/// IR levels above the smooth temperature field, in grey levels: the static hot spots.
const IR_LIT_WINDOW: f64 = 55.0;
const IR_LAMP_HEAD: f64 = 85.0;
const IR_LAMP_GLOW: f64 = 20.0;
const IR_POLE: f64 = 22.0;
const IR_WARM_GROUND: f64 = 20.0;
/// A pixel belongs to the hot-spot mask where the hot spots add at least this much.
const HOT_SPOT_MIN: f64 = 10.0;

/// Key of the static textures (the same for every seed: the background is the scene's).
const TEXTURE_KEY: u64 = 0x5eed_7e47_u64;

/// The static background of one frame size.
#[derive(Debug, Clone)]
pub(super) struct Background {
    /// IR grey levels before noise: temperature field + materials + hot spots; row-major
    /// `height x width`.
    pub ir: Vec<f32>,
    /// RGB levels (0..255 scale) before illumination and noise; row-major
    /// `height x width x 3`.
    pub rgb: Vec<f32>,
    /// Where static hot spots raise the IR by at least [`HOT_SPOT_MIN`].
    pub hot: Array2<bool>,
}

/// The smooth temperature field (grey levels) of the scene, without materials or hot
/// spots: the ambient level objects are warmer or colder than.
pub(super) fn air(x: f64, y: f64) -> f64 {
    use std::f64::consts::TAU;
    100.0
        + 8.0 * (y / REF_HEIGHT)
        + 5.0 * (TAU * (0.8 * x / REF_WIDTH + 0.1)).sin() * (TAU * 0.6 * y / REF_HEIGHT).cos()
        + 3.0 * (TAU * (x + y) / 260.0).sin()
}

/// Smooth value noise in `[-1, 1]`: hashed lattice values, smoothstep-interpolated.
pub(super) fn value_noise(x: f64, y: f64, key: u64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (tx, ty) = (x - fx, y - fy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let lattice = |i: f64, j: f64| -> f64 {
        let h = splitmix64(key ^ splitmix64(((i as i64 as u64) << 32) ^ (j as i64 as u64)));
        (h >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let a = lattice(fx, fy);
    let b = lattice(fx + 1.0, fy);
    let c = lattice(fx, fy + 1.0);
    let d = lattice(fx + 1.0, fy + 1.0);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Ground materials, top to bottom.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Material {
    Facade,
    Window { lit: bool },
    Grass,
    Sidewalk,
    Curb,
    Road,
    Marking,
}

fn material(x: f64, y: f64) -> Material {
    if y < FACADE_END {
        let col = ((x - WINDOW_X0) / WINDOW_STEP).floor();
        let in_col = x - WINDOW_X0 - col * WINDOW_STEP;
        if col >= 0.0 && in_col < WINDOW_W {
            for (row, &(y0, y1)) in WINDOW_ROWS.iter().enumerate() {
                if (y0..y1).contains(&y) {
                    let lit = HOT_WINDOWS.contains(&(col as i32, row));
                    return Material::Window { lit };
                }
            }
        }
        Material::Facade
    } else if y < SIDEWALK.0 {
        Material::Grass
    } else if y < SIDEWALK.1 {
        Material::Sidewalk
    } else if y < ROAD.0 {
        Material::Curb
    } else if y < ROAD.1 {
        let dashed =
            (ROAD_CENTRE - 1.5..ROAD_CENTRE + 1.5).contains(&y) && x.rem_euclid(28.0) < 14.0;
        if dashed {
            Material::Marking
        } else {
            Material::Road
        }
    } else {
        Material::Grass
    }
}

/// IR offset of each material over the temperature field.
fn material_ir(m: Material) -> f64 {
    match m {
        Material::Facade => -4.0,
        Material::Window { lit: true } => IR_LIT_WINDOW,
        Material::Window { lit: false } => -10.0,
        Material::Grass => -8.0,
        Material::Sidewalk => SIDEWALK_IR,
        Material::Curb => 4.0,
        Material::Road => 10.0,
        Material::Marking => 4.0,
    }
}

/// Base colour and texture of each material.
fn material_rgb(m: Material, x: f64, y: f64) -> [f64; 3] {
    let k = TEXTURE_KEY;
    match m {
        Material::Facade => {
            let mortar = (y.rem_euclid(5.0) < 0.8) as u8 as f64;
            let v = 10.0 * value_noise(x / 4.0, y / 4.0, k) - 20.0 * mortar;
            [150.0 + v, 96.0 + 0.7 * v, 78.0 + 0.6 * v]
        }
        Material::Window { lit } => {
            let v = 6.0 * value_noise(x / 5.0, y / 5.0, k ^ 1);
            if lit {
                [124.0 + v, 118.0 + v, 92.0 + v]
            } else {
                [70.0 + v, 82.0 + v, 100.0 + v]
            }
        }
        Material::Grass => {
            let coarse = value_noise(x / 6.0, y / 6.0, k ^ 2);
            let fine = value_noise(x / 1.5, y / 1.5, k ^ 3);
            [
                70.0 + 9.0 * coarse + 5.0 * fine,
                118.0 + 18.0 * coarse + 8.0 * fine,
                48.0 + 7.0 * coarse + 4.0 * fine,
            ]
        }
        Material::Sidewalk => {
            let joint = x.rem_euclid(20.0) < 0.8 || (y - SIDEWALK.0).rem_euclid(16.0) < 0.8;
            let v = 6.0 * value_noise(x / 3.0, y / 3.0, k ^ 4);
            let s = if joint { 0.8 } else { 1.0 };
            [s * (172.0 + v), s * (168.0 + v), s * (158.0 + v)]
        }
        Material::Curb => {
            let v = 4.0 * value_noise(x / 3.0, y / 3.0, k ^ 5);
            [190.0 + v, 188.0 + v, 180.0 + v]
        }
        Material::Road => {
            let v = 6.0 * value_noise(x / 2.0, y / 2.0, k ^ 6);
            [84.0 + v, 84.0 + v, 90.0 + v]
        }
        Material::Marking => [220.0, 220.0, 210.0],
    }
}

/// Static IR hot spots other than lit windows (poles, lamp heads, warm ground), and whether
/// the pixel is on a lamp post (for its colour).
fn lamps_and_ground(x: f64, y: f64) -> (f64, Option<[f64; 3]>) {
    let mut ir = 0.0;
    let mut rgb = None;
    for &lx in &LAMP_X {
        let head = super::shapes::Shape::RoundBox {
            cx: lx,
            cy: LAMP_TOP + 2.5,
            hx: 5.0,
            hy: 2.5,
            r: 1.5,
        };
        let dx = x - lx;
        let dy = y - (LAMP_TOP + 2.5);
        ir += IR_LAMP_GLOW * (-(dx * dx + dy * dy) / (2.0 * 4.0 * 4.0)).exp();
        if head.sdf(x, y) <= 0.0 {
            ir += IR_LAMP_HEAD;
            rgb = Some([215.0, 212.0, 190.0]);
        } else if dx.abs() <= 1.5 && (LAMP_TOP + 5.0..LAMP_FOOT).contains(&y) {
            ir += IR_POLE;
            rgb = Some([58.0, 60.0, 66.0]);
        }
    }
    let (gx, gy, rx, ry) = WARM_GROUND;
    let d2 = ((x - gx) / rx).powi(2) + ((y - gy) / ry).powi(2);
    if d2 < 1.0 {
        ir += IR_WARM_GROUND * (1.0 - d2).powi(2);
    }
    (ir, rgb)
}

/// Renders the static background at `height x width` (pixel centres sampled in reference
/// coordinates).
pub(super) fn background(height: usize, width: usize) -> Background {
    let (sx, sy) = (width as f64 / REF_WIDTH, height as f64 / REF_HEIGHT);
    let mut ir = vec![0f32; height * width];
    let mut rgb = vec![0f32; height * width * 3];
    let mut hot = Array2::<bool>::from_elem((height, width), false);
    for row in 0..height {
        let y = (row as f64 + 0.5) / sy;
        for col in 0..width {
            let x = (col as f64 + 0.5) / sx;
            let m = material(x, y);
            let (spots, lamp_rgb) = lamps_and_ground(x, y);
            let texture = 1.5 * value_noise(x / 5.0, y / 5.0, TEXTURE_KEY ^ 7);
            let lit = if m == (Material::Window { lit: true }) {
                IR_LIT_WINDOW
            } else {
                0.0
            };
            let i = row * width + col;
            ir[i] = (air(x, y) + material_ir(m) + texture + spots) as f32;
            hot[[row, col]] = spots + lit >= HOT_SPOT_MIN;
            let c = lamp_rgb.unwrap_or_else(|| material_rgb(m, x, y));
            for (ch, v) in c.into_iter().enumerate() {
                rgb[3 * i + ch] = v as f32;
            }
        }
    }
    Background { ir, rgb, hot }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_is_bounded_and_smooth() {
        let mut prev = value_noise(0.0, 0.3, 9);
        for i in 1..2000 {
            let v = value_noise(i as f64 * 0.01, 0.3, 9);
            assert!((-1.0..=1.0).contains(&v));
            assert!((v - prev).abs() < 0.05, "jump at {i}");
            prev = v;
        }
    }

    #[test]
    fn hot_spots_are_where_the_lamps_windows_and_warm_ground_are() {
        let bg = background(240, 320);
        let n = bg.hot.iter().filter(|&&h| h).count();
        assert!(n > 500 && n < 320 * 240 / 10, "{n} hot pixels");
        // A lamp head, a lit window, the warm ground; not the road.
        assert!(bg.hot[[32, 36]] && bg.hot[[14, 62]] && bg.hot[[78, 150]]);
        assert!(!bg.hot[[200, 160]]);
        // Hot spots are the brightest things of the background.
        let head = bg.ir[32 * 320 + 36];
        assert!(bg.ir.iter().all(|&v| v <= head + 1.0));
    }
}
