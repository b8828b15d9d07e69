//! Sweep specs: the TOML file, its checks, and its expansion into configurations and runs with
//! stable ids and seeds. The format is documented in `docs/sweeps.md`.
//!
//! Expansion order (it fixes the ids, so it never changes): cases outermost, then the grid as an
//! odometer over its axes in alphabetical order (the last axis fastest), then repeats. Config `c`
//! has runs `c * repeats .. (c + 1) * repeats`; run `id`'s seed is
//! `rng::hash(sweep seed, id, 0, SEED_DRAW)` and its RNG stream is `id`, so a run's result depends
//! on the spec alone, never on batching, backend or shard.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::sample::{Dist, Sample};
use super::schedule::Schedule;
use crate::error::{printable, Error, Result};
use crate::kernels::MazeSet;
use crate::learn::Algorithm;
use crate::maze::{Maze, ParseOptions};
use crate::settings::Settings;
use crate::settings::{load_maze, show};

/// The `draw` slot of run seeds: no kernel draws with it, so seeds share no bits with any other draw.
pub const SEED_DRAW: u32 = 0x5357_4550;

/// Most configurations one spec may expand to (the check runs before anything is built).
pub const MAX_CONFIGS: u64 = 1_000_000;

/// Largest spec file [`Spec::load`] reads (16 MiB, far above any spec written by hand or script),
/// so an endless input (`/dev/zero`) or a wrong file ends there.
pub const MAX_SPEC_BYTES: u64 = 16 << 20;

/// Most values one range may produce.
const MAX_RANGE: u64 = 100_000;

/// One configuration: settings shared by its `repeats` runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// 1-based index into the spec's cases, when it has cases.
    pub case: Option<u32>,
    /// Every setting of its runs: the spec's `fixed` table, its grid point and its case together
    /// (each setting comes from one of them), the rest at their defaults; validated.
    pub settings: Settings,
}

/// One run: a configuration and a repeat, with its seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Run {
    /// The run's id, `config * repeats + repeat`; also its RNG stream.
    pub id: u32,
    /// The 0-based index of its configuration in [`Spec::configs`].
    pub config: u32,
    /// The 0-based repeat within the configuration (below [`Spec::repeats`]).
    pub repeat: u32,
    /// The run's seed, [`run_seed`] of the sweep seed and the id.
    pub seed: u32,
}

/// The mazes of a spec's batches of one maze key ([`Settings::maze_key`]), loaded or generated
/// once.
#[derive(Clone, Debug)]
pub struct SpecMaze {
    /// The maze as parsed from its file (or built-in name); a training pool's first maze.
    pub maze: Maze,
    /// The training mazes' device tables (transitions, start candidates).
    pub set: MazeSet,
    /// The training pool (empty: the one maze `maze`).
    pub pool: Vec<Maze>,
    /// The evaluation pool (may be empty).
    pub eval: Vec<Maze>,
}

impl SpecMaze {
    /// The mazes the batch trains on.
    pub fn train(&self) -> &[Maze] {
        if self.pool.is_empty() {
            std::slice::from_ref(&self.maze)
        } else {
            &self.pool
        }
    }

    /// True when the mazes are generated from the settings (no file to stamp).
    pub fn generated(&self) -> bool {
        !self.pool.is_empty()
    }
}

/// A parsed, checked and expanded spec.
#[derive(Clone, Debug)]
pub struct Spec {
    /// The spec's `algorithm`: `q` or `dqn`.
    pub algorithm: Algorithm,
    /// The spec's `name`; its path (the `origin` given to [`Spec::parse`]) when it sets none.
    pub name: String,
    /// The spec's `seed` (default 0), the sweep seed every run's seed is drawn from.
    pub seed: u32,
    /// The spec's `repeats` (default 1, at least 1): runs, each with its own seed, per configuration.
    pub repeats: u32,
    /// The configurations in expansion order (cases, then the grid, see the module docs).
    pub configs: Vec<Config>,
    /// The spec's `[sample]` section, when it draws configurations.
    pub sample: Option<Sample>,
    /// The spec's `[schedule]` ([`Schedule::Full`] without one).
    pub schedule: Schedule,
    /// By the `maze` setting's value.
    pub mazes: BTreeMap<String, SpecMaze>,
    /// The file as written (copied into the output folder).
    pub text: String,
    /// A digest of everything that decides the results (settings, seeds, maze cells), so a resume
    /// or merge can refuse results of another spec. Comments and formatting do not change it.
    pub hash: String,
}

