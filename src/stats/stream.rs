//! Statistics of data too large to hold, read in a few passes, with results that do not depend on
//! the order the values come in:
//!
//! - [`ExactSum`]: the correctly rounded sum of many f64 values (Shewchuk's exact partials, as
//!   Python's `math.fsum`), so a mean is the same however the values are ordered or split.
//! - [`Select`]: exact order statistics (the median, any quantile) of many groups of values, in
//!   passes over the data with memory bounded by a budget, never by the number of values. Each
//!   wanted rank keeps a bracket of the values' order-preserving 64-bit keys; a pass counts the
//!   values inside the bracket into `H` = 1024 buckets (with the least and greatest key in each),
//!   and the bucket holding the rank, trimmed to the keys seen in it, becomes the new bracket
//!   (below it: counted, never stored). Once a bracket holds few enough values, a pass collects
//!   and sorts them; a bracket of one key is the answer. Each pass narrows a bracket by a factor
//!   of `H` at least, so at most `ceil(64 / 10) + 1 = 8` passes are needed whatever the data;
//!   values that spread as run metrics do take two or three.

use std::collections::HashMap;

use super::Stats;

/// The correctly rounded sum of the values added, whatever their order (non-finite values make it
/// infinite or NaN as a plain sum would).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExactSum {
    /// Non-overlapping partial sums, smallest magnitude first; their exact sum is the total.
    partials: Vec<f64>,
    /// The sum of the non-finite values added (0 when none was).
    special: f64,
}

impl ExactSum {
    /// Adds `x`.
    pub fn add(&mut self, mut x: f64) {
        if !x.is_finite() {
            self.special += x;
            return;
        }
        let mut i = 0;
        for j in 0..self.partials.len() {
            let mut y = self.partials[j];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            let lo = y - (hi - x);
            if !hi.is_finite() {
                // The total passes f64's range: it is infinite.
                self.special += hi;
                self.partials.clear();
                return;
            }
            if lo != 0.0 {
                self.partials[i] = lo;
                i += 1;
            }
            x = hi;
        }
        self.partials.truncate(i);
        self.partials.push(x);
    }

    /// The sum, rounded once (to nearest, ties to even).
    pub fn value(&self) -> f64 {
        if self.special != 0.0 || self.special.is_nan() {
            return self.special;
        }
        let p = &self.partials;
        let mut n = p.len();
        if n == 0 {
            return 0.0;
        }
        n -= 1;
        let mut hi = p[n];
        let mut lo = 0.0;
        while n > 0 {
            let x = hi;
            n -= 1;
            let y = p[n];
            hi = x + y;
            let yr = hi - x;
            lo = y - yr;
            if lo != 0.0 {
                break;
            }
        }
        // Round half to even when the rest of the partials would tip a tie the other way.
        if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
            let y = lo * 2.0;
            let x = hi + y;
            if y == x - hi {
                hi = x;
            }
        }
        hi
    }
}

/// An order-preserving key of `x`: `key(a) < key(b)` exactly when `a` comes before `b` in
/// [`f64::total_cmp`].
pub fn key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

