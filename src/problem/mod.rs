//! Problem files: the schema ([`schema`]), reading with field paths, and the
//! physical validation that runs before any model is built. A problem that
//! passes [`load`] has every value the models rely on checked (positive
//! lengths, uncrossed bounds, sizes that match), so the models can assume it.

pub mod schema;
pub mod uncertainty;

pub use schema::*;

use crate::num::show;
use std::fmt;
use std::path::Path;

/// One rejected field: its JSON path and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldError {
    pub path: String,
    pub reason: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = if self.path.is_empty() || self.path == "." {
            "(top level)"
        } else {
            &self.path
        };
        write!(f, "{path}: {}", self.reason)
    }
}

/// Why a problem file was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("{file}: {}", .errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Invalid {
        file: String,
        errors: Vec<FieldError>,
    },
}

impl ProblemError {
    pub fn errors(&self) -> &[FieldError] {
        match self {
            ProblemError::Io { .. } => &[],
            ProblemError::Invalid { errors, .. } => errors,
        }
    }
}

/// Reads the JSON text of a slewgear file: an optional UTF-8 byte-order
/// mark, one JSON object and nothing after it (serde alone would take a
/// struct from an array of its fields in order, and a `Deserializer`
/// stops at the end of the first value); errors carry the field path.
pub fn read_object<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, FieldError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(FieldError {
            path: String::new(),
            reason: "empty: the file holds one JSON object `{…}`".into(),
        });
    }
    if !text.trim_start().starts_with('{') {
        return Err(FieldError {
            path: String::new(),
            reason: "not a JSON object (the file holds one `{…}`)".into(),
        });
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        // serde_path_to_error writes `?` for a segment it could not name
        // (a file that ends inside a value): the path is the part before.
        let mut path = e.path().to_string();
        while let Some(p) = path.strip_suffix(".?").or(path.strip_suffix('?')) {
            path = p.to_string();
        }
        let reason = e.into_inner().to_string();
        let reason = match reason.starts_with("expected value") {
            true => one_kind_reason::<T>(text, &path).unwrap_or(reason),
            false => reason,
        };
        FieldError { path, reason }
    })?;
    de.end().map_err(|e| FieldError {
        path: String::new(),
        reason: format!("text after the object: {e}"),
    })?;
    Ok(value)
}

/// A section that names one kind by its only key (`"plant": {"one_beam":
/// …}`, a pair's `law`) but holds none or several: serde says only
/// "expected value" at the closing brace or the second key. The kinds
/// there are are asked of the schema itself, by reading the section again
/// with an unknown kind in that place — alone in a document pruned to its
/// path ([`pruned_to`]), so that an error elsewhere in the file (read
/// first: a section sorts before it) does not hide the answer.
fn one_kind_reason<T: serde::de::DeserializeOwned>(text: &str, path: &str) -> Option<String> {
    let root: serde_json::Value = serde_json::from_str(text).ok()?;
    let (mut root, path) = pruned_to(&root, path)?;
    let path = path.as_str();
    let at = value_at(&mut root, path)?;
    let keys: Vec<String> = at.as_object()?.keys().cloned().collect();
    if keys.len() == 1 {
        // serde_json's Value keeps one of a repeated key.
        return Some(format!("`{}` given twice: name one kind once", keys[0]));
    }
    // The kinds, from the schema's refusal of an unknown one; and whether
    // a kind without fields is written as a string here (`"dopri5"`).
    const PROBE: &str = "\u{1}";
    *at = serde_json::json!({ PROBE: null });
    // The error a document gives at the section or inside it (the pruned
    // document's missing fields are reported at its top, after the
    // section is read).
    let refusal = |root: &serde_json::Value| match serde_path_to_error::deserialize::<_, T>(root) {
        Err(e) if within(&e.path().to_string(), path) => {
            Some((e.path().to_string(), e.into_inner().to_string()))
        }
        _ => None,
    };
    let listed = refusal(&root)
        .filter(|(at, _)| at == path)
        .and_then(|(_, m)| m.split_once("expected ").map(|(_, k)| k.to_string()));
    let names = listed
        .as_deref()
        .unwrap_or("")
        .split('`')
        .skip(1)
        .step_by(2);
    let as_string = names.into_iter().find(|name| {
        let mut probe = root.clone();
        if let Some(at) = value_at(&mut probe, path) {
            *at = serde_json::Value::String(name.to_string());
        }
        refusal(&probe).is_none()
    });
    let kinds = listed
        .as_ref()
        .map(|k| format!(" ({k})"))
        .unwrap_or_default();
    let how = match as_string {
        Some(k) => {
            format!("as a string for a kind without fields (\"{k}\"), else as an object's only key")
        }
        None => "as the object's only key".to_string(),
    };
    Some(match keys.len() {
        0 => format!("empty: name one kind{kinds} {how}"),
        n => format!(
            "{n} kinds given ({}): name one kind{kinds} {how}",
            keys.join(", ")
        ),
    })
}

/// Whether an error's field path is `path` or inside it.
fn within(at: &str, path: &str) -> bool {
    at == path
        || at
            .strip_prefix(path)
            .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
}

/// The document cut down to the chain of fields that leads to `path`: at
/// each level only the key on the way, and an array only its element on
/// the way, moved to index 0 (so no other element is read first). Returns
/// the document and the path in it (indices 0).
fn pruned_to(root: &serde_json::Value, path: &str) -> Option<(serde_json::Value, String)> {
    use serde_json::Value;
    fn prune(v: &Value, steps: &[Step<'_>]) -> Option<Value> {
        let Some((step, rest)) = steps.split_first() else {
            return Some(v.clone());
        };
        match step {
            Step::Key(k) => {
                let inner = prune(v.get(*k)?, rest)?;
                let mut m = serde_json::Map::new();
                m.insert((*k).to_string(), inner);
                Some(Value::Object(m))
            }
            Step::Index(i) => Some(Value::Array(vec![prune(v.get(*i)?, rest)?])),
        }
    }
    enum Step<'a> {
        Key(&'a str),
        Index(usize),
    }
    let mut steps = Vec::new();
    let mut out = String::new();
    for seg in path.split('.').filter(|s| !s.is_empty()) {
        let mut parts = seg.split('[');
        let key = parts.next()?;
        if !key.is_empty() {
            steps.push(Step::Key(key));
            if !out.is_empty() {
                out.push('.');
            }
            out.push_str(key);
        }
        for ix in parts {
            steps.push(Step::Index(ix.strip_suffix(']')?.parse().ok()?));
            out.push_str("[0]");
        }
    }
    Some((prune(root, &steps)?, out))
}

/// The value at a field path as errors write it (`pairs[0].law`).
fn value_at<'a>(root: &'a mut serde_json::Value, path: &str) -> Option<&'a mut serde_json::Value> {
    let mut at = root;
    for seg in path.split('.').filter(|s| !s.is_empty()) {
        let mut parts = seg.split('[');
        let key = parts.next()?;
        if !key.is_empty() {
            at = at.get_mut(key)?;
        }
        for ix in parts {
            at = at.get_mut(ix.strip_suffix(']')?.parse::<usize>().ok()?)?;
        }
    }
    Some(at)
}