/// A run's seed from the sweep seed and the run id.
pub fn run_seed(sweep_seed: u32, id: u32) -> u32 {
    crate::rng::hash(sweep_seed, id, 0, SEED_DRAW)
}

fn one() -> u32 {
    1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    #[allow(dead_code)] // checked before this parse
    algorithm: String,
    name: Option<String>,
    #[allow(dead_code)] // free text for people
    description: Option<String>,
    #[serde(default)]
    seed: u32,
    #[serde(default = "one")]
    repeats: u32,
    #[serde(default)]
    fixed: toml::Table,
    #[serde(default)]
    grid: toml::Table,
    cases: Option<toml::Value>,
    sample: Option<toml::Table>,
    schedule: Option<toml::Table>,
}

/// One grid axis: each value is a table of settings (one setting for a plain axis, several for a
/// named bundle).
struct Axis {
    name: String,
    values: Vec<toml::Table>,
}

impl Spec {
    /// Reads (at most [`MAX_SPEC_BYTES`]) and expands the spec at `path`. Maze paths are relative
    /// to the current folder.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::io::read_text(path, MAX_SPEC_BYTES, "a sweep spec")?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and expands spec `text`; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        Self::parse_with(text, origin, true)
    }

    /// Parses and expands spec `text` without loading its mazes, to check a folder's records
    /// against the settings it gives (`sweep merge` and `summary` run where the mazes may not be):
    /// [`Self::mazes`] is empty and [`Self::hash`] is empty.
    pub fn parse_settings(text: &str, origin: &str) -> Result<Self> {
        Self::parse_with(text, origin, false)
    }

    fn parse_with(text: &str, origin: &str, with_mazes: bool) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Error::invalid(origin, e.to_string()))?;
        check_printable(&table, "")?;
        let algorithm = match table.get("algorithm") {
            None => {
                return Err(Error::invalid(
                    "algorithm",
                    format!("{origin} sets none; add `algorithm = \"q\"` or `algorithm = \"dqn\"`"),
                ))
            }
            Some(toml::Value::String(a)) if a == "q" => Algorithm::Q,
            Some(toml::Value::String(a)) if a == "dqn" => Algorithm::Dqn,
            Some(other) => {
                return Err(Error::invalid(
                    "algorithm",
                    format!("`{}` is not one of \"q\", \"dqn\"", show(other)),
                ))
            }
        };
        let raw: RawSpec = toml::from_str(text).map_err(|e| Error::invalid(origin, e.to_string()))?;
        if raw.repeats == 0 {
            return Err(Error::invalid("repeats", "must be at least 1"));
        }
        check_keys(algorithm, "fixed", &raw.fixed)?;
        let axes = raw.grid.iter().map(|(k, v)| axis(algorithm, k, v)).collect::<Result<Vec<_>>>()?;
        let cases = match &raw.cases {
            None => vec![],
            Some(v) => cases(algorithm, v)?,
        };
        let sample = raw.sample.as_ref().map(|t| Sample::parse(algorithm, t)).transpose()?;
        let schedule = Schedule::parse(algorithm, raw.schedule.as_ref())?;
        check_disjoint(&raw.fixed, &axes, &cases, sample.as_ref())?;
        let mut n_configs = cases.len().max(1) as u64;
        for a in &axes {
            n_configs = n_configs.saturating_mul(a.values.len() as u64);
        }
        let points = sample.as_ref().map_or(1, |s| s.count);
        n_configs = n_configs.saturating_mul(points as u64);
        if n_configs > MAX_CONFIGS {
            return Err(Error::invalid(
                "grid",
                format!("expands to {n_configs} configurations, more than {MAX_CONFIGS}; split the sweep"),
            ));
        }
        if n_configs * raw.repeats as u64 > u32::MAX as u64 {
            return Err(Error::invalid(
                "repeats",
                format!(
                    "{n_configs} configurations x {} repeats = {} runs, more than a sweep can number \
                     ({}, ids are 32-bit); lower repeats or split the sweep",
                    raw.repeats,
                    n_configs * raw.repeats as u64,
                    u32::MAX
                ),
            ));
        }
        let mut configs = Vec::with_capacity(n_configs as usize);
        let case_list: Vec<Option<(u32, &toml::Table)>> = if cases.is_empty() {
            vec![None]
        } else {
            cases.iter().enumerate().map(|(i, c)| Some((i as u32 + 1, c))).collect()
        };
        for case in &case_list {
            let mut point = vec![0usize; axes.len()];
            loop {
                for i in 0..points {
                    let drawn = sample.as_ref().map(|s| (i, s.point(raw.seed, i)));
                    let at = configs.len();
                    configs.push(config(algorithm, &raw.fixed, &axes, &point, *case, drawn.as_ref(), at)?);
                }
                if !advance(&mut point, &axes) {
                    break;
                }
            }
        }
        check_schedule(&schedule, sample.as_ref(), &configs)?;
        let (mazes, hash) = if with_mazes {
            let mazes = load_mazes(&configs)?;
            let hash = digest(algorithm, &raw, &configs, &mazes, &schedule);
            (mazes, hash)
        } else {
            (BTreeMap::new(), String::new())
        };
        Ok(Self {
            algorithm,
            name: raw.name.unwrap_or_else(|| printable(origin, false).into_owned()),
            seed: raw.seed,
            repeats: raw.repeats,
            configs,
            sample,
            schedule,
            mazes,
            text: text.to_string(),
            hash,
        })
    }

    /// Runs in the whole sweep.
    pub fn total_runs(&self) -> u32 {
        self.configs.len() as u32 * self.repeats
    }

    /// Run `id` (below [`Self::total_runs`]).
    pub fn run(&self, id: u32) -> Run {
        Run { id, config: id / self.repeats, repeat: id % self.repeats, seed: run_seed(self.seed, id) }
    }

    /// The settings of run `id`.
    pub fn settings(&self, id: u32) -> &Settings {
        &self.configs[(id / self.repeats) as usize].settings
    }
}

