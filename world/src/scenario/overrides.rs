//! `--set KEY=VALUE` overrides: each edits one key of the scenario's TOML text
//! (with `toml_edit`, so the rest of the file and its line numbers stay as
//! they were) before the text is parsed and validated.

use toml_edit::{DocumentMut, Item, Table, Value};

use super::model::{line_column, ScenarioError, DEFAULT_VALVE_NAME};

/// A `KEY=VALUE` override of one scenario key, e.g. `uav.energy_per_m_carrying=20`.
///
/// `KEY` is `<vehicle name>.<key>` for a vehicle's key, `obstacle.<name>.<key>`
/// for an obstacle's, `valve.<key>` for the only valve's (a single `[valve]`
/// table, or a file with one `[[valve]]`), `valve.<name>.<key>` for the valve
/// called `<name>`, or `<table>.<key>` / `<key>` for the other top-level tables
/// (`bounds.max`, `origin.lat_deg`, `name`).
/// `VALUE` is a TOML value (`20`, `[1.0, 2.0, 0.0]`, `"text"`); a bare word is a string.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub key: String,
    pub value: String,
}

impl std::str::FromStr for Override {
    type Err = ScenarioError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() => {
                Ok(Override { key: k.trim().to_string(), value: v.trim().to_string() })
            }
            _ => Err(ScenarioError::Override {
                key: s.to_string(),
                message: "expected KEY=VALUE, e.g. uav.energy_per_m_carrying=20".into(),
            }),
        }
    }
}

const VEHICLE_KEYS: &[&str] = &[
    "name", "kind", "start", "radius", "max_speed", "max_accel", "energy_per_m",
    "energy_per_m_carrying", "deck_height", "mass", "perch_cost", "release_cost", "grip_cost",
    "turn_cost", "perch_duration", "release_duration", "grip_duration", "turn_duration",
    "battery_energy", "sensing_range_m",
];
/// An obstacle's keys, for `--set obstacle.<name>.<key>=VALUE`.
const OBSTACLE_KEYS: &[&str] = &["name", "shape", "min", "max", "from", "to", "radius", "hidden"];
/// A valve's keys, for `--set valve.<key>=VALUE` and `--set valve.<name>.<key>=VALUE`.
const VALVE_KEYS: &[&str] = &["name", "handle", "grip_point", "ugv_goal"];
/// The other top-level tables and their keys.
const TABLE_KEYS: &[(&str, &[&str])] = &[("bounds", &["min", "max"]), ("origin", &["lat_deg", "lon_deg", "alt_m"])];

/// Applies `--set` overrides to the TOML text, keeping the rest of it (and its
/// line numbers) as it was.
pub(super) fn apply_overrides(text: &str, file: &str, overrides: &[Override]) -> Result<String, ScenarioError> {
    let mut doc: DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| {
        let (line, column) = line_column(text, e.span().map_or(0, |s| s.start));
        ScenarioError::Invalid { file: file.to_string(), line, column, message: e.message().trim().to_string() }
    })?;
    for o in overrides {
        let bad = |message: String| ScenarioError::Override { key: o.key.clone(), message };
        let value: Value = match format!("v = {}", o.value).parse::<DocumentMut>() {
            Ok(d) => d.get("v").and_then(|i| i.as_value()).cloned().ok_or_else(|| bad("bad value".into()))?,
            Err(_) => Value::from(o.value.as_str()),
        };
        let (head, key) = match o.key.split_once('.') {
            Some((h, k)) => (Some(h), k),
            None => (None, o.key.as_str()),
        };
        match head {
            None if key == "name" => {
                doc["name"] = Item::Value(value);
            }
            None => return Err(bad(format!("unknown key; use <vehicle>.<key> or one of {}", known_keys()))),
            Some("valve") => set_valve_key(&mut doc, key, value).map_err(bad)?,
            Some(table) if TABLE_KEYS.iter().any(|(t, _)| *t == table) => {
                let keys = TABLE_KEYS.iter().find(|(t, _)| *t == table).map(|(_, k)| *k).unwrap_or(&[]);
                if !keys.contains(&key) {
                    return Err(bad(format!("`{table}` has no key `{key}` (keys: {})", keys.join(", "))));
                }
                if doc.get(table).is_none() {
                    doc[table] = toml_edit::table();
                }
                doc[table][key] = Item::Value(value);
            }
            Some("obstacle") => {
                let Some((name, field)) = key.rsplit_once('.') else {
                    return Err(bad(format!("expected obstacle.<name>.<key> (keys: {})", OBSTACLE_KEYS.join(", "))));
                };
                if !OBSTACLE_KEYS.contains(&field) {
                    return Err(bad(format!("an obstacle has no key `{field}` (keys: {})", OBSTACLE_KEYS.join(", "))));
                }
                let tables = doc.get_mut("obstacle").and_then(|i| i.as_array_of_tables_mut());
                let found = tables.and_then(|ts| ts.iter_mut().find(|t| t.get("name").and_then(|n| n.as_str()) == Some(name)));
                let Some(t) = found else { return Err(bad(format!("no obstacle is called `{name}`"))) };
                t[field] = Item::Value(value);
            }
            Some(vehicle) => {
                if !VEHICLE_KEYS.contains(&key) {
                    return Err(bad(format!("a vehicle has no key `{key}` (keys: {})", VEHICLE_KEYS.join(", "))));
                }
                let tables = doc.get_mut("vehicle").and_then(|i| i.as_array_of_tables_mut());
                let Some(tables) = tables else { return Err(bad("the scenario has no [[vehicle]]".into())) };
                let Some(t) = tables.iter_mut().find(|t| t.get("name").and_then(|n| n.as_str()) == Some(vehicle)) else {
                    return Err(bad(format!("no vehicle or table is called `{vehicle}`; {}", known_keys())));
                };
                t[key] = Item::Value(value);
            }
        }
    }
    Ok(doc.to_string())
}