/// Every section of a file that the schema holds as an object is written
/// as one, its fields by name: serde's derived structs also take a JSON
/// array of the fields in order (`"simulation": ["dopri5", 0.01, 1e-6,
/// 50]` read as max_steps = 50), which no reader of the file can check.
/// Found by comparing the text's shape with the parsed value written back
/// (where that is an object, the text must hold one).
fn sections_by_name<T: serde::Serialize>(text: &str, parsed: &T) -> Result<(), FieldError> {
    fn walk(
        input: &serde_json::Value,
        canon: &serde_json::Value,
        path: &str,
    ) -> Result<(), FieldError> {
        use serde_json::Value;
        match (input, canon) {
            (Value::Array(_), Value::Object(_)) => Err(FieldError {
                path: path.to_string(),
                reason: "a section is an object with its fields by name, not an array".into(),
            }),
            (Value::Object(a), Value::Object(b)) => {
                for (k, v) in a {
                    if let Some(w) = b.get(k) {
                        let sub = if path.is_empty() {
                            k.clone()
                        } else {
                            format!("{path}.{k}")
                        };
                        walk(v, w, &sub)?;
                    }
                }
                Ok(())
            }
            (Value::Array(a), Value::Array(b)) => {
                for (i, (v, w)) in a.iter().zip(b).enumerate() {
                    walk(v, w, &format!("{path}[{i}]"))?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let (Ok(input), Ok(canon)) = (
        serde_json::from_str::<serde_json::Value>(text),
        serde_json::to_value(parsed),
    ) else {
        return Ok(());
    };
    walk(&input, &canon, "")
}

/// Reads and validates a problem file.
pub fn load(path: &Path) -> Result<ProblemSpec, ProblemError> {
    let file = path.display().to_string();
    let text = crate::fsutil::read_input_text(path).map_err(|source| ProblemError::Io {
        file: file.clone(),
        source,
    })?;
    parse(&text).map_err(|errors| ProblemError::Invalid { file, errors })
}

/// The format tag of a standalone design file (`design.json`).
pub const DESIGN_FORMAT: &str = "slewgear-design-1";
/// The format tag of a design run's `result.json`.
pub const RESULT_FORMAT: &str = "slewgear-result-1";

/// The slew's horizon and required time (s): from a millisecond to a
/// quarter of an hour.
pub const MIN_SLEW_TIME: f64 = 1e-3;
pub const MAX_SLEW_TIME: f64 = 900.0;

/// A cam pair's ratio (driven over driving) at least and at most.
pub const MIN_RATIO: f64 = 1e-3;
pub const MAX_RATIO: f64 = 1e3;

/// Multistart points at most.
pub const MAX_MULTISTART: usize = 1024;

/// Points of a ratio table at most. The gear checks and every slew walk the
/// table's spline, and their cost grows with it (1 000 points: ~19 s for a
/// `gear` run, 5 000: ~2 min), while a ratio law that a cam can follow is
/// smooth: a few hundred points describe any of them.
pub const MAX_TABLE_POINTS: usize = 1000;

/// A slew's step limit at most: ten million steps are tens of seconds of
/// one slew (a 3-mode one-beam slew takes ~0.5 µs a step), where a limit
/// of 10¹² on a stiff beam (E = 1e20 Pa) ran for days before it failed.
pub const MAX_STEPS: usize = 10_000_000;

/// The absolute tolerance at least (rad; rates ×10, integrals ×0.01).
pub const MIN_ATOL: f64 = 1e-15;

/// The stability margin a design may ask for at most (1/s).
pub const MAX_STABILITY_MARGIN: f64 = 1e3;

/// A positive objective weight at least and at most: far from the ends of
/// the floats, so that weighted metrics (and designs many orders better
/// than case 1) stay normal numbers.
pub const WEIGHT_RANGE: (f64, f64) = (1e-100, 1e100);

/// Strain gauges per link at most: each is an output, so a gain per motor
/// for the optimiser (and a difference column per gain), while output
/// feedback of N modes needs about N gauges (at most 12 modes).
pub const MAX_GAUGES: usize = 16;

/// Reads a design (laws and gains) from a design file — `design.json` as a
/// design run writes it, or a hand-written one without `format` — or from
/// a design run's `result.json` (its `design`). Errors name the file and
/// the field path. The design's fit to a problem is checked where it is
/// applied ([`crate::study::Study::apply_design`], `gear --design`).
pub fn load_design(path: &Path) -> Result<DesignFileSpec, ProblemError> {
    let file = path.display().to_string();
    let text = crate::fsutil::read_input_text(path).map_err(|source| ProblemError::Io {
        file: file.clone(),
        source,
    })?;
    let invalid = |path: String, reason: String| ProblemError::Invalid {
        file: file.clone(),
        errors: vec![FieldError { path, reason }],
    };
    // (read_input_text has taken off a byte-order mark.)
    let text = text.as_str();
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| invalid(String::new(), format!("not JSON: {e}")))?;
    if !value.is_object() {
        return Err(invalid(
            String::new(),
            "not a JSON object (the file holds one `{…}`)".into(),
        ));
    }
    let nested = match value.get("format").and_then(|f| f.as_str()) {
        Some(RESULT_FORMAT) => match value.get("design") {
            Some(d) => {
                if d.get("format").is_some_and(|f| !f.is_string()) {
                    return Err(invalid("design.format".into(), "must be a string".into()));
                }
                true
            }
            None => {
                return Err(invalid(
                    "design".into(),
                    "missing: a result.json carries its design here".into(),
                ))
            }
        },
        Some(DESIGN_FORMAT) | None => false,
        Some(other) => {
            return Err(invalid(
                "format".into(),
                format!("`{other}` is neither `{DESIGN_FORMAT}` nor `{RESULT_FORMAT}`"),
            ))
        }
    };
    if value.get("format").is_some_and(|f| !f.is_string()) {
        return Err(invalid("format".into(), "must be a string".into()));
    }
    // The typed read from the text itself (not from the parsed value, whose
    // objects keep only the last of duplicated keys): a duplicate is
    // refused, and errors carry the field path.
    #[derive(serde::Deserialize)]
    struct InResult {
        design: DesignFileSpec,
    }
    let typed = if nested {
        read_object::<InResult>(text).map(|r| r.design)
    } else {
        read_object::<DesignFileSpec>(text)
    };
    let design = typed.map_err(|e| invalid(e.path, e.reason))?;
    // The design's sections by name (a law's fields too), as in problems.
    let shape = match value.get("design").filter(|_| nested) {
        Some(d) => sections_by_name(&d.to_string(), &design).map_err(|mut e| {
            e.path = format!("design.{}", e.path);
            e
        }),
        None => sections_by_name(text, &design),
    };
    shape.map_err(|e| invalid(e.path, e.reason))?;
    Ok(design)
}

/// Parses and validates problem JSON text.
pub fn parse(text: &str) -> Result<ProblemSpec, Vec<FieldError>> {
    let spec: ProblemSpec = read_object(text).map_err(|e| vec![e])?;
    sections_by_name(text, &spec).map_err(|e| vec![e])?;
    let errors = validate(&spec);
    if errors.is_empty() {
        Ok(spec)
    } else {
        Err(errors)
    }
}

/// Collects field errors with their paths.
struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    /// Records an error once (a rule checked at both ends of a range can
    /// fail the same way at both).
    fn fail(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        let e = FieldError {
            path: path.into(),
            reason: reason.into(),
        };
        if !self.errors.contains(&e) {
            self.errors.push(e);
        }
    }
    /// A pair's ratio within [`MIN_RATIO`, `MAX_RATIO`] (beyond, one cam's
    /// radius is below a thousandth of the other's: no gear).
    fn ratio(&mut self, path: &str, n: f64) {
        if n.is_finite() && n > 0.0 && !(MIN_RATIO..=MAX_RATIO).contains(&n) {
            self.fail(
                path,
                format!("the ratio reaches {n:.4e}, outside [{MIN_RATIO}, {MAX_RATIO}]"),
            );
        }
    }
    fn positive(&mut self, path: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(
                path,
                format!("must be a positive finite number, got {}", show(v)),
            );
        }
    }
    fn non_negative(&mut self, path: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(
                path,
                format!("must be finite and not negative, got {}", show(v)),
            );
        }
    }
}

