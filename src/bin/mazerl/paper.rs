//! `mazerl paper`: the paper's Tables 2-6 reproduced on the shipped maze, into `DIR/report.md`.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;

use super::BackendArg;
use mazerl::progress::interrupt_flag;
use mazerl::Result;

#[derive(Args, Debug)]
pub struct PaperArgs {
    /// Output folder: report.md, its plots and CSV tables, and the sweeps under q/ and dqn/.
    #[arg(long, default_value = "results/paper")]
    out: PathBuf,
    /// A smaller reproduction in seconds: 10 Q-learning repeats, one DQN seed of 200 iterations.
    #[arg(long)]
    quick: bool,
    /// Q-learning repeats per configuration (default 50, the paper's; 10 with --quick).
    #[arg(long)]
    repeats: Option<u32>,
    /// Seeds per Table 5 network (default 1, one network per width as in the paper's Table 5).
    #[arg(long)]
    dqn_seeds: Option<u32>,
    /// Training episodes per Table 5 DQN (default 2000, the paper's iterations; 200 with --quick).
    #[arg(long)]
    dqn_iterations: Option<u32>,
    #[command(flatten)]
    backend: BackendArg,
}

/// Runs `mazerl paper`.
pub fn run(a: PaperArgs) -> Result<()> {
    let opts = mazerl::paper::PaperOptions {
        out: a.out,
        quick: a.quick,
        q_repeats: a.repeats,
        dqn_seeds: a.dqn_seeds,
        dqn_iterations: a.dqn_iterations,
        backend: a.backend.request()?,
        progress: std::io::stderr().is_terminal(),
    };
    let stop = interrupt_flag();
    let t = mazerl::paper::run(&opts, &stop, &mut |line| eprintln!("{line}"))?;
    if let Some(why) = t.interrupted {
        eprintln!("mazerl: {why}");
        super::stopped();
        return Ok(());
    }
    eprintln!(
        "paper reproduction in {:.1} s (Q-learning {:.1} s, DQN {:.1} s): open {}",
        t.total_seconds,
        t.q_seconds,
        t.dqn_seconds,
        opts.out.join("report.md").display()
    );
    Ok(())
}
