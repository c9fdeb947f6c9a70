//! Bindings of `fluxcore::pipeline`: the streaming `_Tracker` that `fluxpy.Tracker` wraps.
//!
//! Results cross as objects with named fields (`_Frame`, `_Object`, `_Trajectory`,
//! `_Event`, `_Finished`) and numpy arrays; `python/fluxpy/tracking.py` turns them into
//! `FrameResult` and `TrackingResult`.

use fluxcore::{
    FluxConfig, MotionConfig, ObjectScale, OwnedFrameOutput, Pipeline, PipelineConfig, TrackConfig,
    TrackedObject, TrackingSummary,
};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::config;
use crate::errors::{from_core, ConfigError, FormatError, ShapeError};
use crate::segment::{segment_config, Inputs};
use crate::threads;

const SECTIONS: &[&str] = &["flux", "motion", "segment", "track"];

/// One stage's config from the dict given for its section `name`, missing options at the
/// values of `base`.
fn section<T: serde::Serialize + serde::de::DeserializeOwned>(
    name: &str,
    v: &Bound<'_, PyAny>,
    base: &T,
) -> PyResult<T> {
    let Ok(d) = v.downcast::<PyDict>() else {
        return Err(ConfigError::new_err(format!(
            "option {name:?} must be a dict of {name} options"
        )));
    };
    let table = config::dict_to_table(d, name)?;
    config::deserialize_over(base, table, |path| format!("{name}.{}", path.join(".")))
}

/// `object_scale="auto"` or a number.
fn object_scale(v: &Bound<'_, PyAny>) -> PyResult<ObjectScale> {
    if v.is_instance_of::<PyBool>() {
        return Err(ConfigError::new_err(format!(
            "object_scale must be \"auto\" or a number, got {}",
            v.repr()?
        )));
    }
    if let Ok(name) = v.extract::<String>() {
        return name.parse().map_err(from_core);
    }
    match v.extract::<f64>() {
        Ok(s) => {
            let scale = ObjectScale::Fixed(s);
            scale.validate().map_err(from_core)?;
            Ok(scale)
        }
        Err(_) => Err(ConfigError::new_err(format!(
            "object_scale must be \"auto\" or a number, got {}",
            v.repr()?
        ))),
    }
}

fn config_from_kwargs(d: Option<&Bound<'_, PyDict>>) -> PyResult<PipelineConfig> {
    let mut cfg = PipelineConfig::default();
    if let Some(d) = d {
        if let Some(p) = d.get_item("preset")?.filter(|v| !v.is_none()) {
            cfg = PipelineConfig::preset(config::preset(&p)?);
        }
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            if v.is_none() {
                continue;
            }
            match key.as_str() {
                "preset" => {}
                "object_scale" => cfg.object_scale = object_scale(&v)?,
                "flux" => cfg.flux = section::<FluxConfig>("flux", &v, &cfg.flux)?,
                // A name alone is the source: motion="ir" | "rgb" | "fused".
                "motion" => match v.extract::<String>() {
                    Ok(name) => {
                        cfg.motion.source = name.parse().map_err(from_core)?;
                    }
                    Err(_) => cfg.motion = section::<MotionConfig>("motion", &v, &cfg.motion)?,
                },
                "segment" => {
                    let Ok(seg) = v.downcast::<PyDict>() else {
                        return Err(ConfigError::new_err(
                            "option \"segment\" must be a dict of segmentation options",
                        ));
                    };
                    cfg.segment = segment_config(Some(seg), Some("segment."))?;
                }
                "track" => cfg.track = section::<TrackConfig>("track", &v, &cfg.track)?,
                _ => {
                    return Err(ConfigError::new_err(format!(
                        "unknown option {key:?}; Tracker takes preset, object_scale and the \
                         sections {} (each a dict of that stage's options)",
                        SECTIONS.join(", ")
                    )))
                }
            }
        }
    }
    cfg.validate().map_err(from_core)?;
    Ok(cfg)
}

/// One object in one frame (the fields of `fluxpy.TrackedObject`).
#[pyclass(name = "_Object", module = "fluxpy._fluxpy", frozen, get_all)]
pub struct PyObjectRow {
    /// Persistent id (1-based).
    id: u64,
    /// Box of its pixels: x (left column), y (top row), width, height.
    bbox: (usize, usize, usize, usize),
    /// Centroid (x, y) of its pixels.
    centroid: (f64, f64),
    /// Pixels.
    area: usize,
    /// Whether it is a member of a merged group in this frame.
    in_group: bool,
    /// "moving" or "stationary" (stopped, reported with the mask held since).
    state: &'static str,
}

impl PyObjectRow {
    fn new(py: Python<'_>, o: &TrackedObject) -> PyResult<Py<Self>> {
        let b = o.bbox;
        Py::new(
            py,
            PyObjectRow {
                id: o.id,
                bbox: (b.x0, b.y0, b.width(), b.height()),
                centroid: o.centroid,
                area: o.area,
                in_group: o.in_group,
                state: o.state.as_str(),
            },
        )
    }
}

