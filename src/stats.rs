//! Descriptive statistics shared by the learners' metrics, the sweep summary, the paper's report
//! and the plots: mean, sample spread, median, Student-t 95% interval of the mean, Pearson's R,
//! R^2, Spearman's rank correlation, and the percentage format of a rate. [`stream`]: the same
//! statistics over data read in passes (an exact sum, exact quantiles in bounded memory).

pub mod stream;

/// Mean, spread and centre of one metric over a configuration's runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    /// Values summarised (at least 1).
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1); `None` for a single value.
    pub std: Option<f64>,
    /// Median (the mean of the two middle values for an even `n`).
    pub median: f64,
    /// 95% confidence interval of the mean; `None` for a single value.
    pub ci95: Option<(f64, f64)>,
}

impl Stats {
    /// Half the width of the 95% interval; `None` for a single value.
    pub fn ci95_half(&self) -> Option<f64> {
        self.ci95.map(|(lo, hi)| (hi - lo) / 2.0)
    }
}

/// Two-sided 95% quantiles of Student's t for 1..=30 degrees of freedom.
const T95: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
    2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// t_{0.975, df}: the table up to 30, then the Cornish-Fisher expansion around the normal
/// quantile (error below 1e-4 there).
pub fn t95(df: usize) -> f64 {
    if (1..=30).contains(&df) {
        return T95[df - 1];
    }
    let z: f64 = 1.959_963_985;
    let d = df.max(1) as f64;
    z + (z.powi(3) + z) / (4.0 * d) + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
}

