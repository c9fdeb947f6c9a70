//! Bindings of `fluxcore::edges`, `levelset`, `shape` and `segment`: `edge_indicators`,
//! `Segmenter`, and the low-level `signed_distance`, `levelset_step`, `shape_split`.

use std::str::FromStr;

use fluxcore::edges::{ColorEdge, EdgeConfig, EdgeIndicators, Fusion};
use fluxcore::levelset::{self, EdtScratch};
use fluxcore::shape::{self, SplitScratch};
use fluxcore::{ColorView, FrameView, SegmentConfig, SegmentStats, Segmenter};
use ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::PixelArray;
use crate::errors::{raise, to_py};
use crate::threads;

type Maps<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
);

fn parse<T: FromStr<Err = fluxcore::Error>>(py: Python<'_>, s: &str) -> PyResult<T> {
    T::from_str(s).map_err(|e| to_py(py, e))
}

/// An IR frame and an optional colour frame, borrowed from numpy.
pub struct Inputs<'py> {
    ir: PixelArray<'py>,
    rgb: Option<PixelArray<'py>>,
}

impl<'py> Inputs<'py> {
    pub fn extract(ir: &Bound<'py, PyAny>, rgb: Option<&Bound<'py, PyAny>>) -> PyResult<Self> {
        let ir = PixelArray::extract_shaped(ir, 2, "(H, W)", "ir")?;
        let rgb = match rgb {
            Some(r) if !r.is_none() => {
                let a = PixelArray::extract_shaped(r, 3, "(H, W, 3)", "rgb")?;
                let shape = a.shape();
                if shape[2] != 3 {
                    return Err(raise(
                        r.py(),
                        "ShapeError",
                        format!(
                            "rgb must have shape (H, W, 3) with channels in RGB order, got {shape:?}"
                        ),
                    ));
                }
                Some(a)
            }
            _ => None,
        };
        Ok(Inputs { ir, rgb })
    }

    pub fn views(&self) -> Option<(FrameView<'_>, Option<ColorView<'_>>)> {
        let ir = self.ir.frame_view()?;
        let rgb = match &self.rgb {
            Some(a) => Some(a.color_view()?),
            None => None,
        };
        Some((ir, rgb))
    }
}

/// g_IR, g_RGB and the fused g_F of one frame, each float32 (H, W) in (0, 1].
#[pyfunction]
#[pyo3(signature = (ir, rgb=None, *, sigma=1.0, ir_contrast=2.5, rgb_contrast=25.0,
    color_edge="beltrami", harris_k=0.5, fusion="min", ir_weight=3.0))]
#[allow(clippy::too_many_arguments)]
pub fn edge_indicators<'py>(
    py: Python<'py>,
    ir: &Bound<'py, PyAny>,
    rgb: Option<&Bound<'py, PyAny>>,
    sigma: f32,
    ir_contrast: f32,
    rgb_contrast: f32,
    color_edge: &str,
    harris_k: f32,
    fusion: &str,
    ir_weight: f32,
) -> PyResult<Maps<'py>> {
    let cfg = EdgeConfig {
        sigma,
        ir_contrast,
        rgb_contrast,
        color_edge: parse::<ColorEdge>(py, color_edge)?,
        harris_k,
        fusion: parse::<Fusion>(py, fusion)?,
        ir_weight,
    };
    let stage = EdgeIndicators::new(cfg).map_err(|e| to_py(py, e))?;
    let inputs = Inputs::extract(ir, rgb)?;
    let views = inputs.views();
    let result =
        py.allow_threads(|| views.map(|(ir, rgb)| threads::run(|| stage.compute(ir, rgb))));
    match result {
        None => Err(raise(py, "ShapeError", "ir must be 2-D and rgb 3-D".into())),
        Some(Err(e)) => Err(to_py(py, e)),
        Some(Ok(m)) => Ok((
            m.g_ir.into_pyarray(py),
            m.g_rgb.into_pyarray(py),
            m.g_f.into_pyarray(py),
        )),
    }
}