/// The result of one frame (the fields of `fluxpy.FrameResult`).
#[pyclass(name = "_Frame", module = "fluxpy._fluxpy", frozen, get_all)]
pub struct PyFrameRow {
    /// 0-based index of the input frame.
    index: u64,
    /// FGM, bool (H, W).
    motion_mask: Py<PyArray2<bool>>,
    /// Object id per pixel, uint32 (H, W), 0 background.
    labels: Py<PyArray2<u32>>,
    /// FGR, uint32 (H, W).
    regions: Py<PyArray2<u32>>,
    /// The objects seen in the frame.
    objects: Vec<Py<PyObjectRow>>,
    /// The motion threshold T of the frame.
    threshold: f32,
    /// The detector's noise estimate (input units).
    noise_sigma: f32,
    /// With keep_history off, the trajectories, events and pruned ids that became final
    /// with this frame (`frames` empty); None when there are none.
    ended: Option<Py<PyFinished>>,
}

impl PyFrameRow {
    fn new(py: Python<'_>, f: OwnedFrameOutput) -> PyResult<Py<Self>> {
        let objects: PyResult<Vec<_>> = f.objects.iter().map(|o| PyObjectRow::new(py, o)).collect();
        let ended = if f.ended == TrackingSummary::default() {
            None
        } else {
            Some(PyFinished::new(py, Vec::new(), f.ended)?)
        };
        Py::new(
            py,
            PyFrameRow {
                index: f.index,
                motion_mask: f.motion.into_pyarray(py).unbind(),
                labels: f.ids.into_pyarray(py).unbind(),
                regions: f.regions.into_pyarray(py).unbind(),
                objects: objects?,
                threshold: f.motion_stats.threshold,
                noise_sigma: f.motion_stats.noise_sigma,
                ended,
            },
        )
    }
}

/// The observations of one kept trajectory.
#[pyclass(name = "_Trajectory", module = "fluxpy._fluxpy", frozen, get_all)]
pub struct PyTrajectoryRow {
    /// The trajectory's id.
    id: u64,
    /// 0-based frame of each observation.
    frames: Vec<u64>,
    /// The object seen in each of those frames.
    objects: Vec<Py<PyObjectRow>>,
}

/// A tracking event.
#[pyclass(name = "_Event", module = "fluxpy._fluxpy", frozen, get_all)]
pub struct PyEventRow {
    /// 0-based frame.
    frame: u64,
    /// "appearance", "disappearance", "merge", "split", "stop" or "start".
    kind: String,
    /// The ids involved.
    ids: Vec<u64>,
}

/// What `_Tracker.finish` returns.
#[pyclass(name = "_Finished", module = "fluxpy._fluxpy", frozen, get_all)]
pub struct PyFinished {
    /// The frames still in flight at the end of the stream.
    frames: Vec<Py<PyFrameRow>>,
    /// The trajectories kept by the segment filter.
    trajectories: Vec<Py<PyTrajectoryRow>>,
    /// The events, in frame order.
    events: Vec<Py<PyEventRow>>,
    /// Ids dropped by the segment filter.
    pruned: Vec<u64>,
}

impl PyFinished {
    fn new(
        py: Python<'_>,
        frames: Vec<OwnedFrameOutput>,
        s: TrackingSummary,
    ) -> PyResult<Py<Self>> {
        let frames: PyResult<Vec<_>> = frames.into_iter().map(|f| PyFrameRow::new(py, f)).collect();
        let mut trajectories = Vec::with_capacity(s.trajectories.len());
        for t in &s.trajectories {
            let objects: PyResult<Vec<_>> = t
                .observations
                .iter()
                .map(|o| PyObjectRow::new(py, &o.object))
                .collect();
            trajectories.push(Py::new(
                py,
                PyTrajectoryRow {
                    id: t.id,
                    frames: t.observations.iter().map(|o| o.frame).collect(),
                    objects: objects?,
                },
            )?);
        }
        let events: PyResult<Vec<_>> = s
            .events
            .iter()
            .map(|e| {
                Py::new(
                    py,
                    PyEventRow {
                        frame: e.frame,
                        kind: e.kind.as_str().to_string(),
                        ids: e.ids.clone(),
                    },
                )
            })
            .collect();
        Py::new(
            py,
            PyFinished {
                frames: frames?,
                trajectories,
                events: events?,
                pruned: s.pruned,
            },
        )
    }
}

/// The whole pipeline, streaming; `fluxpy.Tracker` wraps it.
#[pyclass(name = "_Tracker", module = "fluxpy")]
pub struct PyTracker {
    inner: Pipeline,
}

impl PyTracker {
    fn build(cfg: PipelineConfig, keep_history: bool) -> PyResult<Self> {
        Ok(PyTracker {
            inner: Pipeline::new(cfg)
                .map_err(from_core)?
                .with_keep_history(keep_history),
        })
    }

