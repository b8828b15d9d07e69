//! One run as mazerl holds it ([`RunRecord`]) and as a line of `runs.jsonl` holds it ([`Line`]
//! writes the current format, [`parse_line`] reads either format), the digest that ties a line to
//! its configuration ([`config_hash`]), and the [`Checker`] that holds each line read against the
//! spec of its folder.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize};

use super::Manifest;
use crate::error::{Error, Result};
use crate::learn::{Algorithm, Metric, Outcome, Place};
use crate::settings::Settings;
use crate::sweep::schedule::RunSchedule;
use crate::sweep::spec::{Config, Spec};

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

/// One finished run: `id`, `config`, `case`, `repeat`, `seed`, `settings`, `outcome` (a line's
/// `metrics`: the outcome's [`Place::Metrics`] fields of its learner), `curve` and `timing`
/// ([`Timing`] and the outcome's [`Place::Timing`] fields). A line of runs.jsonl holds it as
/// [`Line`] writes it: the configuration's case and settings are not repeated there (they are in
/// `configs.jsonl`) and are filled in from the spec when a line is read.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    /// JSON key `id`: the run's id in the sweep, `config * repeats + repeat`; also its RNG stream.
    pub id: u32,
    /// JSON key `config`: the 0-based configuration index in expansion order.
    pub config: u32,
    /// The configuration's 1-based case, `None` when the spec has no cases.
    pub case: Option<u32>,
    /// JSON key `repeat`: the 0-based repeat within the configuration.
    pub repeat: u32,
    /// JSON key `seed`: the run's seed, [`crate::sweep::run_seed`] of the sweep seed and the id.
    pub seed: u32,
    /// Every setting of the run (its configuration's), by its spec key.
    pub settings: Settings,
    /// What the run did (JSON keys `metrics` and, for its machine-dependent fields, `timing`).
    pub outcome: Outcome,
    /// JSON key `curve`: the thinned learning curve (`every` 0 and no windows when a line has none).
    pub curve: Curve,
    /// JSON key `timing`: the machine-dependent times and device; leave it out when comparing.
    pub timing: Timing,
    /// JSON key `schedule` (halving and PBT sweeps only): where the run stopped, its lineage.
    pub schedule: Option<RunSchedule>,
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

    /// A 64-bit digest of the result (every field but the machine-dependent ones and the settings,
    /// which a checked record shares with its configuration): two records of one run with equal
    /// digests hold the same result.
    pub fn result_digest(&self) -> u64 {
        let mut h = Fnv(FNV_START);
        let a = self.algorithm();
        let keep = |m: &Metric| m.recorded(a, Place::Metrics);
        let view = (
            self.id,
            self.config,
            self.case,
            self.repeat,
            self.seed,
            self.outcome.fields(&keep),
            &self.curve,
        );
        // Writing into the digest cannot fail.
        let _ = serde_json::to_writer(&mut h, &view);
        h.0
    }
}

const FNV_START: u64 = 0xcbf2_9ce4_8422_2325;

/// 64-bit FNV-1a over what is written into it.
struct Fnv(u64);

