//! pyo3 bindings of `fluxcore`: conversion, error mapping, GIL release. No algorithms here.

mod convert;
mod errors;
mod flux;
mod folder;
mod register;
mod segment;
mod synth;
mod threads;
mod track;

use pyo3::prelude::*;

/// Python keyword dicts to the stages' configs and back, through serde: a config's fields,
/// names and defaults are the ones its Rust type declares, nowhere else.
pub(crate) mod config {
    use pyo3::prelude::*;
    use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
    use serde::de::DeserializeOwned;
    use serde::Serialize;
    use toml::{Table, Value};

    use crate::errors::ConfigError;

    /// A Python value as a serde value: bool, int, float, str, and dicts, lists and tuples
    /// of those; numpy scalars by their value. `path` names the value in errors. (TOML's
    /// values, not JSON's: they hold NaN, which the configs' checks then reject by name.)
    pub fn to_value(v: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
        if v.is_instance_of::<PyBool>() {
            return Ok(Value::Boolean(v.extract()?));
        }
        if v.is_instance_of::<PyInt>() {
            if let Ok(i) = v.extract::<i64>() {
                return Ok(Value::Integer(i));
            }
        }
        if v.is_instance_of::<PyFloat>() {
            return Ok(Value::Float(v.extract()?));
        }
        if v.is_instance_of::<PyString>() {
            return Ok(Value::String(v.extract()?));
        }
        if let Ok(d) = v.downcast::<PyDict>() {
            return Ok(Value::Table(dict_to_table(d, path)?));
        }
        if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
            let items: PyResult<Vec<Value>> = v
                .try_iter()?
                .enumerate()
                .map(|(i, item)| to_value(&item?, &format!("{path}[{i}]")))
                .collect();
            return Ok(Value::Array(items?));
        }
        // numpy scalars: np.bool_ extracts as bool, integers through __index__, floats
        // through __float__.
        if let Ok(b) = v.extract::<bool>() {
            return Ok(Value::Boolean(b));
        }
        if let Ok(i) = v.extract::<i64>() {
            return Ok(Value::Integer(i));
        }
        if let Ok(f) = v.extract::<f64>() {
            return Ok(Value::Float(f));
        }
        Err(ConfigError::new_err(format!(
            "option {path:?} must be a bool, number, string or dict, got {}",
            v.get_type().name()?
        )))
    }

    /// A dict of options as a table, leaving out those set to None (their default).
    /// `path` prefixes the names in errors ("" at the top).
    pub fn dict_to_table(d: &Bound<'_, PyDict>, path: &str) -> PyResult<Table> {
        let mut out = Table::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                ConfigError::new_err(format!("option names must be strings, got {k}"))
            })?;
            if v.is_none() {
                continue;
            }
            let name = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            let value = to_value(&v, &name)?;
            out.insert(key, value);
        }
        Ok(out)
    }

    /// A JSON value as Python; a float that is an f32 value shows by its shortest f32 form
    /// (0.15, not 0.15000000596046448).
    pub fn to_python<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
        use serde_json::Value as J;
        Ok(match v {
            J::Null => py.None().into_bound(py),
            J::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
            J::Number(n) => {
                if let Some(i) = n.as_i64() {
                    i.into_pyobject(py)?.into_any()
                } else if let Some(u) = n.as_u64() {
                    u.into_pyobject(py)?.into_any()
                } else {
                    let f = n.as_f64().unwrap_or(f64::NAN);
                    let g = f as f32;
                    let shown = if f64::from(g) == f {
                        g.to_string().parse().unwrap_or(f)
                    } else {
                        f
                    };
                    PyFloat::new(py, shown).into_any()
                }
            }
            J::String(s) => PyString::new(py, s).into_any(),
            J::Array(a) => {
                let items: PyResult<Vec<_>> = a.iter().map(|x| to_python(py, x)).collect();
                PyList::new(py, items?)?.into_any()
            }
            J::Object(o) => {
                let d = PyDict::new(py);
                for (k, item) in o {
                    d.set_item(k, to_python(py, item)?)?;
                }
                d.into_any()
            }
        })
    }

    /// A config as JSON, its fields in declaration order (JSON's map keeps the order; a
    /// TOML table sorts its keys).
    pub fn serialize<T: Serialize>(cfg: &T) -> PyResult<serde_json::Value> {
        serde_json::to_value(cfg).map_err(|e| ConfigError::new_err(e.to_string()))
    }

    /// A config deserialized from `table`, missing fields at their defaults. On an error,
    /// the option to blame is found by trying each alone, and named by `name` (given its
    /// path of keys) in the ConfigError.
    pub fn deserialize<T: DeserializeOwned>(
        table: Table,
        name: impl Fn(&[String]) -> String,
    ) -> PyResult<T> {
        let value = Value::Table(table);
        let err = match value.clone().try_into::<T>() {
            Ok(cfg) => return Ok(cfg),
            Err(e) => e.message().to_string(),
        };
        // serde names unknown keys but not the key of a value of the wrong type.
        let mut leaves = Vec::new();
        collect_leaves(&value, &mut Vec::new(), &mut leaves);
        let culprit = leaves
            .into_iter()
            .find(|(path, leaf)| single(path, leaf.clone()).try_into::<T>().is_err());
        let msg = match culprit {
            Some((path, leaf)) => {
                let key = name(&path);
                match err.strip_prefix("unknown variant ") {
                    // The form of fluxcore's own errors for unknown names.
                    Some(rest) => {
                        let choices = rest
                            .split_once("expected ")
                            .map(|(_, c)| c.trim_start_matches("one of "))
                            .unwrap_or(rest)
                            .replace('`', "")
                            .replace(" or ", ", ");
                        format!("unknown {key} {leaf}; use one of: {choices}")
                    }
                    None => format!("{key} = {leaf}: {err}"),
                }
            }
            None => err,
        };
        Err(ConfigError::new_err(msg))
    }

    /// Like [`deserialize`], missing fields at the values of `base`.
    pub fn deserialize_over<T: Serialize + DeserializeOwned>(
        base: &T,
        table: Table,
        name: impl Fn(&[String]) -> String,
    ) -> PyResult<T> {
        let mut merged = Table::try_from(base).map_err(|e| ConfigError::new_err(e.to_string()))?;
        merge(&mut merged, table);
        deserialize(merged, name)
    }

    fn merge(base: &mut Table, over: Table) {
        for (k, v) in over {
            match (base.get_mut(&k), v) {
                (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
                (_, v) => {
                    base.insert(k, v);
                }
            }
        }
    }

    /// The preset named by `v` (a string), for the `preset` keyword.
    pub fn preset(v: &Bound<'_, PyAny>) -> PyResult<fluxcore::Preset> {
        let name: String = v.extract().map_err(|_| {
            ConfigError::new_err(format!(
                "preset must be one of {}, got {v}",
                fluxcore::Preset::NAMES.join(", ")
            ))
        })?;
        name.parse()
            .map_err(|e: fluxcore::Error| ConfigError::new_err(e.to_string()))
    }

    /// Every non-table value under `v`, with its path of keys (an empty table counts as a
    /// value, so that a section given as `{}` is checked too).
    fn collect_leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, Value)>) {
        match v {
            Value::Table(t) if !t.is_empty() => {
                for (k, item) in t {
                    path.push(k.clone());
                    collect_leaves(item, path, out);
                    path.pop();
                }
            }
            _ if !path.is_empty() => out.push((path.clone(), v.clone())),
            _ => {}
        }
    }

    /// `leaf` nested in tables along `path`.
    fn single(path: &[String], leaf: Value) -> Value {
        path.iter().rev().fold(leaf, |acc, k| {
            let mut t = Table::new();
            t.insert(k.clone(), acc);
            Value::Table(t)
        })
    }
}

