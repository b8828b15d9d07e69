//! `[sample]`: configurations drawn from ranges and lists of values instead of (or beside) a grid.
//!
//! ```toml
//! [sample]
//! count = 4096                 # configurations drawn (times the grid and cases, if any)
//! method = "sobol"             # "sobol" (Owen-scrambled, the default) or "random"
//! alpha   = { low = 0.05, high = 1.0 }
//! epsilon = { low = 0.001, high = 0.5, log = true }
//! max_steps = { low = 500, high = 5000, int = true }
//! no_epsilon = { choices = [false, true] }
//! ```
//!
//! Sample point `i` of setting `k` is a function of the sweep seed, `i` and `k`'s dimension (its
//! place among the sampled settings in alphabetical order) only, so a configuration's settings,
//! id and seed never depend on sharding, batch size or backend. With `method = "sobol"` the
//! points are an Owen-scrambled Sobol sequence (`sobol_burley`, at most 2^16 points and 256
//! settings): for a power-of-two `count`, each setting's `count` values lie one in each of
//! `count` equal parts of its range (of its log range with `log = true`). `random` draws each
//! value from the counter RNG.

use crate::error::{Error, Result};
use crate::learn::Algorithm;
use crate::rng;
use crate::settings::show;

/// The `draw` slot of random sample values (no kernel draws with it).
pub const SAMPLE_DRAW: u32 = 0x5341_4d50;
/// The `draw` slot of the Sobol scramble's seed.
const SOBOL_SEED_DRAW: u32 = 0x534f_424c;
/// Most points a Sobol sample has (`sobol_burley`'s sequence length).
pub const MAX_SOBOL_POINTS: u32 = 1 << 16;
/// Most settings a Sobol sample draws (`sobol_burley`'s dimensions).
pub const MAX_SOBOL_SETTINGS: usize = 256;

/// How sample points are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// An Owen-scrambled Sobol sequence: stratified in every setting.
    Sobol,
    /// Independent uniform draws from the counter RNG.
    Random,
}

/// One sampled setting's distribution.
#[derive(Clone, Debug, PartialEq)]
pub enum Dist {
    /// Uniform over `[low, high]` (of `[ln low, ln high]` with `log`); `int` rounds down to whole
    /// numbers, `high` included.
    Range {
        /// Lower end.
        low: f64,
        /// Upper end.
        high: f64,
        /// Uniform in the logarithm.
        log: bool,
        /// Whole numbers.
        int: bool,
    },
    /// One of these values, each equally likely.
    Choices(Vec<toml::Value>),
}

/// One sampled setting.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledSetting {
    /// The setting's key.
    pub key: String,
    /// Its distribution.
    pub dist: Dist,
}

/// A parsed `[sample]` section.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Points drawn.
    pub count: u32,
    /// How.
    pub method: Method,
    /// The sampled settings in alphabetical order (a setting's index is its dimension).
    pub settings: Vec<SampledSetting>,
}

/// What kind of number a setting takes, found by asking its settings struct.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A real number (`alpha`).
    Real,
    /// A whole number (`max_steps`).
    Whole,
    /// Neither (a flag or a string): only `choices` can draw it.
    Other,
}

/// The kind of number setting `key` of `algorithm` takes.
pub fn kind(algorithm: Algorithm, key: &str) -> Kind {
    let takes = |v: toml::Value| algorithm.settings(&toml::Table::from_iter([(key.to_string(), v)])).is_ok();
    if takes(toml::Value::Float(0.5)) {
        Kind::Real
    } else if takes(toml::Value::Integer(1)) {
        Kind::Whole
    } else {
        Kind::Other
    }
}