impl Write for Fnv {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        for &b in buf {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The digest of a configuration's settings that its runs' lines carry (`config_hash`): 64-bit
/// FNV-1a of the settings object as `configs.jsonl` writes it (compact JSON, keys in declaration
/// order), as 16 hex digits.
pub fn config_hash(settings: &Settings) -> String {
    let mut h = Fnv(FNV_START);
    let _ = serde_json::to_writer(&mut h, settings);
    format!("{:016x}", h.0)
}

/// One line of `configs.jsonl`: a configuration's index, case, [`config_hash`] and settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigLine {
    /// JSON key `config`: the 0-based configuration index.
    pub config: u32,
    /// JSON key `case`: its 1-based case, `null` when the spec has no cases.
    pub case: Option<u32>,
    /// JSON key `hash`: [`config_hash`] of `settings`.
    pub hash: String,
    /// JSON key `settings`: every setting of its runs.
    pub settings: Settings,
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

/// A record as a line of runs.jsonl: `id`, `config`, `repeat`, `seed`, `spec` (the folder's spec
/// hash), `config_hash` (its configuration's [`config_hash`]), `metrics`, `curve`, `timing` and,
/// in halving and PBT sweeps, `schedule`.
#[derive(Clone, Copy, Debug)]
pub struct Line<'a> {
    /// The run.
    pub record: &'a RunRecord,
    /// The spec hash of the folder ([`Manifest::spec_hash`]).
    pub spec: &'a str,
    /// [`config_hash`] of the run's settings.
    pub config_hash: &'a str,
}

impl Serialize for Line<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let r = self.record;
        let a = r.algorithm();
        let keep = |m: &Metric| m.recorded(a, Place::Metrics);
        let mut map = s.serialize_map(None)?;
        map.serialize_entry("id", &r.id)?;
        map.serialize_entry("config", &r.config)?;
        map.serialize_entry("repeat", &r.repeat)?;
        map.serialize_entry("seed", &r.seed)?;
        map.serialize_entry("spec", self.spec)?;
        map.serialize_entry("config_hash", self.config_hash)?;
        map.serialize_entry("metrics", &r.outcome.fields(&keep))?;
        map.serialize_entry("curve", &r.curve)?;
        map.serialize_entry("timing", &TimingView(r))?;
        if let Some(sch) = &r.schedule {
            map.serialize_entry("schedule", sch)?;
        }
        map.end()
    }
}

/// A line as parsed, before it is checked against the folder's spec ([`Checker`]).
#[derive(Clone, Debug)]
pub struct RawRun {
    id: u32,
    config: u32,
    repeat: u32,
    seed: u32,
    /// The current format: the spec and configuration digests.
    stamp: Option<(String, String)>,
    /// The first format: the case and settings the line carried.
    written: Option<(Option<u32>, Settings)>,
    outcome: Outcome,
    curve: Curve,
    timing: Timing,
    schedule: Option<RunSchedule>,
}

impl RawRun {
    /// The run's id as the line gives it.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// The line's configuration index.
    pub fn config(&self) -> u32 {
        self.config
    }
}

/// A line of the current format as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LineV2 {
    id: u32,
    config: u32,
    repeat: u32,
    seed: u32,
    spec: String,
    config_hash: String,
    metrics: Outcome,
    #[serde(default)]
    curve: Curve,
    timing: RawTiming,
    #[serde(default)]
    schedule: Option<RunSchedule>,
}

/// A line of [`FORMAT_V1`] as read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LineV1 {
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
    #[serde(default)]
    schedule: Option<RunSchedule>,
}

/// A line's `timing` object: [`Timing`]'s fields and the outcome's [`Place::Timing`] fields.
struct RawTiming {
    timing: Timing,
    outcome: Outcome,
}

impl<'de> Deserialize<'de> for RawTiming {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::{Error as _, MapAccess, Visitor};
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawTiming;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a timing object")
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<RawTiming, A::Error> {
                // Outcome reads the object (refusing keys it does not know) while the map below
                // takes Timing's own keys out of its way.
                let mut parts = TimingParts::default();
                let timed = Outcome::deserialize(MapDeserializer(TimingKeys { map, parts: &mut parts }))?;
                let mut outcome = Outcome::default();
                outcome.take(&timed, |m| m.record == Place::Timing);
                let missing = |k: &'static str| A::Error::missing_field(k);
                let timing = Timing {
                    backend: parts.backend.ok_or_else(|| missing("backend"))?,
                    adapter: parts.adapter.ok_or_else(|| missing("adapter"))?,
                    software_adapter: parts.software_adapter.ok_or_else(|| missing("software_adapter"))?,
                    batch_runs: parts.batch_runs.ok_or_else(|| missing("batch_runs"))?,
                    batch_seconds: parts.batch_seconds.ok_or_else(|| missing("batch_seconds"))?,
                };
                Ok(RawTiming { timing, outcome })
            }
        }
        d.deserialize_map(V)
    }
}

/// [`Timing`]'s fields as a `timing` object is read.
#[derive(Default)]
struct TimingParts {
    backend: Option<String>,
    adapter: Option<String>,
    software_adapter: Option<bool>,
    batch_runs: Option<u32>,
    batch_seconds: Option<f64>,
}