/// The compiled part of the `fluxpy` package.
#[pymodule]
fn _fluxpy(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<flux::PyFluxTensor>()?;
    m.add_class::<flux::PyFluxFrame>()?;
    m.add_function(wrap_pyfunction!(flux::flux_video, m)?)?;
    m.add_class::<segment::PySegmenter>()?;
    m.add_function(wrap_pyfunction!(segment::edge_indicators, m)?)?;
    m.add_function(wrap_pyfunction!(segment::signed_distance, m)?)?;
    m.add_function(wrap_pyfunction!(segment::levelset_step, m)?)?;
    m.add_function(wrap_pyfunction!(segment::shape_split, m)?)?;
    m.add_class::<track::PyTracker>()?;
    m.add_class::<track::PyObjectRow>()?;
    m.add_class::<track::PyFrameRow>()?;
    m.add_class::<track::PyEventRow>()?;
    m.add_class::<track::PyTrajectoryRow>()?;
    m.add_class::<track::PyFinished>()?;
    m.add_function(wrap_pyfunction!(folder::track_folder, m)?)?;
    m.add_function(wrap_pyfunction!(folder::list_images, m)?)?;
    m.add_function(wrap_pyfunction!(register::estimate_homography, m)?)?;
    m.add_function(wrap_pyfunction!(register::read_homography, m)?)?;
    m.add_function(wrap_pyfunction!(register::warp_rgb, m)?)?;
    m.add_function(wrap_pyfunction!(synth::synth_scene, m)?)?;
    m.add_function(wrap_pyfunction!(synth::synth_scene_names, m)?)?;
    m.add_function(wrap_pyfunction!(threads::set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(threads::get_num_threads, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