fn check_keys(algorithm: Algorithm, section: &str, table: &toml::Table) -> Result<()> {
    match table.keys().find(|k| !algorithm.keys().contains(&k.as_str())) {
        Some(k) => Err(unknown(algorithm, &format!("{section}.{k}"))),
        None => Ok(()),
    }
}

/// The odometer step over the grid (last axis fastest); false after the last point.
fn advance(point: &mut [usize], axes: &[Axis]) -> bool {
    for i in (0..axes.len()).rev() {
        point[i] += 1;
        if point[i] < axes[i].values.len() {
            return true;
        }
        point[i] = 0;
    }
    false
}

fn config(
    algorithm: Algorithm,
    fixed: &toml::Table,
    axes: &[Axis],
    point: &[usize],
    case: Option<(u32, &toml::Table)>,
    drawn: Option<&(u32, toml::Table)>,
    index: usize,
) -> Result<Config> {
    let mut table = fixed.clone();
    let mut label = Vec::new();
    if let Some((i, values)) = drawn {
        table.extend(values.iter().map(|(k, v)| (k.clone(), v.clone())));
        label.push(format!("sample point {i}"));
    }
    for (axis, &i) in axes.iter().zip(point) {
        table.extend(axis.values[i].iter().map(|(k, v)| (k.clone(), v.clone())));
        label.push(match axis.values[i].get(&axis.name) {
            Some(v) => format!("{} = {}", axis.name, show(v)),
            None => format!("{} #{}", axis.name, i + 1),
        });
    }
    if let Some((n, c)) = case {
        table.extend(c.iter().map(|(k, v)| (k.clone(), v.clone())));
        label.insert(0, format!("case {n}"));
    }
    let context = if label.is_empty() {
        format!("configuration {index}")
    } else {
        format!("configuration {index}: {}", label.join(", "))
    };
    let s = algorithm.settings(&table).map_err(|e| e.in_spec(""))?;
    s.validate().map_err(|e| e.in_spec(&context))?;
    Ok(Config { case: case.map(|(n, _)| n), settings: s })
}

