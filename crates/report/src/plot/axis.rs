//! Axes: ranges, tick positions and their labels (nice linear steps, decades on log axes).

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::Bounds;

/// How far the drawn range goes past a bound that the axis reaches, as a fraction of its
/// span: points on the bound stay off the axis line. Nothing is ticked out there.
pub(crate) const BOUND_MARGIN: f64 = 0.03;

/// A linear `f64` axis whose ticks we choose ourselves (category positions, nice steps,
/// decades in log space). Plotters' `with_key_points` wrapper cannot be used: it drops the
/// value formatter the mesh insists on.
pub(crate) struct TickedAxis {
    pub(crate) inner: RangedCoordf64,
    pub(crate) major: Vec<f64>,
    pub(crate) minor: Vec<f64>,
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// One axis: range and labelled ticks (labels may hold `\n` for several lines).
#[derive(Debug, Clone, Default)]
pub(crate) struct AxisSpec {
    pub(crate) range: (f64, f64),
    pub(crate) ticks: Vec<(f64, String)>,
    pub(crate) minor: Vec<f64>,
}

impl AxisSpec {
    /// Nice linear ticks over `range` padded by `pad`.
    pub(crate) fn linear(range: (f64, f64), pad: f64, target: usize) -> Self {
        let range = padded(range, pad);
        let ticks = nice_ticks(range.0, range.1, target);
        let step = tick_step(&ticks);
        Self {
            range,
            ticks: ticks.iter().map(|&v| (v, format_linear(v, step))).collect(),
            minor: Vec::new(),
        }
    }

    /// Decade ticks over log10 values `(lo, hi)` (the chart works in exponent space).
    pub(crate) fn log(range: (f64, f64)) -> Self {
        let (lo, hi) = log_decades([range.0, range.1]).unwrap_or((0, 1));
        let (major, minor) = log_ticks(lo, hi);
        let plain = lo >= -3 && hi <= 4;
        Self {
            range: (f64::from(lo), f64::from(hi)),
            ticks: major.iter().map(|&e| (e, format_log(e, plain))).collect(),
            minor,
        }
    }

    /// Linear ticks for values of extent `ext` that cannot leave `bounds`: a range both ends
    /// of the bounds when they are finite (a fraction shows 0 to 1), else the padded extent
    /// cut at the bounds. A constant (or almost constant) series gets a span of its own
    /// size (0 to 1 at zero) instead of a ±1e-9 axis, and no data a unit range at the lower
    /// bound. Ticks lie within the bounds; the drawn range passes a bound the data reach by
    /// [`BOUND_MARGIN`] only.
    pub(crate) fn bounded(ext: Option<(f64, f64)>, bounds: Bounds, target: usize) -> Self {
        let (lo, hi) = if bounds.lo.is_finite() && bounds.hi.is_finite() {
            (bounds.lo, bounds.hi)
        } else {
            let (lo, hi) = match ext {
                None if bounds.lo.is_finite() => (bounds.lo, bounds.lo + 1.0),
                None if bounds.hi.is_finite() => (bounds.hi - 1.0, bounds.hi),
                None => (0.0, 1.0),
                Some((a, b)) if b - a <= 1e-9 * a.abs().max(b.abs()) => {
                    let c = 0.5 * (a + b);
                    if c.abs() < 1e-300 {
                        (0.0, 1.0)
                    } else {
                        (c - 0.1 * c.abs(), c + 0.1 * c.abs())
                    }
                }
                Some(e) => padded(e, 0.05),
            };
            (lo.max(bounds.lo), hi.min(bounds.hi))
        };
        let ticks = nice_ticks(lo, hi, target);
        let step = tick_step(&ticks);
        let margin = BOUND_MARGIN * (hi - lo);
        let range = (
            if lo <= bounds.lo { lo - margin } else { lo },
            if hi >= bounds.hi { hi + margin } else { hi },
        );
        Self {
            range,
            ticks: ticks.iter().map(|&v| (v, format_linear(v, step))).collect(),
            minor: Vec::new(),
        }
    }

    /// Categories at 0, 1, … named by `names`.
    pub(crate) fn categories(names: &[String]) -> Self {
        Self {
            range: (-0.5, names.len().max(1) as f64 - 0.5),
            ticks: names
                .iter()
                .enumerate()
                .map(|(i, n)| (i as f64, n.clone()))
                .collect(),
            minor: Vec::new(),
        }
    }

    /// The same ticks with the drawn range widened by `frac` of its span on each side.
    pub(crate) fn widened(mut self, frac: f64) -> Self {
        let pad = frac * (self.range.1 - self.range.0);
        self.range = (self.range.0 - pad, self.range.1 + pad);
        self
    }

    /// Most lines of any tick label.
    pub(crate) fn lines(&self) -> i32 {
        self.ticks
            .iter()
            .map(|(_, t)| i32::try_from(t.lines().count()).unwrap_or(1))
            .max()
            .unwrap_or(1)
    }
}

/// Whether finite `values` are all positive and span at least two decades (then they read
/// best on a log axis).
pub(crate) fn spans_decades(values: impl IntoIterator<Item = f64>) -> bool {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        if v <= 0.0 {
            return false;
        }
        lo = lo.min(v);
        hi = hi.max(v);
    }
    hi > 0.0 && hi / lo >= 100.0
}

