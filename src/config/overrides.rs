//! `--set section.key=value` overrides: the key catalogue and the typing of a value by the
//! key's default (MODEL.md §13).

use toml::{Table, Value};

use super::{Config, ConfigError};

/// Every section and key with its default value (optional arrays get a one-element
/// template), used to check and type `--set` overrides.
pub(super) fn key_catalog() -> Table {
    let mut c = Config::default();
    c.scenario.wn_positions = Some(vec![[0.0, 0.0]]);
    c.scenario.uav_start = Some(vec![[0.0, 0.0]]);
    c.scenario.wn_battery0_j = Some(vec![0.0]);
    Table::try_from(&c).expect("the default Config serializes to a TOML table")
}

fn key_list(t: &Table) -> String {
    t.keys().map(String::as_str).collect::<Vec<_>>().join(", ")
}

/// Applies one `section.key=value` override to `table`; returns `section.key`.
pub(super) fn apply_override(
    table: &mut Table,
    catalog: &Table,
    arg: &str,
    origin: &str,
) -> Result<String, ConfigError> {
    let err = |message: String| ConfigError::Override {
        arg: arg.to_string(),
        message,
    };
    let (path, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected section.key=value (no `=`)".to_string()))?;
    let (path, raw) = (path.trim(), raw.trim());
    let (section, key) = path.split_once('.').ok_or_else(|| {
        err(format!(
            "expected section.key=value, `{path}` has no section"
        ))
    })?;
    let section_catalog = catalog
        .get(section)
        .and_then(Value::as_table)
        .ok_or_else(|| {
            err(format!(
                "unknown section [{section}]; valid sections: {}",
                key_list(catalog)
            ))
        })?;
    let default = section_catalog.get(key).ok_or_else(|| {
        err(format!(
            "unknown key {section}.{key}; valid keys of [{section}]: {}",
            key_list(section_catalog)
        ))
    })?;
    if default.is_integer() {
        if let Some(v) = integer_literal(raw) {
            if !(0..=i64::MAX as i128).contains(&v) {
                return Err(err(format!(
                    "{section}.{key} = {raw} is out of range: it must be an integer in 0..={}",
                    i64::MAX
                )));
            }
        }
    }
    let value = override_value(raw, default);
    match table
        .entry(section.to_string())
        .or_insert_with(|| Value::Table(Table::new()))
    {
        Value::Table(t) => {
            t.insert(key.to_string(), value);
        }
        other => {
            return Err(ConfigError::Key {
                origin: origin.to_string(),
                location: None,
                key: section.to_string(),
                message: format!("expected a table, found {}", other.type_str()),
            })
        }
    }
    Ok(format!("{section}.{key}"))
}

/// The value of a decimal integer literal (sign and `_` separators allowed) of any size.
fn integer_literal(raw: &str) -> Option<i128> {
    let digits: String = raw.chars().filter(|&c| c != '_').collect();
    let unsigned = digits.strip_prefix(['+', '-']).unwrap_or(&digits);
    if unsigned.is_empty() || !unsigned.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    // Longer than any i128: keep the sign, saturate the size.
    Some(
        digits
            .parse::<i128>()
            .unwrap_or(match digits.starts_with('-') {
                true => i128::MIN,
                false => i128::MAX,
            }),
    )
}

/// The override value typed by the target key: parsed as a TOML value, else taken as a
/// string (so enum keys take bare words and a wrong type is reported against the key);
/// integers become floats where the default is a float.
fn override_value(raw: &str, default: &Value) -> Value {
    match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut t) if t.len() == 1 => match t.remove("v") {
            Some(v) => coerce(v, default),
            None => Value::String(raw.to_string()),
        },
        _ => Value::String(raw.to_string()),
    }
}

fn coerce(value: Value, template: &Value) -> Value {
    match (value, template) {
        (Value::Integer(i), Value::Float(_)) => Value::Float(i as f64),
        (Value::Array(a), Value::Array(t)) if !t.is_empty() => {
            Value::Array(a.into_iter().map(|x| coerce(x, &t[0])).collect())
        }
        (v, _) => v,
    }
}
