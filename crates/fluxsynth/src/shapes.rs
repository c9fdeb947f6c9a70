//! Signed-distance primitives the scene's objects are built of, in reference coordinates
//! (the 320 x 240 frame the scenes are designed in; x = column, y = row, y down).

/// An axis-aligned rectangle `[x0, x1) x [y0, y1)` in reference coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// The empty rectangle, neutral for [`Rect::union`].
    pub const EMPTY: Rect = Rect {
        x0: f64::INFINITY,
        y0: f64::INFINITY,
        x1: f64::NEG_INFINITY,
        y1: f64::NEG_INFINITY,
    };

    pub fn union(self, o: Rect) -> Rect {
        Rect {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }

    pub fn expand(self, by: f64) -> Rect {
        Rect {
            x0: self.x0 - by,
            y0: self.y0 - by,
            x1: self.x1 + by,
            y1: self.y1 + by,
        }
    }

    pub fn intersects(self, o: Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// A primitive shape; [`Shape::sdf`] is negative inside, positive outside, in reference
/// pixels (exact for all three).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Shape {
    /// Disc of radius `r` centred at `(cx, cy)`.
    Circle { cx: f64, cy: f64, r: f64 },
    /// Rectangle of half sizes `(hx, hy)` centred at `(cx, cy)`, corners rounded by `r`.
    RoundBox {
        cx: f64,
        cy: f64,
        hx: f64,
        hy: f64,
        r: f64,
    },
    /// Segment from `(ax, ay)` to `(bx, by)` thickened by `r` (a limb).
    Capsule {
        ax: f64,
        ay: f64,
        bx: f64,
        by: f64,
        r: f64,
    },
}

impl Shape {
    /// Signed distance from `(x, y)` to the shape's outline.
    pub fn sdf(&self, x: f64, y: f64) -> f64 {
        match *self {
            Shape::Circle { cx, cy, r } => (x - cx).hypot(y - cy) - r,
            Shape::RoundBox { cx, cy, hx, hy, r } => {
                let r = r.min(hx).min(hy);
                let qx = (x - cx).abs() - (hx - r);
                let qy = (y - cy).abs() - (hy - r);
                qx.max(0.0).hypot(qy.max(0.0)) + qx.max(qy).min(0.0) - r
            }
            Shape::Capsule { ax, ay, bx, by, r } => {
                let (px, py) = (x - ax, y - ay);
                let (dx, dy) = (bx - ax, by - ay);
                let len2 = dx * dx + dy * dy;
                let h = if len2 > 0.0 {
                    ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (px - dx * h).hypot(py - dy * h) - r
            }
        }
    }

    /// The smallest rectangle holding the shape.
    pub fn bounds(&self) -> Rect {
        match *self {
            Shape::Circle { cx, cy, r } => Rect {
                x0: cx - r,
                y0: cy - r,
                x1: cx + r,
                y1: cy + r,
            },
            Shape::RoundBox { cx, cy, hx, hy, .. } => Rect {
                x0: cx - hx,
                y0: cy - hy,
                x1: cx + hx,
                y1: cy + hy,
            },
            Shape::Capsule { ax, ay, bx, by, r } => Rect {
                x0: ax.min(bx) - r,
                y0: ay.min(by) - r,
                x1: ax.max(bx) + r,
                y1: ay.max(by) + r,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signs_and_bounds() {
        let shapes = [
            Shape::Circle {
                cx: 1.0,
                cy: 2.0,
                r: 3.0,
            },
            Shape::RoundBox {
                cx: 0.0,
                cy: 0.0,
                hx: 4.0,
                hy: 2.0,
                r: 1.0,
            },
            Shape::Capsule {
                ax: -3.0,
                ay: 0.0,
                bx: 3.0,
                by: 4.0,
                r: 1.5,
            },
        ];
        for s in shapes {
            let b = s.bounds();
            let (cx, cy) = ((b.x0 + b.x1) / 2.0, (b.y0 + b.y1) / 2.0);
            assert!(s.sdf(cx, cy) < 0.0, "{s:?} centre");
            // Nothing outside the bounds is inside the shape.
            for i in 0..40 {
                let a = i as f64 * 0.157;
                let (x, y) = (cx + 20.0 * a.cos(), cy + 20.0 * a.sin());
                assert!(s.sdf(x, y) > 0.0, "{s:?} at ({x}, {y})");
            }
        }
        let rb = shapes[1];
        assert!((rb.sdf(6.0, 0.0) - 2.0).abs() < 1e-12);
        assert!((rb.sdf(0.0, -1.0) + 1.0).abs() < 1e-12);
        assert!((shapes[0].sdf(1.0, 7.0) - 2.0).abs() < 1e-12);
    }
}
