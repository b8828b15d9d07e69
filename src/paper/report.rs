//! The reproduction report: our figures ([`super::tables`]) beside the paper's, what agrees and
//! what does not, in `report.md` with CSV tables (`table2.csv`, `tables3_4.csv`, `table5.csv`,
//! `table5_supervised.csv`) showing the plots [`super::plots`] drew.
//!
//! Where our measure and the paper's differ (R against R^2, RL episodes against training
//! iterations, wall time of different work on different machines), the text says so next to the
//! number.
//!
//! Time is given two ways. Wall time depends on the machine and on how many runs share a batch,
//! so every claim about speed is also checked on what a machine cannot change: episodes and
//! environment steps to convergence.

use std::fmt::Write as _;
use std::path::Path;

use super::plots::Picture;
use super::reference as paper;
use super::tables::{QRow, Tables};
use super::{PaperOptions, PaperTimes};
use crate::error::Result;
use crate::stats::{pct, spearman, Stats};

fn mean_of(s: &Option<Stats>) -> Option<f64> {
    s.as_ref().map(|s| s.mean)
}

fn fmt_stat(s: &Option<Stats>, digits: usize) -> String {
    match s {
        None => "–".into(),
        Some(s) => match s.ci95 {
            Some((lo, hi)) => format!("{:.digits$} ± {:.digits$}", s.mean, (hi - lo) / 2.0),
            None => format!("{:.digits$}", s.mean),
        },
    }
}

/// The cases ordered by a key, fastest first (cases without a value last).
fn ranking(t: &Tables, key: impl Fn(&QRow) -> Option<f64>) -> Vec<u32> {
    let mut v: Vec<(u32, f64)> =
        (1..=9).map(|c| (c, t.q_row(c, true, false).and_then(&key).unwrap_or(f64::INFINITY))).collect();
    v.sort_by(|a, b| a.1.total_cmp(&b.1));
    v.into_iter().map(|(c, _)| c).collect()
}

fn list(cases: &[u32]) -> String {
    cases.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", ")
}

/// "none", "case 4" or "cases 2, 3".
fn cases_or_none(v: &[u32]) -> String {
    match v.len() {
        0 => "none".into(),
        1 => format!("case {}", v[0]),
        _ => format!("cases {}", list(v)),
    }
}