/// Physical and structural validation of a parsed problem; empty when valid.
pub fn validate(p: &ProblemSpec) -> Vec<FieldError> {
    let mut c = Checker { errors: Vec::new() };
    if p.name.trim().is_empty() {
        c.fail("name", "must not be empty");
    }
    if p.pairs.is_empty() {
        c.fail("pairs", "at least one gear pair is required");
    }
    if p.slew.joints.len() != p.pairs.len() {
        c.fail(
            "slew.joints",
            format!(
                "{} joint slews given for {} gear pairs; give one per pair",
                p.slew.joints.len(),
                p.pairs.len()
            ),
        );
    }
    for (j, js) in p.slew.joints.iter().enumerate() {
        if js.target.rad() == js.start.rad() {
            c.fail(
                format!("slew.joints[{j}].target"),
                "target equals start: there is no slew",
            );
        }
    }
    for (k, pair) in p.pairs.iter().enumerate() {
        check_pair(&mut c, &format!("pairs[{k}]"), pair, p.slew.joints.get(k));
    }
    let dofs = match &p.plant {
        None => None,
        Some(plant) => {
            for (field, v) in [
                ("slew.duration_s", p.slew.duration_s),
                ("slew.required_time_s", p.slew.required_time_s),
            ] {
                match v {
                    None => c.fail(field, "required for a problem with a plant"),
                    Some(v) if !(MIN_SLEW_TIME..=MAX_SLEW_TIME).contains(&v) => c.fail(
                        field,
                        format!(
                            "{} s is outside [{MIN_SLEW_TIME}, {MAX_SLEW_TIME}] s (a slew's windows, \
                             samples and steps grow with its time)",
                            show(v)
                        ),
                    ),
                    Some(_) => {}
                }
            }
            if let (Some(t), Some(tr)) = (p.slew.duration_s, p.slew.required_time_s) {
                if tr > t {
                    c.fail(
                        "slew.required_time_s",
                        format!(
                            "T_req = {} s is after the horizon T = {} s",
                            show(tr),
                            show(t)
                        ),
                    );
                } else if t - tr < MIN_DWELL_S - 1e-12 * t {
                    // (T − T_req is rounded: 10 − 9.9 is 0.0999…96, and a
                    // dwell written as exactly 0.1 s holds.)
                    // The residual and settle-band limits hold on [T_req, T]:
                    // an empty or shorter span than one residual window
                    // holds nothing after arrival.
                    c.fail(
                        "slew.required_time_s",
                        format!(
                            "T_req = {} s leaves {} s of the horizon T = {} s after arrival: the \
                             residual limits are checked over [T_req, T], so it needs at least {MIN_DWELL_S} s",
                            show(tr),
                            show(t - tr),
                            show(t)
                        ),
                    );
                }
            }
            Some(check_plant(&mut c, plant, p.pairs.len()))
        }
    };
    if let Some(ctrl) = &p.control {
        match dofs {
            None => c.fail("control", "control needs a plant"),
            Some((dof, motors, outputs)) => check_control(&mut c, ctrl, dof, motors, outputs),
        }
    }
    if let Some(d) = &p.design {
        if p.plant.is_none() {
            c.fail("design", "a design needs a plant");
        }
        if p.control.is_none() {
            c.fail("design", "a design needs a control section (LQR weights)");
        }
        check_design(&mut c, d, &p.pairs);
        if let Some(r) = &d.robust {
            check_robust(&mut c, r, p.uncertainty.is_empty());
        }
    }
    check_uncertainty(&mut c, p);
    let s = &p.simulation;
    if !(1e-14..=MAX_RTOL).contains(&s.rtol) {
        c.fail(
            "simulation.rtol",
            format!(
                "must be in [1e-14, {MAX_RTOL}] (tighter is below round-off; looser lets the \
                 step control lose the structure's modes: one_beam at 0.03 slewed its tip to \
                 1.6 km), got {}",
                show(s.rtol)
            ),
        );
    }
    c.positive("simulation.atol", s.atol);
    if s.atol > 0.0 && s.atol < MIN_ATOL {
        c.fail(
            "simulation.atol",
            format!(
                "{} rad: at least {} rad (a state at rest at 0 rad would need a step error below \
                 the round-off of angles of order one, and the first step never passes)",
                show(s.atol),
                show(MIN_ATOL)
            ),
        );
    }
    if p.plant.is_some() && s.atol > 0.0 {
        // Overshoot (limit 1 % of the slew) must be resolved: the angle
        // tolerance may be at most 1e-4 of the slew.
        for (j, js) in p.slew.joints.iter().enumerate() {
            let slew = (js.target.rad() - js.start.rad()).abs();
            if slew > 0.0 && slew < 1e4 * s.atol {
                c.fail(
                    format!("slew.joints[{j}].target"),
                    format!(
                        "a slew of {slew:.3e} rad is too small for simulation.atol = {:.1e} rad to resolve \
                         (it needs at least 1e4·atol = {:.1e} rad); check the units or lower simulation.atol",
                        s.atol,
                        1e4 * s.atol
                    ),
                );
            }
        }
    }
    if s.max_steps == 0 || s.max_steps > MAX_STEPS {
        c.fail(
            "simulation.max_steps",
            format!(
                "{} is outside 1 to {MAX_STEPS} (a slew that needs more steps is no design)",
                s.max_steps
            ),
        );
    }
    if c.errors.is_empty() {
        check_uncertainty_ends(&mut c, p);
    }
    c.errors
}

/// An angle (rad) in degrees to one decimal, in e-notation when huge.
struct Deg1(f64);

