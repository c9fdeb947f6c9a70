//! Bindings of `fluxcore::flux`: `FluxTensor`, `FluxFrame`, `flux_video`.

use fluxcore::aligned::{elements_to_line, LINE};
use fluxcore::{FluxConfig, FluxFrame, FluxTensor, PipelineConfig};
use numpy::{
    Element, IntoPyArray, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;

use crate::config;
use crate::convert::PixelArray;
use crate::errors::{from_core, ShapeError};
use crate::threads;

/// One result of the flux tensor detector.
#[pyclass(name = "FluxFrame", module = "fluxpy", frozen)]
pub struct PyFluxFrame {
    index: u64,
    trace: Py<PyArray2<f32>>,
    mask: Py<PyArray2<bool>>,
    threshold: f32,
    noise_sigma: f32,
}

impl PyFluxFrame {
    fn new(py: Python<'_>, r: FluxFrame) -> Self {
        PyFluxFrame {
            index: r.index,
            trace: r.trace.into_pyarray(py).unbind(),
            mask: r.mask.into_pyarray(py).unbind(),
            threshold: r.threshold,
            noise_sigma: r.noise_sigma,
        }
    }
}

#[pymethods]
impl PyFluxFrame {
    /// 0-based index of the input frame this result describes.
    #[getter]
    fn index(&self) -> u64 {
        self.index
    }
    /// trace(J_F), float32 (H, W).
    #[getter]
    fn trace(&self, py: Python<'_>) -> Py<PyArray2<f32>> {
        self.trace.clone_ref(py)
    }
    /// Motion mask FGM, bool (H, W).
    #[getter]
    fn mask(&self, py: Python<'_>) -> Py<PyArray2<bool>> {
        self.mask.clone_ref(py)
    }
    /// The threshold T the mask was cut at (fixed, or estimated from the noise).
    #[getter]
    fn threshold(&self) -> f32 {
        self.threshold
    }
    /// The sensor's noise as the detector sees it: the standard deviation (input units) of
    /// white noise that gives the trace's current null level.
    #[getter]
    fn noise_sigma(&self) -> f32 {
        self.noise_sigma
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let (h, w) = {
            let t = self.trace.bind(py);
            let s = t.shape();
            (s[0], s[1])
        };
        format!(
            "FluxFrame(index={}, shape=({h}, {w}), threshold={}, noise_sigma={})",
            self.index, self.threshold, self.noise_sigma
        )
    }
}

/// The keyword arguments of `FluxTensor` and `flux_video`, in their signatures' order
/// (`preset` aside).
const FLUX_KEYWORDS: [&str; 9] = [
    "n_ds",
    "n_dt",
    "n_as",
    "n_at",
    "threshold",
    "closing_radius",
    "fill_holes",
    "min_area",
    "noise_factor",
];

/// The detector's config from its keyword arguments (in [`FLUX_KEYWORDS`] order), those
/// not given (None) at the values of `preset` (default: [`FluxConfig::default`]).
fn flux_config(
    values: [Option<&Bound<'_, PyAny>>; 9],
    preset: Option<&Bound<'_, PyAny>>,
) -> PyResult<FluxConfig> {
    let mut table = toml::Table::new();
    for (key, value) in FLUX_KEYWORDS.iter().zip(values) {
        if let Some(v) = value.filter(|v| !v.is_none()) {
            table.insert((*key).to_string(), config::to_value(v, key)?);
        }
    }
    let base = match preset.filter(|v| !v.is_none()) {
        Some(p) => PipelineConfig::preset(config::preset(p)?).flux,
        None => FluxConfig::default(),
    };
    config::deserialize_over(&base, table, |path| path.join("."))
}

/// A config (or any serializable value) shown as `Name(key=value, ...)` with Python reprs.
pub(crate) fn config_repr<T: serde::Serialize>(
    py: Python<'_>,
    name: &str,
    cfg: &T,
) -> PyResult<String> {
    let d = config::to_python(py, &config::serialize(cfg)?)?;
    let d = d.downcast::<pyo3::types::PyDict>()?;
    let mut parts = Vec::new();
    for (k, v) in d.iter() {
        parts.push(format!("{}={}", k, v.repr()?));
    }
    Ok(format!("{name}({})", parts.join(", ")))
}

/// Output arrays of earlier results, kept so that `push` can refill one that Python no longer
/// references instead of allocating: numpy zeroes fresh arrays, which took a twentieth of a
/// frame's time at 640x480 (serially, on the calling thread), and a reused array is still in
/// cache. Refilling is invisible: an array whose only reference is the pool's can be seen by
/// no one. Arrays whose shape, dtype, layout or write flag someone changed are not reused.
struct OutputPool<T: Element> {
    arrays: Vec<Py<PyArray2<T>>>,
}

impl<T: Element> OutputPool<T> {
    /// Arrays kept: the result a loop variable still holds while the next push runs, and
    /// one or two released ones.
    const KEEP: usize = 3;

    fn new() -> Self {
        OutputPool { arrays: Vec::new() }
    }

    /// An `(h, w)` array to fill: a released one from the pool, else a new one.
    fn take<'py>(&mut self, py: Python<'py>, h: usize, w: usize) -> Bound<'py, PyArray2<T>> {
        // The most recently used one first: it is the likeliest to be still in cache.
        let free = self.arrays.iter().rposition(|a| {
            let b = a.bind(py);
            // The Python calls of `unobserved` last, after the cheap checks.
            a.get_refcnt(py) == 1
                && b.shape() == [h, w]
                && b.is_c_contiguous()
                && b.dtype().is_equiv_to(&numpy::dtype::<T>(py))
                && b.try_readwrite().is_ok()
                && unobserved(b)
        });
        match free {
            Some(i) => self.arrays.remove(i).into_bound(py),
            None => zeros_aligned(py, h, w),
        }
    }

    /// Remembers `array` for reuse once Python lets go of it (the oldest is forgotten).
    fn keep(&mut self, array: &Bound<'_, PyArray2<T>>) {
        self.arrays.push(array.clone().unbind());
        if self.arrays.len() > Self::KEEP {
            self.arrays.remove(0);
        }
    }
}

