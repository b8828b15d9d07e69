//! `[schedule]`: how a sweep spends its budget. `full` (the default) trains every configuration to
//! the end of its budget; `halving` ranks the configurations at each rung and only the best share
//! go on, from their own state; `pbt` trains each repeat's configurations as one population whose
//! worst members copy a better member's whole state and perturb its settings every `interval`.
//!
//! ```toml
//! [schedule]
//! kind = "halving"
//! rungs = [100, 300, 1000]     # episodes (Q) or iterations (DQN) at which configurations are ranked
//! keep = 0.3333                # the best third of each rung go on; the rest stop there
//! metric = "mean_steps"        # what ranks them (any outcome metric with a direction)
//! ```
//!
//! ```toml
//! [schedule]
//! kind = "pbt"
//! interval = 50                # episodes (or iterations) between exploit/explore steps
//! quantile = 0.25              # the bottom quarter copy a member of the top quarter
//! perturb = [0.8, 1.25]        # multiply each continuous sampled setting by one of these
//! resample = 0.25              # or, with this probability, draw it again from [sample]
//! metric = "mean_steps"
//! ```
//!
//! Ranking is by the metric's direction ([`crate::learn::Direction`]); an agent without a value
//! (a path that reaches no goal) ranks last; ties go to the lower configuration index.

use std::cmp::Ordering;
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::learn::{metric, outcome::rank_metrics, Algorithm, Direction, Metric};
use crate::settings::show;

/// A sweep's schedule.
#[derive(Clone, Debug, PartialEq)]
pub enum Schedule {
    /// Every configuration to the end of its budget.
    Full,
    /// Successive halving.
    Halving(Halving),
    /// Population-based training.
    Pbt(Pbt),
}

/// `kind = "halving"`.
#[derive(Clone, Debug, PartialEq)]
pub struct Halving {
    /// Episodes at which configurations are ranked, increasing; the survivors of the last one
    /// train to the end of the budget.
    pub rungs: Vec<u32>,
    /// The share of each rung's configurations that go on (at least one).
    pub keep: f64,
    /// What ranks them: the mean over a configuration's repeats.
    pub metric: &'static Metric,
}

/// `kind = "pbt"`.
#[derive(Clone, Debug, PartialEq)]
pub struct Pbt {
    /// Episodes between exploit/explore steps.
    pub interval: u32,
    /// The bottom `quantile` of a population copy a member of its top `quantile`.
    pub quantile: f64,
    /// Factors a continuous sampled setting is multiplied by (one drawn per setting).
    pub perturb: Vec<f64>,
    /// The probability that a sampled setting is drawn again from `[sample]` instead.
    pub resample: f64,
    /// What ranks the members.
    pub metric: &'static Metric,
}

