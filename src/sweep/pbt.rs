//! The population-based training schedule (`[schedule] kind = "pbt"`): the configurations of one
//! repeat are one population, trained side by side in one batch (repeats are independent
//! populations with their own seeds). Every `interval` episodes the members are ranked by the
//! metric over the last interval; each member of the bottom `quantile` copies a member of the top
//! `quantile` — its whole learner state on the device (the `copy_items` kernel) and its settings
//! (exploit) — and then changes each sampled setting (explore): with probability `resample` it is
//! drawn again from `[sample]`, otherwise multiplied by one of the `perturb` factors (kept in its
//! range; a list of choices is only redrawn). A change that would make the settings invalid
//! (epsilon below epsilon_min) is skipped. Every choice is a counter-RNG draw keyed by the sweep
//! seed, the population, the boundary and the member, so a PBT sweep is the same on every device,
//! thread count and shard (a shard holds whole populations: its count must divide `repeats`).
//!
//! A member's record keeps the spec's settings of its configuration; its `schedule.lineage` lists
//! each boundary at which it copied a member (that member's configuration index) and its sampled
//! settings from then on.
//!
//! On disk (`state/pbt/`, removed at the end): `pop-R.st`, population R's saved members at its
//! last boundary with their current settings and lineage, replaced at each boundary. A sweep
//! killed at any moment resumes from there to exactly the uninterrupted result.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::drive::{build, measure, record, Drive};
use super::sample::{Dist, Sample};
use super::schedule::{rank, Pbt, RunSchedule, Step};
use super::spec::{run_seed, Spec};
use super::state::{self, Entry, Header, Index, STATE_DIR};
use super::store::{IdSet, Manifest};
use crate::error::{Error, Result};
use crate::learn::{Outcome, Saved};
use crate::rng;
use crate::settings::learner::typed;
use crate::settings::{Learner, Run, Settings};

/// The `draw` slot base of PBT's choices (no kernel draws with it).
pub const PBT_DRAW: u32 = 0x5042_5400;

/// What a population's state file keeps beside its members' saved states.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
struct Members {
    /// Each member's settings now, in configuration order.
    settings: Vec<Settings>,
    /// Each member's lineage so far.
    lineage: Vec<Vec<Step>>,
    /// Agent-steps the population has taken so far: the sum of its members' step counts (a copy
    /// moves a learner's state, never its counters).
    spent: u64,
    /// The first boundary at which a member held a shortest path, and `spent` then.
    first_shortest: Option<(u32, u64)>,
}

impl Members {
    /// Counts the steps the members took up to boundary `b`, whose outcomes are `outcomes`, and
    /// notes whether one holds a shortest path there.
    fn count(&mut self, b: u32, outcomes: &[Outcome]) {
        self.spent = outcomes.iter().map(|o| u64::from(o.steps)).sum();
        let holds =
            outcomes.iter().any(|o| o.final_path_len.is_some() && o.final_path_len == o.shortest_path);
        if holds && self.first_shortest.is_none() {
            self.first_shortest = Some((b, self.spent));
        }
    }
}

/// The unit draw `j` of member `m` of population `pop` at boundary `b`.
fn unit(seed: u32, pop: u32, b: u32, m: u32, j: u32) -> f32 {
    rng::unit_f32(rng::hash(seed, pop, b, PBT_DRAW.wrapping_add(m.wrapping_mul(1024)).wrapping_add(j)))
}

/// `s` explored (see the module docs): member `m` of population `pop` at boundary `b`.
fn explore(spec: &Spec, sample: &Sample, p: &Pbt, s: &Settings, pop: u32, b: u32, m: u32) -> Settings {
    let mut out = s.clone();
    for (k, d) in sample.settings.iter().enumerate() {
        let k = k as u32;
        let now =
            serde_json::to_value(&out).ok().and_then(|v| v.get(&d.key).and_then(serde_json::Value::as_f64));
        let value = if (unit(spec.seed, pop, b, m, 1 + 3 * k) as f64) < p.resample {
            Some(d.dist.value(unit(spec.seed, pop, b, m, 2 + 3 * k) as f64))
        } else {
            let f = p.perturb[rng::below(
                rng::hash(spec.seed, pop, b, PBT_DRAW.wrapping_add(m * 1024 + 3 + 3 * k)),
                p.perturb.len() as u32,
            ) as usize];
            match (&d.dist, now) {
                (Dist::Range { .. }, Some(v)) => d.dist.scaled(v, f),
                _ => None,
            }
        };
        if let Some(v) = value {
            if let Ok(c) = out.with(&d.key, &v) {
                if c.validate().is_ok() && c.layout_key() == out.layout_key() {
                    out = c;
                }
            }
        }
    }
    out
}