/// Whether no one but the pool can see `array` (whose own count of references the caller
/// checked): nothing else refers to the array its memory belongs to (its `base`; none for
/// an array that owns its memory), and neither has a weak reference, which could hand it
/// back after it was refilled. A view numpy made of `array` (a slice, a reshape) names that
/// base as its own base, not `array`, so `array`'s count misses it.
fn unobserved(array: &Bound<'_, PyAny>) -> bool {
    static WEAKREF_COUNT: GILOnceCell<Py<PyAny>> = GILOnceCell::new();
    let py = array.py();
    let check = || -> PyResult<bool> {
        let count = WEAKREF_COUNT.get_or_try_init(py, || {
            py.import("weakref")?
                .getattr("getweakrefcount")
                .map(Bound::unbind)
        })?;
        let weakrefs =
            |o: &Bound<'_, PyAny>| -> PyResult<usize> { count.bind(py).call1((o,))?.extract() };
        let base = array.getattr("base")?;
        // The base's references: `array`'s and this function's.
        Ok(weakrefs(array)? == 0
            && (base.is_none() || (base.get_refcnt() == 2 && weakrefs(&base)? == 0)))
    };
    check().unwrap_or(false)
}

/// The builtin `slice` type.
fn builtin_slice(py: Python<'_>) -> PyResult<&Bound<'_, PyAny>> {
    static SLICE: GILOnceCell<Py<PyAny>> = GILOnceCell::new();
    SLICE
        .get_or_try_init(py, || {
            py.import("builtins")?.getattr("slice").map(Bound::unbind)
        })
        .map(|s| s.bind(py))
}

/// A zeroed `(h, w)` array whose data starts a cache line: a view into a slightly longer
/// one. numpy's large arrays start 16 bytes into a line, so every 64-byte block the detector
/// wrote into one straddled two lines. Falls back to a plain array if the view fails.
fn zeros_aligned<T: Element>(py: Python<'_>, h: usize, w: usize) -> Bound<'_, PyArray2<T>> {
    let size = std::mem::size_of::<T>().max(1);
    let n = h * w;
    let aligned = || -> PyResult<Bound<'_, PyArray2<T>>> {
        let flat = numpy::PyArray1::<T>::zeros(py, n + LINE / size, false);
        let skip = elements_to_line(flat.data() as usize, size);
        // Python's own `slice`: pyo3 0.23's PySlice::new never releases its three ints.
        let slice = builtin_slice(py)?.call1((skip, skip + n))?;
        let view = flat.get_item(slice)?.call_method1("reshape", ((h, w),))?;
        Ok(view.downcast_into::<PyArray2<T>>()?)
    };
    aligned().unwrap_or_else(|_| PyArray2::<T>::zeros(py, [h, w], false))
}

/// Streaming flux tensor motion detector (paper Section II).
#[pyclass(name = "FluxTensor", module = "fluxpy")]
pub struct PyFluxTensor {
    inner: FluxTensor,
    traces: OutputPool<f32>,
    masks: OutputPool<bool>,
}

#[pymethods]
impl PyFluxTensor {
    /// Options left out (or None) take the values of `preset` (`"default"`: the automatic
    /// threshold; `"paper"`: the paper's `T = 4`), which `config` shows.
    #[new]
    #[pyo3(signature = (n_ds=None, n_dt=None, n_as=None, n_at=None, threshold=None,
        closing_radius=None, fill_holes=None, min_area=None, noise_factor=None, preset=None))]
    #[allow(clippy::too_many_arguments)] // the Python keyword arguments
    fn new(
        n_ds: Option<&Bound<'_, PyAny>>,
        n_dt: Option<&Bound<'_, PyAny>>,
        n_as: Option<&Bound<'_, PyAny>>,
        n_at: Option<&Bound<'_, PyAny>>,
        threshold: Option<&Bound<'_, PyAny>>,
        closing_radius: Option<&Bound<'_, PyAny>>,
        fill_holes: Option<&Bound<'_, PyAny>>,
        min_area: Option<&Bound<'_, PyAny>>,
        noise_factor: Option<&Bound<'_, PyAny>>,
        preset: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let cfg = flux_config(
            [
                n_ds,
                n_dt,
                n_as,
                n_at,
                threshold,
                closing_radius,
                fill_holes,
                min_area,
                noise_factor,
            ],
            preset,
        )?;
        let inner = FluxTensor::new(cfg).map_err(from_core)?;
        Ok(PyFluxTensor {
            inner,
            traces: OutputPool::new(),
            masks: OutputPool::new(),
        })
    }

    /// Frames between an input and its result.
    #[getter]
    fn latency(&self) -> usize {
        self.inner.latency()
    }

    /// Input frames accepted in the current stream.
    #[getter]
    fn frames_in(&self) -> u64 {
        self.inner.frames_in()
    }

    /// The configuration as a dict (the constructor's keywords).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config::to_python(py, &config::serialize(self.inner.config())?)
    }

    /// Feeds one (H, W) frame; returns the FluxFrame `latency` frames back, or None.
    ///
    /// The result's arrays belong to the caller and never change afterwards. Arrays of
    /// earlier results that nothing references any more are refilled instead of allocating
    /// new ones (up to three of each kind are kept for that). Their data starts a cache line:
    /// each is a view into an array one line longer (its `base`).
    fn push(&mut self, py: Python<'_>, frame: &Bound<'_, PyAny>) -> PyResult<Option<PyFluxFrame>> {
        let arr = PixelArray::extract(frame, 2, "frame")?;
        let [h, w] = arr.shape()[..] else {
            return Err(ShapeError::new_err("frame must be 2-D"));
        };
        // The result's numpy arrays, filled by the detector itself (`push_into`): copying
        // its buffers afterwards would be a pass over the frame's memory for nothing.
        let trace = self.traces.take(py, h, w);
        let mask = self.masks.take(py, h, w);
        self.traces.keep(&trace);
        self.masks.keep(&mask);
        let inner = &mut self.inner;
        let view = arr.frame_view();
        let result = {
            let (mut t, mut m) = (trace.readwrite(), mask.readwrite());
            let (Ok(trace_out), Ok(mask_out)) = (t.as_slice_mut(), m.as_slice_mut()) else {
                return Err(ShapeError::new_err("new output arrays are not contiguous"));
            };
            py.allow_threads(|| {
                view.map(|v| threads::run(|| inner.push_into(v, trace_out, mask_out)))
            })
        };
        match result {
            None => Err(ShapeError::new_err("frame must be 2-D")),
            Some(Err(e)) => Err(from_core(e)),
            Some(Ok(index)) => Ok(index.map(|index| PyFluxFrame {
                index,
                trace: trace.unbind(),
                mask: mask.unbind(),
                threshold: self.inner.last_threshold(),
                noise_sigma: self.inner.last_noise_sigma(),
            })),
        }
    }

    /// Returns the remaining results (the stream's end is padded by replicating the last
    /// frame) and readies the detector for a new stream.
    fn flush(&mut self, py: Python<'_>) -> Vec<PyFluxFrame> {
        let inner = &mut self.inner;
        let frames = py.allow_threads(|| threads::run(|| inner.flush()));
        frames
            .into_iter()
            .map(|r| PyFluxFrame::new(py, r))
            .collect()
    }

    /// Forgets the current stream.
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        config_repr(py, "FluxTensor", self.inner.config())
    }
}