/// `(min, max)` of the finite values, or `None` if there are none.
pub(crate) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `(lo, hi)` widened by `frac` of its span on each side; a degenerate range gets ±10 % of
/// its value (±1 at zero) so the axis is never empty.
pub(crate) fn padded((lo, hi): (f64, f64), frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - frac * span, hi + frac * span)
    } else {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - pad, hi + pad)
    }
}

/// Decade exponents `(lo, hi)`, `lo < hi`, with lo ≤ every finite value of `log10_values`
/// ≤ hi (the chart works in exponent space, so callers pass log10 of the data); `None` if
/// there is no finite value.
pub(crate) fn log_decades(log10_values: impl IntoIterator<Item = f64>) -> Option<(i32, i32)> {
    let (lo, hi) = extent(log10_values)?;
    // The slack absorbs rounding in log10 so that exact powers of ten do not gain a decade.
    let mut lo = (lo + 1e-9).floor() as i32;
    let mut hi = (hi - 1e-9).ceil() as i32;
    if hi <= lo {
        // Only when every value is the same power of ten: centre it in two decades.
        lo = lo.min(hi) - 1;
        hi = lo + 2;
    }
    Some((lo, hi))
}

/// Tick exponents for a log axis spanning decades `lo..hi`: `(major, minor)`. Short axes
/// (≤ 2 decades) also label 2× and 5×; long ones label only every k-th decade.
pub(crate) fn log_ticks(lo: i32, hi: i32) -> (Vec<f64>, Vec<f64>) {
    let decades = (hi - lo).max(1);
    let mut major = Vec::new();
    let mut minor = Vec::new();
    let every = (decades + 9) / 10; // at most ~10 decade labels
    for e in lo..=hi {
        if (e - lo) % every == 0 {
            major.push(f64::from(e));
        } else {
            minor.push(f64::from(e));
        }
        if e == hi {
            break;
        }
        for m in 2..=9 {
            let t = f64::from(e) + f64::from(m).log10();
            if decades <= 2 && (m == 2 || m == 5) {
                major.push(t);
            } else if decades <= 6 {
                minor.push(t);
            }
        }
    }
    (major, minor)
}

/// About `target` evenly spaced "nice" ticks (steps of 1, 2, 2.5 or 5 × 10^k) inside
/// `[lo, hi]`.
pub(crate) fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return vec![lo];
    }
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * mag);
    // Integer multiples of the step avoid accumulating rounding error (0.30000000000000004).
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            if v.abs() < step * 1e-9 { 0.0 } else { v }
        })
        .collect()
}

/// Spacing of evenly spaced ticks (1 if there is only one).
pub(crate) fn tick_step(ticks: &[f64]) -> f64 {
    match ticks {
        [a, b, ..] => b - a,
        _ => 1.0,
    }
}

/// Tick label for `v` on a linear axis with tick spacing `step`: just enough decimals to
/// tell neighbours apart, scientific notation for very large or very small magnitudes.
pub(crate) fn format_linear(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".to_owned();
    }
    let step = step.abs();
    if v.abs() >= 1e6 || step < 1e-4 {
        // Enough mantissa decimals to resolve the step at this tick's own exponent (1.5×10⁷
        // and 2×10⁷ must not both print as 2×10⁷), trailing zeros dropped.
        let exp10 = v.abs().log10().floor();
        let mstep = step / 10f64.powf(exp10);
        let mut digits = (-mstep.log10().floor()).max(0.0) as usize;
        let scaled = mstep * 10f64.powi(digits as i32);
        if (scaled - scaled.round()).abs() > 1e-6 {
            digits += 1;
        }
        let digits = digits.min(6);
        let s = format!("{v:.digits$e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        let mantissa = if mantissa.contains('.') {
            mantissa.trim_end_matches('0').trim_end_matches('.')
        } else {
            mantissa
        };
        return match exp.parse::<i32>() {
            Ok(0) | Err(_) => mantissa.to_owned(),
            Ok(n) => format!("{mantissa}×10{}", superscript(n)),
        };
    }
    let mut decimals = (-step.log10().floor()).max(0.0) as usize;
    // A step such as 0.25 needs one more decimal than its magnitude suggests.
    let scaled = step * 10f64.powi(decimals as i32);
    if (scaled - scaled.round()).abs() > 1e-6 {
        decimals += 1;
    }
    format!("{v:.decimals$}")
}

/// Tick label on a log axis for exponent `e` (the tick is at 10^e): a plain number when
/// `plain` (axes within 10⁻³…10⁴, chosen per axis so labels stay uniform), otherwise
/// `m×10ⁿ` with superscript exponents.
pub(crate) fn format_log(e: f64, plain: bool) -> String {
    let n = (e + 1e-9).floor();
    let m = 10f64.powf(e - n).round();
    let n = n as i32;
    if plain {
        let decimals = usize::try_from(-n).unwrap_or(0);
        return format!("{:.decimals$}", m * 10f64.powi(n));
    }
    let power = format!("10{}", superscript(n));
    if m == 1.0 {
        power
    } else {
        format!("{m}×{power}")
    }
}

/// `n` in Unicode superscript digits (DejaVu Sans has all of them).
pub(crate) fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}