/// The sampled settings of `s`, by key.
fn sampled(sample: &Sample, s: &Settings) -> BTreeMap<String, serde_json::Value> {
    // Through text, so an f32 setting reads as written (0.3, not 0.30000001192092896).
    let v: serde_json::Value =
        serde_json::to_string(s).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
    sample.settings.iter().map(|d| (d.key.clone(), v.get(&d.key).cloned().unwrap_or_default())).collect()
}

/// The state file of population `pop`.
fn pop_file(dir: &std::path::Path, pop: u32) -> std::path::PathBuf {
    dir.join(STATE_DIR).join("pbt").join(format!("pop-{pop:010}.st"))
}

/// Runs the PBT schedule `p` on the populations of `drive`'s folder still missing from `done`.
pub(super) fn run<L: Learner>(
    drive: &mut Drive<'_>,
    manifest: &Manifest,
    done: &IdSet,
    p: &Pbt,
) -> Result<()> {
    let spec = drive.spec;
    let Some(sample) = &spec.sample else {
        return Err(Error::invalid(
            "schedule",
            "a pbt schedule perturbs sampled settings: add a [sample] section",
        ));
    };
    let (c_n, reps) = (spec.configs.len() as u32, spec.repeats);
    let budget = spec.configs[0].settings.budget();
    let bounds = spec.schedule.boundaries(budget);
    let ids_of = |pop: u32| -> Vec<u32> { (0..c_n).map(|c| c * reps + pop).collect() };
    // Populations still to finish, by the boundary their saved state stands at (0: none).
    let mut todo: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for pop in (0..reps).filter(|&r| manifest.expected(r)) {
        let ids = ids_of(pop);
        let file = pop_file(drive.dir, pop);
        if ids.iter().all(|id| done.contains(id)) {
            state::remove_file(&file)?;
            continue;
        }
        let at = if file.exists() { state::read_header(&file, &spec.hash)?.0.boundary } else { 0 };
        todo.entry(at).or_default().push(pop);
    }
    let per_batch = (drive.size / c_n as usize).max(1);
    for (from, pops) in todo {
        for group in pops.chunks(per_batch) {
            if drive.stopped() {
                return Ok(());
            }
            if !population_batch::<L>(drive, sample, p, &bounds, from, group, done)? {
                drive.interrupted();
                return Ok(());
            }
            drive.batch_done();
        }
    }
    let top = drive.dir.join(STATE_DIR);
    state::remove(&top.join("pbt"))?;
    if std::fs::read_dir(&top).is_ok_and(|mut d| d.next().is_none()) {
        state::remove(&top)?;
    }
    Ok(())
}

