//! What `sweep summary` adds for a halving or PBT sweep: a section of `summary.md` and, for PBT,
//! the plot `pbt_settings` (the best member's sampled settings over time).
//!
//! - Halving: how many configurations stopped at each rung, and the configurations that reached
//!   the budget ranked by the schedule's metric (the mean over their repeats).
//! - PBT: each population's best member at the end by the schedule's metric, with its sampled
//!   settings then and how many times it copied another member.

use std::collections::BTreeMap;
use std::path::Path;

use super::sample::{Dist, Sample};
use super::schedule::{rank, Schedule};
use super::spec::Spec;
use super::store::RunRecord;
use crate::error::Result;
use crate::learn::Metric;
use crate::report::{Chart, Legend, LineChart, Series};

/// The Markdown section and the plots (stems in `dir`) for `spec`'s schedule; `None` for a full
/// sweep.
pub fn section(spec: &Spec, records: &[RunRecord], dir: &Path) -> Result<Option<(String, Vec<String>)>> {
    match &spec.schedule {
        Schedule::Full => Ok(None),
        Schedule::Halving(h) => Ok(Some((halving(spec, records, h.metric, &h.rungs), vec![]))),
        Schedule::Pbt(p) => pbt(spec, records, p.metric, dir).map(Some),
    }
}

fn show(v: Option<f64>, m: &Metric) -> String {
    v.map_or("–".into(), |x| format!("{x:.digits$}", digits = m.digits.max(1)))
}

/// `s`'s sampled settings as text, `key = value` (f32 values as written).
fn sampled_text(sample: Option<&Sample>, settings: &serde_json::Value) -> String {
    let Some(sample) = sample else { return String::new() };
    sample
        .settings
        .iter()
        .map(|d| format!("{} = {}", d.key, settings.get(&d.key).map_or("?".into(), |v| v.to_string())))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A settings object as JSON, f32 values as written (0.3, not 0.30000001192092896).
fn as_json<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_string(v).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default()
}

fn halving(spec: &Spec, records: &[RunRecord], metric: &Metric, rungs: &[u32]) -> String {
    let budget = spec.configs.first().map_or(0, |c| c.settings.budget());
    let mut by_config: BTreeMap<u32, (u32, Vec<Option<f64>>)> = BTreeMap::new();
    for r in records {
        let rung = r.schedule.as_ref().and_then(|s| s.rung).unwrap_or(budget);
        let e = by_config.entry(r.config).or_insert((rung, Vec::new()));
        e.0 = e.0.max(rung);
        e.1.push((metric.value)(&r.outcome));
    }
    let mut md = format!(
        "\n## Halving\n\nConfigurations ranked at rungs {rungs:?} by `{}` ({} is better, the mean over a \
         configuration's repeats); the rest stopped there.\n\n",
        metric.key,
        metric.direction.map_or("lower", |d| d.name())
    );
    let mut stops: BTreeMap<u32, usize> = BTreeMap::new();
    for (rung, _) in by_config.values() {
        *stops.entry(*rung).or_default() += 1;
    }
    for (rung, n) in &stops {
        let what = if *rung == budget {
            "reached the budget".to_string()
        } else {
            format!("stopped at rung {rung}")
        };
        md.push_str(&format!("- {n} configurations {what}\n"));
    }
    let mut finals: Vec<(u32, Option<f64>)> = by_config
        .iter()
        .filter(|(_, (rung, _))| *rung == budget)
        .map(|(&c, (_, v))| {
            let all: Option<Vec<f64>> = v.iter().copied().collect();
            (c, all.filter(|a| !a.is_empty()).map(|a| a.iter().sum::<f64>() / a.len() as f64))
        })
        .collect();
    rank(metric, &mut finals);
    md.push_str(&format!("\nThe configurations that reached the budget, best first:\n\n| rank | config | settings | {} |\n|---:|---:|---|---:|\n", metric.key));
    for (i, (c, v)) in finals.iter().enumerate() {
        let settings = as_json(&spec.configs[*c as usize].settings);
        md.push_str(&format!(
            "| {} | {c} | {} | {} |\n",
            i + 1,
            sampled_text(spec.sample.as_ref(), &settings),
            show(*v, metric)
        ));
    }
    md
}

