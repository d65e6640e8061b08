//! Checking `[attack]` into an [`AttackKind`] and a random attacked set: each kind's
//! required keys, and every key a kind does not use refused.

use super::*;

/// `[attack.random]`: the model of a random attacked set, checked against `attack.agents`.
pub(super) fn random_attackers(
    spec: &AttackSpec,
    n: usize,
) -> Result<Option<RandomAttackers>, ConfigError> {
    match &spec.random {
        None => {
            if spec.agents.is_empty() {
                return Err(ConfigError::new(
                    "attack.agents",
                    "required (a non-empty list) unless [attack.random] is given",
                ));
            }
            Ok(None)
        }
        Some(r) => {
            if !spec.agents.is_empty() {
                return Err(ConfigError::new(
                    "attack.random",
                    "give either attack.agents or [attack.random], not both",
                ));
            }
            if r.count == 0 || r.count >= n {
                return Err(ConfigError::new(
                    "attack.random.count",
                    format!("must be in 1..={}, got {}", n - 1, r.count),
                ));
            }
            Ok(Some(match r.model {
                RandomModelSpec::Total => RandomAttackers::Total(r.count),
                RandomModelSpec::Local => RandomAttackers::Local(r.count),
            }))
        }
    }
}

/// `attack.vector` of kind `kind`: required, `dim` finite entries.
fn required_vector(spec: &AttackSpec, dim: usize, kind: &str) -> Result<Vec<f64>, ConfigError> {
    let v = spec.vector.clone().ok_or_else(|| {
        ConfigError::new("attack.vector", format!("required for kind \"{kind}\""))
    })?;
    if v.len() != dim || v.iter().any(|x| !x.is_finite()) {
        return Err(ConfigError::new(
            "attack.vector",
            format!("needs {dim} finite entries, got {v:?}"),
        ));
    }
    Ok(v)
}

/// The error for `attack.<key>` given (`present`) to a kind that does not use it.
fn unused_key(key: &str, present: bool, kind: &str) -> Result<(), ConfigError> {
    if present {
        Err(ConfigError::new(
            format!("attack.{key}"),
            format!("not used by kind \"{kind}\""),
        ))
    } else {
        Ok(())
    }
}

/// What the spoofed broadcasts carry, from `attack.kind` and the keys it uses (each other
/// key refused).
pub(super) fn attack_kind(
    spec: &AttackSpec,
    n: usize,
    dim: usize,
) -> Result<AttackKind, ConfigError> {
    let name = spec.kind.as_str();
    if spec.kind != AttackKindSpec::Stealthy {
        unused_key("rho", spec.rho.is_some(), name)?;
        unused_key("assumed_kappa", spec.assumed_kappa.is_some(), name)?;
    }
    if spec.kind != AttackKindSpec::Coordinated {
        unused_key("path", spec.path.is_some(), name)?;
    }
    if spec.kind != AttackKindSpec::Dos {
        unused_key("receivers", spec.receivers.is_some(), name)?;
    }
    Ok(match spec.kind {
        AttackKindSpec::Dos => dos_kind(spec, n)?,
        AttackKindSpec::Stealthy => stealthy_kind(spec, dim)?,
        AttackKindSpec::Coordinated => coordinated_kind(spec, dim)?,
        k @ (AttackKindSpec::Bias | AttackKindSpec::Ramp | AttackKindSpec::TwoFaced) => {
            let name = k.as_str();
            unused_key("scale", spec.scale.is_some(), name)?;
            unused_key("window", spec.window.is_some(), name)?;
            let vector = required_vector(spec, dim, name)?;
            match k {
                AttackKindSpec::Bias => AttackKind::Bias { vector },
                AttackKindSpec::Ramp => AttackKind::Ramp { vector },
                _ => AttackKind::TwoFaced { vector },
            }
        }
        AttackKindSpec::Noise => {
            unused_key("vector", spec.vector.is_some(), "noise")?;
            unused_key("window", spec.window.is_some(), "noise")?;
            let scale = spec
                .scale
                .ok_or_else(|| ConfigError::new("attack.scale", "required for kind \"noise\""))?;
            if !(scale.is_finite() && scale > 0.0) {
                return Err(ConfigError::new(
                    "attack.scale",
                    format!("must be finite and > 0, got {scale}"),
                ));
            }
            AttackKind::Noise { scale }
        }
        AttackKindSpec::Replay => replay_kind(spec)?,
        AttackKindSpec::Frozen => {
            unused_key("vector", spec.vector.is_some(), "frozen")?;
            unused_key("scale", spec.scale.is_some(), "frozen")?;
            unused_key("window", spec.window.is_some(), "frozen")?;
            AttackKind::Frozen
        }
    })
}

