//! Readable names of swept config paths for the sweep figures: a short symbol for panel
//! titles (`γ`, `κ`, `graph`) and an axis title with its meaning (`γ (hallucination gain)`),
//! instead of raw paths such as `method.3.gamma + method.6.gamma`.

use sosh_study::Experiment;

/// What a swept path is called.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Name {
    /// Symbol or short name, for panel titles (`γ = 0.5`).
    pub(super) short: String,
    /// Axis title: the symbol with its meaning.
    pub(super) long: String,
    /// The method a `method.<i>.…` path belongs to.
    pub(super) owner: Option<String>,
}

/// Readable names of a method parameter (the key after `method.<i>.`).
fn method_param(key: &str) -> (&str, &str) {
    match key {
        "gamma" => ("γ", "γ (hallucination gain)"),
        "m" => ("M", "M (bound of the second-order term)"),
        "c" => ("c", "Huber threshold c"),
        "f" => ("F", "F (values trimmed per side)"),
        "window" => ("window", "fit window (steps)"),
        "horizon" => ("horizon", "hallucination horizon (steps)"),
        _ => (key, key),
    }
}

/// Readable names of a top-level or nested key of the experiment config.
fn config_key(parts: &[&str]) -> (String, String) {
    let pair = |s: &str, l: &str| (s.to_owned(), l.to_owned());
    match parts {
        ["detection", "kappa"] => pair("κ", "κ (threshold δ = r̄ + κσ)"),
        ["detection", "warmup"] => pair("warm-up", "detector warm-up (steps)"),
        ["attack"] => pair("attack", "attack"),
        ["attack", "vector", ..] => pair("attack vector", "attack vector, per coordinate"),
        ["attack", "start"] => pair("onset", "attack onset (step)"),
        ["attack", "scale"] => pair("attack scale", "attack noise scale"),
        ["attack", "agents"] => pair("attacked", "attacked agents"),
        ["graph"] => pair("graph", "graph"),
        ["graph", "n"] => pair("N", "agents N"),
        ["dt"] => pair("Δt", "step size Δt"),
        ["steps"] => pair("steps", "steps"),
        ["trials"] => pair("trials", "trials"),
        ["noise", rest @ ..] => {
            let key = rest.join(" ").replace('_', " ");
            (format!("noise {key}"), format!("noise {key}"))
        }
        _ => {
            // Unknown keys still read as words: the non-index parts, underscores as spaces.
            let words: Vec<String> = parts
                .iter()
                .filter(|p| p.parse::<usize>().is_err())
                .map(|p| p.replace('_', " "))
                .collect();
            let text = words.join(" ");
            (text.clone(), text)
        }
    }
}

/// The name of one dotted config path of a sweep over `exp`.
pub(super) fn path_name(path: &str, exp: &Experiment) -> Name {
    let parts: Vec<&str> = path.split('.').collect();
    if let ["method", index, key, ..] = parts.as_slice()
        && let Ok(i) = index.parse::<usize>()
    {
        let (short, long) = method_param(key);
        return Name {
            short: short.to_owned(),
            long: long.to_owned(),
            owner: exp.methods.get(i).map(|m| m.name()),
        };
    }
    let (short, long) = config_key(&parts);
    Name {
        short,
        long,
        owner: None,
    }
}

/// `a`, `a and b`, `a, b and c`.
fn listing(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The names of an axis that sets `paths` together: `(short, long, owners)`, where paths
/// naming the same parameter (`method.3.gamma`, `method.6.gamma`; `attack.vector.0`,
/// `attack.vector.1`) give it once and `owners` lists the methods it is set on.
pub(super) fn axis_names(paths: &[String], exp: &Experiment) -> (String, String, String) {
    let mut names: Vec<Name> = Vec::new();
    let mut owners: Vec<String> = Vec::new();
    for p in paths {
        let n = path_name(p, exp);
        if let Some(o) = &n.owner
            && !owners.contains(o)
        {
            owners.push(o.clone());
        }
        if !names.iter().any(|m| m.short == n.short && m.long == n.long) {
            names.push(n);
        }
    }
    let short: Vec<String> = names.iter().map(|n| n.short.clone()).collect();
    let long: Vec<String> = names.iter().map(|n| n.long.clone()).collect();
    (short.join(", "), listing(&long), listing(&owners))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_paths_read_as_words() {
        assert_eq!(config_key(&["detection", "kappa"]).0, "κ");
        assert_eq!(
            config_key(&["attack", "vector", "1"]).1,
            "attack vector, per coordinate"
        );
        assert_eq!(
            config_key(&["metrics", "steady_window", "0"]).1,
            "metrics steady window"
        );
        assert_eq!(method_param("gamma").0, "γ");
    }

    #[test]
    fn listings_join_with_and() {
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert_eq!(listing(&s(&["a"])), "a");
        assert_eq!(listing(&s(&["a", "b"])), "a and b");
        assert_eq!(listing(&s(&["a", "b", "c"])), "a, b and c");
    }
}
