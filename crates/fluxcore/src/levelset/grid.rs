//! The grids the solver evolves on: ghost-bordered copies of `phi` and of the speed `g` with
//! its gradient, and the runs of the narrow band.

/// A `width x height` grid stored with a one-pixel ghost border (`(width + 2) x (height +
/// 2)`), so the difference stencils need no bounds logic; [`replicate_border`] fills the
/// ghosts with the nearest edge values (the "replicated edges" of the scheme).
#[derive(Debug, Default, Clone)]
pub(super) struct Padded {
    pub(super) data: Vec<f32>,
    pub(super) width: usize,
    pub(super) height: usize,
}

impl Padded {
    pub(super) fn stride(&self) -> usize {
        self.width + 2
    }

    /// Resizes for a `width x height` grid (contents unspecified).
    pub(super) fn reshape(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        // Slack past the last row: the band's rows are computed in whole vector chunks
        // (`CHUNK`), which may read up to a chunk beyond the last pixel.
        self.data
            .resize((width + 2) * (height + 2) + CHUNK + 2, 0.0);
    }

    /// Index of grid pixel `(y, x)`.
    #[inline(always)]
    pub(super) fn at(&self, y: usize, x: usize) -> usize {
        (y + 1) * self.stride() + x + 1
    }

    /// Copies a row-major `width x height` grid in and fills the ghosts.
    pub(super) fn load(&mut self, src: &[f32], width: usize, height: usize) {
        self.reshape(width, height);
        let st = self.stride();
        for y in 0..height {
            self.data[(y + 1) * st + 1..(y + 1) * st + 1 + width]
                .copy_from_slice(&src[y * width..(y + 1) * width]);
        }
        replicate_border(self);
    }
}

/// Fills the ghost border with the nearest edge values (corners with the corner pixel).
pub(super) fn replicate_border(p: &mut Padded) {
    let (w, h, st) = (p.width, p.height, p.stride());
    if w == 0 || h == 0 {
        return;
    }
    for y in 1..=h {
        p.data[y * st] = p.data[y * st + 1];
        p.data[y * st + w + 1] = p.data[y * st + w];
    }
    p.data.copy_within(st..2 * st, 0);
    p.data.copy_within(h * st..(h + 1) * st, (h + 1) * st);
}

/// `g` and its central-difference gradient, padded.
#[derive(Debug, Default, Clone)]
pub(super) struct Speed {
    pub(super) g: Padded,
    pub(super) gx: Padded,
    pub(super) gy: Padded,
}

impl Speed {
    pub(super) fn load(&mut self, g: &[f32], width: usize, height: usize) {
        self.g.load(g, width, height);
        self.gx.reshape(width, height);
        self.gy.reshape(width, height);
        let st = self.g.stride();
        // The ghosts of g replicate its edges, which is what central_gradient does.
        for y in 0..height {
            for x in 0..width {
                let i = (y + 1) * st + x + 1;
                self.gx.data[i] = 0.5 * (self.g.data[i + 1] - self.g.data[i - 1]);
                self.gy.data[i] = 0.5 * (self.g.data[i + st] - self.g.data[i - st]);
            }
        }
    }
}

/// Rates are computed in runs of whole multiples of this many pixels (the extra ones are
/// discarded): rows of the band are short, and a loop whose trip count is below the
/// vector width times the unroll factor would run in its scalar remainder.
pub(super) const CHUNK: usize = 32;

/// A run of consecutive pixels of the padded grid: start index and length.
#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    pub(super) start: u32,
    pub(super) len: u32,
}

/// Spans closer than this many pixels (of the padded grid, ghosts included) share one run
/// of the rate computation: computing the rates of the pixels between is cheaper than
/// starting another vector loop and rounding it up to whole chunks.
pub(super) const RUN_GAP: u32 = 2 * CHUNK as u32;
