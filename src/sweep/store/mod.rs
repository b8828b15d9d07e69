//! A sweep's output folder: `spec.toml` (the spec as given), `manifest.json` (which spec and shard
//! the results belong to), `configs.jsonl` (each configuration's settings, once) and `runs.jsonl`
//! (one JSON line per finished run, appended a batch at a time and fsynced, so a crash loses at
//! most the batch in flight).
//!
//! A run's line names its configuration by index and carries two digests that tie it to its
//! folder: `spec` (the manifest's spec hash) and `config_hash` (the digest of its configuration's
//! settings, [`config_hash`]); its settings are those of its configuration. A line's fields are
//! deterministic (a pure function of the spec) except `timing`, which holds wall times and the
//! device: compare results without it. Folders of the first format ([`FORMAT_V1`]), whose lines
//! carried every setting, are still read by `summary`, `merge` (which writes them out in the
//! current format) and `export`.

mod record;
mod runs;

pub use record::{
    config_hash, parse_line, Checker, ConfigLine, Curve, Line, RawRun, RunRecord, Timing, CURVE_WINDOWS,
};
pub use runs::{
    count_lines, cut_torn, read_done, read_runs, Done, IdSet, RunLines, Runs, RunsWriter, MAX_LINE,
};

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::shard::Shard;
use super::spec::Spec;
use crate::error::{Error, Result};
use record::{first_difference, shown};