impl Sample {
    /// Parses `[sample]` for a spec of `algorithm`; every error names the key.
    pub fn parse(algorithm: Algorithm, t: &toml::Table) -> Result<Self> {
        let count = match t.get("count") {
            Some(toml::Value::Integer(n)) if *n >= 1 && *n <= u32::MAX as i64 => *n as u32,
            Some(other) => {
                return Err(Error::invalid(
                    "sample.count",
                    format!("`{}` must be a whole number of at least 1", show(other)),
                ))
            }
            None => {
                return Err(Error::invalid("sample.count", "is missing: say how many configurations to draw"))
            }
        };
        let method = match t.get("method") {
            None => Method::Sobol,
            Some(toml::Value::String(m)) if m == "sobol" => Method::Sobol,
            Some(toml::Value::String(m)) if m == "random" => Method::Random,
            Some(other) => {
                return Err(Error::invalid(
                    "sample.method",
                    format!("`{}` is not one of \"sobol\", \"random\"", show(other)),
                ))
            }
        };
        let mut settings = Vec::new();
        for (key, v) in t.iter().filter(|(k, _)| !["count", "method"].contains(&k.as_str())) {
            let at = format!("sample.{key}");
            if !algorithm.keys().contains(&key.as_str()) {
                return Err(Error::invalid(
                    at,
                    format!(
                        "is not a {} setting (nor count or method); the settings are: {}",
                        algorithm.title(),
                        algorithm.keys().join(", ")
                    ),
                ));
            }
            let toml::Value::Table(d) = v else {
                return Err(Error::invalid(
                    at,
                    format!(
                        "`{}` is one value; give {{ low = .., high = .. }} or {{ choices = [..] }}",
                        show(v)
                    ),
                ));
            };
            settings.push(SampledSetting { key: key.clone(), dist: dist(algorithm, key, &at, d)? });
        }
        if settings.is_empty() {
            return Err(Error::invalid(
                "sample",
                "samples no setting: add one, e.g. alpha = { low = 0.1, high = 1.0 }",
            ));
        }
        if method == Method::Sobol {
            if count > MAX_SOBOL_POINTS {
                return Err(Error::invalid(
                    "sample.count",
                    format!("{count} is more than the {MAX_SOBOL_POINTS} points a Sobol sample has; use method = \"random\""),
                ));
            }
            if settings.len() > MAX_SOBOL_SETTINGS {
                return Err(Error::invalid(
                    "sample",
                    format!(
                        "samples {} settings, more than the {MAX_SOBOL_SETTINGS} a Sobol sample has",
                        settings.len()
                    ),
                ));
            }
        }
        Ok(Self { count, method, settings })
    }

    /// The unit draw of point `i` in dimension `dim`, in `[0, 1)`.
    pub fn unit(&self, seed: u32, i: u32, dim: u32) -> f32 {
        match self.method {
            Method::Sobol => sobol_burley::sample(i, dim, rng::hash(seed, 0, 0, SOBOL_SEED_DRAW)),
            Method::Random => rng::unit_f32(rng::hash(seed, i, dim, SAMPLE_DRAW)),
        }
    }

    /// Point `i` (below [`Self::count`]) of the sample of sweep seed `seed`: a table of settings.
    pub fn point(&self, seed: u32, i: u32) -> toml::Table {
        self.settings
            .iter()
            .enumerate()
            .map(|(d, s)| (s.key.clone(), s.dist.value(self.unit(seed, i, d as u32) as f64)))
            .collect()
    }
}