type VideoResult<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray3<bool>>);

/// Runs the detector over a whole (T, H, W) video; returns (trace, mask), both (T, H, W).
///
/// Options left out (or None) take the defaults of `FluxTensor`.
#[pyfunction]
#[pyo3(signature = (video, n_ds=None, n_dt=None, n_as=None, n_at=None, threshold=None,
    closing_radius=None, fill_holes=None, min_area=None, noise_factor=None, preset=None))]
#[allow(clippy::too_many_arguments)] // the Python keyword arguments
pub fn flux_video<'py>(
    py: Python<'py>,
    video: &Bound<'py, PyAny>,
    n_ds: Option<&Bound<'py, PyAny>>,
    n_dt: Option<&Bound<'py, PyAny>>,
    n_as: Option<&Bound<'py, PyAny>>,
    n_at: Option<&Bound<'py, PyAny>>,
    threshold: Option<&Bound<'py, PyAny>>,
    closing_radius: Option<&Bound<'py, PyAny>>,
    fill_holes: Option<&Bound<'py, PyAny>>,
    min_area: Option<&Bound<'py, PyAny>>,
    noise_factor: Option<&Bound<'py, PyAny>>,
    preset: Option<&Bound<'py, PyAny>>,
) -> PyResult<VideoResult<'py>> {
    let cfg = flux_config(
        [
            n_ds,
            n_dt,
            n_as,
            n_at,
            threshold,
            closing_radius,
            fill_holes,
            min_area,
            noise_factor,
        ],
        preset,
    )?;
    let mut ft = FluxTensor::new(cfg).map_err(from_core)?;
    let arr = PixelArray::extract(video, 3, "video")?;
    let view = arr.video_view();
    let result = py.allow_threads(|| view.map(|v| threads::run(|| ft.process_video(v))));
    match result {
        None => Err(ShapeError::new_err("video must be 3-D")),
        Some(Err(e)) => Err(from_core(e)),
        Some(Ok((t, m))) => Ok((t.into_pyarray(py), m.into_pyarray(py))),
    }
}
