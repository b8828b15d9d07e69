//! What one agent did, for every learner: the [`Outcome`] record and [`METRICS`], the one table of
//! its fields. A field is declared once, in the `outcome!` list below, with which learners report
//! it, where it is written (the rows of `agents.csv` and `train --json`, a `runs.jsonl` record's
//! `metrics` or `timing`), whether `sweep summary` summarises it, its header, its digits and which
//! way is better. Everything that reads or writes outcomes (train, the sweep store, the runner,
//! the summary, the paper, the Python bindings) goes through this record and this table.
//!
//! A field a learner does not report is `None` (or `false`) for it and is not written for it; a
//! field it reports but that has no value (no convergence yet) is written as `null`.

use serde::ser::{SerializeMap, SerializeTuple};
use serde::{Deserialize, Serialize, Serializer};

/// The learner of a batch, a sweep or a record.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Tabular Q-learning.
    Q,
    /// Deep Q-networks.
    Dqn,
}

impl Algorithm {
    /// Both learners, in the order specs name them.
    pub const ALL: [Algorithm; 2] = [Algorithm::Q, Algorithm::Dqn];

    /// The spec's name for it (`algorithm = "q"`).
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Q => "q",
            Algorithm::Dqn => "dqn",
        }
    }

    /// What errors and headings call it.
    pub fn title(self) -> &'static str {
        match self {
            Algorithm::Q => "Q-learning",
            Algorithm::Dqn => "DQN",
        }
    }

    /// The learner a spec's `algorithm` value names.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// Which learners a field concerns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Learners {
    q: bool,
    dqn: bool,
}

impl Learners {
    /// Tabular Q-learning only.
    pub const Q: Self = Self { q: true, dqn: false };
    /// DQN only.
    pub const DQN: Self = Self { q: false, dqn: true };
    /// Both learners.
    pub const BOTH: Self = Self { q: true, dqn: true };
    /// Neither.
    pub const NONE: Self = Self { q: false, dqn: false };

    /// True when `a` is one of them.
    pub fn has(self, a: Algorithm) -> bool {
        match a {
            Algorithm::Q => self.q,
            Algorithm::Dqn => self.dqn,
        }
    }
}

/// Which way a metric is better, for ranking (halving, PBT, Optuna) and for reading a summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Smaller is better (steps, episodes, path length, loss).
    Lower,
    /// Larger is better (return, R^2).
    Higher,
}

impl Direction {
    /// `lower` or `higher`, as docs and messages say it.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Lower => "lower",
            Direction::Higher => "higher",
        }
    }
}

/// Where a field goes in a `runs.jsonl` record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// `metrics`: deterministic, a function of the spec.
    Metrics,
    /// `timing`: machine-dependent (wall times).
    Timing,
    /// Not in records (derived from other fields, or measured only by `train`).
    Nowhere,
}

/// One field of [`Outcome`], as the table describes it.
#[derive(Clone, Copy, Debug)]
pub struct Metric {
    /// The field's name: its JSON key, CSV column and spec name (`metric = "mean_steps"`).
    pub key: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// The learners that report it.
    pub learners: Learners,
    /// Written in `agents.csv` and the rows of `train --json`.
    pub rows: bool,
    /// Where a `runs.jsonl` record keeps it.
    pub record: Place,
    /// The learners whose `sweep summary` summarises it per configuration (mean, CI, median).
    pub summary: Learners,
    /// The summary's Markdown header for Q-learning and for DQN.
    pub header: (&'static str, &'static str),
    /// Decimal places in Markdown.
    pub digits: usize,
    /// Which way is better; `None` for counts and flags that rank nothing.
    pub direction: Option<Direction>,
    /// Its value as a number (`None`: the agent has none; `true` is 1).
    pub value: fn(&Outcome) -> Option<f64>,
}

/// Metrics are the same when their keys are: the table lists each key once.
impl PartialEq for Metric {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}

impl Metric {
    /// The Markdown header for `a`.
    pub fn header(&self, a: Algorithm) -> &'static str {
        match a {
            Algorithm::Q => self.header.0,
            Algorithm::Dqn => self.header.1,
        }
    }

    /// True when `a`'s records hold it at `place`.
    pub fn recorded(&self, a: Algorithm, place: Place) -> bool {
        self.record == place && self.learners.has(a)
    }
}

/// A field type of [`Outcome`], read as a number.
trait Number {
    fn number(&self) -> Option<f64>;
}

impl Number for u32 {
    fn number(&self) -> Option<f64> {
        Some(*self as f64)
    }
}

impl Number for f32 {
    fn number(&self) -> Option<f64> {
        Some(*self as f64)
    }
}

impl Number for f64 {
    fn number(&self) -> Option<f64> {
        Some(*self)
    }
}