/// The value of a [`key`].
pub fn unkey(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// Mean, sample spread, median and the mean's Student-t 95% interval of `n` values, from their
/// mean, their sum of squared deviations from it and their median (see [`super::stats`]).
pub fn stats_of(n: usize, mean: f64, squares: f64, median: f64) -> Stats {
    let std = (n > 1).then(|| (squares / (n - 1) as f64).sqrt());
    super::finish(n, mean, std, median)
}

/// The ranks (0-based) a median needs among `n` values: the middle one, or the two middle ones.
pub fn median_ranks(n: u64) -> [u64; 2] {
    [(n.max(1) - 1) / 2, n / 2]
}

/// Buckets a histogram pass splits a bracket into, at most.
const BUCKETS: usize = 1024;

/// Bytes a bucket takes: its count, least and greatest key.
const BUCKET_BYTES: usize = 20;

/// One wanted rank (or several that share a bracket) of one group.
#[derive(Clone, Debug)]
struct Target {
    group: u32,
    /// The wanted ranks among the group's values, ascending.
    ranks: Vec<u64>,
    /// The bracket of keys the ranks' values lie in, both ends included.
    lo: u64,
    hi: u64,
    /// Values of the group below the bracket.
    below: u64,
    /// Values of the group inside the bracket.
    inside: u64,
    /// This pass: a histogram of the bracket, or the values inside it.
    work: Work,
}

#[derive(Clone, Debug)]
enum Work {
    /// Waits for a later pass (the budget is spent).
    Idle,
    Count {
        counts: Vec<u32>,
        least: Vec<u64>,
        most: Vec<u64>,
    },
    Collect(Vec<u64>),
}

impl Target {
    /// Bytes this target's work takes in a pass.
    fn cost(&self) -> usize {
        if self.collects() {
            self.inside as usize * 8
        } else {
            self.buckets() * BUCKET_BYTES
        }
    }

    /// Small enough to collect: the values take no more room than a histogram would.
    fn collects(&self) -> bool {
        self.inside * 8 <= (BUCKETS * BUCKET_BYTES) as u64
    }

    fn buckets(&self) -> usize {
        ((self.hi - self.lo) as u128 + 1).min(BUCKETS as u128) as usize
    }

    /// The first key of bucket `b` of `buckets` (`b = buckets`: one past the bracket).
    fn start(&self, b: usize, buckets: usize) -> u128 {
        let width = (self.hi - self.lo) as u128 + 1;
        self.lo as u128 + (b as u128 * width).div_ceil(buckets as u128)
    }
}

/// Exact order statistics of groups of values read in passes (see the module docs). Give each
/// group's count and extremes ([`Select::want`]); then, while [`Select::pending`], feed every value
/// again between [`Select::begin`] and [`Select::end`]; then read [`Select::get`].
#[derive(Clone, Debug)]
pub struct Select {
    targets: Vec<Target>,
    /// Targets of each group: `first[g]..first[g + 1]` into `order` (built by `begin`).
    index: Vec<(u32, u32)>,
    order: Vec<u32>,
    /// Answers: `(group, rank) -> key`.
    found: HashMap<(u32, u64), u64>,
    budget: usize,
    passes: usize,
}

impl Select {
    /// A selection whose passes use at most about `budget` bytes (never less than one target's).
    pub fn new(budget: usize) -> Self {
        Self {
            targets: Vec::new(),
            index: Vec::new(),
            order: Vec::new(),
            found: HashMap::new(),
            budget,
            passes: 0,
        }
    }

    /// Asks for `ranks` (0-based, below `n`) of group `group`, whose `n` values lie between `min`
    /// and `max`.
    pub fn want(&mut self, group: u32, n: u64, min: f64, max: f64, ranks: &[u64]) {
        let mut ranks: Vec<u64> = ranks.iter().copied().filter(|&r| r < n).collect();
        ranks.sort_unstable();
        ranks.dedup();
        if ranks.is_empty() {
            return;
        }
        let (lo, hi) = (key(min), key(max));
        if lo == hi {
            self.found.extend(ranks.iter().map(|&r| ((group, r), lo)));
            return;
        }
        self.targets.push(Target { group, ranks, lo, hi, below: 0, inside: n, work: Work::Idle });
    }

    /// True while some rank is not found yet: another pass is needed.
    pub fn pending(&self) -> bool {
        !self.targets.is_empty()
    }

    /// Passes begun so far.
    pub fn passes(&self) -> usize {
        self.passes
    }

    /// Starts a pass: gives work to the targets that fit the budget (at least one).
    pub fn begin(&mut self) {
        self.passes += 1;
        let mut spent = 0usize;
        for t in &mut self.targets {
            let cost = t.cost();
            if spent > 0 && spent + cost > self.budget {
                t.work = Work::Idle;
                continue;
            }
            spent += cost;
            t.work = if t.collects() {
                Work::Collect(Vec::with_capacity(t.inside as usize))
            } else {
                let b = t.buckets();
                Work::Count { counts: vec![0; b], least: vec![u64::MAX; b], most: vec![0; b] }
            };
        }
        // Which targets each group has, for `feed`.
        let groups = self.targets.iter().map(|t| t.group + 1).max().unwrap_or(0) as usize;
        self.index.clear();
        self.index.resize(groups, (0, 0));
        let mut by_group: Vec<u32> = (0..self.targets.len() as u32)
            .filter(|&i| !matches!(self.targets[i as usize].work, Work::Idle))
            .collect();
        by_group.sort_by_key(|&i| self.targets[i as usize].group);
        for (at, &i) in by_group.iter().enumerate() {
            let g = self.targets[i as usize].group as usize;
            if self.index[g].1 == 0 {
                self.index[g].0 = at as u32;
            }
            self.index[g].1 += 1;
        }
        self.order = by_group;
    }

    /// One value of group `group` (every value of every group, once per pass).
    pub fn feed(&mut self, group: u32, x: f64) {
        let Some(&(first, count)) = self.index.get(group as usize) else { return };
        let k = key(x);
        for &i in &self.order[first as usize..(first + count) as usize] {
            let t = &mut self.targets[i as usize];
            if k < t.lo || k > t.hi {
                continue;
            }
            match &mut t.work {
                Work::Idle => {}
                Work::Collect(v) => v.push(k),
                Work::Count { counts, least, most } => {
                    let width = (t.hi - t.lo) as u128 + 1;
                    let b = ((k - t.lo) as u128 * counts.len() as u128 / width) as usize;
                    counts[b] += 1;
                    least[b] = least[b].min(k);
                    most[b] = most[b].max(k);
                }
            }
        }
    }

    /// Ends a pass: resolves the collected targets and narrows the counted ones.
    pub fn end(&mut self) {
        let mut next = Vec::with_capacity(self.targets.len());
        for mut t in std::mem::take(&mut self.targets) {
            match std::mem::replace(&mut t.work, Work::Idle) {
                Work::Idle => next.push(t),
                Work::Collect(mut v) => {
                    v.sort_unstable();
                    for &r in &t.ranks {
                        // The bracket holds ranks below..below + inside; a short feed would leave
                        // the rank out: take the nearest value then (the data changed between passes).
                        let at = r.saturating_sub(t.below).min(v.len().saturating_sub(1) as u64) as usize;
                        self.found.insert((t.group, r), v.get(at).copied().unwrap_or(t.lo));
                    }
                }
                Work::Count { counts: c, least, most } => {
                    let buckets = c.len();
                    // Split the ranks by the bucket that holds each.
                    let mut cum = t.below;
                    let mut b = 0;
                    let mut ranks = t.ranks.iter().copied().peekable();
                    while let Some(&r) = ranks.peek() {
                        while b < buckets && cum + c[b] as u64 <= r {
                            cum += c[b] as u64;
                            b += 1;
                        }
                        let mut mine = Vec::new();
                        while let Some(&r) = ranks.peek() {
                            if b < buckets && r < cum + c[b] as u64 || b == buckets {
                                mine.push(r);
                                ranks.next();
                            } else {
                                break;
                            }
                        }
                        let b = b.min(buckets - 1);
                        // The bucket, trimmed to the keys seen in it (an empty one when the data
                        // changed between passes: its whole range).
                        let (lo, hi) = if c[b] > 0 {
                            (least[b], most[b])
                        } else {
                            (t.start(b, buckets) as u64, (t.start(b + 1, buckets) - 1) as u64)
                        };
                        if lo == hi {
                            self.found.extend(mine.iter().map(|&r| ((t.group, r), lo)));
                        } else {
                            next.push(Target {
                                group: t.group,
                                ranks: mine,
                                lo,
                                hi,
                                below: cum,
                                inside: c[b] as u64,
                                work: Work::Idle,
                            });
                        }
                    }
                }
            }
        }
        self.targets = next;
        self.index.clear();
        self.order.clear();
    }

    /// The value of rank `rank` of group `group`, once found.
    pub fn get(&self, group: u32, rank: u64) -> Option<f64> {
        self.found.get(&(group, rank)).map(|&k| unkey(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> u64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *seed >> 11
    }

    #[test]
    fn exact_sums_do_not_depend_on_the_order() {
        let mut s = 7u64;
        let xs: Vec<f64> = (0..10_000)
            .map(|i| {
                let m = (lcg(&mut s) % 1_000_000) as f64 / 7.0;
                if i % 3 == 0 {
                    m * 1e12
                } else if i % 3 == 1 {
                    -m * 1e-9
                } else {
                    m
                }
            })
            .collect();
        let sum = |v: &[f64]| {
            let mut e = ExactSum::default();
            v.iter().for_each(|&x| e.add(x));
            e.value()
        };
        let mut rev = xs.clone();
        rev.reverse();
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(sum(&xs).to_bits(), sum(&rev).to_bits());
        assert_eq!(sum(&xs).to_bits(), sum(&sorted).to_bits());
        // Cancellation a plain sum gets wrong.
        assert_eq!(sum(&[1e16, 1.0, -1e16]), 1.0);
        assert_eq!(sum(&[0.1; 10]), 1.0);
        assert_eq!(sum(&[]), 0.0);
        assert_eq!(sum(&[f64::MAX, f64::MAX]), f64::INFINITY);
    }

    #[test]
    fn keys_keep_the_order() {
        let xs = [-f64::INFINITY, -1e300, -2.5, -0.0, 0.0, 1e-300, 3.0, f64::MAX];
        for w in xs.windows(2) {
            assert!(key(w[0]) < key(w[1]), "{w:?}");
        }
        for &x in &xs {
            assert_eq!(unkey(key(x)).to_bits(), x.to_bits());
        }
    }

    /// Every rank of groups of different shapes, found exactly, with a budget small enough to
    /// need several passes.
    #[test]
    fn selection_finds_exact_ranks_in_bounded_passes() {
        let mut s = 11u64;
        let shapes: Vec<Vec<f64>> = vec![
            (0..5000).map(|_| (lcg(&mut s) % 1000) as f64).collect(), // many ties
            (0..7777).map(|_| ((lcg(&mut s) % 60_000) as f64 / 1000.0).exp2() - 40.0).collect(), // heavy tail
            (0..4).map(|i| i as f64).collect(),
            vec![2.5; 100],
            (0..3000).map(|i| if i % 2 == 0 { -1e9 } else { 1e9 + (i as f64) * 1e-7 }).collect(), // two clusters
            (0..20_000).map(|_| 1.0 + (lcg(&mut s) % 1_000_000) as f64 * 1e-15).collect(), // a narrow band
        ];
        // Adversarial too: many equal values beside far-away ones, infinities.
        let mut hard = shapes.clone();
        hard.push((0..9000).map(|i| if i % 10 == 0 { (i as f64).exp2() } else { 93.0 }).collect());
        hard.push((0..5000).map(|i| if i % 3 == 0 { f64::INFINITY } else { -(i as f64) * 1e-300 }).collect());
        let shapes = hard;
        // Every shape's targets selected with a memory budget, pass after pass until done.
        let select = |budget: usize| {
            let mut sel = Select::new(budget);
            for (g, v) in shapes.iter().enumerate() {
                let min = v.iter().copied().fold(f64::INFINITY, f64::min);
                let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let n = v.len() as u64;
                sel.want(g as u32, n, min, max, &[0, n / 10, (n - 1) / 2, n / 2, n - 1]);
            }
            while sel.pending() {
                sel.begin();
                for (g, v) in shapes.iter().enumerate() {
                    v.iter().for_each(|&x| sel.feed(g as u32, x));
                }
                sel.end();
                assert!(sel.passes() < 40, "too many passes");
            }
            sel
        };
        let sel = select(64 << 10);
        // The budget admits one target or two a pass; without it every target takes at most 8.
        let alone = select(usize::MAX);
        assert!(alone.passes() <= 8, "{} passes", alone.passes());
        for (g, v) in shapes.iter().enumerate() {
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let n = v.len() as u64;
            for r in [0, n / 10, (n - 1) / 2, n / 2, n - 1] {
                assert_eq!(sel.get(g as u32, r), Some(sorted[r as usize]), "group {g} rank {r}");
            }
        }
        // Medians of values shaped as run metrics take a few passes.
        let shapes = &shapes[..6];
        let mut sel = Select::new(usize::MAX);
        for (g, v) in shapes.iter().enumerate() {
            let n = v.len() as u64;
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            sel.want(g as u32, n, min, max, &median_ranks(n));
        }
        while sel.pending() {
            sel.begin();
            for (g, v) in shapes.iter().enumerate() {
                v.iter().for_each(|&x| sel.feed(g as u32, x));
            }
            sel.end();
        }
        assert!(sel.passes() <= 3, "{} passes", sel.passes());
    }
}
