//! The halving schedule (`[schedule] kind = "halving"`): every configuration trains to the first
//! rung; its runs' outcomes there rank the configurations (the mean of the metric over a
//! configuration's repeats; a configuration with a repeat that has no value ranks after every one
//! that has values, ties by configuration index); the best `keep` share go on to the next rung
//! from their own saved state, the others stop and are recorded with the rung where they stopped;
//! the survivors of the last rung train to the end of the budget.
//!
//! On disk (`state/halving/` in the sweep folder, removed at the end): `rung-R/*.st`, the outcome,
//! curve and saved state of every run that reached rung R, written a batch at a time; and
//! `ranking-R.json`, the configurations that went on from rung R, written before any record of
//! a run stopped there is appended. A sweep killed at any moment resumes from these to exactly the
//! uninterrupted result: a run is always trained from its last saved state, and training a run
//! from a saved state gives the bits of training it straight through.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;

use super::drive::{record, Drive};
use super::schedule::{rank, Halving, RunSchedule};
use super::spec::Spec;
use super::state::{self, Entry, Header, Index, STATE_DIR};
use super::store::{IdSet, Manifest};
use crate::error::{Error, Result};
use crate::learn::Saved;

/// The state folder of a halving sweep in sweep folder `dir`.
pub fn state_dir(dir: &Path) -> std::path::PathBuf {
    dir.join(STATE_DIR).join("halving")
}

/// `ids` in batches of at most `size`, a batch never mixing batch keys (in order of first
/// appearance).
pub(super) fn pack(spec: &Spec, ids: &[u32], size: usize) -> Vec<Vec<u32>> {
    let mut groups: Vec<(String, Vec<u32>)> = Vec::new();
    let mut at: HashMap<String, usize> = HashMap::new();
    for &id in ids {
        let key = spec.settings(id).batch_key();
        let g = *at.entry(key.clone()).or_insert_with(|| {
            groups.push((key, Vec::new()));
            groups.len() - 1
        });
        groups[g].1.push(id);
    }
    groups
        .into_iter()
        .flat_map(|(_, g)| g.chunks(size.max(1)).map(<[u32]>::to_vec).collect::<Vec<_>>())
        .collect()
}

/// Runs the halving schedule `h` on the runs of `drive`'s folder still missing from `done`.
pub(super) fn run(drive: &mut Drive<'_>, manifest: &Manifest, done: &IdSet, h: &Halving) -> Result<()> {
    let spec = drive.spec;
    debug_assert!(manifest.shard.is_none(), "run_sweep refuses a sharded halving sweep");
    let budget = spec.configs[0].settings.budget();
    let rungs = spec.schedule.boundaries(budget);
    let root = state_dir(drive.dir);
    let repeats = spec.repeats;
    let mut alive: Vec<u32> = (0..spec.configs.len() as u32).collect();
    let runs_of = |configs: &[u32]| -> Vec<u32> {
        configs.iter().flat_map(|&c| (0..repeats).map(move |k| c * repeats + k)).collect()
    };
    let mut recorded: IdSet = done.clone();
    for (r, &rung) in rungs.iter().enumerate() {
        let last = r + 1 == rungs.len();
        let here = root.join(format!("rung-{r}"));
        let ranking = root.join(format!("ranking-{r}.json"));
        if let Some(next) = read_ranking(&ranking)? {
            // Ranked already: make sure the runs stopped here are recorded (a crash can fall
            // between the ranking and their records), then go on with the survivors.
            let stopped: Vec<u32> = alive.iter().copied().filter(|c| !next.contains(c)).collect();
            if here.exists() {
                append_stopped(drive, &here, &runs_of(&stopped), rung, &mut recorded)?;
            }
            alive = next;
            continue;
        }
        let (_, headers) = Index::build(&here, &spec.hash)?;
        let have: HashSet<u32> = headers.iter().flat_map(|h| h.entries.iter().map(|e| e.id)).collect();
        let todo: Vec<u32> =
            runs_of(&alive).into_iter().filter(|id| !have.contains(id) && !recorded.contains(id)).collect();
        let before = if r > 0 {
            Some(Index::build(&root.join(format!("rung-{}", r - 1)), &spec.hash)?.0)
        } else {
            None
        };
        for ids in pack(spec, &todo, drive.size) {
            if drive.stopped() {
                return Ok(());
            }
            // A run without a saved state trains from the start: the same bits (see the module docs).
            let saved: Vec<Option<Saved>> = match &before {
                Some(index) => ids.iter().map(|&id| index.saved(id)).collect::<Result<_>>()?,
                None => vec![],
            };
            let n = ids.len();
            let trained = drive.train(&ids, &saved, rung, !last)?;
            let Some(t) = trained else {
                drive.interrupted();
                return Ok(());
            };
            if last {
                let records: Vec<_> = ids
                    .iter()
                    .zip(t.outcomes)
                    .zip(t.curves)
                    .map(|((&id, o), c)| record(spec, id, o, c, t.timing.clone(), Some(stopped_at(rung))))
                    .collect();
                drive.append(&records)?;
                ids.iter().for_each(|&id| {
                    recorded.insert(id);
                });
            } else {
                let entries = ids
                    .iter()
                    .zip(t.outcomes)
                    .zip(t.curves)
                    .map(|((&id, outcome), curve)| Entry {
                        id,
                        outcome,
                        curve,
                        timing: t.timing.clone(),
                        words: 0,
                    })
                    .collect();
                let header = Header {
                    spec_hash: spec.hash.clone(),
                    boundary: rung,
                    entries,
                    extra: serde_json::Value::Null,
                };
                let saved: Vec<Option<Saved>> = t.saved.into_iter().map(Some).collect();
                state::write(&here.join(format!("b{:010}-{n}.st", ids[0])), header, &saved)?;
            }
            drive.batch_done();
        }
        if last {
            break;
        }
        let next = survivors(spec, h, &here, &alive)?;
        write_ranking(&ranking, &next)?;
        let stopped: Vec<u32> = alive.iter().copied().filter(|c| !next.contains(c)).collect();
        append_stopped(drive, &here, &runs_of(&stopped), rung, &mut recorded)?;
        if r > 0 {
            state::remove(&root.join(format!("rung-{}", r - 1)))?;
        }
        (drive.log)(&format!(
            "halving: rung {} ({rung} episodes) ranked {} configurations by {}; {} go on",
            r + 1,
            alive.len(),
            h.metric.key,
            next.len()
        ));
        alive = next;
    }
    state::remove(&root)?;
    let top = drive.dir.join(STATE_DIR);
    if std::fs::read_dir(&top).is_ok_and(|mut d| d.next().is_none()) {
        state::remove(&top)?;
    }
    Ok(())
}