impl fmt::Display for Deg1 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = self.0.to_degrees();
        if d.abs() < 1e6 {
            write!(f, "{d:.1}")
        } else {
            write!(f, "{d:.3e}")
        }
    }
}

/// A gauge at the place of an earlier one (to 1e-9 of the place, as the
/// free tip is judged) measures the same strain: its
/// output column repeats, and the feedback's gains on the two can trade
/// against each other without changing the loop (a direction the design
/// cannot fix).
fn repeated(c: &mut Checker, path: &str, positions: &[f64]) {
    for (i, xi) in positions.iter().enumerate() {
        if let Some(k) = positions[..i]
            .iter()
            .position(|xk| (xk - xi).abs() <= 1e-9 * xk.abs().max(xi.abs()))
        {
            c.fail(
                format!("{path}[{i}]"),
                format!(
                    "{} repeats {path}[{k}] ({}): two gauges at one place measure the same strain",
                    show(*xi),
                    show(positions[k])
                ),
            );
        }
    }
}

/// The least span [T_req, T] after arrival (one residual window of the
/// metrics, MODEL.md §6): the residual limits are held over it.
pub const MIN_DWELL_S: f64 = 0.1;

fn check_pair(c: &mut Checker, path: &str, pair: &PairSpec, slew: Option<&JointSlewSpec>) {
    c.positive(&format!("{path}.center_distance_m"), pair.center_distance_m);
    // The pitch curves scale with C: outside this range their arc lengths
    // and radii overflow or underflow (C = 1e300 gave an infinite arc
    // length and a NaN mismatch that passed as a number).
    let cd = pair.center_distance_m;
    if cd > 0.0 && !(MIN_CENTER_DISTANCE_M..=MAX_CENTER_DISTANCE_M).contains(&cd) {
        c.fail(
            format!("{path}.center_distance_m"),
            format!(
                "{cd:e} m: a gear pair's centres lie {MIN_CENTER_DISTANCE_M:e} to \
                 {MAX_CENTER_DISTANCE_M:e} m apart"
            ),
        );
    }
    c.positive(&format!("{path}.baseline_ratio"), pair.baseline_ratio);
    let m = pair.design_margin.rad();
    c.non_negative(&format!("{path}.design_margin"), m);
    let span = slew.map(|j| (j.target.rad() - j.start.rad()).abs());
    c.errors
        .extend(check_law(&format!("{path}.law"), &pair.law, m, span));
    let l = &pair.limits;
    let band = l.band_limit.rad();
    if !(band > 0.0 && band <= std::f64::consts::TAU) {
        c.fail(
            format!("{path}.limits.band_limit"),
            "must be in (0, 360°]: a band-wrapped cam turns less than a revolution",
        );
    } else if let Some(span) = span.filter(|s| s.is_finite() && m.is_finite()) {
        // The driven cam turns the design range whatever the law: no pair
        // can make a slew whose range exceeds the band limit.
        // (Within rounding: 290° + 2 × 5° in radians is 300° give or take
        // an ulp.)
        let turn = span + 2.0 * m;
        if turn > band * (1.0 + 1e-12) {
            c.fail(
                format!("{path}.limits.band_limit"),
                format!(
                    "the driven cam turns the slew ({}°) plus the design margin at both ends \
                     (2 × {}°), {}° in all, above this band limit of {}°: no band-wrapped \
                     pair can make this slew (a smaller slew or margin, or a band limit of at most 360°)",
                    Deg1(span),
                    Deg1(m),
                    Deg1(turn),
                    Deg1(band)
                ),
            );
        }
    }
    if !(l.min_radius_fraction >= 0.0 && l.min_radius_fraction < 0.5) {
        c.fail(
            format!("{path}.limits.min_radius_fraction"),
            "must be in [0, 0.5): both radii add up to C",
        );
    }
    if !l.min_convexity_margin.is_finite() {
        c.fail(
            format!("{path}.limits.min_convexity_margin"),
            "must be finite",
        );
    }
}

/// Checks one ratio law at `path` (a problem's `pairs[k].law` or a design
/// file's `laws[k]`) for a pair with design margin `m` (rad) whose joint
/// slews over `span` (rad, when known): the same rules and messages for
/// every file a law comes from. A law must be defined over the whole design
/// range θ ∈ [−m, span + m]: a hyperbolic law needs c1 > m (n is singular
/// at θ = −c1), a table must have points over all of it (outside them it
/// would be extrapolated, which no gear can be cut from).
pub fn check_law(path: &str, law: &LawSpec, m: f64, span: Option<f64>) -> Vec<FieldError> {
    let mut c = Checker { errors: Vec::new() };
    match law {
        LawSpec::Hyperbolic { c1, c2 } => {
            c.positive(&format!("{path}.hyperbolic.c1"), c1.rad());
            c.positive(&format!("{path}.hyperbolic.c2"), c2.rad());
            if c1.rad() <= m {
                c.fail(
                    format!("{path}.hyperbolic.c1"),
                    format!(
                        "c1 = {} rad must exceed the design margin m = {} rad (n is singular at θ = −c1)",
                        show(c1.rad()),
                        show(m)
                    ),
                );
            } else {
                // n falls from c2/(c1 − m) to c2/(c1 + span + m).
                let end = c1.rad() + span.unwrap_or(0.0) + m;
                for n in [c2.rad() / (c1.rad() - m), c2.rad() / end] {
                    // c1 and c2 each positive, their quotient can still
                    // round to 0 or overflow (c1 = 1e200, c2 = 1e-200):
                    // the ratio rule's range check skips what is not a
                    // positive finite number, so it is refused here.
                    let valid = c1.rad().is_finite()
                        && c2.rad() > 0.0
                        && c2.rad().is_finite()
                        && m.is_finite()
                        && end.is_finite();
                    if valid && !(n.is_finite() && n > 0.0) {
                        // One message for the law (both ends may fail).
                        c.fail(
                            format!("{path}.hyperbolic"),
                            format!(
                                "the ratio c2/(c1 + θ) reaches {} over the design range: not a positive \
                                 finite number, so no gear",
                                show(n)
                            ),
                        );
                        break;
                    }
                    c.ratio(&format!("{path}.hyperbolic"), n);
                }
            }
        }
        LawSpec::Constant { ratio } => {
            c.positive(&format!("{path}.constant.ratio"), *ratio);
            c.ratio(&format!("{path}.constant.ratio"), *ratio);
        }
        LawSpec::RatioTable { points, angle_unit } => {
            let lp = format!("{path}.ratio_table.points");
            if points.len() < 2 {
                c.fail(&lp, "at least two (angle, ratio) points are needed");
            }
            if points.len() > MAX_TABLE_POINTS {
                c.fail(
                    &lp,
                    format!(
                        "{} points: at most {MAX_TABLE_POINTS} (a smooth law needs far fewer; the \
                         checks' cost grows with the table)",
                        points.len()
                    ),
                );
            }
            for (i, pt) in points.iter().enumerate() {
                if !(angle_unit.to_rad(pt[0]).abs() <= MAX_TABLE_ANGLE_RAD) {
                    c.fail(
                        format!("{lp}[{i}]"),
                        format!(
                            "angle must be finite and within ±{MAX_TABLE_ANGLE_RAD} rad (a cam \
                             turns less than a revolution; knots 1e308 apart overflowed the \
                             interpolation), got {}",
                            show(pt[0])
                        ),
                    );
                }
                if !(pt[1].is_finite() && pt[1] > 0.0) {
                    c.fail(format!("{lp}[{i}]"), "ratio must be positive");
                } else {
                    c.ratio(&format!("{lp}[{i}]"), pt[1]);
                }
                if i > 0 && !(pt[0] > points[i - 1][0]) {
                    c.fail(format!("{lp}[{i}]"), "angles must increase strictly");
                }
            }
            if let (Some(span), Some(first), Some(last)) = (span, points.first(), points.last()) {
                let (lo, hi) = (angle_unit.to_rad(first[0]), angle_unit.to_rad(last[0]));
                let tol = 1e-9 * (span + m).max(1.0);
                if points.len() >= 2 && (lo > -m + tol || hi < span + m - tol) {
                    c.fail(
                        &lp,
                        format!(
                            "the table covers θ ∈ [{:.4}°, {:.4}°] but the design range is [{:.4}°, {:.4}°] \
                             (the slew ± the design margin); give points over all of it",
                            lo.to_degrees(),
                            hi.to_degrees(),
                            (-m).to_degrees(),
                            (span + m).to_degrees()
                        ),
                    );
                }
            }
        }
    }
    c.errors
}