/// The error for a key this algorithm does not have, listing those it has.
fn unknown(algorithm: Algorithm, at: &str) -> Error {
    Error::invalid(
        at,
        format!("is not a {} setting; the settings are: {}", algorithm.title(), algorithm.keys().join(", ")),
    )
}

/// A `[grid]` entry: a setting with a list or a range of values, or a named bundle whose values are
/// tables of settings that change together.
fn axis(algorithm: Algorithm, name: &str, v: &toml::Value) -> Result<Axis> {
    let at = format!("grid.{name}");
    let is_setting = algorithm.keys().contains(&name);
    let values: Vec<toml::Table> = match v {
        toml::Value::Array(items) if items.is_empty() => {
            return Err(Error::invalid(at, "is an empty list: an axis with no values makes no runs"))
        }
        toml::Value::Array(items) if is_setting => {
            items.iter().map(|x| toml::Table::from_iter([(name.to_string(), x.clone())])).collect()
        }
        toml::Value::Table(t) if is_setting => range(&at, t, whole_setting(algorithm, name))?
            .into_iter()
            .map(|x| toml::Table::from_iter([(name.to_string(), x)]))
            .collect(),
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, x)| match x {
                toml::Value::Table(t) => check_keys(algorithm, &format!("{at}[{i}]"), t).map(|_| t.clone()),
                _ => Err(unknown(algorithm, &at)),
            })
            .collect::<Result<_>>()?,
        _ if is_setting => {
            return Err(Error::invalid(
                at,
                format!(
                    "`{}` is one value; give a list like [a, b] or a range, or move it to [fixed]",
                    show(v)
                ),
            ))
        }
        _ => return Err(unknown(algorithm, &at)),
    };
    Ok(Axis { name: name.to_string(), values })
}

/// True when setting `name` takes whole numbers only (it reads 1 but not 1.5).
fn whole_setting(algorithm: Algorithm, name: &str) -> bool {
    let one = |v: toml::Value| algorithm.settings(&toml::Table::from_iter([(name.to_string(), v)])).is_ok();
    one(toml::Value::Integer(1)) && !one(toml::Value::Float(1.5))
}

