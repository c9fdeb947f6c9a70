//! Bindings of `fluxcore::pipeline`: the streaming `_Tracker` that `fluxpy.Tracker` wraps.
//!
//! Results cross as plain tuples and numpy arrays; `python/fluxpy/tracking.py` turns them
//! into `FrameResult` and `TrackingResult`.

use fluxcore::{
    FluxConfig, OwnedFrameOutput, Pipeline, PipelineConfig, SegmentConfig, TrackConfig,
    TrackedObject, TrackingSummary,
};
use ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::errors::{raise, to_py};
use crate::segment::{set_segment_option, unknown_key, Inputs, SEGMENT_KEYS};
use crate::threads;

const SECTIONS: &[&str] = &["flux", "segment", "track"];
const SEGMENT_TABLES: &[&str] = &["edges", "contour", "split", "stage"];

/// A Python value (bool, int, float, str, or a dict of those) as a TOML value.
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let py = v.py();
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.downcast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, item) in d.iter() {
            let k: String = k.extract()?;
            let value = to_toml(&item, &k)?;
            t.insert(k, value);
        }
        return Ok(toml::Value::Table(t));
    }
    // numpy scalars and the like: try float.
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(raise(
        py,
        "ConfigError",
        format!(
            "option {key:?} must be a bool, number, string or dict, got {}",
            v.get_type().name()?
        ),
    ))
}

/// A TOML value as Python; floats that are f32 values show by their shortest f32 form.
fn from_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => {
            let g = *f as f32;
            let shown = if f64::from(g) == *f {
                g.to_string().parse().unwrap_or(*f)
            } else {
                *f
            };
            PyFloat::new(py, shown).into_any()
        }
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, item) in t {
                d.set_item(k, from_toml(py, item)?)?;
            }
            d.into_any()
        }
        toml::Value::Array(a) => {
            let items: PyResult<Vec<_>> = a.iter().map(|x| from_toml(py, x)).collect();
            PyList::new(py, items?)?.into_any()
        }
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
    })
}

fn section<T: serde::de::DeserializeOwned>(
    py: Python<'_>,
    name: &str,
    v: &Bound<'_, PyAny>,
) -> PyResult<T> {
    let value = to_toml(v, name)?;
    if !value.is_table() {
        return Err(raise(
            py,
            "ConfigError",
            format!("option {name:?} must be a dict of {name} options"),
        ));
    }
    let table = value.as_table().cloned().unwrap_or_default();
    value.try_into().map_err(|e: toml::de::Error| {
        // serde names unknown keys but not the key of a value of the wrong type: find it.
        let culprit = table.iter().find(|(k, v)| {
            let mut one = toml::Table::new();
            one.insert((*k).clone(), (*v).clone());
            toml::Value::Table(one).try_into::<T>().is_err()
        });
        let msg = match culprit {
            Some((k, v)) if !e.message().contains(k.as_str()) => {
                format!("{name}.{k} = {v}: {}", e.message())
            }
            _ => format!("{name}: {}", e.message()),
        };
        raise(py, "ConfigError", msg)
    })
}

/// The segment section: flat keywords as `Segmenter` takes them, or the nested
/// `edges` / `contour` / `split` / `stage` tables of the TOML form.
fn segment_section(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<SegmentConfig> {
    let Ok(d) = v.downcast::<PyDict>() else {
        return Err(raise(
            py,
            "ConfigError",
            "option \"segment\" must be a dict of segmentation options".into(),
        ));
    };
    let nested = PyDict::new(py);
    let mut flat = Vec::new();
    for (k, item) in d.iter() {
        let key: String = k.extract()?;
        if SEGMENT_TABLES.contains(&key.as_str()) && item.is_instance_of::<PyDict>() {
            nested.set_item(&key, item)?;
        } else {
            flat.push((key, item));
        }
    }
    let mut cfg: SegmentConfig = section(py, "segment", nested.as_any())?;
    for (key, item) in flat {
        if !set_segment_option(&mut cfg, &key, &item)? {
            let mut keys: Vec<&str> = SEGMENT_KEYS.to_vec();
            keys.extend(SEGMENT_TABLES);
            return Err(unknown_key(py, &key, &keys));
        }
    }
    Ok(cfg)
}

fn config_from_kwargs(py: Python<'_>, d: Option<&Bound<'_, PyDict>>) -> PyResult<PipelineConfig> {
    let mut cfg = PipelineConfig::default();
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            match key.as_str() {
                "flux" => cfg.flux = section::<FluxConfig>(py, "flux", &v)?,
                "segment" => cfg.segment = segment_section(py, &v)?,
                "track" => cfg.track = section::<TrackConfig>(py, "track", &v)?,
                _ => {
                    return Err(raise(
                        py,
                        "ConfigError",
                        format!(
                            "unknown option {key:?}; Tracker takes the sections {} (each a \
                             dict of that stage's options)",
                            SECTIONS.join(", ")
                        ),
                    ))
                }
            }
        }
    }
    cfg.validate().map_err(|e| to_py(py, e))?;
    Ok(cfg)
}

type ObjectRow = (u64, usize, usize, usize, usize, f64, f64, usize, bool);

fn object_row(o: &TrackedObject) -> ObjectRow {
    let b = o.bbox;
    (
        o.id,
        b.x0,
        b.y0,
        b.width(),
        b.height(),
        o.centroid.0,
        o.centroid.1,
        o.area,
        o.in_group,
    )
}