/// A `timing` object's entries with [`Timing`]'s taken into `parts`: the rest are the outcome's.
struct TimingKeys<'p, A> {
    map: A,
    parts: &'p mut TimingParts,
}

impl<'de, A: serde::de::MapAccess<'de>> serde::de::MapAccess<'de> for TimingKeys<'_, A> {
    type Error = A::Error;

    fn next_key_seed<K: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> std::result::Result<Option<K::Value>, A::Error> {
        use serde::de::IntoDeserializer;
        loop {
            let Some(key) = self.map.next_key::<std::borrow::Cow<'de, str>>()? else { return Ok(None) };
            let p = &mut *self.parts;
            match key.as_ref() {
                "backend" => p.backend = Some(self.map.next_value()?),
                "adapter" => p.adapter = Some(self.map.next_value()?),
                "software_adapter" => p.software_adapter = Some(self.map.next_value()?),
                "batch_runs" => p.batch_runs = Some(self.map.next_value()?),
                "batch_seconds" => p.batch_seconds = Some(self.map.next_value()?),
                _ => return seed.deserialize(key.into_deserializer()).map(Some),
            }
        }
    }

    fn next_value_seed<V: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> std::result::Result<V::Value, A::Error> {
        self.map.next_value_seed(seed)
    }
}

/// A map given to whatever deserializes from it (a struct, a map).
struct MapDeserializer<A>(A);

impl<'de, A: serde::de::MapAccess<'de>> serde::Deserializer<'de> for MapDeserializer<A> {
    type Error = A::Error;

    fn deserialize_any<V: serde::de::Visitor<'de>>(
        self,
        visitor: V,
    ) -> std::result::Result<V::Value, A::Error> {
        visitor.visit_map(self.0)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option
        unit unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
    }
}

/// Parses one line of a folder of format `format` (the manifest's). Only the JSON is checked
/// here; [`Checker::check`] holds it against the spec.
pub fn parse_line(line: &[u8], compact: bool) -> serde_json::Result<RawRun> {
    let joined = |metrics: &Outcome, timed: &Outcome| {
        let mut outcome = Outcome::default();
        outcome.take(metrics, |m| m.record == Place::Metrics);
        outcome.take(timed, |m| m.record == Place::Timing);
        outcome
    };
    if compact {
        let l: LineV2 = serde_json::from_slice(line)?;
        Ok(RawRun {
            id: l.id,
            config: l.config,
            repeat: l.repeat,
            seed: l.seed,
            stamp: Some((l.spec, l.config_hash)),
            written: None,
            outcome: joined(&l.metrics, &l.timing.outcome),
            curve: l.curve,
            timing: l.timing.timing,
            schedule: l.schedule,
        })
    } else {
        let l: LineV1 = serde_json::from_slice(line)?;
        Ok(RawRun {
            id: l.id,
            config: l.config,
            repeat: l.repeat,
            seed: l.seed,
            stamp: None,
            written: Some((l.case, l.settings)),
            outcome: joined(&l.metrics, &l.timing.outcome),
            curve: l.curve,
            timing: l.timing.timing,
            schedule: l.schedule,
        })
    }
}

/// `value` as JSON through its text, so an f32 reads as written (0.3, not 0.30000001192092896).
pub(super) fn json_value<T: Serialize>(value: &T) -> Option<serde_json::Value> {
    serde_json::from_str(&serde_json::to_string(value).ok()?).ok()
}

/// What `value` looks like in a message (JSON text, `none` for null).
pub(super) fn shown<T: Serialize>(value: &T) -> String {
    match json_value(value).ok_or(()) {
        Ok(serde_json::Value::Null) => "none".into(),
        Ok(v) => v.to_string(),
        Err(_) => "?".into(),
    }
}

/// Checks lines of one folder against the spec its results belong to: each line's id is one of
/// the spec's runs, and its configuration, repeat, seed and learner, its spec hash and its
/// configuration's hash (the current format) or its case and every setting (the first format)
/// are what the spec gives for that id. A mismatch names the run, the field and both values.
#[derive(Debug)]
pub struct Checker<'a> {
    spec: &'a Spec,
    /// The spec hash lines must carry: the manifest's (a spec read without its mazes has none).
    spec_hash: &'a str,
    /// [`config_hash`] of each configuration, computed when first needed.
    hashes: HashMap<u32, String>,
}

