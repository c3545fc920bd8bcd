//! Results to Python: numpy arrays, dicts from serde values, columns from records;
//! and arguments from Python: columns of numbers or flags, matrices.

use super::*;

pub(crate) fn arr<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

pub(crate) fn opt_f64(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

/// Plain Python from JSON (fit.json's groups).
pub(crate) fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => py.None().into_bound(py),
        J::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        J::Number(n) => match n.as_i64() {
            Some(i) if !n.is_f64() => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        J::String(s) => PyString::new(py, s).into_any(),
        J::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_to_py(py, x)?)?;
            }
            l.into_any()
        }
        J::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// An output struct as a dict, from its serde value (the one description the CLI's JSON
/// files are written from): every field, in order. Fields named in `columnar` (lists of
/// records) become dicts of columns: numpy arrays (`int64` where every value is an
/// integer, `float64` with NaN for `null` where they are numbers), lists otherwise.
pub(crate) fn json_dict<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
    columnar: &[&str],
) -> PyResult<Bound<'py, PyDict>> {
    let v = serde_json::to_value(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let serde_json::Value::Object(o) = v else {
        return Err(PyRuntimeError::new_err("an output is not a JSON object"));
    };
    let d = PyDict::new(py);
    for (k, x) in &o {
        match x {
            serde_json::Value::Array(rows) if columnar.contains(&k.as_str()) => {
                d.set_item(k, records_to_columns(py, rows)?)?
            }
            _ => d.set_item(k, json_to_py(py, x)?)?,
        }
    }
    Ok(d)
}

/// A list of JSON records as a dict of columns (the keys of the first record, in order).
pub(crate) fn records_to_columns<'py>(py: Python<'py>, rows: &[serde_json::Value]) -> PyResult<Bound<'py, PyDict>> {
    use serde_json::Value as J;
    let d = PyDict::new(py);
    let Some(J::Object(first)) = rows.first() else { return Ok(d) };
    for k in first.keys() {
        let cells: Vec<&J> = rows.iter().map(|r| r.get(k).unwrap_or(&J::Null)).collect();
        let ints: Option<Vec<i64>> = cells.iter().map(|c| c.as_i64().filter(|_| !c.is_f64())).collect();
        let numbers = cells.iter().all(|c| c.is_number() || c.is_null());
        if let Some(ints) = ints {
            d.set_item(k, ints.into_pyarray(py))?;
        } else if numbers {
            d.set_item(k, arr(py, cells.iter().map(|c| c.as_f64().unwrap_or(f64::NAN)).collect()))?;
        } else {
            let l = PyList::empty(py);
            for c in cells {
                l.append(json_to_py(py, c)?)?;
            }
            d.set_item(k, l)?;
        }
    }
    Ok(d)
}

pub(crate) use opt_f64 as nan_if_none;

/// A column of numbers: a 1-D numpy array of any numeric dtype (float64 without a copy
/// of Python objects) or a sequence of numbers; `what` names the argument in messages.
pub(crate) fn vec_f64(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<f64>>() {
        return Ok(a.as_array().to_vec());
    }
    if let Ok(ndim) = obj.getattr("ndim").and_then(|n| n.extract::<usize>()) {
        let shape = obj.getattr("shape").map(|s| s.to_string()).unwrap_or_default();
        if ndim != 1 {
            return Err(bad(format!(
                "{what} must be 1-D (one value per sample), not an array of {ndim} dimensions (shape {shape})"
            )));
        }
        let dtype = obj.getattr("dtype").map(|d| d.to_string()).unwrap_or_default();
        let as_float = obj.call_method1("astype", ("float64",));
        return match as_float.as_ref().map(|a| a.extract::<PyReadonlyArray1<f64>>()) {
            Ok(Ok(a)) => Ok(a.as_array().to_vec()),
            _ => Err(bad(format!("{what} must hold numbers, not values of dtype {dtype}"))),
        };
    }
    if obj.is_instance_of::<PyString>() {
        return Err(bad(format!("{what} must be a sequence of numbers, not a str")));
    }
    obj.extract::<Vec<f64>>()
        .map_err(|_| bad(format!("{what} must be a 1-D sequence of numbers, not a {}", type_name(obj))))
}

pub(crate) fn vec_bool(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<bool>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<bool>>() {
        return Ok(a.as_array().to_vec());
    }
    let v: Vec<f64> = vec_f64(obj, what)?;
    Ok(v.into_iter().map(|x| x != 0.0).collect())
}

pub(crate) fn matrix<'py>(py: Python<'py>, m: &[Vec<f64>]) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray2::from_vec2(py, m).map_err(|e| PyRuntimeError::new_err(e.to_string()))?.into_any())
}