/// Trains populations `pops` (saved at boundary `from`, 0: fresh) to the end of the budget in one
/// batch; false when Ctrl-C stopped it (its populations resume from their last saved boundary).
fn population_batch<L: Learner>(
    drive: &mut Drive<'_>,
    sample: &Sample,
    p: &Pbt,
    bounds: &[u32],
    from: u32,
    pops: &[u32],
    done: &IdSet,
) -> Result<bool> {
    let spec = drive.spec;
    let (c_n, reps) = (spec.configs.len() as u32, spec.repeats);
    let ids: Vec<u32> = pops.iter().flat_map(|&pop| (0..c_n).map(move |c| c * reps + pop)).collect();
    let mut members: Vec<Members> = Vec::with_capacity(pops.len());
    let mut saved: Vec<Option<Saved>> = Vec::with_capacity(ids.len());
    for &pop in pops {
        let file = pop_file(drive.dir, pop);
        if from > 0 {
            let (index, headers) = Index::build_files(std::slice::from_ref(&file), &spec.hash)?;
            let m: Members = serde_json::from_value(headers[0].extra.clone()).map_err(|e| {
                Error::invalid(file.display().to_string(), format!("has no population in its header ({e})"))
            })?;
            for c in 0..c_n {
                saved.push(index.saved(c * reps + pop)?);
            }
            members.push(m);
        } else {
            let settings: Vec<Settings> =
                (0..c_n).map(|c| spec.configs[c as usize].settings.clone()).collect();
            members.push(Members { settings, lineage: vec![Vec::new(); c_n as usize], ..Members::default() });
            saved.extend((0..c_n).map(|_| None));
        }
    }
    let restored: Vec<Option<&Saved>> = saved.iter().map(Option::as_ref).collect();
    let all: Vec<&Settings> = members.iter().flat_map(|m| &m.settings).collect();
    let mut batch = build::<L>(spec, drive.device, &ids, &all, &restored)?;
    drop(saved);
    let n = ids.len();
    let mut wall = 0.0;
    for &b in bounds.iter().filter(|&&b| b > from) {
        let advanced = {
            let d = &*drive;
            batch.advance(b, d.stop, &mut |s| {
                d.draw(n, s.episodes_done as f64 / s.episodes_total.max(1) as f64)
            })?
        };
        if advanced.interrupted {
            return Ok(false);
        }
        wall += advanced.wall_seconds;
        let (outcomes, curves, mut timing) = measure(spec, &batch, &ids, advanced.wall_seconds)?;
        for (k, m) in members.iter_mut().enumerate() {
            m.count(b, &outcomes[k * c_n as usize..(k + 1) * c_n as usize]);
        }
        let holding = members.iter().filter(|m| m.first_shortest.is_some()).count();
        (drive.log)(&format!(
            "pbt: episode {b} of {}: {} agent-steps in {} population(s) of {c_n}; {holding} have held a shortest path",
            bounds.last().expect("a budget"),
            members.iter().map(|m| m.spent).sum::<u64>(),
            pops.len(),
        ));
        if b == *bounds.last().expect("a budget") {
            timing.batch_seconds = wall;
            let mut records = Vec::new();
            for (k, &pop) in pops.iter().enumerate() {
                for c in 0..c_n {
                    let (i, id) = (k * c_n as usize + c as usize, c * reps + pop);
                    if done.contains(&id) {
                        continue;
                    }
                    let lineage = std::mem::take(&mut members[k].lineage[c as usize]);
                    let schedule = RunSchedule {
                        lineage,
                        population_steps: Some(members[k].spent),
                        first_shortest: members[k].first_shortest,
                        ..RunSchedule::default()
                    };
                    records.push(record(
                        spec,
                        id,
                        outcomes[i].clone(),
                        curves[i].clone(),
                        timing.clone(),
                        Some(schedule),
                    ));
                }
            }
            drive.append(&records)?;
            for &pop in pops {
                state::remove_file(&pop_file(drive.dir, pop))?;
            }
            return Ok(true);
        }
        // Exploit and explore, population by population.
        let mut pairs = Vec::new();
        let mut changes: Vec<(usize, Settings)> = Vec::new();
        for (k, &pop) in pops.iter().enumerate() {
            let base = k * c_n as usize;
            let mut values: Vec<(u32, Option<f64>)> =
                (0..c_n).map(|c| (c, (p.metric.value)(&outcomes[base + c as usize]))).collect();
            rank(p.metric, &mut values);
            let q = ((p.quantile * c_n as f64).floor() as usize).clamp(1, c_n as usize / 2);
            let (top, bottom) = (&values[..q], &values[c_n as usize - q..]);
            for &(m, _) in bottom {
                let pick =
                    rng::below(rng::hash(spec.seed, pop, b, PBT_DRAW.wrapping_add(m * 1024)), q as u32);
                let w = top[pick as usize].0;
                pairs.push((base + w as usize, base + m as usize));
                let new = explore(spec, sample, p, &members[k].settings[w as usize], pop, b, m);
                members[k].lineage[m as usize].push(Step {
                    episode: b,
                    copied: w,
                    settings: sampled(sample, &new),
                });
                changes.push((base + m as usize, new));
            }
            for &(i, ref s) in changes.iter().filter(|(i, _)| (base..base + c_n as usize).contains(i)) {
                members[k].settings[i - base] = s.clone();
            }
        }
        batch.copy_agents(&pairs)?;
        let typed_new = typed::<L>(changes.iter().map(|(_, s)| s))?;
        let runs: Vec<(usize, Run<'_, L::Settings>)> = changes
            .iter()
            .zip(&typed_new)
            .map(|((i, _), s)| {
                (*i, Run { settings: *s, seed: run_seed(spec.seed, ids[*i]), stream: ids[*i] })
            })
            .collect();
        batch.set_settings(&runs)?;
        // Save every population at this boundary.
        let states = batch.save()?;
        for (k, &pop) in pops.iter().enumerate() {
            let base = k * c_n as usize;
            let entries = (0..c_n as usize)
                .map(|c| Entry {
                    id: ids[base + c],
                    outcome: outcomes[base + c].clone(),
                    curve: curves[base + c].clone(),
                    timing: timing.clone(),
                    words: 0,
                })
                .collect();
            let extra =
                serde_json::to_value(&members[k]).map_err(|e| Error::invalid("state", e.to_string()))?;
            let header = Header { spec_hash: spec.hash.clone(), boundary: b, entries, extra };
            let mine: Vec<Option<Saved>> =
                states[base..base + c_n as usize].iter().cloned().map(Some).collect();
            state::write(&pop_file(drive.dir, pop), header, &mine)?;
        }
    }
    Ok(true)
}
