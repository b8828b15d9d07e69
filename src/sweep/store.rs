//! A sweep's output folder: `spec.toml` (the spec as given), `manifest.json` (which spec and shard
//! the results belong to) and `runs.jsonl` (one JSON line per finished run, appended a batch at a
//! time and fsynced, so a crash loses at most the batch in flight).
//!
//! A line's fields are deterministic (a pure function of the spec) except `timing`, which holds
//! wall times and the device: compare results without it.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use serde::ser::SerializeMap;

use super::shard::Shard;
use super::spec::Spec;
use crate::error::{Error, Result};
use crate::learn::{Algorithm, Metric, Outcome, Place};
use crate::settings::Settings;

/// The copy of the spec a folder was started with, byte for byte as given.
pub const SPEC_FILE: &str = "spec.toml";
/// The folder's [`Manifest`] as pretty-printed JSON.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The finished runs, one [`RunRecord`] JSON object per line.
pub const RUNS_FILE: &str = "runs.jsonl";
/// The manifest's `format`, bumped when the layout changes.
pub const FORMAT: &str = "mazerl-sweep/1";

/// What the results in a folder belong to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// JSON key `format`: the layout version, [`FORMAT`]; another value is refused on read.
    pub format: String,
    /// JSON key `name`: the spec's `name` (the spec's path when it sets none).
    pub name: String,
    /// JSON key `algorithm`: `q` or `dqn`.
    pub algorithm: String,
    /// [`Spec::hash`]: results of two folders can be joined only when these agree.
    pub spec_hash: String,
    /// JSON key `total_runs`: runs of the whole sweep (configurations x repeats), not of the shard.
    pub total_runs: u32,
    /// JSON key `configs`: configurations the spec expands to.
    pub configs: u32,
    /// JSON key `repeats`: runs (seeds) per configuration.
    pub repeats: u32,
    /// JSON key `seed`: the sweep seed every run's seed is drawn from.
    pub seed: u32,
    /// `None`: the whole sweep.
    pub shard: Option<Shard>,
    /// JSON key `mazerl_version`: the crate version of the mazerl that wrote the folder.
    pub mazerl_version: String,
    /// JSON key `mazes`: each maze the spec names (its `maze` value), with where it was read and a
    /// digest of its cells, so a changed maze is told apart from an edited spec. Absent in folders
    /// written before it was recorded.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub mazes: BTreeMap<String, MazeStamp>,
}

/// Which file a spec's maze was read from and what it held, as recorded in the manifest.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MazeStamp {
    /// JSON key `file`: where the `maze` value was resolved ([`maze_file`]).
    pub file: String,
    /// JSON key `cells`: [`super::spec::fnv1a`] of the maze's digits.
    pub cells: String,
}

/// Where a spec's `maze` value is read from, as a message shows it: an absolute path as is, a
/// relative one with the folder it was resolved from, the built-in paper maze by that name.
pub fn maze_file(name: &str) -> String {
    let path = Path::new(name);
    if name == crate::settings::PAPER_MAZE_PATH && !path.exists() {
        return format!("the built-in {name}");
    }
    if path.is_absolute() {
        return name.to_string();
    }
    match std::env::current_dir() {
        Ok(cwd) => {
            format!("{} (resolved from the current folder {})", cwd.join(path).display(), cwd.display())
        }
        Err(_) => name.to_string(),
    }
}

/// The stamps of `spec`'s mazes.
fn maze_stamps(spec: &Spec) -> BTreeMap<String, MazeStamp> {
    spec.mazes
        .iter()
        .map(|(name, m)| {
            let stamp =
                MazeStamp { file: maze_file(name), cells: super::spec::fnv1a(m.maze.to_digits().as_bytes()) };
            (name.clone(), stamp)
        })
        .collect()
}