fn check_beam(c: &mut Checker, path: &str, b: &BeamSpec) {
    for (f, v) in [
        ("length_m", b.length_m),
        ("width_m", b.width_m),
        ("thickness_m", b.thickness_m),
        ("density_kg_m3", b.density_kg_m3),
        ("youngs_modulus_pa", b.youngs_modulus_pa),
    ] {
        c.positive(&format!("{path}.{f}"), v);
    }
    // The Euler–Bernoulli model (MODEL.md §3) is a slender beam's: shear
    // and rotary inertia are left out, which holds for a thickness well
    // below the length (a tenth is where the first mode's error reaches
    // percent); a block is no beam.
    if b.thickness_m > 0.1 * b.length_m && b.length_m > 0.0 {
        c.fail(
            format!("{path}.thickness_m"),
            format!(
                "{} m for a {} m beam: the model is a slender (Euler–Bernoulli) beam, \
                 thickness at most a tenth of the length",
                show(b.thickness_m),
                show(b.length_m)
            ),
        );
    }
    if b.modes == 0 {
        c.fail(
            format!("{path}.modes"),
            "at least one assumed mode is needed",
        );
    } else if b.modes > crate::model::MAX_MODES {
        c.fail(
            format!("{path}.modes"),
            format!("at most {} modes are supported", crate::model::MAX_MODES),
        );
    }
    if let Some(z) = &b.damping_ratios {
        if z.len() != b.modes {
            c.fail(
                format!("{path}.damping_ratios"),
                format!("{} ratios for {} modes", z.len(), b.modes),
            );
        }
        for (i, &zi) in z.iter().enumerate() {
            if !(zi.is_finite() && (0.0..1.0).contains(&zi)) {
                c.fail(format!("{path}.damping_ratios[{i}]"), "must be in [0, 1)");
            }
        }
    }
}

/// The number at a field path (`a.b[2].c`) of a JSON value, if there is one.
pub fn number_at(v: &serde_json::Value, path: &str) -> Option<f64> {
    pointer(path)
        .and_then(|p| v.pointer(&p))
        .and_then(|x| x.as_f64())
}

/// A field path (`a.b[2].c`) as a JSON pointer (`/a/b/2/c`); `None` when
/// it is not one.
pub fn pointer(path: &str) -> Option<String> {
    let mut out = String::new();
    for part in path.split('.') {
        let (name, rest) = part.split_once('[').unwrap_or((part, ""));
        // A field name, never an index: `a.0` would reach an array's
        // element past the `a[0]` spelling every check compares.
        if name.is_empty()
            || name.starts_with(|c: char| c.is_ascii_digit())
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return None;
        }
        out.push('/');
        out.push_str(name);
        let mut rest = rest;
        while !rest.is_empty() {
            let (idx, tail) = rest.split_once(']')?;
            idx.parse::<usize>().ok()?;
            out.push('/');
            out.push_str(idx);
            rest =
                tail.strip_prefix('[')
                    .unwrap_or(if tail.is_empty() { "" } else { return None });
        }
    }
    Some(out)
}

/// A ratio table's angles lie within ± this (rad).
pub const MAX_TABLE_ANGLE_RAD: f64 = 100.0;

/// The loosest relative tolerance a slew may be run at: DOPRI5 at 0.03
/// lets one_beam's slew diverge (a tip peak of 1.6e3 m, a negative
/// tip_ise), at 0.01 its metrics are within 0.1 % of rtol 1e-7's.
pub const MAX_RTOL: f64 = 1e-2;

/// At most this many uncertain parameters (a plant has a few dozen
/// numbers; each duplicate check compares every pair).
pub const MAX_UNCERTAIN: usize = 256;

/// Scenario sets of 1 to this many samples: each costs a slew per
/// evaluation of case 6.
pub const MAX_SCENARIOS: usize = 64;

fn check_robust(c: &mut Checker, r: &RobustDesignSpec, no_uncertainty: bool) {
    if no_uncertainty {
        c.fail(
            "design.robust",
            "a robust design needs uncertain parameters: give `uncertainty`",
        );
    }
    if r.scenarios == 0 || r.scenarios > MAX_SCENARIOS {
        c.fail(
            "design.robust.scenarios",
            format!("give 1 to {MAX_SCENARIOS} scenarios, got {}", r.scenarios),
        );
    }
    if !(r.kappa.is_finite() && (0.0..=10.0).contains(&r.kappa)) {
        c.fail(
            "design.robust.kappa",
            format!("must lie in [0, 10], got {}", r.kappa),
        );
    }
    if r.check_samples == 1 || r.check_samples > uncertainty::MAX_SAMPLES {
        c.fail(
            "design.robust.check_samples",
            format!(
                "give 0 (no check) or 2 to {}, got {}",
                uncertainty::MAX_SAMPLES,
                r.check_samples
            ),
        );
    }
}

/// Uncertain parameters name numbers of this problem (with a plant) and
/// have proper distributions.
/// A gear pair's centre distance at least (1 µm) and at most (1 km).
pub const MIN_CENTER_DISTANCE_M: f64 = 1e-6;
pub const MAX_CENTER_DISTANCE_M: f64 = 1e3;