/// Kind `dos`: the receivers silenced (all when not listed).
fn dos_kind(spec: &AttackSpec, n: usize) -> Result<AttackKind, ConfigError> {
    let name = spec.kind.as_str();
    unused_key("vector", spec.vector.is_some(), name)?;
    unused_key("scale", spec.scale.is_some(), name)?;
    unused_key("window", spec.window.is_some(), name)?;
    if spec.start == 0 {
        return Err(ConfigError::new(
            "attack.start",
            "must be >= 1 for kind \"dos\" (every link delivers step 0)",
        ));
    }
    let receivers = match &spec.receivers {
        None => None,
        Some(r) => {
            if let Some(&a) = r.iter().find(|&&a| a >= n) {
                return Err(ConfigError::new(
                    "attack.receivers",
                    format!(
                        "agent {a} out of range for {n} agents (allowed 0..={})",
                        n - 1
                    ),
                ));
            }
            let mut r = r.clone();
            r.sort_unstable();
            r.dedup();
            Some(r)
        }
    };
    Ok(AttackKind::Dos { receivers })
}

/// Kind `stealthy`: the drift direction (normalised), ρ and the assumed κ.
fn stealthy_kind(spec: &AttackSpec, dim: usize) -> Result<AttackKind, ConfigError> {
    let name = spec.kind.as_str();
    unused_key("scale", spec.scale.is_some(), name)?;
    unused_key("window", spec.window.is_some(), name)?;
    let u = required_vector(spec, dim, name)?;
    let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(ConfigError::new(
            "attack.vector",
            "the drift direction must be a non-zero vector",
        ));
    }
    let rho = spec
        .rho
        .ok_or_else(|| ConfigError::new("attack.rho", "required for kind \"stealthy\" (ρ > 0)"))?;
    let u: Vec<f64> = u.iter().map(|x| x / norm).collect();
    let attack = StealthyAttack::new(rho, &u).map_err(|e| ConfigError::detect("attack", e))?;
    if let Some(k) = spec.assumed_kappa
        && !(k.is_finite() && k >= 0.0)
    {
        return Err(ConfigError::new(
            "attack.assumed_kappa",
            format!("must be finite and >= 0, got {k}"),
        ));
    }
    Ok(AttackKind::Stealthy {
        attack,
        assumed_kappa: spec.assumed_kappa,
    })
}

/// Kind `coordinated`: the waypoints of the offset path.
fn coordinated_kind(spec: &AttackSpec, dim: usize) -> Result<AttackKind, ConfigError> {
    let name = spec.kind.as_str();
    unused_key("vector", spec.vector.is_some(), name)?;
    unused_key("scale", spec.scale.is_some(), name)?;
    unused_key("window", spec.window.is_some(), name)?;
    let rows = spec.path.as_ref().ok_or_else(|| {
        ConfigError::new(
            "attack.path",
            "required for kind \"coordinated\" ([[steps after start, offset...], ...])",
        )
    })?;
    let mut path = Vec::with_capacity(rows.len());
    for (r, row) in rows.iter().enumerate() {
        let ok = row.len() == dim + 1 && row.iter().all(|x| x.is_finite());
        let after = path
            .last()
            .is_none_or(|(t, _): &(f64, Vec<f64>)| row[0] > *t);
        if !ok || !after || (r == 0 && row[0] != 0.0) || row[0] < 0.0 {
            return Err(ConfigError::new(
                format!("attack.path[{r}]"),
                format!(
                    "needs [step, {dim} offsets], finite, steps strictly increasing from 0, got {row:?}"
                ),
            ));
        }
        path.push((row[0], row[1..].to_vec()));
    }
    if path.is_empty() {
        return Err(ConfigError::new(
            "attack.path",
            "needs at least one waypoint",
        ));
    }
    Ok(AttackKind::Coordinated { path })
}

/// Kind `replay`: the replayed window, before the attack starts.
fn replay_kind(spec: &AttackSpec) -> Result<AttackKind, ConfigError> {
    unused_key("vector", spec.vector.is_some(), "replay")?;
    unused_key("scale", spec.scale.is_some(), "replay")?;
    let [from, to] = spec.window.ok_or_else(|| {
        ConfigError::new("attack.window", "required for kind \"replay\" ([from, to])")
    })?;
    if from > to || to >= spec.start {
        return Err(ConfigError::new(
            "attack.window",
            format!(
                "needs from <= to < attack.start = {}, got [{from}, {to}]",
                spec.start
            ),
        ));
    }
    Ok(AttackKind::Replay { from, to })
}