/// Every keyword a segmentation config accepts, for error messages.
pub const SEGMENT_KEYS: &[&str] = &[
    "sigma",
    "ir_contrast",
    "rgb_contrast",
    "color_edge",
    "harris_k",
    "fusion",
    "ir_weight",
    "c",
    "max_iterations",
    "band",
    "cfl",
    "margin",
    "convergence",
    "split",
    "se1_radius",
    "se2_radius",
    "min_part_area",
    "min_part_fraction",
    "max_separator_fraction",
    "max_column_overlap",
    "fill_holes",
    "active_contours",
    "min_area",
];

/// Sets one segmentation option by its keyword; `Ok(false)` when the key is not one.
pub fn set_segment_option(
    cfg: &mut SegmentConfig,
    key: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<bool> {
    let py = value.py();
    match key {
        "sigma" => cfg.edges.sigma = value.extract()?,
        "ir_contrast" => cfg.edges.ir_contrast = value.extract()?,
        "rgb_contrast" => cfg.edges.rgb_contrast = value.extract()?,
        "color_edge" => cfg.edges.color_edge = parse(py, &value.extract::<String>()?)?,
        "harris_k" => cfg.edges.harris_k = value.extract()?,
        "fusion" => cfg.edges.fusion = parse(py, &value.extract::<String>()?)?,
        "ir_weight" => cfg.edges.ir_weight = value.extract()?,
        "c" => cfg.contour.c = value.extract()?,
        "max_iterations" => cfg.contour.max_iterations = value.extract()?,
        "band" => cfg.contour.band = value.extract()?,
        "cfl" => cfg.contour.cfl = value.extract()?,
        "margin" => cfg.contour.margin = value.extract()?,
        "convergence" => cfg.contour.convergence = value.extract()?,
        "split" => cfg.split.enabled = value.extract()?,
        "se1_radius" => cfg.split.se1_radius = value.extract()?,
        "se2_radius" => cfg.split.se2_radius = value.extract()?,
        "min_part_area" => cfg.split.min_part_area = value.extract()?,
        "min_part_fraction" => cfg.split.min_part_fraction = value.extract()?,
        "max_separator_fraction" => cfg.split.max_separator_fraction = value.extract()?,
        "max_column_overlap" => cfg.split.max_column_overlap = value.extract()?,
        "fill_holes" => cfg.stage.fill_holes = value.extract()?,
        "active_contours" => cfg.stage.active_contours = value.extract()?,
        "min_area" => cfg.stage.min_area = value.extract()?,
        _ => return Ok(false),
    }
    Ok(true)
}

/// An f32 as the f64 with the same shortest decimal form, so 0.15 shows as 0.15 in Python.
fn short(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::from(v))
}

/// The segmentation config as a flat dict with the keywords of [`SEGMENT_KEYS`].
pub fn segment_config_dict<'py>(
    py: Python<'py>,
    c: &SegmentConfig,
    d: &Bound<'py, PyDict>,
) -> PyResult<()> {
    d.set_item("sigma", short(c.edges.sigma))?;
    d.set_item("ir_contrast", short(c.edges.ir_contrast))?;
    d.set_item("rgb_contrast", short(c.edges.rgb_contrast))?;
    d.set_item("color_edge", c.edges.color_edge.as_str())?;
    d.set_item("harris_k", short(c.edges.harris_k))?;
    d.set_item("fusion", c.edges.fusion.as_str())?;
    d.set_item("ir_weight", short(c.edges.ir_weight))?;
    d.set_item("c", short(c.contour.c))?;
    d.set_item("max_iterations", c.contour.max_iterations)?;
    d.set_item("band", short(c.contour.band))?;
    d.set_item("cfl", short(c.contour.cfl))?;
    d.set_item("margin", c.contour.margin)?;
    d.set_item("convergence", short(c.contour.convergence))?;
    d.set_item("split", c.split.enabled)?;
    d.set_item("se1_radius", c.split.se1_radius)?;
    d.set_item("se2_radius", c.split.se2_radius)?;
    d.set_item("min_part_area", c.split.min_part_area)?;
    d.set_item("min_part_fraction", short(c.split.min_part_fraction))?;
    d.set_item(
        "max_separator_fraction",
        short(c.split.max_separator_fraction),
    )?;
    d.set_item("max_column_overlap", short(c.split.max_column_overlap))?;
    d.set_item("fill_holes", c.stage.fill_holes)?;
    d.set_item("active_contours", c.stage.active_contours)?;
    d.set_item("min_area", c.stage.min_area)?;
    let _ = py;
    Ok(())
}