fn check_uncertainty(c: &mut Checker, p: &ProblemSpec) {
    if p.uncertainty.is_empty() {
        return;
    }
    if p.uncertainty.len() > MAX_UNCERTAIN {
        c.fail(
            "uncertainty",
            format!(
                "{} uncertain parameters: at most {MAX_UNCERTAIN} (a plant has far fewer numbers)",
                p.uncertainty.len()
            ),
        );
        return;
    }
    let value = nominal_value(p);
    let pointers: Vec<Option<String>> = p.uncertainty.iter().map(|u| pointer(&u.path)).collect();
    for (k, u) in p.uncertainty.iter().enumerate() {
        let at = format!("uncertainty[{k}]");
        // The same parameter twice (in any spelling of its path): the second
        // would silently win.
        if let Some(j) = pointers[..k]
            .iter()
            .position(|w| w.is_some() && *w == pointers[k])
        {
            c.fail(
                format!("{at}.path"),
                format!("`{}` is uncertain already (uncertainty[{j}])", u.path),
            );
        }
        match number_at(&value, &u.path) {
            None => c.fail(
                format!("{at}.path"),
                format!("`{}` names no number of this problem file", u.path),
            ),
            Some(_) if !u.path.starts_with("plant.") => c.fail(
                format!("{at}.path"),
                format!(
                    "`{}` is not a plant parameter, and only those (`plant.…`) can be \
                     uncertain: {}",
                    u.path,
                    if u.path.starts_with("control.") {
                        "a design carries its own gains, so control settings (the LQR's \
                         weights, the problem's gains) change no slew a robust evaluation or \
                         design makes"
                    } else {
                        "the slew, the limits and the simulation settings are what the design \
                         is asked to meet, not a property of the hardware (a sweep varies them: \
                         `slewgear sweep --vary`)"
                    }
                ),
            ),
            Some(v) if u.relative && v == 0.0 => c.fail(
                format!("{at}.relative"),
                format!(
                    "a factor of `{}`, whose nominal value is 0, varies nothing: give the \
                     range absolutely",
                    u.path
                ),
            ),
            Some(_)
                if pointer(&u.path)
                    .and_then(|q| value.pointer(&q))
                    .is_some_and(|x| x.is_u64() || x.is_i64()) =>
            {
                c.fail(
                    format!("{at}.path"),
                    format!(
                        "`{}` is a count (a whole number), which cannot be uncertain",
                        u.path
                    ),
                )
            }
            Some(_) => {}
        }
        let (lo, hi) = match u.distribution {
            DistributionSpec::Uniform { lo, hi } => (lo, hi),
            DistributionSpec::Normal { mean, std, lo, hi } => {
                c.positive(&format!("{at}.distribution.normal.std"), std);
                if !(mean.is_finite() && mean >= lo && mean <= hi) {
                    c.fail(
                        format!("{at}.distribution.normal.mean"),
                        format!("must lie in [lo, hi] = [{lo}, {hi}], got {mean}"),
                    );
                }
                (lo, hi)
            }
        };
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            c.fail(
                format!("{at}.distribution"),
                format!("needs finite lo < hi, got [{lo}, {hi}]"),
            );
        }
    }
    if p.uncertainty.len() > 256 {
        c.fail("uncertainty", "at most 256 uncertain parameters");
    }
}

/// The problem without its uncertainty, as JSON (where the uncertain
/// parameters' nominal values are read).
fn nominal_value(p: &ProblemSpec) -> serde_json::Value {
    let mut plain = p.clone();
    plain.uncertainty.clear();
    serde_json::to_value(&plain).unwrap_or_default()
}

/// Each uncertain parameter's range ends, one at a time with the others
/// nominal, must give a valid problem (run once everything else passed,
/// so an error elsewhere is not blamed on the uncertainty). Combinations
/// of parameters are not checked here: a sample that is no plant is a
/// failed sample at run time.
fn check_uncertainty_ends(c: &mut Checker, p: &ProblemSpec) {
    for (k, end, made) in uncertainty_ends(p) {
        if let Err(why) = made {
            c.fail(
                format!("uncertainty[{k}].distribution"),
                format!("at its end {} the problem is not valid: {why}", show(end)),
            );
        }
    }
}

/// Each uncertain parameter's range ends, one at a time with the others
/// nominal: (parameter index, end, the problem there or why it is none),
/// stopping at a parameter's first end that is none.
pub fn uncertainty_ends(p: &ProblemSpec) -> Vec<(usize, f64, Result<ProblemSpec, String>)> {
    let value = nominal_value(p);
    let mut out = Vec::new();
    for (k, u) in p.uncertainty.iter().enumerate() {
        let (lo, hi) = match u.distribution {
            DistributionSpec::Uniform { lo, hi } | DistributionSpec::Normal { lo, hi, .. } => {
                (lo, hi)
            }
        };
        for end in [lo, hi] {
            let values: Vec<f64> = p
                .uncertainty
                .iter()
                .enumerate()
                .map(|(i, w)| match (i == k, w.relative) {
                    (true, _) => end,
                    (false, true) => 1.0,
                    (false, false) => number_at(&value, &w.path).unwrap_or(f64::NAN),
                })
                .collect();
            let made = uncertainty::perturbed(p, &values);
            let failed = made.is_err();
            out.push((k, end, made));
            if failed {
                break;
            }
        }
    }
    out
}

fn check_body(c: &mut Checker, path: &str, b: &PayloadSpec) {
    c.non_negative(&format!("{path}.mass_kg"), b.mass_kg);
    c.non_negative(&format!("{path}.inertia_kg_m2"), b.inertia_kg_m2);
}

fn check_drive(c: &mut Checker, path: &str, d: &DriveSpec) {
    let m = &d.motor;
    c.positive(&format!("{path}.motor.resistance_ohm"), m.resistance_ohm);
    c.positive(
        &format!("{path}.motor.torque_constant_n_m_per_a"),
        m.torque_constant_n_m_per_a,
    );
    c.non_negative(
        &format!("{path}.motor.back_emf_v_s_per_rad"),
        m.back_emf_v_s_per_rad,
    );
    c.non_negative(
        &format!("{path}.motor.viscous_drag_n_m_s_per_rad"),
        m.viscous_drag_n_m_s_per_rad,
    );
    c.positive(
        &format!("{path}.motor.rotor_inertia_kg_m2"),
        m.rotor_inertia_kg_m2,
    );
    c.positive(&format!("{path}.motor.max_voltage_v"), m.max_voltage_v);
    c.positive(&format!("{path}.gearbox_reduction"), d.gearbox_reduction);
}