/// When `spec`'s hash differs from the manifest's because a maze's cells changed: a message
/// naming each such maze, where it was read at the start and where now. `None` when every maze
/// the manifest recorded is unchanged (the settings differ), or the manifest records none.
pub fn changed_mazes(spec: &Spec, manifest: &Manifest) -> Option<String> {
    let now = maze_stamps(spec);
    let changed: Vec<String> = now
        .iter()
        .filter_map(|(name, stamp)| {
            let then = manifest.mazes.get(name)?;
            (then.cells != stamp.cells).then(|| {
                format!(
                    "maze \"{name}\" was read from {} at the start but {} now holds other cells",
                    then.file, stamp.file
                )
            })
        })
        .collect();
    (!changed.is_empty()).then(|| changed.join("; "))
}

impl Manifest {
    /// The manifest of `spec`'s folder for `shard` (`None`: the whole sweep).
    pub fn new(spec: &Spec, shard: Option<Shard>) -> Self {
        Self {
            format: FORMAT.into(),
            name: spec.name.clone(),
            algorithm: spec.algorithm.name().into(),
            spec_hash: spec.hash.clone(),
            total_runs: spec.total_runs(),
            configs: spec.configs.len() as u32,
            repeats: spec.repeats,
            seed: spec.seed,
            shard,
            mazerl_version: env!("CARGO_PKG_VERSION").into(),
            mazes: maze_stamps(spec),
        }
    }

    /// Runs this folder is meant to hold.
    pub fn expected(&self, id: u32) -> bool {
        id < self.total_runs && self.shard.is_none_or(|s| s.contains(id))
    }

    /// How many runs this folder is meant to hold: `total_runs`, or the ids of its shard.
    pub fn expected_count(&self) -> u32 {
        match self.shard {
            None => self.total_runs,
            // Ids k, k + n, k + 2n, ... below the total.
            Some(s) => {
                ((self.total_runs as u64 + s.count as u64 - 1 - s.index as u64) / s.count as u64) as u32
            }
        }
    }
}

/// A learning curve, thinned for runs.jsonl: the mean over windows of `every` episodes (window i
/// covers episodes `i * every .. (i + 1) * every`) of the recorded steps per episode and, for
/// DQN, the mean minibatch loss. Deterministic.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curve {
    /// JSON key `every`: episodes per window (at least 1).
    pub every: u32,
    /// JSON key `steps`: mean steps per recorded episode, one per window; `None` for a window
    /// without a recorded episode.
    pub steps: Vec<Option<f64>>,
    /// JSON key `loss` (DQN only, absent for Q-learning): mean loss per window; `None` for a
    /// window without a recorded loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<Vec<Option<f64>>>,
}

/// Windows a curve is thinned to.
pub const CURVE_WINDOWS: u32 = 50;

impl Curve {
    /// Thins `points` (episode, steps, loss) of a run of `episodes` episodes.
    pub fn thin(
        episodes: u32,
        points: impl Iterator<Item = (u32, u32, Option<f32>)>,
        with_loss: bool,
    ) -> Self {
        let every = episodes.div_ceil(CURVE_WINDOWS).max(1);
        let n = episodes.div_ceil(every).max(1) as usize;
        let mut steps = vec![(0.0f64, 0u32); n];
        let mut loss = vec![(0.0f64, 0u32); n];
        for (e, st, l) in points {
            let i = (e / every) as usize;
            if i < n {
                steps[i].0 += st as f64;
                steps[i].1 += 1;
                if let Some(l) = l {
                    loss[i].0 += l as f64;
                    loss[i].1 += 1;
                }
            }
        }
        let mean = |v: &[(f64, u32)]| v.iter().map(|&(s, k)| (k > 0).then(|| s / k as f64)).collect();
        Self { every, steps: mean(&steps), loss: with_loss.then(|| mean(&loss)) }
    }
}

/// Machine-dependent facts of a run: they differ between two runs of the same spec. A record's
/// `timing` object also holds the outcome's machine-dependent fields ([`Place::Timing`]:
/// `converged_seconds`, DQN's `agent_seconds`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Where the batch ran: `cpu` or `gpu`.
    pub backend: String,
    /// The GPU adapter's name, or the CPU path's (`cpu (N threads)`).
    pub adapter: String,
    /// True when the adapter is a software one (llvmpipe/lavapipe): its times are not a GPU's.
    pub software_adapter: bool,
    /// Runs trained together with this one.
    pub batch_runs: u32,
    /// Wall seconds of the batch's training, from its first dispatch to its end.
    pub batch_seconds: f64,
}