impl Schedule {
    /// The schedule's name in specs and manifests.
    pub fn name(&self) -> &'static str {
        match self {
            Schedule::Full => "full",
            Schedule::Halving(_) => "halving",
            Schedule::Pbt(_) => "pbt",
        }
    }

    /// Parses `[schedule]` (`None`: the section is absent) for a spec of `algorithm`.
    pub fn parse(algorithm: Algorithm, t: Option<&toml::Table>) -> Result<Self> {
        let Some(t) = t else { return Ok(Schedule::Full) };
        let kind = match t.get("kind") {
            Some(toml::Value::String(k)) => k.as_str(),
            Some(other) => {
                return Err(Error::invalid("schedule.kind", format!("`{}` is not a string", show(other))))
            }
            None => {
                return Err(Error::invalid("schedule.kind", "is missing: \"full\", \"halving\" or \"pbt\""))
            }
        };
        let allowed: &[&str] = match kind {
            "full" => &["kind"],
            "halving" => &["kind", "rungs", "keep", "metric"],
            "pbt" => &["kind", "interval", "quantile", "perturb", "resample", "metric"],
            other => {
                return Err(Error::invalid(
                    "schedule.kind",
                    format!("`{other}` is not one of \"full\", \"halving\", \"pbt\""),
                ))
            }
        };
        if let Some(k) = t.keys().find(|k| !allowed.contains(&k.as_str())) {
            return Err(Error::invalid(
                format!("schedule.{k}"),
                format!("is not a key of a {kind} schedule; it takes {}", allowed.join(", ")),
            ));
        }
        Ok(match kind {
            "full" => Schedule::Full,
            "halving" => {
                let rungs = whole_list(t, "rungs")?;
                if rungs.is_empty() || rungs.windows(2).any(|w| w[0] >= w[1]) || rungs[0] == 0 {
                    return Err(Error::invalid(
                        "schedule.rungs",
                        "must be increasing episode counts above 0, like [100, 300, 1000]",
                    ));
                }
                let keep = real(t, "keep", None)?;
                if !(keep > 0.0 && keep < 1.0) {
                    return Err(Error::invalid("schedule.keep", format!("{keep} must be in (0, 1)")));
                }
                Schedule::Halving(Halving { rungs, keep, metric: rank_metric(algorithm, t)? })
            }
            _ => {
                let interval = whole(t, "interval")?;
                let quantile = real(t, "quantile", Some(0.25))?;
                if !(quantile > 0.0 && quantile <= 0.5) {
                    return Err(Error::invalid(
                        "schedule.quantile",
                        format!("{quantile} must be in (0, 0.5]"),
                    ));
                }
                let perturb = match t.get("perturb") {
                    None => vec![0.8, 1.25],
                    Some(toml::Value::Array(a)) if !a.is_empty() => a
                        .iter()
                        .map(|v| match v {
                            toml::Value::Float(f) if f.is_finite() && *f > 0.0 => Ok(*f),
                            toml::Value::Integer(i) if *i > 0 => Ok(*i as f64),
                            other => Err(Error::invalid(
                                "schedule.perturb",
                                format!("`{}` is not a positive factor", show(other)),
                            )),
                        })
                        .collect::<Result<_>>()?,
                    Some(other) => {
                        return Err(Error::invalid(
                            "schedule.perturb",
                            format!("`{}` is not a non-empty list of factors, like [0.8, 1.25]", show(other)),
                        ))
                    }
                };
                let resample = real(t, "resample", Some(0.25))?;
                if !(0.0..=1.0).contains(&resample) {
                    return Err(Error::invalid("schedule.resample", format!("{resample} must be in [0, 1]")));
                }
                Schedule::Pbt(Pbt {
                    interval,
                    quantile,
                    perturb,
                    resample,
                    metric: rank_metric(algorithm, t)?,
                })
            }
        })
    }

    /// The episode counts at which a run of budget `budget` pauses (its last boundary is the
    /// budget itself).
    pub fn boundaries(&self, budget: u32) -> Vec<u32> {
        let mut b: Vec<u32> = match self {
            Schedule::Full => vec![],
            Schedule::Halving(h) => h.rungs.iter().copied().filter(|&r| r < budget).collect(),
            Schedule::Pbt(p) => (1..).map(|k| k * p.interval).take_while(|&e| e < budget).collect(),
        };
        b.push(budget);
        b
    }
}

fn whole(t: &toml::Table, k: &str) -> Result<u32> {
    match t.get(k) {
        Some(toml::Value::Integer(i)) if *i >= 1 && *i <= u32::MAX as i64 => Ok(*i as u32),
        Some(other) => Err(Error::invalid(
            format!("schedule.{k}"),
            format!("`{}` must be a whole number of at least 1", show(other)),
        )),
        None => Err(Error::invalid(format!("schedule.{k}"), "is missing")),
    }
}

fn whole_list(t: &toml::Table, k: &str) -> Result<Vec<u32>> {
    match t.get(k) {
        Some(toml::Value::Array(a)) => a
            .iter()
            .map(|v| match v {
                toml::Value::Integer(i) if *i >= 1 && *i <= u32::MAX as i64 => Ok(*i as u32),
                other => Err(Error::invalid(
                    format!("schedule.{k}"),
                    format!("`{}` is not a whole number of episodes", show(other)),
                )),
            })
            .collect(),
        Some(other) => {
            Err(Error::invalid(format!("schedule.{k}"), format!("`{}` is not a list", show(other))))
        }
        None => Err(Error::invalid(format!("schedule.{k}"), "is missing")),
    }
}

fn real(t: &toml::Table, k: &str, default: Option<f64>) -> Result<f64> {
    match (t.get(k), default) {
        (Some(toml::Value::Float(f)), _) if f.is_finite() => Ok(*f),
        (Some(toml::Value::Integer(i)), _) => Ok(*i as f64),
        (Some(other), _) => {
            Err(Error::invalid(format!("schedule.{k}"), format!("`{}` is not a finite number", show(other))))
        }
        (None, Some(d)) => Ok(d),
        (None, None) => Err(Error::invalid(format!("schedule.{k}"), "is missing")),
    }
}