fn stopped_at(rung: u32) -> RunSchedule {
    RunSchedule { rung: Some(rung), ..RunSchedule::default() }
}

/// The configurations of `alive` that go on from the rung whose states are in `here`: the best
/// `keep` share (at least one) by the mean of the metric over each configuration's repeats.
fn survivors(spec: &Spec, h: &Halving, here: &Path, alive: &[u32]) -> Result<Vec<u32>> {
    let (_, headers) = Index::build(here, &spec.hash)?;
    let mut by_config: BTreeMap<u32, Vec<Option<f64>>> = BTreeMap::new();
    for e in headers.iter().flat_map(|h| &h.entries) {
        by_config.entry(e.id / spec.repeats).or_default().push((h.metric.value)(&e.outcome));
    }
    let mut values: Vec<(u32, Option<f64>)> = alive
        .iter()
        .map(|&c| {
            let v = by_config.get(&c).filter(|v| v.len() == spec.repeats as usize).and_then(|v| {
                let all: Option<Vec<f64>> = v.iter().copied().collect();
                all.map(|a| a.iter().sum::<f64>() / a.len() as f64)
            });
            (c, v)
        })
        .collect();
    rank(h.metric, &mut values);
    let keep = ((h.keep * alive.len() as f64).ceil() as usize).clamp(1, alive.len());
    let mut next: Vec<u32> = values[..keep].iter().map(|v| v.0).collect();
    next.sort_unstable();
    Ok(next)
}

/// Appends the records of the runs of `ids` not yet recorded, from the rung states in `here`.
fn append_stopped(
    drive: &mut Drive<'_>,
    here: &Path,
    ids: &[u32],
    rung: u32,
    recorded: &mut IdSet,
) -> Result<()> {
    let spec = drive.spec;
    let (_, headers) = Index::build(here, &spec.hash)?;
    let wanted: HashSet<u32> = ids.iter().copied().filter(|id| !recorded.contains(id)).collect();
    let mut records = Vec::new();
    for e in headers.into_iter().flat_map(|h| h.entries) {
        if wanted.contains(&e.id) {
            records.push(record(spec, e.id, e.outcome, e.curve, e.timing, Some(stopped_at(rung))));
        }
    }
    records.sort_by_key(|r| r.id);
    if records.len() != wanted.len() {
        return Err(Error::invalid(
            here.display().to_string(),
            format!(
                "holds {} of the {} runs that stopped at this rung; the state folder was damaged: remove {STATE_DIR}/ \
                 and the sweep's records, or start the sweep in a new folder",
                records.len(),
                wanted.len()
            ),
        ));
    }
    if !records.is_empty() {
        drive.append(&records)?;
        records.iter().for_each(|r| {
            recorded.insert(r.id);
        });
    }
    Ok(())
}

fn read_ranking(path: &Path) -> Result<Option<Vec<u32>>> {
    match std::fs::read_to_string(path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| Error::invalid(path.display().to_string(), format!("is not a ranking ({e})"))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(path, e)),
    }
}

fn write_ranking(path: &Path, configs: &[u32]) -> Result<()> {
    let text = serde_json::to_string(configs).map_err(|e| Error::invalid("ranking", e.to_string()))?;
    if let Some(dir) = path.parent() {
        crate::io::make_dir(dir)?;
    }
    crate::io::write_file(path, text.as_bytes())
}
