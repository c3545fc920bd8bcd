//! Every TOML file hillfit reads (config, FIT.toml, SWEEP.toml, DESIGN.toml) goes through
//! [`parse`], so that its messages read the same everywhere and in plain words: the line
//! and column, the key, the value as written and the rule (`line 2, column 8:
//! solver.rtol = "fast": must be a number, not text`); a choice lists its valid values;
//! no Rust or serde wording (`invalid type`, `expected f64`, `struct Muscle`, `i128`,
//! `sequence`), and at most [`QUOTE`] characters of the input quoted.

use std::ops::Range;

use serde::de::DeserializeOwned;
use toml::de::{DeTable, DeValue};

/// The most characters of the input a message quotes.
pub const QUOTE: usize = 60;

/// A TOML text that does not parse as the schema asks: where (1-based line and column,
/// when the reader knows) and what, in plain words. The message starts with the line
/// and column; the caller adds the file's name.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct TomlError {
    /// Line and column of the fault, if the reader located it.
    pub at: Option<(usize, usize)>,
    /// The plain message ([`plain`]).
    pub message: String,
}

/// Parse `text` as `T`.
///
/// # Errors
///
/// A [`TomlError`]: TOML syntax, an unknown key, a wrong type or a refused value, in the
/// words of [`plain`].
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T, TomlError> {
    toml::from_str(text).map_err(|e| {
        let at = e.span().filter(|s| s.start <= text.len()).map(|s| line_col(text, s.start));
        TomlError { at, message: plain::<T>(text, &e) }
    })
}

/// `e`, an error of parsing `text` as `T`, in plain words.
pub fn plain<T: DeserializeOwned>(text: &str, e: &toml::de::Error) -> String {
    let span = e.span().filter(|s| s.start <= text.len() && s.end <= text.len());
    let raw = e.message().trim();
    let Some(span) = span else { return words(raw) };
    let (line, col) = line_col(text, span.start);
    let key = key_at(text, &span);
    let value = quote(text.get(span.clone()).unwrap_or(""));
    let choices = || choices_at::<T>(text, &span);
    let what = explain(raw, key.as_deref(), &value, choices);
    format!("line {line}, column {col}: {what}")
}

/// 1-based line and column (in characters) of byte `at`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..floor(text, at)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

fn floor(text: &str, mut at: usize) -> usize {
    at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// The input as quoted in a message: one line, at most [`QUOTE`] characters.
fn quote(s: &str) -> String {
    let first = s.trim().lines().next().unwrap_or("").trim();
    let mut out: String = first.chars().take(QUOTE).collect();
    if out.len() < first.len() || s.trim().lines().count() > 1 {
        out.push('…');
    }
    out
}

/// The dotted key (`solver.rtol`, `trial[2].data`) whose key or value holds `span`.
fn key_at(text: &str, span: &Range<usize>) -> Option<String> {
    let doc = DeTable::parse(text).ok()?;
    let mut path = Vec::new();
    walk_table(doc.get_ref(), span.start, &mut path);
    (!path.is_empty()).then(|| path.join(".").replace(".[", "["))
}

/// Find the key or value at byte `at` below `t`, pushing its path. Tables are searched
/// whole: the span of a `[section]` covers only its header.
fn walk_table(t: &DeTable<'_>, at: usize, path: &mut Vec<String>) -> bool {
    for (k, v) in t.iter() {
        path.push(k.get_ref().to_string());
        if k.span().contains(&at) || walk_value(v, at, path) {
            return true;
        }
        path.pop();
    }
    false
}

fn walk_value(v: &toml::Spanned<DeValue<'_>>, at: usize, path: &mut Vec<String>) -> bool {
    match v.get_ref() {
        DeValue::Table(t) => walk_table(t, at, path) || v.span().contains(&at),
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                path.push(format!("[{i}]"));
                if walk_value(item, at, path) {
                    return true;
                }
                path.pop();
            }
            v.span().contains(&at)
        }
        _ => v.span().contains(&at),
    }
}

/// The valid values of the choice at `span`: the file parsed again with a word no
/// choice is, which makes serde list them.
fn choices_at<T: DeserializeOwned>(text: &str, span: &Range<usize>) -> Option<String> {
    let probe = format!("{}\"?\"{}", &text[..span.start], &text[span.end..]);
    let e = toml::from_str::<T>(&probe).err()?;
    let rest = e.message().trim().strip_prefix("unknown variant `?`, expected ")?;
    Some(list(rest))
}