pub fn unknown_key(py: Python<'_>, key: &str, keys: &[&str]) -> PyErr {
    raise(
        py,
        "ConfigError",
        format!(
            "unknown option {key:?}; the options are: {}",
            keys.join(", ")
        ),
    )
}

/// A motion mask: bool (H, W), or uint8 where nonzero is motion (0/255 masks from disk).
pub enum MaskArray<'py> {
    /// bool.
    Bool(PyReadonlyArray2<'py, bool>),
    /// uint8, converted once.
    Owned(Array2<bool>),
}

impl<'py> MaskArray<'py> {
    /// Accepts a bool or uint8 (H, W) array; `what` names it in errors.
    pub fn extract(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Self> {
        let py = obj.py();
        if let Ok(a) = obj.downcast::<numpy::PyArray2<bool>>() {
            return Ok(MaskArray::Bool(a.readonly()));
        }
        if let Ok(a) = obj.downcast::<numpy::PyArray2<u8>>() {
            return Ok(MaskArray::Owned(a.readonly().as_array().mapv(|v| v != 0)));
        }
        let desc = match obj.downcast::<numpy::PyUntypedArray>() {
            Ok(u) => format!(
                "an array of dtype {} and shape {:?}",
                u.dtype().str().map(|s| s.to_string()).unwrap_or_default(),
                u.shape()
            ),
            Err(_) => obj
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default(),
        };
        let class = match obj.downcast::<numpy::PyUntypedArray>() {
            Ok(u) if u.ndim() != 2 => "ShapeError",
            _ => "DtypeError",
        };
        Err(raise(
            py,
            class,
            format!("{what} must be a bool or uint8 array of shape (H, W), got {desc}"),
        ))
    }

    /// The mask as a view.
    pub fn view(&self) -> ArrayView2<'_, bool> {
        match self {
            MaskArray::Bool(a) => a.as_array(),
            MaskArray::Owned(a) => a.view(),
        }
    }
}

fn stats_dict<'py>(py: Python<'py>, s: &SegmentStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("blobs", s.blobs)?;
    d.set_item("regions", s.regions)?;
    d.set_item("iterations", s.iterations)?;
    d.set_item("converged", s.converged)?;
    d.set_item("splits", s.splits)?;
    Ok(d)
}

/// Motion-constrained segmentation (Algorithm 1): FGM blobs to FGR object labels.
#[pyclass(name = "Segmenter", module = "fluxpy")]
pub struct PySegmenter {
    inner: Segmenter,
    last: SegmentStats,
}

#[pymethods]
impl PySegmenter {
    #[new]
    #[pyo3(signature = (**config))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut cfg = SegmentConfig::default();
        if let Some(d) = config {
            for (k, v) in d.iter() {
                let key: String = k.extract()?;
                if !set_segment_option(&mut cfg, &key, &v)? {
                    return Err(unknown_key(py, &key, SEGMENT_KEYS));
                }
            }
        }
        let inner = Segmenter::new(cfg).map_err(|e| to_py(py, e))?;
        Ok(PySegmenter {
            inner,
            last: SegmentStats::default(),
        })
    }

    /// The configuration as a dict (the keywords of the constructor).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        segment_config_dict(py, self.inner.config(), &d)?;
        Ok(d)
    }

    /// Counters of the last `segment` call: blobs, regions, iterations, converged, splits.
    #[getter]
    fn last_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, &self.last)
    }

    /// Segments one frame: returns FGR as uint32 (H, W) labels, 0 background.
    #[pyo3(signature = (ir, rgb, motion_mask))]
    fn segment<'py>(
        &mut self,
        py: Python<'py>,
        ir: &Bound<'py, PyAny>,
        rgb: Option<&Bound<'py, PyAny>>,
        motion_mask: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let inputs = Inputs::extract(ir, rgb)?;
        let mask = MaskArray::extract(motion_mask, "motion_mask")?;
        let views = inputs.views();
        let mview = mask.view();
        let inner = &mut self.inner;
        let result = py.allow_threads(|| {
            views.map(|(ir, rgb)| threads::run(|| inner.segment(ir, rgb, mview)))
        });
        match result {
            None => Err(raise(py, "ShapeError", "ir must be 2-D and rgb 3-D".into())),
            Some(Err(e)) => Err(to_py(py, e)),
            Some(Ok((labels, stats))) => {
                self.last = stats;
                Ok(labels.into_pyarray(py))
            }
        }
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let d = PyDict::new(py);
        segment_config_dict(py, self.inner.config(), &d)?;
        let mut parts = Vec::new();
        for (k, v) in d.iter() {
            parts.push(format!("{}={}", k, v.repr()?));
        }
        Ok(format!("Segmenter({})", parts.join(", ")))
    }
}