impl<'a> Checker<'a> {
    /// A checker for lines of the folder whose manifest is `manifest`, against `spec`.
    pub fn new(spec: &'a Spec, manifest: &'a Manifest) -> Self {
        Self { spec, spec_hash: &manifest.spec_hash, hashes: HashMap::new() }
    }

    /// The spec lines are checked against.
    pub fn spec(&self) -> &'a Spec {
        self.spec
    }

    /// [`config_hash`] of configuration `c` (below the spec's count).
    pub fn config_hash(&mut self, c: u32) -> &str {
        let spec = self.spec;
        self.hashes.entry(c).or_insert_with(|| config_hash(&spec.configs[c as usize].settings))
    }

    /// Checks `raw` (read from `file`) and returns its record, with its configuration's case and
    /// settings.
    pub fn check(&mut self, raw: RawRun, file: &Path) -> Result<RunRecord> {
        let spec = self.spec;
        let what = file.display().to_string();
        let id = raw.id;
        let mismatch = |field: &str, found: String, want: String| {
            Error::invalid(
                what.clone(),
                format!(
                    "run {id}: {field} is {found} here but the spec gives {want}; the folder holds results \
                     of another spec or edited lines (remove them, or use a new folder)"
                ),
            )
        };
        if id >= spec.total_runs() {
            return Err(Error::invalid(
                what,
                format!("run {id} is not a run of this sweep (it has {} runs)", spec.total_runs()),
            ));
        }
        let run = spec.run(id);
        let config: &Config = &spec.configs[run.config as usize];
        let algo = |a: Algorithm| a.name().to_string();
        if let Some((_, settings)) = &raw.written {
            if settings.algorithm() != spec.algorithm {
                return Err(mismatch("algorithm", algo(settings.algorithm()), algo(spec.algorithm)));
            }
        }
        let metrics_algorithm = raw.outcome.algorithm();
        if metrics_algorithm != spec.algorithm {
            return Err(mismatch("metrics", algo(metrics_algorithm), algo(spec.algorithm)));
        }
        for (field, found, want) in [
            ("config", raw.config, run.config),
            ("repeat", raw.repeat, run.repeat),
            ("seed", raw.seed, run.seed),
        ] {
            if found != want {
                return Err(mismatch(field, found.to_string(), want.to_string()));
            }
        }
        if let Some((case, _)) = &raw.written {
            if *case != config.case {
                return Err(mismatch("case", shown(case), shown(&config.case)));
            }
        }
        match &raw.written {
            Some((_, settings)) => {
                if settings != &config.settings {
                    let (k, found, want) = first_difference(settings, &config.settings);
                    return Err(mismatch(&format!("settings.{k}"), found, want));
                }
            }
            None => {
                let (spec_hash, hash) = raw.stamp.as_ref().expect("a line has a stamp or settings");
                if spec_hash != self.spec_hash {
                    return Err(mismatch("spec", shown(spec_hash), shown(&self.spec_hash)));
                }
                let want = self.config_hash(run.config);
                if hash != want {
                    let want = shown(&want);
                    return Err(mismatch("config_hash", shown(hash), want));
                }
            }
        }
        Ok(RunRecord {
            id,
            config: raw.config,
            case: config.case,
            repeat: raw.repeat,
            seed: raw.seed,
            settings: match raw.written {
                Some((_, s)) => s,
                None => config.settings.clone(),
            },
            outcome: raw.outcome,
            curve: raw.curve,
            timing: raw.timing,
            schedule: raw.schedule,
        })
    }
}

/// The first setting where `found` and `want` differ: its key and both values as JSON text.
pub(super) fn first_difference(found: &Settings, want: &Settings) -> (String, String, String) {
    let field = match (json_value(found), json_value(want)) {
        (Some(serde_json::Value::Object(a)), Some(serde_json::Value::Object(b))) => b
            .iter()
            .find(|(k, v)| a.get(*k) != Some(v))
            .map(|(k, v)| (k.clone(), a.get(k).map_or("none".into(), |x| x.to_string()), v.to_string())),
        _ => None,
    };
    field.unwrap_or_else(|| ("settings".into(), shown(found), shown(want)))
}