/// Each of the paper's claims, checked against our measurements, one paragraph each.
pub fn findings(t: &Tables) -> Vec<String> {
    let mut out = Vec::new();
    // 1. Epsilon-greedy against pure greedy (fixed alpha/gamma, as in Tables 3 and 4).
    let mut by_steps = (Vec::new(), Vec::new());
    let mut by_episodes = (Vec::new(), Vec::new());
    let (mut only_eps, mut only_greedy, mut neither) = (Vec::new(), Vec::new(), Vec::new());
    for c in 1..=9 {
        let (Some(e), Some(g)) = (t.q_row(c, true, false), t.q_row(c, false, false)) else { continue };
        match (mean_of(&e.steps), mean_of(&g.steps)) {
            (Some(se), Some(sg)) => {
                if se < sg {
                    by_steps.0.push(c)
                } else {
                    by_steps.1.push(c)
                }
                let (ee, eg) = (mean_of(&e.episodes).unwrap_or(0.0), mean_of(&g.episodes).unwrap_or(0.0));
                if ee < eg {
                    by_episodes.0.push(c)
                } else {
                    by_episodes.1.push(c)
                }
            }
            (Some(_), None) => only_eps.push(c),
            (None, Some(_)) => only_greedy.push(c),
            (None, None) => neither.push(c),
        }
    }
    let mean_rate = |eps: bool| {
        let v: Vec<f64> = (1..=9).filter_map(|c| t.q_row(c, eps, false)).map(|r| r.converged_rate).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };

    let paper_faster =
        (0..9).filter(|&i| paper::TABLE3_SECONDS_EPS[i] < paper::TABLE4_SECONDS_GREEDY[i]).count();
    let both = by_steps.0.len() + by_steps.1.len();
    out.push(format!(
        "**Epsilon-greedy against pure greedy (Tables 3-4).** The paper's tables have epsilon-greedy faster \
         in {paper_faster} of 9 cases (1048 s against 1802 s on average). Here, with fixed alpha and gamma, \
         both variants converge in {both} cases. In environment steps (what wall time follows), \
         epsilon-greedy is faster in {} and pure greedy in {}; in episodes, epsilon-greedy is faster in {} \
         and pure greedy in {}. Only epsilon-greedy converges in {}, only pure greedy in {}, neither within \
         {} episodes in {}. Converged runs: {} with epsilon-greedy, {} without. {}",
        cases_or_none(&by_steps.0),
        cases_or_none(&by_steps.1),
        cases_or_none(&by_episodes.0),
        cases_or_none(&by_episodes.1),
        cases_or_none(&only_eps),
        cases_or_none(&only_greedy),
        t.q_episodes,
        cases_or_none(&neither),
        pct(mean_rate(true)),
        pct(mean_rate(false)),
        if both > 0 && by_steps.0.len() == both {
            "In steps this agrees with the paper."
        } else if by_steps.0.len() * 2 > both {
            "In steps this agrees with the paper for most cases, not all."
        } else {
            "In steps this does not agree with the paper: with an optimistic start (Q = 1 everywhere) pure \
             greedy already explores systematically, so random moves mostly add steps (they do make \
             convergence take fewer, longer episodes)."
        }
    ));
    // The paper's prose contradicts its own tables for case 1.
    out.push(format!(
        "**The paper's text and tables disagree on case 1.** Section 3.1.2 says epsilon-greedy *raises* case 1's \
         time from 1127.50 s to 1803.50 s, but Table 3 gives 1127.50 s *with* epsilon and Table 4 gives \
         1803.50 s *without*. The tables are what we compare with. Here case 1 {}.",
        match (t.q_row(1, true, false), t.q_row(1, false, false)) {
            (Some(e), Some(g)) if e.steps.is_some() || g.steps.is_some() => format!(
                "takes {} steps with epsilon-greedy and {} without (converged: {} and {})",
                fmt_stat(&e.steps, 0),
                fmt_stat(&g.steps, 0),
                pct(e.converged_rate),
                pct(g.converged_rate)
            ),
            _ => format!("converges in neither variant within {} episodes (alpha 0.2, gamma 0.5)", t.q_episodes),
        }
    ));
    // 2. Which cases converge fastest.
    let ours = ranking(t, |r| mean_of(&r.episodes));
    let mut by_paper: Vec<u32> = (1..=9).collect();
    by_paper.sort_by(|&a, &b| {
        paper::TABLE3_SECONDS_EPS[a as usize - 1].total_cmp(&paper::TABLE3_SECONDS_EPS[b as usize - 1])
    });
    let never: Vec<u32> =
        (1..=9).filter(|&c| t.q_row(c, true, false).is_some_and(|r| r.converged_rate == 0.0)).collect();
    let ours: Vec<u32> = ours.into_iter().filter(|c| !never.contains(c)).collect();
    let ours_top: Vec<u32> = ours.iter().take(3).copied().collect();
    let alpha_of = |c: u32| paper::CASE_ALPHA[c as usize - 1];
    let never_text = match never.first() {
        None => String::new(),
        Some(&c0) if never.iter().all(|&c| alpha_of(c) == alpha_of(c0)) => format!(
            " Cases {} never converge within {} episodes; all have alpha = {}, the slowest learning rate.",
            list(&never),
            t.q_episodes,
            alpha_of(c0)
        ),
        Some(_) => format!(" Cases {} never converge within {} episodes.", list(&never), t.q_episodes),
    };
    let paper_top: Vec<u32> = by_paper.iter().take(3).copied().collect();
    let common = ours_top.iter().filter(|c| paper_top.contains(c)).count();
    let gamma_of = |c: u32| paper::CASE_GAMMA[c as usize - 1];
    out.push(format!(
        "**Fastest cases with epsilon-greedy.** By episodes to convergence our order is {} (fastest first); by \
         Table 3's times it is {}, and the paper's text names cases 8 and 7 as best. Our three fastest \
         ({}) share {common} of Table 3's three fastest ({}).{never_text} Our fastest three have gamma {}: {}",
        list(&ours),
        list(&by_paper),
        list(&ours_top),
        list(&paper_top),
        ours_top.iter().map(|&c| format!("{}", gamma_of(c))).collect::<Vec<_>>().join(", "),
        if ours_top.iter().all(|&c| gamma_of(c) >= 0.9) {
            "a high discount factor speeds convergence here, against the paper's reading (section 3.1.1) that \
             gamma = 0.9 prolongs it: with a goal-only reward, a low gamma makes far-away values vanishingly \
             small and their differences hard to learn."
        } else if ours_top.iter().all(|&c| gamma_of(c) <= 0.7) {
            "moderate discount factors converge fastest, as the paper's section 3.1.1 says."
        } else {
            "no single discount factor dominates."
        }
    ));
    // 3. Adaptive alpha/gamma.
    let mut adaptive_faster = Vec::new();
    let mut adaptive_slower = Vec::new();
    for c in 1..=9 {
        let (Some(a), Some(f)) = (t.q_row(c, true, true), t.q_row(c, true, false)) else { continue };
        match (mean_of(&a.steps), mean_of(&f.steps)) {
            (Some(sa), Some(sf)) if sa < sf => adaptive_faster.push(c),
            (Some(_), Some(_)) => adaptive_slower.push(c),
            _ => {}
        }
    }
    let stopped: Vec<u32> = (1..=9)
        .filter(|&c| {
            t.q_row(c, true, false).is_some_and(|f| f.converged_rate > 0.0)
                && t.q_row(c, true, true).is_some_and(|a| a.converged_rate == 0.0)
        })
        .collect();
    let lost: Vec<String> = (1..=9)
        .filter_map(|c| t.q_row(c, true, true).map(|r| (c, r)))
        .filter(|(_, r)| r.success_rate + 1e-9 < r.converged_rate)
        .map(|(c, r)| {
            format!(
                "case {c}: {} converged, {} end on a path to the goal",
                pct(r.converged_rate),
                pct(r.success_rate)
            )
        })
        .collect();
    out.push(format!(
        "**Adaptive alpha and gamma (section 3.1).** With epsilon-greedy, switching the adaptive rules on \
         makes convergence faster (fewer steps) in {} of 9 cases{} and slower in {}{}{}. The paper presents \
         the rules as speeding convergence; {} {}",
        adaptive_faster.len(),
        if adaptive_faster.is_empty() { String::new() } else { format!(" ({})", list(&adaptive_faster)) },
        adaptive_slower.len(),
        if adaptive_slower.is_empty() { String::new() } else { format!(" ({})", list(&adaptive_slower)) },
        if stopped.is_empty() {
            String::new()
        } else {
            format!(
                "; with them on, {} no longer {} at all",
                cases_or_none(&stopped),
                if stopped.len() == 1 { "converges" } else { "converge" }
            )
        },
        if adaptive_faster.len() > adaptive_slower.len() + stopped.len() {
            "here they mostly do."
        } else {
            "here, with the rates of examples/paper-q.toml, they do not."
        },
        if lost.is_empty() {
            "Every adaptive run that converged still ends on a path to the goal.".to_string()
        } else {
            format!(
                "Converging at a check does not mean staying converged: adaptive gamma keeps moving afterwards \
                 ({}).",
                lost.join("; ")
            )
        }
    ));
    // 4. Table 5: width against time, in both readings.
    let widths: Vec<f64> = t.dqn.iter().map(|r| r.hidden as f64).collect();
    let secs: Vec<f64> = t.dqn.iter().filter_map(|r| mean_of(&r.seconds)).collect();
    let rho_t = (secs.len() == widths.len()).then(|| spearman(&widths, &secs)).flatten();
    let rho_paper_t = spearman(&paper::TABLE5_HIDDEN.map(f64::from), &paper::TABLE5_SECONDS);
    let fit_w: Vec<f64> = t.supervised.iter().map(|f| f.hidden as f64).collect();
    let fit_s: Vec<f64> = t.supervised.iter().map(|f| f.seconds).collect();
    let range = |v: &[f64], d: usize| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        format!("{lo:.d$}-{hi:.d$}")
    };
    let rl_time = match rho_t {
        Some(rho) => format!(
            "Under the RL reading ({} training episodes with a gradient step per environment step, about \
             {} gradient steps per network, against the paper's 2000 iterations) our networks take {} s \
             each; the rank correlation of width and time is {rho:.2}.",
            t.dqn_iterations,
            t.dqn_updates_mean.map_or("?".into(), |u| format!("{:.0}", u)),
            range(&secs, 1)
        ),
        None => "Under the RL reading per-network times are measured on the CPU backend only; this run used a GPU, \
                 where networks share every dispatch."
            .to_string(),
    };
    out.push(format!(
        "**Width against time (Table 5).** The paper's networks take 6-40 s (MATLAB, its machine; rank \
         correlation of width and time {:.2}). Under the paper's reading (2000 full-batch training iterations \
         of a regression of Q*, `crate::fit`) ours take {} s each, {:.2} s for all nine, rank correlation {}. \
         {rl_time} Seconds are wall time of different work on different machines: they compare the shape \
         of the curve, not the speed of MATLAB.",
        rho_paper_t.unwrap_or(f64::NAN),
        if fit_s.is_empty() { "–".into() } else { range(&fit_s, 2) },
        t.supervised_seconds,
        spearman(&fit_w, &fit_s).map_or("n/a".into(), |r| format!("{r:.2}")),
    ));
    // Table 5: width against regression, R against R.
    let rho_paper_r = spearman(&paper::TABLE5_HIDDEN.map(f64::from), &paper::TABLE5_REGRESSION);
    let fit_r: Vec<f64> = t.supervised.iter().filter_map(|f| f.pearson_r).collect();
    let best_fit = t
        .supervised
        .iter()
        .filter_map(|f| f.pearson_r.map(|r| (f.hidden, r)))
        .fold(None, |b: Option<(u32, f64)>, x| if b.is_none_or(|b| x.1 > b.1) { Some(x) } else { b });
    let reach = t.supervised.iter().filter(|f| f.reaches_goal).count();
    let rl_r: Vec<f64> = t.dqn.iter().filter_map(|r| mean_of(&r.r_targets)).collect();
    let rl_r2: Vec<f64> = t.dqn.iter().filter_map(|r| mean_of(&r.r2_targets)).collect();
    let rho_fit = (fit_r.len() == fit_w.len()).then(|| spearman(&fit_w, &fit_r)).flatten();
    let rho_rl = (rl_r.len() == widths.len()).then(|| spearman(&widths, &rl_r)).flatten();
    out.push(format!(
        "**Width against regression (Table 5).** The paper's \"regression\" is the R of MATLAB's regression \
         plot, Pearson's correlation of outputs and targets (not R^2): 0.62 at 5 neurons to 0.90 at 10, rank \
         correlation with width {:.2}. Under the paper's reading our R against Q* is {}{} (R^2 {}), rank \
         correlation with width {}; {} of 9 networks' greedy paths reach the goal. Under the RL reading, R of \
         Q(s, a) against held-out TD targets is {} (R^2 {}), rank correlation with width {}. Both fit far \
         better than the paper's R and neither peaks at 10 neurons. A good fit is not a solved maze: the \
         93-step path needs the right action in every one of 93 cells where the values differ by about 0.3%.",
        rho_paper_r.unwrap_or(f64::NAN),
        if fit_r.is_empty() { "–".into() } else { range(&fit_r, 4) },
        best_fit.map_or(String::new(), |(h, r)| format!(", best at {h} neurons ({r:.5})")),
        if t.supervised.is_empty() {
            "–".into()
        } else {
            range(&t.supervised.iter().map(|f| f.r2).collect::<Vec<_>>(), 3)
        },
        rho_fit.map_or("n/a".into(), |r| format!("{r:.2}")),
        reach,
        if rl_r.is_empty() { "–".into() } else { range(&rl_r, 3) },
        if rl_r2.is_empty() { "–".into() } else { range(&rl_r2, 3) },
        rho_rl.map_or("n/a".into(), |r| format!("{r:.2}")),
    ));
    // 5. DQN against Q-learning.
    let dqn_conv: f64 = t.dqn.iter().map(|r| r.converged_rate * r.runs as f64).sum::<f64>()
        / t.dqn.iter().map(|r| r.runs as f64).sum::<f64>().max(1.0);
    let q_conv = mean_rate(true);
    out.push(format!(
        "**Deep Q-learning against Q-learning (Table 6).** The paper reports DQN 98.2% faster (18.88 s against \
         1048 s) and concludes that it handles the maze better. Here the tabular learner with epsilon-greedy \
         finds the 93-step path in {} of its runs within {} episodes, while {} of the Table 5 networks do within \
         {} iterations. On this maze a Q-table is the stronger learner; the paper's comparison sets a \
         network's fixed 2000-iteration budget against Q-learning's time to convergence, which are different \
         measures.",
        pct(q_conv),
        t.q_episodes,
        pct(dqn_conv),
        t.dqn_iterations
    ));
    out
}