/// The statistics of `xs`; `None` when it is empty.
pub fn stats(xs: &[f64]) -> Option<Stats> {
    let n = xs.len();
    if n == 0 {
        return None;
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    let mut sorted = xs.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 { sorted[n / 2] } else { (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0 };
    let std = (n > 1).then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
    Some(finish(n, mean, std, median))
}

/// The [`Stats`] of `n` values with this mean, sample spread and median: the interval added.
pub(crate) fn finish(n: usize, mean: f64, std: Option<f64>, median: f64) -> Stats {
    let ci95 = std.map(|s| {
        let h = t95(n - 1) * s / (n as f64).sqrt();
        (mean - h, mean + h)
    });
    Stats { n, mean, std, median, ci95 }
}

/// The mean of `v`, `None` when empty.
pub fn mean(v: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.into_iter().fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Pearson's correlation of `a` and `b`; `None` when their lengths differ, there are fewer than
/// two values, a value is not finite, or either side is constant.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 || a.iter().chain(b).any(|v| !v.is_finite()) {
        return None;
    }
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if saa == 0.0 || sbb == 0.0 {
        return None;
    }
    Some((sab / (saa.sqrt() * sbb.sqrt())).clamp(-1.0, 1.0))
}

/// The coefficient of determination of `outputs` for `targets`, `1 - SS_res / SS_tot`; `None`
/// when the lengths differ, a value is not finite, or the targets are constant.
pub fn r_squared(outputs: &[f64], targets: &[f64]) -> Option<f64> {
    if outputs.len() != targets.len() || outputs.iter().chain(targets).any(|v| !v.is_finite()) {
        return None;
    }
    let n = targets.len() as f64;
    let mean = targets.iter().sum::<f64>() / n;
    let ss_tot: f64 = targets.iter().map(|t| (t - mean) * (t - mean)).sum();
    let ss_res: f64 = outputs.iter().zip(targets).map(|(o, t)| (o - t) * (o - t)).sum();
    (ss_tot > 0.0).then(|| 1.0 - ss_res / ss_tot)
}

/// The ranks of `v` from 1, ties getting the mean of the ranks they span.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        for &k in &idx[i..=j] {
            r[k] = (i + j) as f64 / 2.0 + 1.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation of two equal-length samples of at least three values (ties get
/// mean ranks); `None` otherwise or when either side is constant.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 3 {
        return None;
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
    (vx > 0.0 && vy > 0.0).then(|| cov / (vx * vy).sqrt())
}

/// A rate in [0, 1] as a whole percentage: `0.25` -> `"25%"`.
pub fn pct(x: f64) -> String {
    format!("{:.0}%", 100.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_match_hand_computed_values() {
        let s = stats(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!((s.n, s.mean, s.median), (4, 2.5, 2.5));
        let sd = (5.0f64 / 3.0).sqrt();
        assert!((s.std.unwrap() - sd).abs() < 1e-12);
        let half = 3.182 * sd / 2.0;
        let (lo, hi) = s.ci95.unwrap();
        assert!((lo - (2.5 - half)).abs() < 1e-9 && (hi - (2.5 + half)).abs() < 1e-9);
        assert!((s.ci95_half().unwrap() - half).abs() < 1e-9);
        let one = stats(&[7.0]).unwrap();
        assert_eq!((one.median, one.std, one.ci95, one.ci95_half()), (7.0, None, None, None));
        assert_eq!(stats(&[3.0, 1.0, 2.0]).unwrap().median, 2.0);
        assert!(stats(&[]).is_none());
        // Past the table, the expansion continues it smoothly toward 1.96.
        assert!((t95(31) - 2.0395).abs() < 1e-3 && (t95(49) - 2.0096).abs() < 1e-3);
        assert!((t95(1000) - 1.9623).abs() < 1e-3);
    }

    #[test]
    fn mean_of_values_and_of_none() {
        assert_eq!(mean([1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(mean(std::iter::empty()), None);
    }

    #[test]
    fn pearson_of_perfect_and_anti_correlated_fits() {
        let a = [1.0, 2.0, 4.0, 8.0, 9.5];
        let up: Vec<f64> = a.iter().map(|x| 3.0 * x - 7.0).collect();
        let down: Vec<f64> = a.iter().map(|x| 2.0 - 0.5 * x).collect();
        assert!((pearson(&a, &up).unwrap() - 1.0).abs() < 1e-12);
        assert!((pearson(&a, &down).unwrap() + 1.0).abs() < 1e-12);
        let r = pearson(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap();
        assert!((r - 0.8).abs() < 1e-12, "{r}");
        assert_eq!(pearson(&a, &[5.0; 5]), None, "a constant side has no correlation");
        assert_eq!(pearson(&a, &a[..4]), None, "lengths differ");
        assert_eq!(pearson(&[1.0], &[2.0]), None);
        assert_eq!(pearson(&[1.0, f64::NAN], &[1.0, 2.0]), None);
    }

    #[test]
    fn r_squared_of_mean_and_perfect_predictors() {
        let t = [0.2, 0.5, 0.9, 0.4, 1.0];
        let m = t.iter().sum::<f64>() / t.len() as f64;
        assert!(r_squared(&[m; 5], &t).unwrap().abs() < 1e-12);
        assert_eq!(r_squared(&t, &t), Some(1.0));
        assert!(r_squared(&[0.0; 5], &t).unwrap() < 0.0, "worse than the mean is negative");
        assert_eq!(r_squared(&t, &[0.3; 5]), None, "constant targets");
        assert_eq!(r_squared(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]), Some(1.0));
        assert_eq!(r_squared(&[2.0, 2.0, 2.0], &[1.0, 2.0, 3.0]), Some(0.0));
        assert!(r_squared(&[0.0, 0.0], &[1.0, 1.0]).is_none(), "constant targets have no R^2");
        assert!(r_squared(&[1.0], &[1.0]).is_none());
    }

    #[test]
    fn spearman_is_one_for_monotone_and_handles_ties() {
        assert_eq!(spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 25.0, 90.0]), Some(1.0));
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        // Ties get mean ranks: x ranks 1.5 1.5 3, y ranks 1 2 3 -> r = 0.866.
        let r = spearman(&[1.0, 1.0, 2.0], &[1.0, 2.0, 3.0]).unwrap();
        assert!((r - 0.8660254).abs() < 1e-6, "{r}");
        assert_eq!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(spearman(&[1.0, 2.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn pct_rounds_to_whole_percent() {
        assert_eq!((pct(0.0), pct(1.0), pct(0.333)), ("0%".into(), "100%".into(), "33%".into()));
    }
}