/// `{ start, stop, step }` (stop included when reached) or `{ start, stop, count }` (evenly spaced,
/// both ends included; `count = 1` needs `start = stop`). All-integer bounds and step give
/// integers. `whole`: the setting takes whole numbers, so every value must be one.
fn range(at: &str, t: &toml::Table, whole: bool) -> Result<Vec<toml::Value>> {
    if let Some(k) = t.keys().find(|k| !["start", "stop", "step", "count"].contains(&k.as_str())) {
        return Err(Error::invalid(
            format!("{at}.{k}"),
            "is not a range key; a range has start, stop and step or count",
        ));
    }
    let num = |k: &str| -> Result<f64> {
        match t.get(k) {
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(toml::Value::Float(f)) if whole && f.is_finite() && f.fract() != 0.0 => Err(Error::invalid(
                format!("{at}.{k}"),
                format!("{f} is not a whole number; this setting takes whole numbers, so start, stop and step must be whole"),
            )),
            Some(toml::Value::Float(f)) if f.is_finite() => Ok(*f),
            Some(toml::Value::Float(f)) => {
                Err(Error::invalid(format!("{at}.{k}"), format!("`{f}` is not a finite number")))
            }
            Some(other) => {
                Err(Error::invalid(format!("{at}.{k}"), format!("`{}` is not a finite number", show(other))))
            }
            None => Err(Error::invalid(
                format!("{at}.{k}"),
                "is missing; a range has start, stop and step or count",
            )),
        }
    };
    let (start, stop) = (num("start")?, num("stop")?);
    let ints = ["start", "stop", "step"].iter().all(|k| !matches!(t.get(*k), Some(toml::Value::Float(_))));
    let values: Vec<f64> = match (t.get("step"), t.get("count")) {
        (Some(_), Some(_)) | (None, None) => {
            return Err(Error::invalid(at, "a range takes exactly one of step and count"));
        }
        (Some(_), None) => {
            let step = num("step")?;
            if step == 0.0 || (stop - start) * step < 0.0 {
                return Err(Error::invalid(
                    format!("{at}.step"),
                    format!("{step} never goes from {start} to {stop}"),
                ));
            }
            // A hair of slack so 0.1..0.5 by 0.1 includes 0.5 despite binary rounding.
            let n = ((stop - start) / step + 1e-9).floor() as u64 + 1;
            if n > MAX_RANGE {
                return Err(Error::invalid(at, format!("makes {n} values, more than {MAX_RANGE}")));
            }
            (0..n).map(|i| start + i as f64 * step).collect()
        }
        (None, Some(c)) => {
            let count = match c {
                toml::Value::Integer(n) if (1..=MAX_RANGE as i64).contains(n) => *n as u64,
                other => {
                    return Err(Error::invalid(
                        format!("{at}.count"),
                        format!("`{}` must be a whole number in 1..={MAX_RANGE}", show(other)),
                    ))
                }
            };
            if count == 1 && start != stop {
                return Err(Error::invalid(
                    format!("{at}.count"),
                    format!(
                        "1 gives one value, but start ({start}) and stop ({stop}) differ; give start = stop, \
                         or a list such as [{start}]"
                    ),
                ));
            }
            let span = if count > 1 { (stop - start) / (count - 1) as f64 } else { 0.0 };
            (0..count).map(|i| if i + 1 == count { stop } else { start + i as f64 * span }).collect()
        }
    };
    if whole {
        if let Some(x) = values.iter().find(|x| x.fract() != 0.0) {
            return Err(Error::invalid(
                format!("{at}.count"),
                format!("spaces the values {start}..{stop} so that one is {x}, not whole; this setting takes whole numbers"),
            ));
        }
    }
    // Integer bounds give integers (for episodes, max_steps, ...) when every value is whole, and so
    // does a setting that takes whole numbers only.
    let whole = (ints || whole) && values.iter().all(|x| x.fract() == 0.0 && x.abs() < 9e15);
    Ok(values
        .into_iter()
        .map(|x| if whole { toml::Value::Integer(x as i64) } else { toml::Value::Float(x) })
        .collect())
}

/// `[cases]` as a table of equal-length lists (zipped: case i takes element i of each), or
/// `[[cases]]` as a list of tables.
fn cases(algorithm: Algorithm, v: &toml::Value) -> Result<Vec<toml::Table>> {
    let list: Vec<toml::Table> = match v {
        toml::Value::Table(t) => {
            check_keys(algorithm, "cases", t)?;
            let mut len = None;
            for (k, v) in t {
                let n = v
                    .as_array()
                    .ok_or_else(|| {
                        Error::invalid(format!("cases.{k}"), format!("`{}` is not a list", show(v)))
                    })?
                    .len();
                match len {
                    None => len = Some((k, n)),
                    Some((k0, n0)) if n0 != n => {
                        return Err(Error::invalid(
                            format!("cases.{k}"),
                            format!("has {n} values but cases.{k0} has {n0}; every case list needs one value per case"),
                        ))
                    }
                    _ => {}
                }
            }
            let n = len.map_or(0, |(_, n)| n);
            (0..n)
                .map(|i| {
                    t.iter().map(|(k, v)| (k.clone(), v.as_array().expect("checked")[i].clone())).collect()
                })
                .collect()
        }
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, x)| match x {
                toml::Value::Table(t) => check_keys(algorithm, &format!("cases[{i}]"), t).map(|_| t.clone()),
                other => Err(Error::invalid(
                    format!("cases[{i}]"),
                    format!("`{}` is not a table of settings", show(other)),
                )),
            })
            .collect::<Result<_>>()?,
        other => {
            return Err(Error::invalid(
                "cases",
                format!("`{}` is neither a table of lists nor a list of tables", show(other)),
            ))
        }
    };
    if list.is_empty() {
        return Err(Error::invalid("cases", "holds no case: remove it or give at least one"));
    }
    Ok(list)
}

