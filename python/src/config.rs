//! Configs as Python gives them: a path, a TOML string, a nested dict, or a loaded
//! `Config`.

use super::*;

/// A config's text and the name messages give it.
pub(crate) struct Source {
    /// The file (as given) or `<string>` / `<dict>`.
    pub name: String,
    pub text: String,
    /// The file's path, when the config is a file.
    pub path: Option<PathBuf>,
}

/// Whether a string is TOML text rather than a path: a path names an existing file;
/// otherwise text with `=`, `[` or a newline is TOML.
pub(crate) fn looks_like_toml(s: &str) -> bool {
    !Path::new(s).is_file() && (s.contains('=') || s.contains('\n') || s.trim_start().starts_with('['))
}

pub(crate) fn source_of(obj: &Bound<'_, PyAny>) -> PyResult<Source> {
    if let Ok(d) = obj.downcast::<PyDict>() {
        let table = dict_to_toml(d, "")?;
        let text = toml::to_string(&table).map_err(|e| bad(format!("<dict>: {e}")))?;
        return Ok(Source { name: "<dict>".into(), text, path: None });
    }
    if let Ok(s) = obj.downcast::<PyString>() {
        let s = &*s.to_cow()?;
        if looks_like_toml(s) {
            return Ok(Source { name: "<string>".into(), text: s.to_owned(), path: None });
        }
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        bad(format!(
            "a config must be a path, a TOML string or a dict, not {}",
            obj.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    let text = adapt::read_text(&path).map_err(|e| bad(e.to_string()))?;
    Ok(Source { name: path.display().to_string(), text, path: Some(path) })
}

/// How deep a dict config may nest (a config is a few tables deep; the limit keeps a
/// hostile or runaway structure from exhausting the stack).
pub(crate) const MAX_DEPTH: usize = 32;

/// The Python type of a value, for messages.
pub(crate) fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_default()
}

/// A dict config's value as TOML: bool, int, float, str, dict, list or tuple, and numpy
/// scalars and arrays as the Python values they hold. `stack` holds the containers
/// being converted (a container inside itself is refused), `key` names the value.
pub(crate) fn py_to_toml(v: &Bound<'_, PyAny>, key: &str, stack: &mut Vec<usize>) -> PyResult<toml::Value> {
    let int = |v: &Bound<'_, PyAny>| {
        v.extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| bad(format!("<dict>: {key} = {v}: an integer must be between {} and {}", i64::MIN, i64::MAX)))
    };
    if v.is_none() {
        return Err(bad(format!("<dict>: {key} is None: give a value, or leave the key out for its default")));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return int(v);
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.downcast::<PyString>() {
        return Ok(toml::Value::String(s.to_cow()?.into_owned()));
    }
    let d = v.downcast::<PyDict>().ok();
    let seq = v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>();
    if d.is_some() || seq {
        let id = v.as_ptr() as usize;
        if stack.contains(&id) {
            return Err(bad(format!("<dict>: {key}: the {} contains itself", type_name(v))));
        }
        if stack.len() >= MAX_DEPTH {
            return Err(bad(format!("<dict>: {key}: nested more than {MAX_DEPTH} levels deep")));
        }
        stack.push(id);
        let out = match d {
            Some(d) => dict_to_toml_in(d, key, stack).map(toml::Value::Table),
            None => {
                let mut out = Vec::new();
                for (i, x) in v.try_iter()?.enumerate() {
                    out.push(py_to_toml(&x?, &format!("{key}[{i}]"), stack)?);
                }
                Ok(toml::Value::Array(out))
            }
        };
        stack.pop();
        return out;
    }
    // numpy scalars and arrays: the value by its dtype's kind (0-d), or a list.
    if let Ok(dtype) = v.getattr("dtype") {
        let kind: String = dtype.getattr("kind").and_then(|k| k.extract()).unwrap_or_default();
        let ndim: usize = v.getattr("ndim").and_then(|n| n.extract()).unwrap_or(0);
        if ndim == 0 {
            match kind.as_str() {
                "b" => return Ok(toml::Value::Boolean(v.is_truthy()?)),
                "i" | "u" => return int(&v.call_method0("item")?),
                "f" => return Ok(toml::Value::Float(v.extract()?)),
                _ => {}
            }
        } else if matches!(kind.as_str(), "b" | "i" | "u" | "f") {
            return py_to_toml(&v.call_method0("tolist")?, key, stack);
        }
    }
    Err(bad(format!("<dict>: {key}: a {} is not a config value (bool, int, float, str, dict or list)", type_name(v))))
}

pub(crate) fn dict_to_toml(d: &Bound<'_, PyDict>, prefix: &str) -> PyResult<toml::Table> {
    dict_to_toml_in(d, prefix, &mut vec![d.as_ptr() as usize])
}

pub(crate) fn dict_to_toml_in(d: &Bound<'_, PyDict>, prefix: &str, stack: &mut Vec<usize>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let k: String = k.extract().map_err(|_| {
            let at = if prefix.is_empty() { String::new() } else { format!(" {prefix}:") };
            bad(format!("<dict>:{at} keys must be strings, not {}", type_name(&k)))
        })?;
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        t.insert(k, py_to_toml(&v, &key, stack)?);
    }
    Ok(t)
}

/// A loaded, checked config (INTERFACE.md "Config"): pass it to `simulate`, `synth`,
/// `estimate` or `read_trace` to skip parsing on every call.
#[pyclass(module = "hillfit", name = "Config", frozen)]
pub struct PyConfig {
    pub cfg: Config,
    #[pyo3(get)]
    pub source: String,
}

#[pymethods]
impl PyConfig {
    /// The whole config as TOML (every key, defaults included).
    fn to_toml(&self) -> PyResult<String> {
        self.cfg.to_toml().map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    fn __repr__(&self) -> String {
        format!("hillfit.Config({:?}, muscle={:?})", self.source, self.cfg.muscle.name)
    }
}

/// The `hillfit simulate` reading of a config: messages `SOURCE: <what>`.
pub(crate) fn parse_config(src: &Source) -> PyResult<Config> {
    hillfit_config::parse(&src.text).map_err(|e| bad(format!("{}: {e}", src.name)))
}

/// A config from anything accepted, without copying an already loaded one.
pub(crate) fn with_config<T>(obj: &Bound<'_, PyAny>, f: impl FnOnce(&Config, &str) -> PyResult<T>) -> PyResult<T> {
    if let Ok(c) = obj.downcast::<PyConfig>() {
        let c = c.get();
        return f(&c.cfg, &c.source);
    }
    let src = source_of(obj)?;
    let cfg = parse_config(&src)?;
    f(&cfg, &src.name)
}