/// One line of runs.jsonl: `id`, `config`, `case`, `repeat`, `seed`, `settings`, `metrics` (the
/// outcome's [`Place::Metrics`] fields of its learner), `curve` and `timing` ([`Timing`] and the
/// outcome's [`Place::Timing`] fields).
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    /// JSON key `id`: the run's id in the sweep, `config * repeats + repeat`; also its RNG stream.
    pub id: u32,
    /// JSON key `config`: the 0-based configuration index in expansion order.
    pub config: u32,
    /// JSON key `case`: the configuration's 1-based case, `null` when the spec has no cases.
    pub case: Option<u32>,
    /// JSON key `repeat`: the 0-based repeat within the configuration.
    pub repeat: u32,
    /// JSON key `seed`: the run's seed, [`super::spec::run_seed`] of the sweep seed and the id.
    pub seed: u32,
    /// JSON key `settings`: every setting of the run, by its spec key.
    pub settings: Settings,
    /// What the run did (JSON keys `metrics` and, for its machine-dependent fields, `timing`).
    pub outcome: Outcome,
    /// JSON key `curve`: the thinned learning curve (`every` 0 and no windows when a line has none).
    pub curve: Curve,
    /// JSON key `timing`: the machine-dependent times and device; leave it out when comparing.
    pub timing: Timing,
}

impl RunRecord {
    /// The learner of the run.
    pub fn algorithm(&self) -> Algorithm {
        self.settings.algorithm()
    }

    /// True when the two records hold the same result: equal but for machine-dependent fields.
    pub fn same_result(&self, other: &RunRecord) -> bool {
        let deterministic = |r: &RunRecord| {
            let mut outcome = Outcome::default();
            outcome.take(&r.outcome, |m| m.record == Place::Metrics);
            RunRecord { outcome, timing: other.timing.clone(), ..r.clone() }
        };
        deterministic(self) == deterministic(other)
    }
}

/// A record's `timing` object.
struct TimingView<'a>(&'a RunRecord);

impl Serialize for TimingView<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let (r, t) = (self.0, &self.0.timing);
        let mut map = s.serialize_map(None)?;
        map.serialize_entry("backend", &t.backend)?;
        map.serialize_entry("adapter", &t.adapter)?;
        map.serialize_entry("software_adapter", &t.software_adapter)?;
        map.serialize_entry("batch_runs", &t.batch_runs)?;
        map.serialize_entry("batch_seconds", &t.batch_seconds)?;
        let a = r.algorithm();
        let keep = |m: &Metric| m.recorded(a, Place::Timing);
        r.outcome.write_entries(&mut map, keep)?;
        map.end()
    }
}

impl Serialize for RunRecord {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let a = self.algorithm();
        let keep = |m: &Metric| m.recorded(a, Place::Metrics);
        let mut map = s.serialize_map(None)?;
        map.serialize_entry("id", &self.id)?;
        map.serialize_entry("config", &self.config)?;
        map.serialize_entry("case", &self.case)?;
        map.serialize_entry("repeat", &self.repeat)?;
        map.serialize_entry("seed", &self.seed)?;
        map.serialize_entry("settings", &self.settings)?;
        map.serialize_entry("metrics", &self.outcome.fields(&keep))?;
        map.serialize_entry("curve", &self.curve)?;
        map.serialize_entry("timing", &TimingView(self))?;
        map.end()
    }
}

/// A record as read: its outcome in two parts.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecord {
    id: u32,
    config: u32,
    case: Option<u32>,
    repeat: u32,
    seed: u32,
    settings: Settings,
    metrics: Outcome,
    #[serde(default)]
    curve: Curve,
    timing: RawTiming,
}

#[derive(Deserialize)]
struct RawTiming {
    #[serde(flatten)]
    timing: Timing,
    #[serde(flatten)]
    outcome: serde_json::Map<String, serde_json::Value>,
}