/// serde's `` `a` or `b` `` and ``one of `a`, `b`, `c` `` as `"a" or "b"`, `"a", "b" or "c"`.
fn list(serde: &str) -> String {
    let items: Vec<String> = serde.split('`').skip(1).step_by(2).map(|s| format!("\"{s}\"")).collect();
    match items.as_slice() {
        [] => words(serde),
        [one] => one.clone(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

/// The keys a table takes, for an unknown key: `a, b, c`.
fn keys(serde: &str) -> String {
    let items: Vec<&str> = serde.split('`').skip(1).step_by(2).collect();
    items.join(", ")
}

/// One message in plain words: `key = value: rule`.
fn explain(raw: &str, key: Option<&str>, value: &str, choices: impl Fn() -> Option<String>) -> String {
    let k = key.unwrap_or("this value");
    let section = |k: &str| match k.rsplit_once('.') {
        Some((s, _)) => format!("[{s}]"),
        None => "the top level".to_string(),
    };
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    if let Some(rest) = raw.strip_prefix("unknown variant `") {
        let (given, expected) = rest.split_once("`, expected ").unwrap_or((rest, ""));
        return format!("{k} = \"{given}\": must be {}", list(expected));
    }
    if let Some(rest) = raw.strip_prefix("unknown field `") {
        let (given, expected) = rest.split_once("`, expected ").unwrap_or((rest.trim_end_matches('`'), ""));
        let given = given.trim_end_matches("`, there are no fields");
        let place = key.map_or("the top level".to_string(), section);
        let known = keys(expected);
        return if known.is_empty() {
            format!("unknown key {given:?} in {place}: it takes no keys")
        } else {
            format!("unknown key {given:?} in {place}: the keys there are {known}")
        };
    }
    if let Some(rest) = raw.strip_prefix("missing field `") {
        let field = rest.trim_end_matches('`');
        return match key {
            Some(k) => format!("{k} needs the key {field:?}"),
            None => format!("the key {field:?} is missing"),
        };
    }
    if raw.starts_with("duplicate key") {
        // The file does not parse, so the key is the text at the error.
        return match key {
            Some(k) => format!("{k} is given twice; give each key once"),
            None => format!("the key {value:?} is given twice in its table; give each key once"),
        };
    }
    if let Some(k) = key.filter(|_| value.starts_with("[[")) {
        let name = k.split('[').next().unwrap_or(k);
        return format!("[[{name}]] makes a list of tables; [{name}] is one table: write [{name}]");
    }
    if raw == "wanted string or table" || raw.contains("did not match any variant") {
        return match choices() {
            Some(c) => format!("{k} = {value}: must be {c} (in quotes)"),
            None => format!("{k} = {value}: not one of the values this key takes"),
        };
    }
    if raw.contains("max recursion depth") || raw.contains("recursion limit") {
        return format!("values nested too deeply (lists or inline tables inside each other) at {value}");
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = raw.strip_prefix(prefix) {
            let (given, expected) = rest.split_once(", expected ").unwrap_or((rest, ""));
            let given = given_as(given);
            let expected = expected_as(expected);
            return if expected.contains("table") && key.is_some_and(|k| !k.contains('.')) {
                format!("[{k}] must be a table of keys ({}), not {given}", last(k))
            } else {
                format!("{k} = {value}: must be {expected}, not {given}")
            };
        }
    }
    if let Some(rest) = raw.strip_prefix("invalid length ") {
        let (n, expected) = rest.split_once(", expected ").unwrap_or((rest, ""));
        return format!("{k} has {n} values; it must have {}", words(expected));
    }
    // A message of hillfit's own (it names its key) or of the TOML syntax.
    let msg = words(raw);
    match key {
        Some(k) if !msg.contains(k) && !msg.contains(&last(k)) => format!("{k}: {msg}"),
        _ if key.is_none() && !value.is_empty() => format!("{msg} (at {value})"),
        _ => msg,
    }
}

/// What serde says was given, as a user would say it.
fn given_as(serde: &str) -> String {
    let kind = serde.split([' ', '`']).next().unwrap_or("");
    match kind {
        "string" => "text".into(),
        "integer" => "a whole number".into(),
        "floating" => "a number with a decimal point".into(),
        "boolean" => "true or false".into(),
        "sequence" => "a list".into(),
        "map" => "a table".into(),
        "unit" | "option" => "empty".into(),
        _ => words(serde),
    }
}

/// What serde says was expected, as a rule.
fn expected_as(serde: &str) -> String {
    let s = serde.trim();
    match s {
        "f64" | "f32" | "a float" => "a number".into(),
        "u8" | "u16" | "u32" | "u64" | "u128" | "usize" => "a whole number >= 0".into(),
        "i8" | "i16" | "i32" | "i64" | "i128" | "isize" => "a whole number".into(),
        "a string" | "a borrowed string" | "string" | "a character" => "text in quotes".into(),
        "a boolean" => "true or false".into(),
        "a sequence" => "a list [ … ]".into(),
        "a map" => "a table".into(),
        _ if s.starts_with("struct ") => "a table".into(),
        _ if s.starts_with("tuple") => "a list [ … ]".into(),
        _ => words(s),
    }
}

/// Rust and serde words replaced by plain ones in any message.
pub fn words(msg: &str) -> String {
    let mut s = msg.replace('`', "\"");
    for (from, to) in [
        (" as i128", ""),
        (" as u128", ""),
        ("expected a sequence", "expected a list"),
        ("a sequence", "a list"),
        ("expected f64", "expected a number"),
        ("expected u32", "expected a whole number"),
        ("expected u64", "expected a whole number"),
        ("expected usize", "expected a whole number"),
        ("invalid type: ", ""),
        ("invalid value: ", ""),
    ] {
        s = s.replace(from, to);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Solver {
        rtol: Option<f64>,
        method: Option<Method>,
        count: Option<u32>,
        names: Option<Vec<String>>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(rename_all = "lowercase")]
    enum Method {
        Radau5,
        Rodas5p,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct File {
        solver: Option<Solver>,
        name: Option<String>,
    }

    fn msg(text: &str) -> String {
        parse::<File>(text).unwrap_err().message
    }

    #[test]
    fn the_error_carries_the_line_and_column_its_message_starts_with() {
        let e = parse::<File>("[solver]\nrtol = \"fast\"").unwrap_err();
        assert_eq!(e.at, Some((2, 8)));
        assert!(e.message.starts_with("line 2, column 8: "), "{e}");
    }

    #[test]
    fn messages_name_line_key_value_and_rule_in_plain_words() {
        for (text, want) in [
            ("[solver]\nrtol = \"fast\"", "line 2, column 8: solver.rtol = \"fast\": must be a number, not text"),
            ("[solver]\nmethod = \"euler\"", "solver.method = \"euler\": must be \"radau5\" or \"rodas5p\""),
            ("[solver]\nmethod = 3", "solver.method = 3: must be \"radau5\" or \"rodas5p\" (in quotes)"),
            (
                "[solver]\ncount = 1.5",
                "solver.count = 1.5: must be a whole number >= 0, not a number with a decimal point",
            ),
            ("[solver]\nnames = \"a\"", "solver.names = \"a\": must be a list [ … ], not text"),
            ("[solver]\nnames = [1]", "solver.names[0] = 1: must be text in quotes, not a whole number"),
            ("solver = 3", "[solver] must be a table of keys (solver), not a whole number"),
            (
                "[solver]\nrtoll = 1.0",
                "unknown key \"rtoll\" in [solver]: the keys there are rtol, method, count, names",
            ),
            ("name = 3", "name = 3: must be text in quotes, not a whole number"),
            ("[solver]\nrtol = 1.0\nrtol = 2.0", "is given twice"),
        ] {
            let m = msg(text);
            assert!(m.contains(want), "{text:?}: {m}");
            for word in ["invalid type", "expected", "f64", "u32", "struct", "sequence", "`"] {
                assert!(!m.contains(word), "{text:?}: {word:?} in {m}");
            }
        }
    }

    #[test]
    fn long_or_deep_input_is_quoted_short() {
        let deep = format!("name = {}", "[".repeat(200));
        let m = msg(&deep);
        assert!(m.starts_with("line 1, column"), "{m}");
        assert!(m.chars().count() < 200, "{m}");
        let long = format!("[solver]\nrtol = \"{}\"", "x".repeat(500));
        let m = msg(&long);
        assert!(m.contains("solver.rtol") && m.chars().count() < 200, "{m}");
    }
}