/// The copy of the spec a folder was started with, byte for byte as given.
pub const SPEC_FILE: &str = "spec.toml";
/// The folder's [`Manifest`] as pretty-printed JSON.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The finished runs, one [`RunRecord`] JSON object per line.
pub const RUNS_FILE: &str = "runs.jsonl";
/// Each configuration's settings, one [`ConfigLine`] per line in configuration order.
pub const CONFIGS_FILE: &str = "configs.jsonl";
/// Present while `sweep merge` writes a folder; a folder that still holds it is an interrupted
/// merge, which every command refuses.
pub const MERGE_MARK: &str = "MERGE_IN_PROGRESS";
/// The manifest's `format`, bumped when the layout changes.
pub const FORMAT: &str = "mazerl-sweep/2";
/// The first format: every line carried its run's settings and case; no `configs.jsonl`.
pub const FORMAT_V1: &str = "mazerl-sweep/1";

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
        .filter(|(_, m)| !m.generated())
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

    /// True for a folder of the current format, false for one of [`FORMAT_V1`].
    pub fn compact(&self) -> bool {
        self.format == FORMAT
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

pub(crate) fn json_err(path: &Path, what: &str) -> impl Fn(serde_json::Error) -> Error {
    let (path, what) = (path.display().to_string(), what.to_string());
    move |e| Error::invalid(path.clone(), format!("{what}: {e}"))
}

/// The manifest of `dir`, `None` when it has none. A folder that holds [`MERGE_MARK`] (an
/// interrupted `sweep merge`) is refused, manifest or not.
pub fn read_manifest(dir: &Path) -> Result<Option<Manifest>> {
    if std::fs::symlink_metadata(dir.join(MERGE_MARK)).is_ok() {
        return Err(Error::invalid(
            dir.display().to_string(),
            format!(
                "holds {MERGE_MARK}: a `mazerl sweep merge` into it is still running or was interrupted \
                 (killed, or out of disk), so the folder is incomplete; remove the folder and merge again"
            ),
        ));
    }
    let path = dir.join(MANIFEST_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let m: Manifest = serde_json::from_str(&text).map_err(json_err(&path, "not a sweep manifest"))?;
            if m.format != FORMAT && m.format != FORMAT_V1 {
                return Err(Error::invalid(
                    path.display().to_string(),
                    format!(
                        "format {} is not {FORMAT} (or {FORMAT_V1}), the ones this mazerl reads; a newer \
                         mazerl wrote it",
                        m.format
                    ),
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

/// The error for a folder of [`FORMAT_V1`] that a command cannot `do` (resume, append to):
/// how to convert it.
pub fn old_format(dir: &Path, manifest: &Manifest, what: &str) -> Error {
    Error::invalid(
        dir.display().to_string(),
        format!(
            "holds a sweep of format {} (every line repeats its settings), which this mazerl reads but does \
             not {what}; `mazerl sweep merge NEW {}` writes it into a new folder in the current format \
             ({FORMAT}), then continue with --out NEW",
            manifest.format,
            dir.display()
        ),
    )
}

/// Writes the spec copy, the manifest and `configs.jsonl` of a new (or merged) folder, the
/// manifest before the configurations (a resume writes a missing `configs.jsonl` again).
pub fn write_header(dir: &Path, manifest: &Manifest, spec: &Spec) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::io::write_file(&dir.join(SPEC_FILE), spec.text.as_bytes())?;
    write_manifest(dir, manifest)?;
    write_configs(dir, spec)
}

/// Writes `dir`'s manifest.json.
pub fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<()> {
    let json = serde_json::to_string_pretty(manifest).map_err(json_err(dir, "manifest"))? + "\n";
    crate::io::write_file(&dir.join(MANIFEST_FILE), json.as_bytes())
}

/// The manifest and spec of the sweep folder `dir` ([`require_manifest`], [`folder_spec`]), its
/// `configs.jsonl` checked against the spec when it has one.
pub fn open_folder(dir: &Path) -> Result<(Manifest, Spec)> {
    let manifest = require_manifest(dir)?;
    let spec = folder_spec(dir, &manifest)?;
    if manifest.compact() {
        check_configs(dir, &spec)?;
    }
    Ok((manifest, spec))
}

/// Writes `configs.jsonl` for `spec` into `dir` (whole or not at all).
pub fn write_configs(dir: &Path, spec: &Spec) -> Result<()> {
    let path = dir.join(CONFIGS_FILE);
    let mut out = crate::io::staged::Staged::create(&path)?;
    for (c, config) in spec.configs.iter().enumerate() {
        let line = ConfigLine {
            config: c as u32,
            case: config.case,
            hash: config_hash(&config.settings),
            settings: config.settings.clone(),
        };
        serde_json::to_writer(&mut out, &line).map_err(json_err(&path, "configuration"))?;
        out.write_all(b"\n").map_err(|e| Error::io(&path, e))?;
    }
    out.commit()
}

/// Checks `dir`'s `configs.jsonl` against `spec`: one line per configuration, in order, each with
/// the spec's case and settings and their hash. Returns false when the folder has none (it was
/// deleted; `sweep run --resume` writes it again). An edited line is named with the setting and
/// both values.
pub fn check_configs(dir: &Path, spec: &Spec) -> Result<bool> {
    let path = dir.join(CONFIGS_FILE);
    let file = match File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(Error::io(&path, e)),
    };
    let edited = |n: usize, what: String| {
        Error::invalid(
            format!("{}:{n}", path.display()),
            format!(
                "{what}; the file was edited after the run: restore it, or delete it and run `mazerl sweep \
                 run SPEC --out DIR --resume`, which writes it from the spec"
            ),
        )
    };
    let mut count = 0usize;
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| Error::io(&path, e))?;
        let n = i + 1;
        let c: ConfigLine = serde_json::from_str(&line)
            .map_err(|e| edited(n, format!("is not a configuration line ({e})")))?;
        let Some(want) = spec.configs.get(i) else {
            return Err(edited(n, format!("is configuration {} but the spec has {}", i, spec.configs.len())));
        };
        if c.config as usize != i {
            return Err(edited(n, format!("line {n} is configuration {}, not {i}", c.config)));
        }
        if c.case != want.case {
            return Err(edited(
                n,
                format!(
                    "configuration {i}: case is {} but the spec gives {}",
                    shown(&c.case),
                    shown(&want.case)
                ),
            ));
        }
        if c.settings != want.settings {
            let (k, found, w) = first_difference(&c.settings, &want.settings);
            return Err(edited(
                n,
                format!("configuration {i}: settings.{k} is {found} here but the spec gives {w}"),
            ));
        }
        let hash = config_hash(&want.settings);
        if c.hash != hash {
            return Err(edited(
                n,
                format!("configuration {i}: hash is {} but its settings hash to {hash}", c.hash),
            ));
        }
        count += 1;
    }
    if count != spec.configs.len() {
        return Err(edited(
            count,
            format!("ends after {count} configurations but the spec has {}", spec.configs.len()),
        ));
    }
    Ok(true)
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
                    let files: Vec<String> = spec
                        .mazes
                        .iter()
                        .filter(|(_, m)| !m.generated())
                        .map(|(k, _)| maze_file(k))
                        .collect();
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