/// Refuses control characters (ESC, NUL, CR, newline, ...) in the keys and strings of spec table
/// `table` (at `at`): names, settings and labels reach terminals, messages and `summary.md`, where
/// they would act raw. Only the top-level `description` (free text, never shown) may hold newlines
/// and tabs.
fn check_printable(table: &toml::Table, at: &str) -> Result<()> {
    fn refuse(at: &str, what: &str, c: char) -> Error {
        Error::invalid(
            at,
            format!(
                "{what} holds the control character {} (U+{:04X}); a spec's keys and strings must be \
                 printable text",
                c.escape_debug(),
                c as u32
            ),
        )
    }
    fn value(v: &toml::Value, at: &str, free_text: bool) -> Result<()> {
        match v {
            toml::Value::String(s) => {
                match s.chars().find(|&c| c.is_control() && !(free_text && (c == '\n' || c == '\t'))) {
                    Some(c) => Err(refuse(at, "its value", c)),
                    None => Ok(()),
                }
            }
            toml::Value::Array(items) => {
                items.iter().enumerate().try_for_each(|(i, x)| value(x, &format!("{at}[{i}]"), false))
            }
            toml::Value::Table(t) => check_printable(t, at),
            _ => Ok(()),
        }
    }
    for (k, v) in table {
        let here = if at.is_empty() {
            printable(k, false).into_owned()
        } else {
            format!("{at}.{}", printable(k, false))
        };
        if let Some(c) = k.chars().find(|c| c.is_control()) {
            return Err(refuse(&here, "the key", c));
        }
        value(v, &here, at.is_empty() && k == "description")?;
    }
    Ok(())
}

/// A setting may come from one place only: [fixed], one grid axis, or the cases.
fn check_disjoint(
    fixed: &toml::Table,
    axes: &[Axis],
    cases: &[toml::Table],
    sample: Option<&Sample>,
) -> Result<()> {
    let mut owner: BTreeMap<String, String> = BTreeMap::new();
    let mut claim = |key: &str, by: String| -> Result<()> {
        match owner.get(key) {
            Some(first) if *first != by => Err(Error::invalid(
                key,
                format!("is set by both {first} and {by}; set each setting in one place"),
            )),
            _ => {
                owner.insert(key.to_string(), by);
                Ok(())
            }
        }
    };
    for k in fixed.keys() {
        claim(k, "[fixed]".into())?;
    }
    for a in axes {
        for k in a.values.iter().flat_map(|t| t.keys()) {
            claim(k, format!("grid.{}", a.name))?;
        }
    }
    for k in cases.iter().flat_map(|t| t.keys()) {
        claim(k, "[cases]".into())?;
    }
    for s in sample.iter().flat_map(|s| &s.settings) {
        claim(&s.key, "[sample]".into())?;
    }
    Ok(())
}