impl Number for bool {
    fn number(&self) -> Option<f64> {
        Some(*self as u32 as f64)
    }
}

impl<T: Number> Number for Option<T> {
    fn number(&self) -> Option<f64> {
        self.as_ref().and_then(Number::number)
    }
}

const NO_HEADER: (&str, &str) = ("", "");

/// Declares [`Outcome`]'s fields once: the struct, [`METRICS`] and the field-by-field writers.
macro_rules! outcome {
    ($( $(#[doc = $doc:expr])+ $field:ident : $ty:ty = {
        learners: $learners:expr, rows: $rows:expr, record: $record:expr, summary: $summary:expr,
        header: $header:expr, digits: $digits:expr, direction: $direction:expr $(,)?
    } )*) => {
        /// What one agent did (see the module docs): every learner's fields in one record.
        #[derive(Clone, Debug, Default, PartialEq, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct Outcome {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        /// Every field of [`Outcome`], in record order.
        pub const METRICS: &[Metric] = &[
            $( Metric {
                key: stringify!($field),
                doc: concat!($($doc),+),
                learners: $learners,
                rows: $rows,
                record: $record,
                summary: $summary,
                header: $header,
                digits: $digits,
                direction: $direction,
                value: |o: &Outcome| Number::number(&o.$field),
            }, )*
        ];

        impl Outcome {
            /// Writes the fields `keep` chooses as entries of `map`, in table order.
            pub fn write_entries<M: SerializeMap>(&self, map: &mut M, keep: impl Fn(&Metric) -> bool) -> Result<(), M::Error> {
                let mut i = 0;
                $(
                    if keep(&METRICS[i]) {
                        map.serialize_entry(stringify!($field), &self.$field)?;
                    }
                    i += 1;
                )*
                let _ = i;
                Ok(())
            }

            /// Takes the fields `keep` chooses from `other` (a record's `metrics` and `timing` are
            /// read separately and joined).
            pub fn take(&mut self, other: &Outcome, keep: impl Fn(&Metric) -> bool) {
                let mut i = 0;
                $(
                    if keep(&METRICS[i]) {
                        self.$field = other.$field.clone();
                    }
                    i += 1;
                )*
                let _ = i;
            }

            /// Writes the fields `keep` chooses as elements of `tuple` (a CSV row), in table order.
            fn write_elements<T: SerializeTuple>(&self, tuple: &mut T, keep: impl Fn(&Metric) -> bool) -> Result<(), T::Error> {
                let mut i = 0;
                $(
                    if keep(&METRICS[i]) {
                        tuple.serialize_element(&self.$field)?;
                    }
                    i += 1;
                )*
                let _ = i;
                Ok(())
            }
        }
    };
}

use Direction::{Higher, Lower};
use Place::{Metrics, Nowhere, Timing};