    /// With a homography (RGB to IR) and a region of interest (bool, C-contiguous),
    /// checked by `python/fluxpy/tracking.py`.
    fn with_inputs(
        mut self,
        homography: Option<[[f64; 3]; 3]>,
        roi: Option<PyReadonlyArray2<'_, bool>>,
    ) -> PyResult<Self> {
        if let Some(m) = homography {
            let mut cfg = self.inner.config().clone();
            cfg.homography = Some(crate::register::homography(m)?);
            let keep = self.inner.keeps_history();
            self = PyTracker::build(cfg, keep)?;
        }
        if let Some(r) = roi {
            self.inner.set_roi(Some(r.as_array())).map_err(from_core)?;
        }
        Ok(self)
    }
}

#[pymethods]
impl PyTracker {
    /// `fps`: the frame rate of the stream; the settings, given for 30 fps, are scaled to
    /// it (`PipelineConfig::for_frame_rate`).
    #[new]
    #[pyo3(signature = (*, keep_history=true, fps=None, homography=None, roi=None, **config))]
    fn new(
        keep_history: bool,
        fps: Option<f64>,
        homography: Option<[[f64; 3]; 3]>,
        roi: Option<PyReadonlyArray2<'_, bool>>,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let cfg = config_from_kwargs(config)?;
        let cfg = match fps {
            None => cfg,
            Some(f) if f.is_finite() && f > 0.0 && f <= 1000.0 => cfg.for_frame_rate(f),
            Some(f) => {
                return Err(ConfigError::new_err(format!(
                    "fps must be a number of frames per second in (0, 1000], got {f}"
                )))
            }
        };
        PyTracker::build(cfg, keep_history)?.with_inputs(homography, roi)
    }

    /// A tracker configured by a TOML file (tables [flux], [motion], [segment.edges],
    /// [segment.contour], [segment.split], [segment.stage], [track]; top-level preset,
    /// object_scale and homography).
    #[staticmethod]
    #[pyo3(signature = (path, *, keep_history=true, homography=None, roi=None))]
    fn from_toml(
        path: std::path::PathBuf,
        keep_history: bool,
        homography: Option<[[f64; 3]; 3]>,
        roi: Option<PyReadonlyArray2<'_, bool>>,
    ) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            FormatError::new_err(format!(
                "cannot read the config file {}: {e}",
                path.display()
            ))
        })?;
        let cfg = PipelineConfig::from_toml_str(&text).map_err(|e| {
            ConfigError::new_err(format!(
                "{}: {}",
                path.display(),
                e.to_string().trim_start_matches("invalid configuration: ")
            ))
        })?;
        PyTracker::build(cfg, keep_history)?.with_inputs(homography, roi)
    }

    /// The object scale of the stream (None with "auto" before the first frame).
    #[getter]
    fn object_scale(&self) -> Option<f64> {
        self.inner.object_scale()
    }

    /// The homography (RGB to IR) the colour frames are warped by, if any.
    #[getter]
    fn homography(&self) -> Option<[[f64; 3]; 3]> {
        self.inner.config().homography.map(|h| h.matrix())
    }

    /// The region of interest, if any.
    #[getter]
    fn roi<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<bool>>> {
        self.inner.roi().map(|r| r.to_owned().into_pyarray(py))
    }

    /// Whether the whole history is kept until finish (False: bounded, for endless streams).
    #[getter]
    fn keep_history(&self) -> bool {
        self.inner.keeps_history()
    }

    /// With keep_history off: frames after its end by which a trajectory is handed out.
    #[getter]
    fn history_horizon(&self) -> u64 {
        self.inner.tracker().history_horizon()
    }

    /// What the tracker holds now: (open tracks, ended tracks waiting, observations, masks,
    /// events, graph nodes).
    fn retained(&self) -> (usize, usize, usize, usize, usize, usize) {
        let r = self.inner.tracker().retained();
        (
            r.open_tracks,
            r.ended_tracks,
            r.observations,
            r.masks,
            r.events,
            r.graph_nodes,
        )
    }

    /// The configuration, nested by stage (the TOML form).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config::to_python(py, &config::serialize(self.inner.config())?)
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

    /// One frame in; `None` or the `_Frame` of frame `frames_in - 1 - latency` out.
    #[pyo3(signature = (ir, rgb=None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        ir: &Bound<'py, PyAny>,
        rgb: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Py<PyFrameRow>>> {
        let inputs = Inputs::extract(ir, rgb)?;
        let Some((ir_v, rgb_v)) = inputs.views() else {
            return Err(ShapeError::new_err("ir must be 2-D and rgb 3-D"));
        };
        let inner = &mut self.inner;
        let out = py.allow_threads(|| {
            threads::run(|| inner.update(ir_v, rgb_v).map(|o| o.map(|f| f.to_owned())))
        });
        match out {
            Err(e) => Err(from_core(e)),
            Ok(None) => Ok(None),
            Ok(Some(f)) => Ok(Some(PyFrameRow::new(py, f)?)),
        }
    }

    /// Ends the stream: the frames still in flight, the trajectories and the events.
    fn finish(&mut self, py: Python<'_>) -> PyResult<Py<PyFinished>> {
        let inner = &mut self.inner;
        let (frames, summary) = py
            .allow_threads(|| threads::run(|| inner.finish()))
            .map_err(from_core)?;
        PyFinished::new(py, frames, summary)
    }

    /// Starts a new stream.
    fn reset(&mut self) {
        self.inner.reset();
    }
}