/// Exact signed distance of a bool (H, W) mask: float32, negative inside, zero level on
/// the pixel edges between inside and outside.
#[pyfunction]
pub fn signed_distance<'py>(
    py: Python<'py>,
    mask: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let m = MaskArray::extract(mask, "mask")?;
    let v = m.view();
    let (h, w) = v.dim();
    if h == 0 || w == 0 {
        return Err(to_py(
            py,
            fluxcore::Error::EmptyFrame {
                height: h,
                width: w,
            },
        ));
    }
    let mut phi = Array2::zeros((h, w));
    py.allow_threads(|| levelset::signed_distance(v, phi.view_mut(), &mut EdtScratch::default()))
        .map_err(|e| to_py(py, e))?;
    Ok(phi.into_pyarray(py))
}

fn f32_image<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Array2<f32>> {
    let a = PixelArray::extract_shaped(obj, 2, "(H, W)", what)?;
    match a.frame_view() {
        Some(FrameView::F32(v)) => {
            FrameView::F32(v)
                .validate()
                .map_err(|e| to_py(obj.py(), e))?;
            Ok(v.to_owned())
        }
        Some(FrameView::U8(v)) => Ok(v.mapv(f32::from)),
        Some(FrameView::U16(v)) => Ok(v.mapv(f32::from)),
        None => Err(raise(obj.py(), "ShapeError", format!("{what} must be 2-D"))),
    }
}

/// One explicit update of eq. 15 on the whole grid: phi + dt * d(phi)/dt, float32 (H, W).
#[pyfunction]
#[pyo3(signature = (phi, g, c=1.0, dt=0.25))]
pub fn levelset_step<'py>(
    py: Python<'py>,
    phi: &Bound<'py, PyAny>,
    g: &Bound<'py, PyAny>,
    c: f32,
    dt: f32,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let phi = f32_image(phi, "phi")?;
    let g = f32_image(g, "g")?;
    if phi.dim() != g.dim() {
        return Err(raise(
            py,
            "ShapeError",
            format!(
                "phi {:?} and g {:?} must have the same shape",
                phi.dim(),
                g.dim()
            ),
        ));
    }
    let out = py
        .allow_threads(|| levelset::levelset_step(phi.view(), g.view(), c, dt))
        .map_err(|e| to_py(py, e))?;
    Ok(out.into_pyarray(py))
}

/// Shape-based split (Algorithm 2) of one 8-connected region: uint32 part labels (H, W),
/// 0 outside and on the separators.
#[pyfunction]
#[pyo3(signature = (region, se1_radius=3, se2_radius=2, min_part_area=60,
    min_part_fraction=0.15, max_separator_fraction=0.25, max_column_overlap=0.5))]
#[allow(clippy::too_many_arguments)]
pub fn shape_split<'py>(
    py: Python<'py>,
    region: &Bound<'py, PyAny>,
    se1_radius: usize,
    se2_radius: usize,
    min_part_area: usize,
    min_part_fraction: f32,
    max_separator_fraction: f32,
    max_column_overlap: f32,
) -> PyResult<Bound<'py, PyArray2<u32>>> {
    let cfg = shape::SplitConfig {
        max_column_overlap,
        enabled: true,
        se1_radius,
        se2_radius,
        min_part_area,
        min_part_fraction,
        max_separator_fraction,
    };
    cfg.validate().map_err(|e| to_py(py, e))?;
    let m = MaskArray::extract(region, "region")?;
    let v = m.view();
    let mut labels = Array2::zeros(v.dim());
    py.allow_threads(|| {
        shape::shape_split(v, &cfg, &mut SplitScratch::default(), labels.view_mut())
    })
    .map_err(|e| to_py(py, e))?;
    Ok(labels.into_pyarray(py))
}