impl<'de> Deserialize<'de> for RunRecord {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let raw = RawRecord::deserialize(d)?;
        let timed: Outcome = serde_json::from_value(serde_json::Value::Object(raw.timing.outcome))
            .map_err(serde::de::Error::custom)?;
        let mut outcome = Outcome::default();
        outcome.take(&raw.metrics, |m| m.record == Place::Metrics);
        outcome.take(&timed, |m| m.record == Place::Timing);
        Ok(RunRecord {
            id: raw.id,
            config: raw.config,
            case: raw.case,
            repeat: raw.repeat,
            seed: raw.seed,
            settings: raw.settings,
            outcome,
            curve: raw.curve,
            timing: raw.timing.timing,
        })
    }
}

fn json_err(path: &Path, what: &str) -> impl Fn(serde_json::Error) -> Error {
    let (path, what) = (path.display().to_string(), what.to_string());
    move |e| Error::invalid(path.clone(), format!("{what}: {e}"))
}

/// The manifest of `dir`, `None` when it has none.
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>> {
    let path = dir.join(MANIFEST_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let m: Manifest = serde_json::from_str(&text).map_err(json_err(&path, "not a sweep manifest"))?;
            if m.format != FORMAT {
                return Err(Error::invalid(
                    path.display().to_string(),
                    format!("format {} is not {FORMAT}, the one this mazerl reads", m.format),
                ));
            }
            Ok(Some(m))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(&path, e)),
    }
}

/// The manifest of `dir`, which must be a sweep output folder.
pub fn require_manifest(dir: &Path) -> Result<Manifest> {
    read_manifest(dir)?.ok_or_else(|| {
        missing_manifest(dir).unwrap_or_else(|| {
            Error::invalid(
                dir.display().to_string(),
                format!("has no {MANIFEST_FILE}: not a sweep output folder"),
            )
        })
    })
}

/// The error for a folder that holds a `runs.jsonl` but no manifest (deleted, or lost): the
/// results stay as they are. `None` when `dir` has no `runs.jsonl` either.
pub fn missing_manifest(dir: &Path) -> Option<Error> {
    let runs = dir.join(RUNS_FILE);
    std::fs::symlink_metadata(&runs).is_ok().then(|| {
        Error::invalid(
            dir.display().to_string(),
            format!(
                "holds {RUNS_FILE} but its {MANIFEST_FILE} is missing (deleted or never written); {} is kept \
                 as it is. Restore {MANIFEST_FILE} (from a backup or a shard of the same sweep), or choose \
                 another folder",
                runs.display()
            ),
        )
    })
}

/// Writes the spec copy and the manifest of a new (or merged) folder.
pub fn write_header(dir: &Path, manifest: &Manifest, spec_text: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::io::write_file(&dir.join(SPEC_FILE), spec_text.as_bytes())?;
    let json = serde_json::to_string_pretty(manifest).map_err(json_err(dir, "manifest"))? + "\n";
    crate::io::write_file(&dir.join(MANIFEST_FILE), json.as_bytes())
}

/// The lines of a runs file. `repair`: a torn last line (a crash mid-write: no final newline, or
/// not valid JSON) is cut off the file; otherwise it is skipped. Returns the records and whether a
/// torn line was found. A bad line before the last is corruption, not a crash, and an error.
pub fn read_runs(dir: &Path, repair: bool) -> Result<(Vec<RunRecord>, bool)> {
    let path = dir.join(RUNS_FILE);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((vec![], false)),
        Err(e) => return Err(Error::io(&path, e)),
    };
    let mut records = Vec::new();
    let mut good_end = 0;
    let mut torn = false;
    let mut start = 0;
    let mut line_no = 0;
    while start < bytes.len() {
        line_no += 1;
        let end = bytes[start..].iter().position(|&b| b == b'\n').map(|p| start + p);
        let line = &bytes[start..end.unwrap_or(bytes.len())];
        let parsed = std::str::from_utf8(line).ok().and_then(|s| serde_json::from_str::<RunRecord>(s).ok());
        match (parsed, end) {
            (Some(r), Some(e)) => {
                records.push(r);
                good_end = e + 1;
                start = e + 1;
            }
            (_, None) => {
                torn = true;
                break;
            }
            (None, Some(e)) if e + 1 == bytes.len() => {
                torn = true;
                break;
            }
            (None, Some(_)) => {
                let err =
                    serde_json::from_slice::<RunRecord>(line).err().map_or(String::new(), |e| e.to_string());
                return Err(Error::invalid(
                    format!("{}:{line_no}", path.display()),
                    format!("is not a run record ({err}); the file is damaged before its last line"),
                ));
            }
        }
    }
    if torn && repair {
        let f = OpenOptions::new().write(true).open(&path).map_err(|e| Error::io(&path, e))?;
        f.set_len(good_end as u64).and_then(|_| f.sync_all()).map_err(|e| Error::io(&path, e))?;
    }
    Ok((records, torn))
}

