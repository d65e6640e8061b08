//! Dotted-path overrides written into a TOML document: a point's assignments, a sweep's
//! `[set]`.

use super::axis::Point;
use super::error::SweepError;

/// Sets the value at a dotted `path` (table keys, or decimal indices into arrays) of `value`.
///
/// Every intermediate segment must exist; the last may be new inside an existing table (the
/// schema check that follows rejects unknown keys). Replacing an existing value with one of a
/// different TOML type is an error, except integer ↔ float.
pub fn set_dotted(value: &mut toml::Value, path: &str, new: toml::Value) -> Result<(), SweepError> {
    let segments: Vec<&str> = path.split('.').collect();
    if path.is_empty() || segments.iter().any(|s| s.is_empty()) {
        return Err(SweepError::new(format!("{path:?}"), "empty path segment"));
    }
    let mut cur = value;
    for (depth, seg) in segments.iter().enumerate() {
        let here = segments[..=depth].join(".");
        let last = depth + 1 == segments.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    if let Some(old) = t.get(*seg) {
                        check_same_type(&here, old, &new)?;
                    }
                    t.insert((*seg).to_string(), new);
                    return Ok(());
                }
                t.get_mut(*seg)
                    .ok_or_else(|| SweepError::new(&here, "unknown key"))?
            }
            toml::Value::Array(a) => {
                let i: usize = seg
                    .parse()
                    .map_err(|_| SweepError::new(&here, "expected an array index"))?;
                let len = a.len();
                let slot = a.get_mut(i).ok_or_else(|| {
                    SweepError::new(&here, format!("index {i} out of range (len {len})"))
                })?;
                if last {
                    check_same_type(&here, slot, &new)?;
                    *slot = new;
                    return Ok(());
                }
                slot
            }
            other => {
                return Err(SweepError::new(
                    &here,
                    format!("cannot index into a {}", other.type_str()),
                ));
            }
        };
    }
    unreachable!("the loop returns at the last segment")
}

fn check_same_type(path: &str, old: &toml::Value, new: &toml::Value) -> Result<(), SweepError> {
    let numeric = |v: &toml::Value| matches!(v, toml::Value::Integer(_) | toml::Value::Float(_));
    if old.type_str() != new.type_str() && !(numeric(old) && numeric(new)) {
        return Err(SweepError::new(
            path,
            format!("expected {}, got {}", old.type_str(), new.type_str()),
        ));
    }
    Ok(())
}

/// The base document with a point's values written in, shorter paths first.
pub fn point_document(base: &toml::Value, point: &Point) -> Result<toml::Value, SweepError> {
    let mut v = base.clone();
    let mut order: Vec<&(String, toml::Value)> = point.assignments.iter().collect();
    // Stable: paths of equal depth keep axis order.
    order.sort_by_key(|(p, _)| p.split('.').count());
    for (path, new) in order {
        set_dotted(&mut v, path, new.clone())?;
    }
    Ok(v)
}

/// The base with the `[set]` overrides written in, shorter paths first.
pub fn with_set(base: &toml::Table, set: &toml::Table) -> Result<toml::Value, SweepError> {
    let mut v = toml::Value::Table(base.clone());
    let mut order: Vec<(&String, &toml::Value)> = set.iter().collect();
    order.sort_by_key(|(p, _)| p.split('.').count());
    for (path, new) in order {
        set_dotted(&mut v, path, new.clone()).map_err(|e| SweepError {
            key: format!("set.{}", e.key),
            kind: e.kind,
        })?;
    }
    Ok(v)
}