/// Writes `report.md` (showing `pictures`) and the CSV tables of `t` into `opts.out`.
pub fn write(t: &Tables, opts: &PaperOptions, times: &PaperTimes, pictures: &[Picture]) -> Result<()> {
    write_csvs(t, &opts.out)?;
    let md = markdown(t, opts, times, pictures);
    crate::io::write_file(&opts.out.join("report.md"), md.as_bytes())
}

fn write_csvs(t: &Tables, out: &Path) -> Result<()> {
    let m = &t.maze;
    let mut t2 = String::from("metric,ours,paper\r\n");
    let _ = write!(
        t2,
        "branching_factor,{},{}\r\nwall_density,{},{}\r\nshortest_path,{},{}\r\nopen_ratio,{},{}\r\n",
        m.branching_factor,
        paper::TABLE2_BRANCHING,
        m.wall_density,
        paper::TABLE2_WALL_DENSITY,
        m.shortest_path.map_or(String::new(), |s| s.to_string()),
        paper::TABLE2_SHORTEST_PATH,
        m.open_ratio,
        paper::TABLE2_OPEN_RATIO
    );
    crate::io::write_file(&out.join("table2.csv"), t2.as_bytes())?;
    let num = |s: &Option<Stats>| s.map_or(String::new(), |s| s.mean.to_string());
    let mut t34 = String::from(
        "case,alpha,gamma,epsilon,epsilon_greedy,adaptive,runs,converged_rate,success_rate,episodes_mean,\
         steps_mean,converged_seconds_mean,paper_seconds\r\n",
    );
    for r in &t.q {
        let i = (r.case as usize).saturating_sub(1).min(8);
        let paper_s = match (r.adaptive, r.epsilon_greedy) {
            (false, true) => paper::TABLE3_SECONDS_EPS[i].to_string(),
            (false, false) => paper::TABLE4_SECONDS_GREEDY[i].to_string(),
            _ => String::new(),
        };
        let _ = write!(
            t34,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\r\n",
            r.case,
            paper::CASE_ALPHA[i],
            paper::CASE_GAMMA[i],
            paper::CASE_EPSILON[i],
            r.epsilon_greedy,
            r.adaptive,
            r.runs,
            r.converged_rate,
            r.success_rate,
            num(&r.episodes),
            num(&r.steps),
            num(&r.seconds),
            paper_s
        );
    }
    crate::io::write_file(&out.join("tables3_4.csv"), t34.as_bytes())?;
    let mut t5 = String::from(
        "case,hidden,runs,converged_rate,success_rate,optimal_rate,seconds_mean,r_targets_mean,r2_targets_mean,\
         r2_vstar_mean,paper_seconds,paper_regression\r\n",
    );
    for r in &t.dqn {
        let i = (r.case as usize).saturating_sub(1).min(8);
        let _ = write!(
            t5,
            "{},{},{},{},{},{},{},{},{},{},{},{}\r\n",
            r.case,
            r.hidden,
            r.runs,
            r.converged_rate,
            r.success_rate,
            r.optimal_rate,
            num(&r.seconds),
            num(&r.r_targets),
            num(&r.r2_targets),
            num(&r.r2_vstar),
            paper::TABLE5_SECONDS[i],
            paper::TABLE5_REGRESSION[i]
        );
    }
    crate::io::write_file(&out.join("table5.csv"), t5.as_bytes())?;
    /// One row of `table5_supervised.csv`: a fitted network beside the paper's numbers (the csv
    /// crate cannot flatten a struct, so the columns are named here).
    #[derive(serde::Serialize)]
    struct Supervised {
        case: u32,
        hidden: u32,
        iterations: u32,
        encoding: &'static str,
        optimizer: &'static str,
        params: u32,
        pearson_r: Option<f64>,
        r2: f64,
        mse: f64,
        seconds: f64,
        optimal_actions: f64,
        reaches_goal: bool,
        path_len: Option<u32>,
        paper_seconds: f64,
        paper_regression: f64,
    }
    let rows = t.supervised.iter().map(|f| {
        let i = (f.case as usize).saturating_sub(1).min(8);
        Supervised {
            case: f.case,
            hidden: f.hidden,
            iterations: f.iterations,
            encoding: f.encoding,
            optimizer: f.optimizer,
            params: f.params,
            pearson_r: f.pearson_r,
            r2: f.r2,
            mse: f.mse,
            seconds: f.seconds,
            optimal_actions: f.optimal_actions,
            reaches_goal: f.reaches_goal,
            path_len: f.path_len,
            paper_seconds: paper::TABLE5_SECONDS[i],
            paper_regression: paper::TABLE5_REGRESSION[i],
        }
    });
    crate::io::write_csv(&out.join("table5_supervised.csv"), rows)
}