outcome! {
    /// Episodes completed (DQN: iterations).
    episodes: u32 = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Episodes that reached a goal.
    goals: u32 = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Environment steps taken in all.
    steps: u32 = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Gradient steps taken.
    updates: Option<u32> = { learners: Learners::DQN, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Step (1-based) at which the agent first reached a goal; `None` when it never did.
    steps_to_first_goal: Option<u32> = { learners: Learners::BOTH, rows: true, record: Metrics,
        summary: Learners::Q, header: ("steps to first goal", "steps to first goal"), digits: 1,
        direction: Some(Lower) }
    /// The greedy path from the start equalled the BFS shortest path at a check.
    converged: bool = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Episodes completed at the first check where the greedy path was a shortest path; `None`
    /// when it never was.
    converged_episode: Option<u32> = { learners: Learners::BOTH, rows: true, record: Metrics,
        summary: Learners::BOTH, header: ("episodes to converge", "iterations to converge"), digits: 1,
        direction: Some(Lower) }
    /// Steps taken at that check; `None` when it never converged.
    converged_steps: Option<u32> = { learners: Learners::BOTH, rows: true, record: Metrics,
        summary: Learners::BOTH, header: ("steps to converge", "steps to converge"), digits: 1,
        direction: Some(Lower) }
    /// Wall time from the start of the batch to the end of the dispatch in which it converged.
    converged_seconds: Option<f64> = { learners: Learners::BOTH, rows: true, record: Timing,
        summary: Learners::Q, header: ("seconds to converge", "seconds to converge"), digits: 3,
        direction: None }
    /// Greedy path length from the start; `None` when it does not reach a goal.
    final_path_len: Option<u32> = { learners: Learners::BOTH, rows: true, record: Metrics,
        summary: Learners::BOTH, header: ("final path", "final path"), digits: 1, direction: Some(Lower) }
    /// The maze's BFS shortest path, what convergence is measured against.
    shortest_path: Option<u32> = { learners: Learners::BOTH, rows: false, record: Metrics,
        summary: Learners::NONE, header: NO_HEADER, digits: 0, direction: None }
    /// The final greedy path reaches a goal.
    success: bool = { learners: Learners::DQN, rows: true, record: Nowhere, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// The final greedy path is a shortest path.
    optimal: bool = { learners: Learners::DQN, rows: true, record: Nowhere, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Learning rate at the end (differs from the setting only with adaptive alpha).
    final_alpha: Option<f32> = { learners: Learners::Q, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Discount at the end (differs from the setting only with adaptive gamma).
    final_gamma: Option<f32> = { learners: Learners::Q, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Exploration rate at the end.
    final_epsilon: f32 = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::NONE,
        header: NO_HEADER, digits: 0, direction: None }
    /// Mean minibatch loss over the last recorded iteration with gradient steps; `None` when
    /// none had any.
    final_loss: Option<f32> = { learners: Learners::DQN, rows: true, record: Metrics, summary: Learners::DQN,
        header: ("final loss", "final loss"), digits: 6, direction: Some(Lower) }
    /// R^2 of Q(s, a) against the TD targets on held-out transitions (the paper's "regression").
    r2_targets: Option<f64> = { learners: Learners::DQN, rows: true, record: Metrics, summary: Learners::DQN,
        header: ("R² vs TD targets", "R² vs TD targets"), digits: 3, direction: Some(Higher) }
    /// Pearson's R of the same pairs (what MATLAB's regression plot, and Table 5, print).
    r_targets: Option<f64> = { learners: Learners::DQN, rows: true, record: Metrics, summary: Learners::DQN,
        header: ("R vs TD targets", "R vs TD targets"), digits: 3, direction: Some(Higher) }
    /// R^2 of max_a Q against value iteration's V* over every cell that reaches a goal.
    r2_vstar: Option<f64> = { learners: Learners::DQN, rows: true, record: Metrics, summary: Learners::DQN,
        header: ("R² vs V*", "R² vs V*"), digits: 3, direction: Some(Higher) }
    /// Success rate of the greedy policy on the evaluation mazes (`None`: none given).
    eval_success: Option<f64> = { learners: Learners::DQN, rows: true, record: Metrics, summary: Learners::DQN,
        header: ("success on unseen mazes", "success on unseen mazes"), digits: 3, direction: Some(Higher) }
    /// Mean over the evaluation mazes it solved of the greedy path's length over the shortest
    /// path (1 is optimal; `None`: no evaluation mazes, or none solved).
    eval_path_ratio: Option<f64> = { learners: Learners::DQN, rows: true, record: Metrics,
        summary: Learners::DQN, header: ("path / shortest, unseen", "path / shortest, unseen"), digits: 3,
        direction: Some(Lower) }
    /// DQN on the CPU: the time this network's own computation took.
    agent_seconds: Option<f64> = { learners: Learners::DQN, rows: true, record: Timing, summary: Learners::DQN,
        header: ("seconds per network", "seconds per network"), digits: 3, direction: None }
    /// Mean steps per episode over the window (the episodes since the last boundary: the whole
    /// run, a halving rung or a PBT interval).
    mean_steps: Option<f64> = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::BOTH,
        header: ("mean steps", "mean steps"), digits: 1, direction: Some(Lower) }
    /// Mean return over the recorded episodes of the window (every episode of the learning
    /// curve's first part, then every `stride`-th).
    mean_return: Option<f64> = { learners: Learners::BOTH, rows: true, record: Metrics, summary: Learners::BOTH,
        header: ("mean return", "mean return"), digits: 3, direction: Some(Higher) }
}

/// The metric named `key`.
pub fn metric(key: &str) -> Option<&'static Metric> {
    METRICS.iter().find(|m| m.key == key)
}

/// The metrics that can rank agents of `a` (those with a direction), for messages.
pub fn rank_metrics(a: Algorithm) -> Vec<&'static str> {
    METRICS.iter().filter(|m| m.direction.is_some() && m.learners.has(a)).map(|m| m.key).collect()
}

/// A JSON view of an outcome: the fields of `learner` that `keep` chooses, in table order.
#[derive(Clone, Copy)]
pub struct Fields<'a> {
    outcome: &'a Outcome,
    keep: &'a dyn Fn(&Metric) -> bool,
}

impl std::fmt::Debug for Fields<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fields").field("outcome", self.outcome).finish()
    }
}

impl Serialize for Fields<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        self.outcome.write_entries(&mut map, self.keep)?;
        map.end()
    }
}