/// The checks a halving or PBT schedule needs of the configurations: one budget for all, a
/// greedy-path check at every boundary (a batch pauses only at checks, see
/// [`crate::qlearn::QBatch::advance`]), and for PBT sampled settings that a running agent can
/// change (not its batch or its saved state's layout) and a population of at least two.
fn check_schedule(schedule: &Schedule, sample: Option<&Sample>, configs: &[Config]) -> Result<()> {
    if *schedule == Schedule::Full {
        return Ok(());
    }
    let kind = schedule.name();
    let budget = configs[0].settings.budget();
    if let Some(c) = configs.iter().position(|c| c.settings.budget() != budget) {
        return Err(Error::invalid(
            "schedule",
            format!(
                "a {kind} schedule needs one budget for every configuration, but configuration {c} has {} \
                 episodes and configuration 0 has {budget}",
                configs[c].settings.budget()
            ),
        ));
    }
    for b in schedule.boundaries(budget).into_iter().filter(|&b| b < budget) {
        if let Some(c) =
            configs.iter().position(|c| c.settings.check_every() == 0 || b % c.settings.check_every() != 0)
        {
            return Err(Error::invalid(
                "check_every",
                format!(
                    "{} (configuration {c}) does not check the greedy path at episode {b}, a boundary of the {kind} \
                     schedule; make every boundary a multiple of check_every",
                    configs[c].settings.check_every()
                ),
            ));
        }
    }
    if let Schedule::Pbt(_) = schedule {
        let Some(sample) = sample else {
            return Err(Error::invalid(
                "schedule",
                "a pbt schedule perturbs sampled settings: add a [sample] section",
            ));
        };
        if configs.len() < 2 {
            return Err(Error::invalid("sample.count", "a pbt population needs at least two configurations"));
        }
        let base = &configs[0].settings;
        for s in &sample.settings {
            let other = match &s.dist {
                Dist::Choices(list) => {
                    list.iter().find_map(|v| base.with(&s.key, v).ok().filter(|o| o != base))
                }
                Dist::Range { low, high, int, .. } => {
                    let v =
                        |x: f64| if *int { toml::Value::Integer(x as i64) } else { toml::Value::Float(x) };
                    [*low, *high]
                        .into_iter()
                        .find_map(|x| base.with(&s.key, &v(x)).ok().filter(|o| o != base))
                }
            };
            if let Some(other) = other {
                if other.layout_key() != base.layout_key() {
                    return Err(Error::invalid(
                        format!("sample.{}", s.key),
                        "changes what a batch shares or how an agent's state is laid out, so a pbt member cannot \
                         change it while training; fix it, or use a halving schedule",
                    ));
                }
            }
        }
    }
    Ok(())
}

fn load_mazes(configs: &[Config]) -> Result<BTreeMap<String, SpecMaze>> {
    let keys: BTreeMap<String, &Config> = configs.iter().map(|c| (c.settings.maze_key(), c)).collect();
    let mut mazes = BTreeMap::new();
    for (key, config) in keys {
        let (pool, eval) = match config.settings.as_dqn() {
            Some(d) => d.pools().map_err(|e| e.in_spec(""))?,
            None => (None, Vec::new()),
        };
        let pool = pool.unwrap_or_default();
        let name = config.settings.maze();
        let maze = match pool.first() {
            Some(m) => m.clone(),
            // A spec names the setting by its key (`maze`), never as a flag.
            None => load_maze(name, &ParseOptions::default()).map_err(|e| e.in_spec(""))?,
        };
        let set = if pool.is_empty() { MazeSet::single(&maze)? } else { MazeSet::new(&pool)? };
        if set.descs.iter().any(|d| d.n_open == 0)
            && configs.iter().any(|c| c.settings.maze_key() == key && c.settings.random_start())
        {
            let key = match configs[0].settings.algorithm() {
                Algorithm::Q => "random_start",
                Algorithm::Dqn => "fixed_start",
            };
            return Err(Error::invalid(
                key,
                format!("maze {name} has no open non-goal cell to start on (random starts need one)"),
            ));
        }
        mazes.insert(key, SpecMaze { maze, set, pool, eval });
    }
    Ok(mazes)
}

/// 64-bit FNV-1a, as 16 hex digits.
pub fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn digest(
    algorithm: Algorithm,
    raw: &RawSpec,
    configs: &[Config],
    mazes: &BTreeMap<String, SpecMaze>,
    schedule: &Schedule,
) -> String {
    let settings: Vec<(Option<u32>, &Settings)> = configs.iter().map(|c| (c.case, &c.settings)).collect();
    // Generated pools are a function of the settings, which the identity holds.
    let cells: Vec<(&String, String)> =
        mazes.iter().filter(|(_, m)| !m.generated()).map(|(k, m)| (k, m.maze.to_digits())).collect();
    let mut identity = serde_json::json!({
        "algorithm": algorithm.name(),
        "seed": raw.seed,
        "repeats": raw.repeats,
        "configs": settings,
        "mazes": cells,
    });
    // A full sweep's hash is what it was before schedules existed, so its folders still resume.
    if *schedule != Schedule::Full {
        identity["schedule"] = serde_json::to_value(&raw.schedule).unwrap_or_default();
    }
    fnv1a(identity.to_string().as_bytes())
}
