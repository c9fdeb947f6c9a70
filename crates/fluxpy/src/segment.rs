//! Bindings of `fluxcore::edges`, `levelset`, `shape` and `segment`: `edge_indicators`,
//! `Segmenter`, and the low-level `signed_distance`, `levelset_step`, `shape_split`.

use fluxcore::edges::{EdgeConfig, EdgeIndicators};
use fluxcore::levelset::{self, EdtScratch};
use fluxcore::shape::{self, SplitScratch};
use fluxcore::{ColorView, FrameView, SegmentConfig, SegmentStats, Segmenter};
use ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config;
use crate::convert::PixelArray;
use crate::errors::{from_core, ConfigError, DtypeError, ShapeError};
use crate::threads;

type Maps<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
);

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
                    return Err(ShapeError::new_err(format!(
                        "rgb must have shape (H, W, 3) with channels in RGB order, got {shape:?}"
                    )));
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
///
/// Options left out (or None) take the defaults of `Segmenter`.
#[pyfunction]
#[pyo3(signature = (ir, rgb=None, *, sigma=None, ir_contrast=None, rgb_contrast=None,
    color_edge=None, harris_k=None, fusion=None, ir_weight=None))]
#[allow(clippy::too_many_arguments)] // the Python keyword arguments
pub fn edge_indicators<'py>(
    py: Python<'py>,
    ir: &Bound<'py, PyAny>,
    rgb: Option<&Bound<'py, PyAny>>,
    sigma: Option<&Bound<'py, PyAny>>,
    ir_contrast: Option<&Bound<'py, PyAny>>,
    rgb_contrast: Option<&Bound<'py, PyAny>>,
    color_edge: Option<&Bound<'py, PyAny>>,
    harris_k: Option<&Bound<'py, PyAny>>,
    fusion: Option<&Bound<'py, PyAny>>,
    ir_weight: Option<&Bound<'py, PyAny>>,
) -> PyResult<Maps<'py>> {
    let cfg: EdgeConfig = options_config(
        toml::Table::new(),
        &[
            ("sigma", sigma),
            ("ir_contrast", ir_contrast),
            ("rgb_contrast", rgb_contrast),
            ("color_edge", color_edge),
            ("harris_k", harris_k),
            ("fusion", fusion),
            ("ir_weight", ir_weight),
        ],
    )?;
    let stage = EdgeIndicators::new(cfg).map_err(from_core)?;
    let inputs = Inputs::extract(ir, rgb)?;
    let views = inputs.views();
    let result =
        py.allow_threads(|| views.map(|(ir, rgb)| threads::run(|| stage.compute(ir, rgb))));
    match result {
        None => Err(ShapeError::new_err("ir must be 2-D and rgb 3-D")),
        Some(Err(e)) => Err(from_core(e)),
        Some(Ok(m)) => Ok((
            m.g_ir.into_pyarray(py),
            m.g_rgb.into_pyarray(py),
            m.g_f.into_pyarray(py),
        )),
    }
}