/// Every field, in table order (records and rows choose theirs with [`Outcome::fields`]).
impl Serialize for Outcome {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        self.write_entries(&mut map, |_| true)?;
        map.end()
    }
}

impl Outcome {
    /// The learner whose fields this record carries: DQN records count gradient steps.
    pub fn algorithm(&self) -> Algorithm {
        if self.updates.is_some() {
            Algorithm::Dqn
        } else {
            Algorithm::Q
        }
    }

    /// The value of metric `key` (`None`: no such metric, or the agent has no value).
    pub fn value(&self, key: &str) -> Option<f64> {
        metric(key).and_then(|m| (m.value)(self))
    }

    /// The fields `keep` chooses, as a JSON map.
    pub fn fields<'a>(&'a self, keep: &'a dyn Fn(&Metric) -> bool) -> Fields<'a> {
        Fields { outcome: self, keep }
    }

    /// Writes this outcome's row fields of learner `a` into `map` (a row of `train --json`).
    pub fn write_row_entries<M: SerializeMap>(&self, a: Algorithm, map: &mut M) -> Result<(), M::Error> {
        self.write_entries(map, |m| m.rows && m.learners.has(a))
    }

    /// Writes this outcome's row fields of learner `a` into `tuple` (a row of `agents.csv`).
    pub fn write_row_elements<T: SerializeTuple>(&self, a: Algorithm, tuple: &mut T) -> Result<(), T::Error> {
        self.write_elements(tuple, |m| m.rows && m.learners.has(a))
    }

    /// The row columns of learner `a`, in order.
    pub fn row_keys(a: Algorithm) -> impl Iterator<Item = &'static str> {
        METRICS.iter().filter(move |m| m.rows && m.learners.has(a)).map(|m| m.key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_lists_every_field_once_in_declaration_order() {
        let keys: Vec<&str> = METRICS.iter().map(|m| m.key).collect();
        let mut sorted = keys.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), keys.len());
        // Every field written, in table order, and read back: the table and the struct agree.
        let o = Outcome { updates: Some(4), final_loss: Some(0.5), ..Outcome::default() };
        let text = serde_json::to_string(&o.fields(&|_| true)).unwrap();
        let map: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&text).unwrap();
        assert_eq!(map.keys().cloned().collect::<Vec<_>>().len(), keys.len());
        let order: Vec<usize> = keys.iter().map(|k| text.find(&format!("\"{k}\":")).unwrap()).collect();
        assert!(order.windows(2).all(|w| w[0] < w[1]), "{text}");
        assert_eq!(serde_json::from_str::<Outcome>(&text).unwrap(), o);
        assert!(serde_json::from_str::<Outcome>(r#"{"episodes": 1, "bogus": 2}"#).is_err());
    }

    #[test]
    fn a_record_keeps_the_learners_fields_and_nulls_what_has_no_value() {
        let o = Outcome { episodes: 3, final_alpha: Some(0.5), final_gamma: Some(0.7), ..Outcome::default() };
        let keep = |m: &Metric| m.recorded(Algorithm::Q, Place::Metrics);
        let text = serde_json::to_string(&o.fields(&keep)).unwrap();
        assert!(
            text.starts_with(r#"{"episodes":3,"goals":0,"steps":0,"steps_to_first_goal":null"#),
            "{text}"
        );
        assert!(
            !text.contains("updates") && !text.contains("r2_targets") && !text.contains("seconds"),
            "{text}"
        );
        let back: Outcome = serde_json::from_str(&text).unwrap();
        assert_eq!(back, o);
        assert_eq!(back.algorithm(), Algorithm::Q);
        let d = Outcome { updates: Some(9), ..Outcome::default() };
        let keep = |m: &Metric| m.recorded(Algorithm::Dqn, Place::Metrics);
        let text = serde_json::to_string(&d.fields(&keep)).unwrap();
        assert!(text.contains(r#""updates":9"#) && text.contains(r#""r2_vstar":null"#), "{text}");
        assert!(!text.contains("final_alpha"), "{text}");
        assert_eq!(serde_json::from_str::<Outcome>(&text).unwrap().algorithm(), Algorithm::Dqn);
    }

    #[test]
    fn values_read_as_numbers() {
        let o = Outcome {
            converged: true,
            final_path_len: Some(93),
            mean_return: Some(-1.5),
            ..Outcome::default()
        };
        assert_eq!(o.value("converged"), Some(1.0));
        assert_eq!(o.value("final_path_len"), Some(93.0));
        assert_eq!(o.value("converged_episode"), None);
        assert_eq!(o.value("no_such_metric"), None);
        assert!(rank_metrics(Algorithm::Q).contains(&"mean_steps"));
        assert!(!rank_metrics(Algorithm::Q).contains(&"r2_vstar"));
    }
}