/// runs.jsonl opened for appending.
#[derive(Debug)]
pub struct RunsWriter {
    file: File,
    path: PathBuf,
}

impl RunsWriter {
    /// Opens (creating it when missing) `dir`'s runs.jsonl for appending.
    pub fn open(dir: &Path) -> Result<Self> {
        let path = dir.join(RUNS_FILE);
        let file =
            OpenOptions::new().create(true).append(true).open(&path).map_err(|e| Error::io(&path, e))?;
        crate::io::sync_dir(&path);
        Ok(Self { file, path })
    }

    /// Appends `records`, one line each, in one write, then waits until they are on disk.
    pub fn append(&mut self, records: &[RunRecord]) -> Result<()> {
        let mut text = String::new();
        for r in records {
            text.push_str(&serde_json::to_string(r).map_err(json_err(&self.path, "run record"))?);
            text.push('\n');
        }
        self.file
            .write_all(text.as_bytes())
            .and_then(|_| self.file.flush())
            .and_then(|_| self.file.sync_all())
            .map_err(|e| Error::io(&self.path, e))
    }
}

/// `value` as JSON through its text, so an f32 reads as written (0.3, not 0.30000001192092896).
fn json_value<T: Serialize>(value: &T) -> Option<serde_json::Value> {
    serde_json::from_str(&serde_json::to_string(value).ok()?).ok()
}

/// What `value` looks like in a message (JSON text, `none` for null).
fn shown<T: Serialize>(value: &T) -> String {
    match json_value(value).ok_or(()) {
        Ok(serde_json::Value::Null) => "none".into(),
        Ok(v) => v.to_string(),
        Err(_) => "?".into(),
    }
}

/// Checks that record `r` (read from `file`) is what `spec` gives for its id: the id is one of
/// the spec's runs, and its algorithm, configuration, case, repeat, seed and every setting equal
/// the spec's. A mismatch names the run, the field and both values.
pub fn check_record(spec: &Spec, r: &RunRecord, file: &Path) -> Result<()> {
    let what = file.display().to_string();
    let mismatch = |field: &str, found: String, want: String| {
        Error::invalid(
            what.clone(),
            format!(
                "run {}: {field} is {found} here but the spec gives {want}; the folder holds results of \
                 another spec or edited lines (remove them, or use a new folder)",
                r.id
            ),
        )
    };
    if r.id >= spec.total_runs() {
        return Err(Error::invalid(
            what,
            format!("run {} is not a run of this sweep (it has {} runs)", r.id, spec.total_runs()),
        ));
    }
    let run = spec.run(r.id);
    let algo = |a: Algorithm| a.name().to_string();
    if r.settings.algorithm() != spec.algorithm {
        return Err(mismatch("algorithm", algo(r.settings.algorithm()), algo(spec.algorithm)));
    }
    let metrics_algorithm = r.outcome.algorithm();
    if metrics_algorithm != spec.algorithm {
        return Err(mismatch("metrics", algo(metrics_algorithm), algo(spec.algorithm)));
    }
    let case = spec.configs[run.config as usize].case;
    for (field, found, want) in [
        ("config", shown(&r.config), shown(&run.config)),
        ("case", shown(&r.case), shown(&case)),
        ("repeat", shown(&r.repeat), shown(&run.repeat)),
        ("seed", shown(&r.seed), shown(&run.seed)),
    ] {
        if found != want {
            return Err(mismatch(field, found, want));
        }
    }
    let want = spec.settings(r.id);
    if &r.settings != want {
        let field = match (json_value(&r.settings), json_value(want)) {
            (Some(serde_json::Value::Object(a)), Some(serde_json::Value::Object(b))) => b
                .iter()
                .find(|(k, v)| a.get(*k) != Some(v))
                .map(|(k, v)| (k.clone(), a.get(k).map_or("none".into(), |x| x.to_string()), v.to_string())),
            _ => None,
        };
        let (k, found, want) = field.unwrap_or_else(|| ("settings".into(), shown(&r.settings), shown(want)));
        return Err(mismatch(&format!("settings.{k}"), found, want));
    }
    Ok(())
}