/// A config from keyword arguments added to `table`, those not given (None) at the
/// defaults of `T`.
fn options_config<T: serde::de::DeserializeOwned>(
    mut table: toml::Table,
    options: &[(&str, Option<&Bound<'_, PyAny>>)],
) -> PyResult<T> {
    for (key, value) in options {
        if let Some(v) = value.filter(|v| !v.is_none()) {
            table.insert((*key).to_string(), config::to_value(v, key)?);
        }
    }
    config::deserialize(table, |path| path.join("."))
}

/// The flat keyword of `field` of the table `table`: the field's name, except that a
/// table's `enabled` switch is named after the table (`split`).
fn keyword(table: &str, field: &str) -> String {
    if field == "enabled" {
        table.to_string()
    } else {
        field.to_string()
    }
}

/// Every keyword of the flat form of a segmentation config with its table and field, in
/// the order `SegmentConfig` declares them; derived from the serialized default.
pub fn segment_keys() -> PyResult<Vec<(String, String, String)>> {
    let mut keys = Vec::new();
    if let serde_json::Value::Object(tables) = config::serialize(&SegmentConfig::default())? {
        for (table, fields) in tables {
            if let serde_json::Value::Object(fields) = fields {
                for field in fields.keys() {
                    keys.push((keyword(&table, field), table.clone(), field.clone()));
                }
            }
        }
    }
    Ok(keys)
}

/// A segmentation config from flat keywords (as `Segmenter` takes them), missing ones at
/// their defaults. With `prefix` (the Tracker's `segment.`), the nested tables of the TOML
/// form are accepted too; a flat keyword wins over the same option in a table.
pub fn segment_config(
    d: Option<&Bound<'_, PyDict>>,
    prefix: Option<&str>,
) -> PyResult<SegmentConfig> {
    let given = match d {
        Some(d) => config::dict_to_table(d, prefix.unwrap_or_default().trim_end_matches('.'))?,
        None => toml::Table::new(),
    };
    let keys = segment_keys()?;
    let mut nested = toml::Table::new();
    let is_table = |k: &str| keys.iter().any(|(_, table, _)| table == k);
    let (tables, flat): (Vec<_>, Vec<_>) = given
        .into_iter()
        .partition(|(k, v)| prefix.is_some() && v.is_table() && is_table(k));
    for (k, v) in tables {
        nested.insert(k, v);
    }
    for (k, v) in flat {
        let Some((_, table, field)) = keys.iter().find(|(kw, _, _)| *kw == k) else {
            let mut names: Vec<&str> = keys.iter().map(|(kw, _, _)| kw.as_str()).collect();
            if prefix.is_some() {
                for (_, table, _) in &keys {
                    if !names.contains(&table.as_str()) {
                        names.push(table);
                    }
                }
            }
            return Err(unknown_key(
                &format!("{}{k}", prefix.unwrap_or_default()),
                &names,
            ));
        };
        let entry = nested
            .entry(table.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = entry {
            t.insert(field.clone(), v);
        }
    }
    config::deserialize(nested, |path| match path {
        [table, field] => format!("{}{}", prefix.unwrap_or_default(), keyword(table, field)),
        _ => format!("{}{}", prefix.unwrap_or_default(), path.join(".")),
    })
}

/// The segmentation config as a flat dict with the keywords of [`segment_keys`].
pub fn segment_config_dict<'py>(py: Python<'py>, c: &SegmentConfig) -> PyResult<Bound<'py, PyAny>> {
    let mut flat = serde_json::Map::new();
    if let serde_json::Value::Object(tables) = config::serialize(c)? {
        for (table, fields) in tables {
            if let serde_json::Value::Object(fields) = fields {
                for (field, v) in fields {
                    flat.insert(keyword(&table, &field), v);
                }
            }
        }
    }
    config::to_python(py, &serde_json::Value::Object(flat))
}

/// The ConfigError of an unknown option `key`, listing the options `keys`.
pub fn unknown_key(key: &str, keys: &[&str]) -> PyErr {
    ConfigError::new_err(format!(
        "unknown option {key:?}; the options are: {}",
        keys.join(", ")
    ))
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
        let msg = format!("{what} must be a bool or uint8 array of shape (H, W), got {desc}");
        Err(match obj.downcast::<numpy::PyUntypedArray>() {
            Ok(u) if u.ndim() != 2 => ShapeError::new_err(msg),
            _ => DtypeError::new_err(msg),
        })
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
    /// Options left out (or None) take the defaults of `default_config()`; unknown ones
    /// and values of the wrong type raise ConfigError naming the option.
    #[new]
    #[pyo3(signature = (**config))]
    fn new(config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cfg = segment_config(config, None)?;
        let inner = Segmenter::new(cfg).map_err(from_core)?;
        Ok(PySegmenter {
            inner,
            last: SegmentStats::default(),
        })
    }

    /// The default configuration as a dict: every keyword the constructor takes.
    #[staticmethod]
    fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
        segment_config_dict(py, &SegmentConfig::default())
    }

    /// The configuration as a dict (the keywords of the constructor).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        segment_config_dict(py, self.inner.config())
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
            None => Err(ShapeError::new_err("ir must be 2-D and rgb 3-D")),
            Some(Err(e)) => Err(from_core(e)),
            Some(Ok((labels, stats))) => {
                self.last = stats;
                Ok(labels.into_pyarray(py))
            }
        }
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let d = segment_config_dict(py, self.inner.config())?;
        let mut parts = Vec::new();
        for (k, v) in d.downcast::<PyDict>()?.iter() {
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
        return Err(from_core(fluxcore::Error::EmptyFrame {
            height: h,
            width: w,
        }));
    }
    let mut phi = Array2::zeros((h, w));
    py.allow_threads(|| levelset::signed_distance(v, phi.view_mut(), &mut EdtScratch::default()))
        .map_err(from_core)?;
    Ok(phi.into_pyarray(py))
}