fn dist(algorithm: Algorithm, key: &str, at: &str, d: &toml::Table) -> Result<Dist> {
    if let Some(choices) = d.get("choices") {
        if let Some(k) = d.keys().find(|k| *k != "choices") {
            return Err(Error::invalid(format!("{at}.{k}"), "goes with low and high, not with choices"));
        }
        let toml::Value::Array(list) = choices else {
            return Err(Error::invalid(
                format!("{at}.choices"),
                format!("`{}` is not a list", show(choices)),
            ));
        };
        if list.is_empty() {
            return Err(Error::invalid(format!("{at}.choices"), "is empty: give at least one value"));
        }
        for v in list {
            algorithm
                .settings(&toml::Table::from_iter([(key.to_string(), v.clone())]))
                .map_err(|e| e.in_spec(""))?;
        }
        return Ok(Dist::Choices(list.clone()));
    }
    if let Some(k) = d.keys().find(|k| !["low", "high", "log", "int"].contains(&k.as_str())) {
        return Err(Error::invalid(
            format!("{at}.{k}"),
            "is not a distribution key; give low, high and optionally log and int, or choices",
        ));
    }
    let num = |k: &str| -> Result<f64> {
        match d.get(k) {
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(toml::Value::Float(f)) if f.is_finite() => Ok(*f),
            Some(other) => {
                Err(Error::invalid(format!("{at}.{k}"), format!("`{}` is not a finite number", show(other))))
            }
            None => Err(Error::invalid(format!("{at}.{k}"), "is missing; a range has low and high")),
        }
    };
    let flag = |k: &str| -> Result<bool> {
        match d.get(k) {
            None => Ok(false),
            Some(toml::Value::Boolean(b)) => Ok(*b),
            Some(other) => {
                Err(Error::invalid(format!("{at}.{k}"), format!("`{}` is not true or false", show(other))))
            }
        }
    };
    let (low, high, log, int) = (num("low")?, num("high")?, flag("log")?, flag("int")?);
    if low >= high {
        return Err(Error::invalid(at, format!("low {low} must be below high {high}")));
    }
    if log && low <= 0.0 {
        return Err(Error::invalid(format!("{at}.low"), format!("{low} must be above 0 with log = true")));
    }
    match (kind(algorithm, key), int) {
        (Kind::Real, true) => {
            return Err(Error::invalid(
                format!("{at}.int"),
                format!("{key} takes any real number; drop int = true"),
            ))
        }
        (Kind::Whole, false) => {
            return Err(Error::invalid(at, format!("{key} takes whole numbers; add int = true")));
        }
        (Kind::Other, _) => {
            return Err(Error::invalid(at, format!("{key} is not a number; draw it with choices = [..]")));
        }
        _ => {}
    }
    if int && (low.fract() != 0.0 || high.fract() != 0.0) {
        return Err(Error::invalid(
            at,
            format!("low {low} and high {high} must be whole numbers with int = true"),
        ));
    }
    let dist = Dist::Range { low, high, log, int };
    // Both ends must be numbers the setting can hold (whether they make sense with the other
    // settings is checked configuration by configuration).
    for end in [low, high] {
        let v = if int { toml::Value::Integer(end as i64) } else { toml::Value::Float(end) };
        let t = toml::Table::from_iter([(key.to_string(), v)]);
        algorithm.settings(&t).map_err(|e| e.in_spec(""))?;
    }
    Ok(dist)
}

impl Dist {
    /// The value at unit draw `u` in `[0, 1)`.
    pub fn value(&self, u: f64) -> toml::Value {
        match self {
            Dist::Choices(list) => list[((u * list.len() as f64) as usize).min(list.len() - 1)].clone(),
            Dist::Range { low, high, log: _, int: true } => {
                let v = (low + u * (high - low + 1.0)).floor().min(*high);
                toml::Value::Integer(v as i64)
            }
            Dist::Range { low, high, log: true, int: false } => {
                toml::Value::Float((low.ln() + u * (high.ln() - low.ln())).exp().clamp(*low, *high))
            }
            Dist::Range { low, high, log: false, int: false } => toml::Value::Float(low + u * (high - low)),
        }
    }

    /// `v` moved by factor `f`, kept in the range (whole numbers stay whole); `None` for choices.
    pub fn scaled(&self, v: f64, f: f64) -> Option<toml::Value> {
        match self {
            Dist::Choices(_) => None,
            Dist::Range { low, high, int, .. } => {
                let x = (v * f).clamp(*low, *high);
                Some(if *int { toml::Value::Integer(x.round() as i64) } else { toml::Value::Float(x) })
            }
        }
    }
}