/// Checks the sensor block; returns the number of gauges.
fn check_sensors(c: &mut Checker, path: &str, s: &SensorSpec, length: f64) -> usize {
    c.positive(
        &format!("{path}.potentiometer_v_per_rad"),
        s.potentiometer_v_per_rad,
    );
    c.positive(
        &format!("{path}.tachometer_v_s_per_rad"),
        s.tachometer_v_s_per_rad,
    );
    c.positive(
        &format!("{path}.strain_gauge_v_per_strain"),
        s.strain_gauge_v_per_strain,
    );
    // Too many gauges is the error: their positions are not checked (the
    // repeat check compares every pair).
    let many = |c: &mut Checker, field: &str, n: usize| {
        if n > MAX_GAUGES {
            c.fail(
                format!("{path}.{field}"),
                format!(
                    "{n} gauges: at most {MAX_GAUGES} (each is an output and a gain per motor to \
                     design; a gauge per mode is what the feedback can use)"
                ),
            );
        }
        n > MAX_GAUGES
    };
    match (&s.gauge_positions_m, &s.gauge_positions_fraction) {
        (Some(x), None) => {
            if many(c, "gauge_positions_m", x.len()) {
                return x.len();
            }
            for (i, &xi) in x.iter().enumerate() {
                if !(xi >= 0.0 && xi <= length) {
                    c.fail(
                        format!("{path}.gauge_positions_m[{i}]"),
                        format!(
                            "gauge at {} m is outside the beam [0, {}] m",
                            show(xi),
                            show(length)
                        ),
                    );
                } else if xi >= length * (1.0 - 1e-9) {
                    c.fail(format!("{path}.gauge_positions_m[{i}]"), AT_FREE_TIP);
                }
            }
            repeated(c, &format!("{path}.gauge_positions_m"), x);
            x.len()
        }
        (None, Some(f)) => {
            if many(c, "gauge_positions_fraction", f.len()) {
                return f.len();
            }
            for (i, &fi) in f.iter().enumerate() {
                if !(0.0..=1.0).contains(&fi) {
                    c.fail(
                        format!("{path}.gauge_positions_fraction[{i}]"),
                        format!("fraction {} is outside the beam [0, 1]", show(fi)),
                    );
                } else if fi >= 1.0 - 1e-9 {
                    c.fail(format!("{path}.gauge_positions_fraction[{i}]"), AT_FREE_TIP);
                }
            }
            repeated(c, &format!("{path}.gauge_positions_fraction"), f);
            f.len()
        }
        (None, None) => 0,
        (Some(_), Some(_)) => {
            c.fail(
                path,
                "give gauge_positions_m or gauge_positions_fraction, not both",
            );
            0
        }
    }
}

/// The modes are clamped–free (MODEL.md §3), whose curvature is zero at
/// x = L whatever the beam carries there: a gauge at the tip reads zero
/// strain in every mode, and its gains would be design variables that do
/// nothing (G₀'s column for it came out 1e-17).
const AT_FREE_TIP: &str = "a gauge at the beam's tip reads zero strain in every mode (the model's \
     clamped–free modes have no curvature at x = L, MODEL.md §3): it measures nothing; place it \
     inboard";

/// Returns (degrees of freedom, motors, outputs).
fn check_plant(c: &mut Checker, plant: &PlantSpec, pairs: usize) -> (usize, usize, usize) {
    match plant {
        PlantSpec::OneBeam(o) => {
            let p = "plant.one_beam";
            check_beam(c, &format!("{p}.beam"), &o.beam);
            c.positive(&format!("{p}.hub_inertia_kg_m2"), o.hub_inertia_kg_m2);
            if let Some(pl) = &o.payload {
                check_body(c, &format!("{p}.payload"), pl);
            }
            check_drive(c, &format!("{p}.drive"), &o.drive);
            let g = check_sensors(c, &format!("{p}.sensors"), &o.sensors, o.beam.length_m);
            if pairs != 1 {
                c.fail(
                    "pairs",
                    format!("one_beam has one joint; {pairs} pairs given"),
                );
            }
            (o.beam.modes.saturating_add(1), 1, 2 + g)
        }
        PlantSpec::TwoBeam(t) => {
            let p = "plant.two_beam";
            check_beam(c, &format!("{p}.link1"), &t.link1);
            check_beam(c, &format!("{p}.link2"), &t.link2);
            c.positive(&format!("{p}.hub_inertia_kg_m2"), t.hub_inertia_kg_m2);
            check_body(c, &format!("{p}.joint_hub"), &t.joint_hub);
            check_body(c, &format!("{p}.payload"), &t.payload);
            if t.drives.len() != 2 {
                c.fail(
                    format!("{p}.drives"),
                    format!("two drives needed, {} given", t.drives.len()),
                );
            }
            for (k, d) in t.drives.iter().enumerate() {
                check_drive(c, &format!("{p}.drives[{k}]"), d);
            }
            let mut outputs = 0;
            if t.sensors.len() != 2 {
                c.fail(
                    format!("{p}.sensors"),
                    format!("two sensor blocks needed, {} given", t.sensors.len()),
                );
            }
            for (k, s) in t.sensors.iter().enumerate() {
                let len = if k == 0 {
                    t.link1.length_m
                } else {
                    t.link2.length_m
                };
                outputs += 2 + check_sensors(c, &format!("{p}.sensors[{k}]"), s, len);
            }
            if t.link1.modes.saturating_add(t.link2.modes) > crate::model::two_beam::MAX_TOTAL_MODES
            {
                c.fail(
                    format!("{p}.link2.modes"),
                    format!(
                        "at most {} modes in both links together are supported",
                        crate::model::two_beam::MAX_TOTAL_MODES
                    ),
                );
            }
            if pairs != 2 {
                c.fail(
                    "pairs",
                    format!("two_beam has two joints; {pairs} pairs given"),
                );
            }
            (
                t.link1
                    .modes
                    .saturating_add(t.link2.modes)
                    .saturating_add(2),
                2,
                outputs,
            )
        }
    }
}

fn check_control(c: &mut Checker, ctrl: &ControlSpec, dof: usize, motors: usize, outputs: usize) {
    // A plant of more modes than any model supports has its own error
    // (`….modes`); sizes measured against it would only repeat it.
    if dof > 2 + 2 * crate::model::MAX_MODES {
        return;
    }
    let q = &ctrl.lqr.q_diag;
    if q.len() != 2 * dof {
        c.fail(
            "control.lqr.q_diag",
            format!(
                "{} entries for a state of dimension {} (2 × {dof} degrees of freedom)",
                q.len(),
                2 * dof
            ),
        );
    }
    for (i, &v) in q.iter().enumerate() {
        c.non_negative(&format!("control.lqr.q_diag[{i}]"), v);
    }
    if ctrl.lqr.r_diag.len() != motors {
        c.fail(
            "control.lqr.r_diag",
            format!("{} entries for {motors} motor(s)", ctrl.lqr.r_diag.len()),
        );
    }
    for (i, &v) in ctrl.lqr.r_diag.iter().enumerate() {
        c.positive(&format!("control.lqr.r_diag[{i}]"), v);
    }
    if let Some(g) = &ctrl.gains {
        if g.len() != motors {
            c.fail(
                "control.gains",
                format!(
                    "{} rows for {motors} motor(s): G is {motors} × {outputs}",
                    g.len()
                ),
            );
        }
        for (i, row) in g.iter().enumerate() {
            if row.len() != outputs {
                c.fail(
                    format!("control.gains[{i}]"),
                    format!(
                        "{} columns for {outputs} outputs: G is {motors} × {outputs}",
                        row.len()
                    ),
                );
            }
            if row.iter().any(|v| !v.is_finite()) {
                c.fail(format!("control.gains[{i}]"), "gains must be finite");
            }
        }
    }
}