/// A member's sampled settings over time: `(episode, settings)` from its start and its lineage.
fn history(r: &RunRecord) -> Vec<(u32, serde_json::Value)> {
    let mut out = vec![(0, as_json(&r.settings))];
    for step in r.schedule.iter().flat_map(|s| &s.lineage) {
        let mut s = out.last().map(|(_, s)| s.clone()).unwrap_or_default();
        for (k, v) in &step.settings {
            s[k] = v.clone();
        }
        out.push((step.episode, s));
    }
    out
}

fn pbt(spec: &Spec, records: &[RunRecord], metric: &Metric, dir: &Path) -> Result<(String, Vec<String>)> {
    let mut by_pop: BTreeMap<u32, Vec<&RunRecord>> = BTreeMap::new();
    for r in records {
        by_pop.entry(r.repeat).or_default().push(r);
    }
    let mut md = format!(
        "\n## Population-based training\n\nEach repeat is one population of {} members. The best member of \
         each at the end by `{}` ({} is better), its sampled settings then, and the times it copied another \
         member, and what the population spent: its agent-steps in all and when a member first held a \
         shortest path (episode and agent-steps then):\n\n| population | member (config) | settings at the end \
         | copies | {} | final path | agent-steps | first on a shortest path |\n\
         |---:|---:|---|---:|---:|---:|---:|---:|\n",
        spec.configs.len(),
        metric.key,
        metric.direction.map_or("lower", |d| d.name()),
        metric.key
    );
    let mut best_overall: Vec<(u32, Option<f64>)> = Vec::new();
    for (pop, members) in &by_pop {
        let mut values: Vec<(u32, Option<f64>)> =
            members.iter().enumerate().map(|(i, r)| (i as u32, (metric.value)(&r.outcome))).collect();
        rank(metric, &mut values);
        let (i, v) = values[0];
        let r = members[i as usize];
        let end = history(r).pop().map(|(_, s)| s).unwrap_or_default();
        let copies = r.schedule.as_ref().map_or(0, |s| s.lineage.len());
        let spent = r.schedule.as_ref().and_then(|s| s.population_steps);
        let first = r.schedule.as_ref().and_then(|s| s.first_shortest);
        md.push_str(&format!(
            "| {pop} | {} | {} | {copies} | {} | {} | {} | {} |\n",
            r.config,
            sampled_text(spec.sample.as_ref(), &end),
            show(v, metric),
            r.outcome.final_path_len.map_or("–".into(), |l| l.to_string()),
            spent.map_or("–".into(), |s| s.to_string()),
            first.map_or("never".into(), |(e, s)| format!("episode {e}, {s} agent-steps")),
        ));
        best_overall.push((r.id, v));
    }
    rank(metric, &mut best_overall);
    let mut plots = Vec::new();
    if let (Some(&(id, _)), Some(sample)) = (best_overall.first(), spec.sample.as_ref()) {
        let r = records.iter().find(|r| r.id == id).expect("a ranked record");
        let budget = spec.configs[0].settings.budget() as f64;
        let h = history(r);
        let series = sample
            .settings
            .iter()
            .filter_map(|d| {
                let Dist::Range { low, high, log, .. } = d.dist else { return None };
                let share = |x: f64| {
                    if log {
                        (x.ln() - low.ln()) / (high.ln() - low.ln())
                    } else {
                        (x - low) / (high - low)
                    }
                };
                let mut points = Vec::new();
                for (k, (e, s)) in h.iter().enumerate() {
                    let x = s.get(&d.key).and_then(serde_json::Value::as_f64)?;
                    if k > 0 {
                        points.push((*e as f64, points.last().map_or(0.0, |p: &(f64, f64)| p.1)));
                    }
                    points.push((*e as f64, share(x)));
                }
                points.push((budget, points.last().map_or(0.0, |p| p.1)));
                Some(Series::new(format!("{}{}", d.key, if log { " (log range)" } else { "" }), points))
            })
            .collect::<Vec<_>>();
        if !series.is_empty() {
            let chart = LineChart {
                title: format!(
                    "{}: settings of the best member (config {}, repeat {})",
                    spec.name, r.config, r.repeat
                ),
                x_label: "episode".into(),
                y_label: "setting, as a share of its sampled range".into(),
                series,
                y_range: Some((0.0, 1.0)),
                legend: Legend::Outside,
                ..Default::default()
            };
            chart.save(&dir.join("pbt_settings"))?;
            plots.push("pbt_settings".to_string());
        }
    }
    Ok((md, plots))
}