fn frame_tuple<'py>(py: Python<'py>, f: OwnedFrameOutput) -> PyResult<Bound<'py, PyTuple>> {
    let objects: Vec<ObjectRow> = f.objects.iter().map(object_row).collect();
    (
        f.index,
        f.motion.into_pyarray(py),
        f.ids.into_pyarray(py),
        f.regions.into_pyarray(py),
        objects,
    )
        .into_pyobject(py)
}

fn summary_tuple<'py>(py: Python<'py>, s: TrackingSummary) -> PyResult<Bound<'py, PyTuple>> {
    let trajectories = PyDict::new(py);
    for t in &s.trajectories {
        // frame, cx, cy, x, y, w, h, area, in_group
        let mut a = Array2::<f64>::zeros((t.observations.len(), 9));
        for (row, o) in t.observations.iter().enumerate() {
            let b = o.object.bbox;
            let vals = [
                o.frame as f64,
                o.object.centroid.0,
                o.object.centroid.1,
                b.x0 as f64,
                b.y0 as f64,
                b.width() as f64,
                b.height() as f64,
                o.object.area as f64,
                f64::from(u8::from(o.object.in_group)),
            ];
            for (c, v) in vals.into_iter().enumerate() {
                a[(row, c)] = v;
            }
        }
        trajectories.set_item(t.id, a.into_pyarray(py))?;
    }
    let events: Vec<(u64, &str, Vec<u64>)> = s
        .events
        .iter()
        .map(|e| (e.frame, e.kind.as_str(), e.ids.clone()))
        .collect();
    (trajectories, events, s.pruned).into_pyobject(py)
}

/// The whole pipeline, streaming; `fluxpy.Tracker` wraps it.
#[pyclass(name = "_Tracker", module = "fluxpy")]
pub struct PyTracker {
    inner: Pipeline,
}

#[pymethods]
impl PyTracker {
    #[new]
    #[pyo3(signature = (**config))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cfg = config_from_kwargs(py, config)?;
        Ok(PyTracker {
            inner: Pipeline::new(cfg).map_err(|e| to_py(py, e))?,
        })
    }

    /// A tracker configured by a TOML file (tables [flux], [segment.edges],
    /// [segment.contour], [segment.split], [segment.stage], [track]).
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            raise(
                py,
                "FormatError",
                format!("cannot read the config file {}: {e}", path.display()),
            )
        })?;
        let cfg = PipelineConfig::from_toml_str(&text).map_err(|e| {
            raise(
                py,
                "ConfigError",
                format!(
                    "{}: {}",
                    path.display(),
                    e.to_string().trim_start_matches("invalid configuration: ")
                ),
            )
        })?;
        Ok(PyTracker {
            inner: Pipeline::new(cfg).map_err(|e| to_py(py, e))?,
        })
    }

    /// The configuration, nested by stage (the TOML form).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = toml::Value::try_from(self.inner.config())
            .map_err(|e| raise(py, "ConfigError", e.to_string()))?;
        from_toml(py, &v)
    }

    /// The configuration as a TOML document.
    fn config_toml(&self) -> String {
        self.inner.config().to_toml_string()
    }

    /// Frames between an input and its result.
    #[getter]
    fn latency(&self) -> usize {
        self.inner.latency()
    }

    /// Frames given since the start.
    #[getter]
    fn frames_in(&self) -> u64 {
        self.inner.frames_in()
    }

    /// Seconds spent per stage: (motion, segment, track).
    #[getter]
    fn stage_seconds(&self) -> (f64, f64, f64) {
        let t = self.inner.stage_times();
        (
            t.motion.as_secs_f64(),
            t.segment.as_secs_f64(),
            t.track.as_secs_f64(),
        )
    }

    /// One frame in; `None` or `(index, motion, ids, regions, objects)` out.
    #[pyo3(signature = (ir, rgb=None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        ir: &Bound<'py, PyAny>,
        rgb: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let inputs = Inputs::extract(ir, rgb)?;
        let Some((ir_v, rgb_v)) = inputs.views() else {
            return Err(raise(py, "ShapeError", "ir must be 2-D and rgb 3-D".into()));
        };
        let inner = &mut self.inner;
        let out = py.allow_threads(|| {
            threads::run(|| inner.update(ir_v, rgb_v).map(|o| o.map(|f| f.to_owned())))
        });
        match out {
            Err(e) => Err(to_py(py, e)),
            Ok(None) => Ok(None),
            Ok(Some(f)) => Ok(Some(frame_tuple(py, f)?)),
        }
    }

    /// Ends the stream: `(frames, trajectories, events, pruned)`.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let inner = &mut self.inner;
        let (frames, summary) = py
            .allow_threads(|| threads::run(|| inner.finish()))
            .map_err(|e| to_py(py, e))?;
        let frames: PyResult<Vec<_>> = frames.into_iter().map(|f| frame_tuple(py, f)).collect();
        let (traj, events, pruned) =
            summary_tuple(py, summary)?
                .extract::<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)>()?;
        (frames?, traj, events, pruned).into_pyobject(py)
    }

    /// Starts a new stream.
    fn reset(&mut self) {
        self.inner.reset();
    }
}