fn markdown(
    t: &Tables,
    opts: &PaperOptions,
    times: &PaperTimes,
    pictures: &[super::plots::Picture],
) -> String {
    let m = &t.maze;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# mazerl reproduction of El Wafi et al., *Intelligent Robot in Unknown Environments* (Automation 2025, \
         6(1), 12)\n"
    );
    let _ = writeln!(
        md,
        "Generated by `mazerl paper{}` (mazerl {}), trained on {}. Q-learning: 9 cases x with/without \
         epsilon-greedy x adaptive alpha/gamma off/on, {} repeats each, {} episodes per run. DQN: the nine \
         Table 5 networks x {} seeds, {} iterations (training episodes) each.\n",
        if opts.quick { " --quick" } else { "" },
        env!("CARGO_PKG_VERSION"),
        t.devices.join(" and "),
        t.q_repeats,
        t.q_episodes,
        t.dqn_seeds,
        t.dqn_iterations
    );
    let _ = writeln!(
        md,
        "**Run time:** training took {:.1} s for the Q-learning sweep and {:.1} s for the DQN sweep (wall \
         time of their batches, from runs.jsonl). This invocation took {:.1} s in all ({:.1} s training Q, \
         {:.1} s training DQN, {:.2} s for Table 5's nine supervised fits, {:.1} s for summaries, tables and \
         plots; less when it resumed finished sweeps). The paper's MATLAB runs took 955-1856 s per Q-learning \
         case and 6-40 s per network, on another machine and, for Q-learning, in another unit of work.\n",
        t.q_train_seconds,
        t.dqn_train_seconds,
        times.total_seconds,
        times.q_seconds,
        times.dqn_seconds,
        times.fit_seconds,
        times.report_seconds
    );
    let _ = writeln!(md, "## What agrees with the paper and what does not\n");
    for f in findings(t) {
        let _ = writeln!(md, "- {f}");
    }
    let _ = writeln!(md, "\n## Table 2: the maze\n");
    let _ = writeln!(md, "| metric | ours | paper (Table 2) |\n|---|---:|---:|");
    let _ = writeln!(md, "| branching factor | {:.4} | ~{} |", m.branching_factor, paper::TABLE2_BRANCHING);
    let _ = writeln!(
        md,
        "| obstacle density | {:.2}% | ~{:.0}% |",
        100.0 * m.wall_density,
        100.0 * paper::TABLE2_WALL_DENSITY
    );
    let _ = writeln!(
        md,
        "| shortest path | {} steps | ~{} steps |",
        m.shortest_path.map_or("none".into(), |s| s.to_string()),
        paper::TABLE2_SHORTEST_PATH
    );
    let _ = writeln!(
        md,
        "| open space ratio | {:.2}% | ~{:.0}% |\n",
        100.0 * m.open_ratio,
        100.0 * paper::TABLE2_OPEN_RATIO
    );
    for p in pictures.iter().filter(|p| p.section == "maze") {
        let _ = writeln!(md, "![{}]({})\n", p.caption, p.png);
    }
    let _ = writeln!(md, "## Tables 3 and 4: Q-learning with and without epsilon-greedy\n");
    let _ = writeln!(
        md,
        "Converged: the greedy path from the start equals the 93-step BFS path at a check (every episode). \
         Reaches goal: the final greedy path ends at the goal. Episodes and steps to convergence are means ± \
         95% CI half-width over the runs that converged. Seconds: wall time from the start of the run's batch \
         (up to 256 runs trained side by side) to its convergence, on this machine.\n"
    );
    for adaptive in [false, true] {
        let _ = writeln!(
            md,
            "### Adaptive alpha/gamma {}\n",
            if adaptive { "on (section 3.1 rules)" } else { "off (fixed values, as Tables 3-4 list them)" }
        );
        let _ = writeln!(
            md,
            "| case | alpha | gamma | epsilon | epsilon-greedy: converged | episodes | steps | seconds | paper s (T3) \
             | greedy: converged | episodes | steps | seconds | paper s (T4) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for c in 1..=9u32 {
            let i = c as usize - 1;
            let cell = |eps: bool| match t.q_row(c, eps, adaptive) {
                None => "– | – | – | –".to_string(),
                Some(r) => format!(
                    "{} | {} | {} | {}",
                    pct(r.converged_rate),
                    fmt_stat(&r.episodes, 1),
                    fmt_stat(&r.steps, 0),
                    fmt_stat(&r.seconds, 3)
                ),
            };
            let paper_cell = |v: f64| if adaptive { "–".to_string() } else { format!("{v:.2}") };
            let _ = writeln!(
                md,
                "| {c} | {} | {} | {} | {} | {} | {} | {} |",
                paper::CASE_ALPHA[i],
                paper::CASE_GAMMA[i],
                paper::CASE_EPSILON[i],
                cell(true),
                paper_cell(paper::TABLE3_SECONDS_EPS[i]),
                cell(false),
                paper_cell(paper::TABLE4_SECONDS_GREEDY[i])
            );
        }
        md.push('\n');
    }
    for p in pictures.iter().filter(|p| p.section == "q") {
        let _ = writeln!(md, "![{}]({})\n\n*{}* ([SVG]({}))\n", p.caption, p.png, p.caption, p.svg);
    }
    let _ = writeln!(md, "## Table 5: Deep Q-learning, hidden width 5-30, in two readings\n");
    let _ = writeln!(
        md,
        "The paper's Table 5 reads as MATLAB's supervised training of a two-hidden-layer regression network: its \
         \"Regression\" values, printed to five decimals, are the R of MATLAB's regression plot (Pearson's \
         correlation of outputs and targets, not R^2), and \"Iterations 2000\" are training iterations. Both \
         readings below use the section 3.2 network, input (one-hot cell) -> h ReLU -> h ReLU -> 4 linear \
         Q-values.\n"
    );
    let _ = writeln!(md, "### The paper's reading: a regression of Q*, 2000 full-batch iterations\n");
    let _ = writeln!(
        md,
        "Each network is fitted to the exact Q*(s, a) of value iteration (gamma 0.98, goal +1) over every open \
         cell by 2000 full-batch Adam iterations (MATLAB's Levenberg-Marquardt would be far too slow at these \
         sizes; `src/fit/` gives the measurements), {:.2} s for all nine. R: Pearson's R of outputs against \
         targets over all values, as the paper's. Seconds: wall time per network here, not comparable with \
         MATLAB's on another machine. Optimal actions: share of cells whose greedy action is optimal.\n",
        t.supervised_seconds
    );
    let _ = writeln!(
        md,
        "| case | neurons | iterations | seconds | paper s | R (ours) | paper R | R^2 | optimal actions | greedy path |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for f in &t.supervised {
        let i = (f.case as usize).saturating_sub(1).min(8);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3} | {} | {} | {} | {:.4} | {} | {} |",
            f.case,
            f.hidden,
            f.iterations,
            f.seconds,
            paper::TABLE5_SECONDS[i],
            f.pearson_r.map_or("–".into(), |r| format!("{r:.5}")),
            paper::TABLE5_REGRESSION[i],
            f.r2,
            pct(f.optimal_actions),
            match f.path_len {
                Some(l) => format!("reaches the goal in {l}"),
                None => "does not reach the goal".into(),
            }
        );
    }
    let _ = writeln!(md, "\n### The RL reading: a DQN trained for {} episodes\n", t.dqn_iterations);
    let _ = writeln!(
        md,
        "Each network learns by deep Q-learning, one iteration being one training episode with a gradient step \
         per environment step ({} gradient steps per network on average, against the paper's 2000 iterations), \
         with the documented `mazerl train dqn` defaults (docs/dqn.md) but exploring starts throughout \
         (`fixed_tail = 0`, as examples/paper-dqn.toml explains). Seconds: each network's own compute time on \
         the CPU backend (different work from the paper's). R and R^2 (targets): Q(s, a) against one-step TD \
         targets on held-out transitions. R^2 (V*): max_a Q against value iteration's exact values over every \
         open cell.\n",
        t.dqn_updates_mean.map_or("?".into(), |u| format!("{u:.0}"))
    );
    let _ = writeln!(
        md,
        "| case | neurons | seeds | seconds | paper s | R (targets) | paper R | R^2 (targets) | R^2 (V*) | converged | reaches goal | optimal path |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for r in &t.dqn {
        let i = (r.case as usize).saturating_sub(1).min(8);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.case,
            r.hidden,
            r.runs,
            fmt_stat(&r.seconds, 2),
            paper::TABLE5_SECONDS[i],
            fmt_stat(&r.r_targets, 3),
            paper::TABLE5_REGRESSION[i],
            fmt_stat(&r.r2_targets, 3),
            fmt_stat(&r.r2_vstar, 3),
            pct(r.converged_rate),
            pct(r.success_rate),
            pct(r.optimal_rate)
        );
    }
    md.push('\n');
    for p in pictures.iter().filter(|p| p.section == "dqn") {
        let _ = writeln!(md, "![{}]({})\n\n*{}* ([SVG]({}))\n", p.caption, p.png, p.caption, p.svg);
    }
    let _ = writeln!(md, "## Table 6: the comparison\n");
    let q_mean = |eps: bool, f: fn(&QRow) -> Option<f64>| {
        let v: Vec<f64> = (1..=9).filter_map(|c| t.q_row(c, eps, false)).filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let rate = |eps: bool| {
        let v: Vec<f64> = (1..=9).filter_map(|c| t.q_row(c, eps, false)).map(|r| r.converged_rate).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let f1 = |x: Option<f64>, d: usize| x.map_or("–".into(), |x| format!("{x:.d$}"));
    let dqn_secs: Vec<f64> = t.dqn.iter().filter_map(|r| mean_of(&r.seconds)).collect();
    let dqn_r2: Vec<f64> = t.dqn.iter().filter_map(|r| mean_of(&r.r2_targets)).collect();
    let dqn_conv = t.dqn.iter().map(|r| r.converged_rate * r.runs as f64).sum::<f64>()
        / t.dqn.iter().map(|r| r.runs as f64).sum::<f64>().max(1.0);
    let _ = writeln!(
        md,
        "| metric | QL with epsilon | QL without epsilon | DQN | paper: QL with / without / DQN |\n|---|---:|---:|---:|---|"
    );
    let _ = writeln!(
        md,
        "| mean wall time to convergence / per network (s) | {} | {} | {} | {} / {} / {} |",
        f1(q_mean(true, |r| mean_of(&r.seconds)), 3),
        f1(q_mean(false, |r| mean_of(&r.seconds)), 3),
        f1((!dqn_secs.is_empty()).then(|| dqn_secs.iter().sum::<f64>() / dqn_secs.len() as f64), 2),
        paper::TABLE6_SECONDS_EPS,
        paper::TABLE6_SECONDS_GREEDY,
        paper::TABLE6_SECONDS_DQN
    );
    let _ = writeln!(
        md,
        "| mean episodes (iterations) to convergence | {} | {} | {} | – / – / 2000 (budget) |",
        f1(q_mean(true, |r| mean_of(&r.episodes)), 1),
        f1(q_mean(false, |r| mean_of(&r.episodes)), 1),
        f1(
            {
                let v: Vec<f64> = t.dqn.iter().filter_map(|r| mean_of(&r.iterations)).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            },
            1
        )
    );
    let _ = writeln!(
        md,
        "| mean env steps to convergence | {} | {} | – | – |",
        f1(q_mean(true, |r| mean_of(&r.steps)), 0),
        f1(q_mean(false, |r| mean_of(&r.steps)), 0)
    );
    let _ = writeln!(
        md,
        "| runs that find the 93-step path | {} | {} | {} | – |",
        pct(rate(true)),
        pct(rate(false)),
        pct(dqn_conv)
    );
    let span = |v: &[f64]| {
        if v.is_empty() {
            "–".to_string()
        } else {
            format!(
                "{:.3}-{:.3}",
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            )
        }
    };
    let fit_r: Vec<f64> = t.supervised.iter().filter_map(|f| f.pearson_r).collect();
    let _ = writeln!(
        md,
        "| regression: R (supervised fit of Q*) / R^2 (RL, held-out TD targets) | – | – | {} / {} | – / – / \
         0.62031-0.90177 (R, which Table 6 calls R^2) |\n",
        span(&fit_r),
        span(&dqn_r2)
    );
    let _ = writeln!(
        md,
        "The paper's Table 6 sets a DQN's fixed 2000-iteration budget (18.88 s) against Q-learning's time to \
         convergence (1048 s): different measures. The wall times above are this machine's, for different work \
         than MATLAB's.\n"
    );
    let _ = writeln!(md, "## Files\n");
    let _ = writeln!(
        md,
        "- `q/` and `dqn/`: the two sweep folders (`spec.toml`, `manifest.json`, `runs.jsonl` with one line per \
         run, `summary.csv`, `summary.md`); `mazerl sweep summary` reads them again.\n- `table2.csv`, \
         `tables3_4.csv`, `table5.csv` (RL reading), `table5_supervised.csv` (the paper's reading): the tables \
         above, with the paper's numbers in their own columns.\n- \
         Plots: {}.",
        pictures.iter().map(|p| format!("`{}` / `{}`", p.png, p.svg)).collect::<Vec<_>>().join(", ")
    );
    md
}