/// The spec a sweep folder was run with, read from its `spec.toml` to check its records. When the
/// spec's mazes can be loaded from here, its hash must be the manifest's (a `spec.toml` edited
/// after the run is refused); otherwise only its settings are read.
pub fn folder_spec(dir: &Path, manifest: &Manifest) -> Result<Spec> {
    let path = dir.join(SPEC_FILE);
    let text = crate::io::read_text(&path, super::spec::MAX_SPEC_BYTES, "a sweep spec")?;
    let origin = path.display().to_string();
    let spec = match Spec::parse(&text, &origin) {
        Ok(spec) => {
            if spec.hash != manifest.spec_hash {
                if let Some(mazes) = changed_mazes(&spec, manifest) {
                    return Err(Error::invalid(
                        origin,
                        format!(
                            "names a maze that changed since the run: {mazes}; restore the maze, or run \
                             this from the folder the sweep was started in"
                        ),
                    ));
                }
                let also = if manifest.mazes.is_empty() {
                    let files: Vec<String> = spec.mazes.keys().map(|m| maze_file(m)).collect();
                    format!(" (or a maze it names changed: {})", files.join(", "))
                } else {
                    String::new()
                };
                return Err(Error::invalid(
                    origin,
                    format!(
                        "has hash {} but {MANIFEST_FILE} records {}: the spec was edited after the run{also}; \
                         restore it",
                        spec.hash, manifest.spec_hash
                    ),
                ));
            }
            spec
        }
        Err(_) => Spec::parse_settings(&text, &origin)?,
    };
    if spec.total_runs() != manifest.total_runs || spec.seed != manifest.seed {
        return Err(Error::invalid(
            origin,
            format!(
                "gives {} runs with seed {} but {MANIFEST_FILE} records {} runs with seed {}; restore the \
                 spec the folder was run with",
                spec.total_runs(),
                spec.seed,
                manifest.total_runs,
                manifest.seed
            ),
        ));
    }
    Ok(spec)
}

/// On resume, `dir`'s copy of the spec ([`SPEC_FILE`]): rewritten from `spec` (whose hash is the
/// manifest's) when missing, and refused, naming it and the manifest, when it no longer gives the
/// manifest's hash (edited, or not a spec any more). Returns true when it was rewritten.
pub fn restore_spec_copy(dir: &Path, spec: &Spec, manifest: &Manifest) -> Result<bool> {
    let path = dir.join(SPEC_FILE);
    if std::fs::symlink_metadata(&path).is_err_and(|e| e.kind() == std::io::ErrorKind::NotFound) {
        crate::io::write_file(&path, spec.text.as_bytes())?;
        return Ok(true);
    }
    let text = crate::io::read_text(&path, super::spec::MAX_SPEC_BYTES, "a sweep spec")?;
    if text == spec.text {
        return Ok(false);
    }
    let origin = path.display().to_string();
    let found = match Spec::parse(&text, &origin) {
        Ok(copy) if copy.hash == manifest.spec_hash => return Ok(false),
        Ok(copy) => format!("gives hash {}", copy.hash),
        Err(e) => {
            let e = e.to_string();
            let why = e.strip_prefix(&format!("invalid {origin}: ")).unwrap_or(&e);
            format!("no longer reads as a spec ({})", why.lines().next().unwrap_or(""))
        }
    };
    Err(Error::invalid(
        origin,
        format!(
            "{found} but {} records {}: the copy was edited after the sweep started. The spec given to \
             --resume matches the manifest: copy it over {SPEC_FILE}, or choose another --out",
            dir.join(MANIFEST_FILE).display(),
            manifest.spec_hash
        ),
    ))
}