/// `valve.<key>` (the only valve) or `valve.<name>.<key>` (the valve called `<name>`).
/// A file without any valve gets a `[valve]` table, which validation then completes or refuses.
fn set_valve_key(doc: &mut DocumentMut, key: &str, value: Value) -> Result<(), String> {
    let (name, field) = match key.split_once('.') {
        Some((n, f)) => (Some(n), f),
        None => (None, key),
    };
    let keys = VALVE_KEYS.join(", ");
    if !VALVE_KEYS.contains(&field) {
        return Err(format!("a valve has no key `{field}` (keys: {keys}; or valve.<name>.<key>)"));
    }
    let names = valve_names(doc);
    let listed = if names.is_empty() { "none".to_string() } else { names.join(", ") };
    if name.is_none() && doc.get("valve").is_none() {
        doc["valve"] = toml_edit::table();
    }
    let table: Option<&mut Table> = match (name, doc.get_mut("valve")) {
        (None, Some(Item::Table(t))) => Some(t),
        (None, Some(Item::ArrayOfTables(ts))) if ts.len() == 1 => ts.get_mut(0),
        (None, Some(_)) => {
            return Err(format!("the scenario has {} valves ({listed}): use valve.<name>.<key> (keys: {keys})", names.len()));
        }
        (Some(n), Some(Item::Table(t))) if table_valve_name(t) == Some(n) => Some(t),
        (Some(n), Some(Item::ArrayOfTables(ts))) => ts.iter_mut().find(|t| t.get("name").and_then(|v| v.as_str()) == Some(n)),
        (Some(_), _) | (None, None) => None,
    };
    let Some(table) = table else {
        return Err(format!("no valve is called `{}` (valves: {listed}; keys: {keys})", name.unwrap_or_default()));
    };
    table[field] = Item::Value(value);
    Ok(())
}

/// A single `[valve]` table's name: its `name`, or the default.
fn table_valve_name(t: &Table) -> Option<&str> {
    match t.get("name") {
        None => Some(DEFAULT_VALVE_NAME),
        Some(n) => n.as_str(),
    }
}

/// The valves' names as the document gives them (for error messages).
fn valve_names(doc: &DocumentMut) -> Vec<String> {
    match doc.get("valve") {
        Some(Item::Table(t)) => vec![table_valve_name(t).unwrap_or("?").to_string()],
        Some(Item::ArrayOfTables(ts)) => ts.iter().map(|t| t.get("name").and_then(|n| n.as_str()).unwrap_or("?").to_string()).collect(),
        _ => Vec::new(),
    }
}

fn known_keys() -> String {
    let tables: Vec<String> = TABLE_KEYS.iter().map(|(t, k)| format!("{t}.{{{}}}", k.join(","))).collect();
    format!(
        "tables: name, {}, valve.{{{v}}}, valve.<name>.{{{v}}}, obstacle.<name>.{{{}}}",
        tables.join(", "),
        OBSTACLE_KEYS.join(","),
        v = VALVE_KEYS.join(",")
    )
}