fn rank_metric(algorithm: Algorithm, t: &toml::Table) -> Result<&'static Metric> {
    let name = match t.get("metric") {
        None => "mean_steps",
        Some(toml::Value::String(m)) => m.as_str(),
        Some(other) => {
            return Err(Error::invalid("schedule.metric", format!("`{}` is not a metric name", show(other))))
        }
    };
    match metric(name) {
        Some(m) if m.direction.is_some() && m.learners.has(algorithm) => Ok(m),
        _ => Err(Error::invalid(
            "schedule.metric",
            format!(
                "`{name}` does not rank {} runs; use one of {}",
                algorithm.title(),
                rank_metrics(algorithm).join(", ")
            ),
        )),
    }
}

/// What a halving or PBT schedule adds to a run's record (JSON key `schedule`, absent for a full
/// sweep).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSchedule {
    /// Halving: the rung (episodes) where the run stopped, its metrics being those there; the
    /// budget for a run that went through every rung.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rung: Option<u32>,
    /// PBT: every boundary at which this member copied another, oldest first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lineage: Vec<Step>,
    /// PBT: agent-steps the member's population took in all (the sum of its members' steps; a
    /// copy moves a learner's state, never its counters).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub population_steps: Option<u64>,
    /// PBT: the first boundary at which a member of the population held a shortest path, and the
    /// population's agent-steps then.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_shortest: Option<(u32, u64)>,
}

/// One exploit/explore step of a PBT member.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// The boundary (episodes done).
    pub episode: u32,
    /// The configuration index of the member it copied (state and settings).
    pub copied: u32,
    /// Its sampled settings from then on, by key.
    pub settings: BTreeMap<String, serde_json::Value>,
}

/// Orders `(index, value)` pairs best first by `metric`'s direction: no value ranks last, ties go
/// to the lower index.
pub fn rank(metric: &Metric, values: &mut [(u32, Option<f64>)]) {
    let dir = metric.direction.unwrap_or(Direction::Lower);
    values.sort_by(|a, b| {
        let by_value = match (a.1, b.1) {
            (Some(x), Some(y)) => match dir {
                Direction::Lower => x.total_cmp(&y),
                Direction::Higher => y.total_cmp(&x),
            },
            (Some(_), None) => Ordering::Less,
            (None, Some(_)) => Ordering::Greater,
            (None, None) => Ordering::Equal,
        };
        by_value.then(a.0.cmp(&b.0))
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Schedule> {
        let t: toml::Table = toml::from_str(text).unwrap();
        Schedule::parse(Algorithm::Q, Some(&t))
    }

    #[test]
    fn schedules_parse_and_name_bad_keys() {
        let h = parse("kind = \"halving\"\nrungs = [10, 30]\nkeep = 0.5").unwrap();
        assert_eq!(h.boundaries(100), [10, 30, 100]);
        assert_eq!(h.boundaries(30), [10, 30]);
        assert_eq!(h.boundaries(10), [10]);
        let p = parse("kind = \"pbt\"\ninterval = 25").unwrap();
        assert_eq!(p.boundaries(100), [25, 50, 75, 100]);
        assert_eq!(Schedule::Full.boundaries(7), [7]);
        for (text, key) in [
            ("kind = \"halving\"\nrungs = [30, 10]\nkeep = 0.5", "schedule.rungs"),
            ("kind = \"halving\"\nrungs = [10]\nkeep = 1.0", "schedule.keep"),
            ("kind = \"halving\"\nrungs = [10]\nkeep = 0.5\nmetric = \"r2_vstar\"", "schedule.metric"),
            ("kind = \"halving\"\nrungs = [10]\nkeep = 0.5\nrung = 3", "schedule.rung"),
            ("kind = \"pbt\"\ninterval = 0", "schedule.interval"),
            ("kind = \"pbt\"\ninterval = 5\nquantile = 0.7", "schedule.quantile"),
            ("kind = \"pbt\"\ninterval = 5\nperturb = [0.0]", "schedule.perturb"),
            ("kind = \"bayes\"", "schedule.kind"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }

    #[test]
    fn ranking_puts_missing_values_last_and_breaks_ties_by_index() {
        let m = metric("mean_steps").unwrap();
        let mut v = vec![(3, Some(2.0)), (0, None), (1, Some(2.0)), (2, Some(1.0))];
        rank(m, &mut v);
        assert_eq!(v.iter().map(|p| p.0).collect::<Vec<_>>(), [2, 1, 3, 0]);
        let m = metric("mean_return").unwrap();
        rank(m, &mut v);
        assert_eq!(v.iter().map(|p| p.0).collect::<Vec<_>>(), [1, 3, 2, 0]);
    }
}