fn check_design(c: &mut Checker, d: &DesignSpec, pairs: &[PairSpec]) {
    for (f, b) in [("c1_bounds", d.c1_bounds), ("c2_bounds", d.c2_bounds)] {
        let path = format!("design.{f}");
        if !(b.lo.is_finite() && b.hi.is_finite()) {
            c.fail(&path, "bounds must be finite");
        } else if b.lo >= b.hi {
            c.fail(
                &path,
                format!(
                    "bounds crossed: lower {} ≥ upper {} (rad)",
                    show(b.lo),
                    show(b.hi)
                ),
            );
        } else if b.lo <= 0.0 {
            c.fail(&path, "c1 and c2 must stay positive: lower bound ≤ 0");
        }
    }
    let max_margin = pairs
        .iter()
        .map(|p| p.design_margin.rad())
        .fold(0.0, f64::max);
    if d.c1_bounds.lo <= max_margin {
        c.fail(
            "design.c1_bounds",
            format!(
                "lower bound {} rad must exceed the design margin {} rad",
                show(d.c1_bounds.lo),
                show(max_margin)
            ),
        );
    }
    if let TimeMaxima::Ks { rho } = d.time_maxima {
        if !(rho.is_finite() && (1.0..=1e4).contains(&rho)) {
            c.fail(
                "design.time_maxima.ks.rho",
                format!(
                    "must be in [1, 1e4] (a sharpness per unit of the constraint's limit), got {}",
                    show(rho)
                ),
            );
        }
    }
    let [n_lo, n_hi] = d.n0_bounds;
    if !(n_lo.is_finite() && n_hi.is_finite() && n_lo > 0.0) {
        c.fail("design.n0_bounds", "bounds must be positive and finite");
    } else if n_lo >= n_hi {
        c.fail(
            "design.n0_bounds",
            format!(
                "bounds crossed: lower {} ≥ upper {}",
                show(n_lo),
                show(n_hi)
            ),
        );
    } else {
        for (i, p) in pairs.iter().enumerate() {
            if !(p.baseline_ratio >= n_lo && p.baseline_ratio <= n_hi) {
                c.fail(
                    format!("pairs[{i}].baseline_ratio"),
                    format!(
                        "{} lies outside design.n0_bounds [{}, {}]",
                        show(p.baseline_ratio),
                        show(n_lo),
                        show(n_hi)
                    ),
                );
            }
        }
    }
    // Below 1, the LQR start G₀ itself lies outside the gains' box; above
    // 1e6 × |G₀| no gain is bounded (the cap a design file's gains keep).
    let gf = d.gain_bound_factor;
    if !(gf.is_finite() && (1.0..=crate::study::MAX_GAIN_OVER_G0).contains(&gf)) {
        c.fail(
            "design.gain_bound_factor",
            format!(
                "must be in [1, 1e6] (gains are bounded by ±factor·|G₀|: below 1 the LQR start \
                 lies outside its own box), got {}",
                show(gf)
            ),
        );
    }
    // A c1/c2 box in which every law breaks the ratio rule (the checks
    // below are certain, not sampled: each bounds the ratio over every law
    // in the box): the run would optimise laws no gear can follow.
    let (b1, b2) = (d.c1_bounds, d.c2_bounds);
    let boxed = b1.lo.is_finite() && b1.hi.is_finite() && b2.lo.is_finite() && b2.hi.is_finite();
    for (i, p) in pairs.iter().enumerate() {
        let m = p.design_margin.rad();
        if !(boxed && b1.lo > m && b2.lo > 0.0) {
            break;
        }
        // The largest ratio any law reaches is at θ = −m: c2/(c1 − m).
        let largest = b2.hi / (b1.lo - m);
        // At θ = 0 every law's ratio is c2/c1, at least c2_lo/c1_hi.
        let at_start = b2.lo / b1.hi;
        let why = if largest < MIN_RATIO {
            Some(format!("every law's ratio stays below {}", show(largest)))
        } else if at_start > MAX_RATIO {
            Some(format!(
                "every law's ratio at the start is above {}",
                show(at_start)
            ))
        } else {
            None
        };
        if let Some(why) = why {
            c.fail(
                "design.c2_bounds",
                format!(
                    "no law in c1 ∈ [{}, {}], c2 ∈ [{}, {}] rad keeps pairs[{i}]'s ratio within \
                     [{MIN_RATIO}, {MAX_RATIO}]: {why}",
                    show(b1.lo),
                    show(b1.hi),
                    show(b2.lo),
                    show(b2.hi)
                ),
            );
            break;
        }
    }
    if d.objective.is_empty() {
        c.fail("design.objective", "give at least one weighted metric");
    } else if d.objective.values().all(|w| *w == 0.0) {
        c.fail(
            "design.objective",
            "every weight is 0: the objective would be 0 everywhere",
        );
    }
    for (k, &w) in &d.objective {
        if !(w.is_finite() && w >= 0.0) {
            c.fail(format!("design.objective.{k}"), "weight must be ≥ 0");
        } else if w != 0.0 && !(WEIGHT_RANGE.0..=WEIGHT_RANGE.1).contains(&w) {
            c.fail(
                format!("design.objective.{k}"),
                format!(
                    "weight {}: must be 0 or between {} and {} (only the weights' ratios matter: \
                     the objective is normalised by case 1's)",
                    show(w),
                    show(WEIGHT_RANGE.0),
                    show(WEIGHT_RANGE.1)
                ),
            );
        }
    }
    let k = &d.constraints;
    c.positive("design.constraints.max_undershoot", k.max_undershoot);
    c.non_negative("design.constraints.max_overshoot", k.max_overshoot);
    // Fractions of the slew: a limit above the slew itself holds nothing,
    // and is most likely a percentage (5 for 5 %).
    for (field, v) in [
        ("max_undershoot", k.max_undershoot),
        ("max_overshoot", k.max_overshoot),
    ] {
        if v > 1.0 {
            c.fail(
                format!("design.constraints.{field}"),
                format!(
                    "{}: a fraction of the slew, at most 1 (0.05 for 5 %)",
                    show(v)
                ),
            );
        }
    }
    c.positive(
        "design.constraints.max_residual_tip_m",
        k.max_residual_tip_m,
    );
    c.non_negative(
        "design.constraints.min_stability_margin_per_s",
        k.min_stability_margin_per_s,
    );
    if k.min_stability_margin_per_s > MAX_STABILITY_MARGIN {
        c.fail(
            "design.constraints.min_stability_margin_per_s",
            format!(
                "{} /s: at most {} /s (every pole of the loop, the beam's modes among them, \
                 faster than 1 ms: no design meets it, and the optimiser would search for minutes)",
                show(k.min_stability_margin_per_s),
                show(MAX_STABILITY_MARGIN)
            ),
        );
    }
    if !(1..=MAX_MULTISTART).contains(&d.multistart) {
        c.fail(
            "design.multistart",
            format!(
                "must be 1 to {MAX_MULTISTART} (each start is a whole optimisation), got {}",
                d.multistart
            ),
        );
    }
}