fn f32_image<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Array2<f32>> {
    let a = PixelArray::extract_shaped(obj, 2, "(H, W)", what)?;
    match a.frame_view() {
        Some(FrameView::F32(v)) => {
            FrameView::F32(v).validate().map_err(from_core)?;
            Ok(v.to_owned())
        }
        Some(FrameView::U8(v)) => Ok(v.mapv(f32::from)),
        Some(FrameView::U16(v)) => Ok(v.mapv(f32::from)),
        None => Err(ShapeError::new_err(format!("{what} must be 2-D"))),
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
        return Err(ShapeError::new_err(format!(
            "phi {:?} and g {:?} must have the same shape",
            phi.dim(),
            g.dim()
        )));
    }
    let out = py
        .allow_threads(|| levelset::levelset_step(phi.view(), g.view(), c, dt))
        .map_err(from_core)?;
    Ok(out.into_pyarray(py))
}

/// Shape-based split (Algorithm 2) of one 8-connected region: uint32 part labels (H, W),
/// 0 outside and on the separators.
///
/// Options left out (or None) take the defaults of `Segmenter`.
#[pyfunction]
#[pyo3(signature = (region, se1_radius=None, se2_radius=None, min_part_area=None,
    min_part_fraction=None, max_separator_fraction=None, max_column_overlap=None,
    min_part_aspect=None))]
#[allow(clippy::too_many_arguments)] // the Python keyword arguments
pub fn shape_split<'py>(
    py: Python<'py>,
    region: &Bound<'py, PyAny>,
    se1_radius: Option<&Bound<'py, PyAny>>,
    se2_radius: Option<&Bound<'py, PyAny>>,
    min_part_area: Option<&Bound<'py, PyAny>>,
    min_part_fraction: Option<&Bound<'py, PyAny>>,
    max_separator_fraction: Option<&Bound<'py, PyAny>>,
    max_column_overlap: Option<&Bound<'py, PyAny>>,
    min_part_aspect: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<u32>>> {
    // Asked for explicitly, the split runs whatever the default.
    let mut on = toml::Table::new();
    on.insert("enabled".into(), toml::Value::Boolean(true));
    let cfg: shape::SplitConfig = options_config(
        on,
        &[
            ("se1_radius", se1_radius),
            ("se2_radius", se2_radius),
            ("min_part_area", min_part_area),
            ("min_part_fraction", min_part_fraction),
            ("max_separator_fraction", max_separator_fraction),
            ("max_column_overlap", max_column_overlap),
            ("min_part_aspect", min_part_aspect),
        ],
    )?;
    cfg.validate().map_err(from_core)?;
    let m = MaskArray::extract(region, "region")?;
    let v = m.view();
    let mut labels = Array2::zeros(v.dim());
    py.allow_threads(|| {
        shape::shape_split(v, &cfg, &mut SplitScratch::default(), labels.view_mut())
    })
    .map_err(from_core)?;
    Ok(labels.into_pyarray(py))
}
