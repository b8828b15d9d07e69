//! The DQN kernel `shaders/dqn_train.wgsl` on the CPU: DQN agents, each running up to `k_steps`
//! environment steps (acting, storing the transition, and a minibatch gradient step every
//! `train_every` steps), as one workgroup does on the GPU. Rayon spreads agents over threads.
//!
//! Two implementations compute the same bits:
//! - [`mirror`], the reference: the kernel written out function for function and loop for loop,
//!   to be read line by line against the WGSL. The parity tests hold the GPU and the fast path to
//!   it ([`run_mirror`], the `DQN_TRAIN_MIRROR` kernel entry);
//! - the fast path ([`Scratch`], what the CPU device runs: [`run`]): a minibatch's passes as
//!   register-blocked matrix products over its samples, each gradient entry accumulated over the
//!   samples in one pass, the online network passed once per distinct input of a minibatch, and
//!   the target network's Q-values cached per cell until the target network changes. Element-wise
//!   work (the optimiser, padded copies, the backward pass's masks and sums) runs in blocks of eight
//!   lanes (the small-network core, `src/nn/`). A pass of one network on one input gives the same bits whatever else is in
//!   its batch, so none of this shows in the results: the fast path is tested against the mirror
//!   bit for bit (the DQN parity tests' CPU variants, `tests/it/dqn_grad.rs`), and its weights
//!   against the golden runs of `tests/data/dqn_golden.txt`.
//!
//! Both keep the kernel's float rules, so that with SGD the GPU gives the same bits (Adam's `sqrt`
//! and division are only bounded on GPUs; see the DQN parity tests):
//! - every sum runs in one fixed order: `z[j] = b[j] + w[0][j] x[0] + w[1][j] x[1] + ...`, a
//!   gradient entry `0 + (sample 0's term) + (sample 1's term) + ...`;
//! - products that feed an add go through [`mulb`](super::common::policy::mulb), never fused;
//! - ReLU is `select(0, z, z > 0)`, so `-0` never leaks out of `max`.
//!
//! The network: `x -> W1,b1 -> ReLU -> W2,b2 -> ReLU -> W3,b3 -> Q[4]`, weights input-major
//! (`W[k][j]` at `k * out + j`), see [`NetLayout`]. With the one-hot encoding `x` is never built:
//! layer 1 reads row `cell` of `W1`, and only the rows of sampled cells get gradients and updates.
// SYNC: shaders/dqn_train.wgsl

mod fast;
pub mod mirror;

use crate::kernels::table::bind::dqn_train::Named;
use rayon::prelude::*;

pub use crate::nn::NetLayout;
pub use fast::{forward, greedy_walk, minibatch_grad, Scratch};

use super::common::env::pool_maze;
use super::{params, CpuArgs, Tables};
use crate::kernels::layout::{
    DqnAgentParams, DqnAgentState, DqnParams, ENC_ONEHOT, ENTRY_CELL, OPT_ADAM, PARAM_ALTERNATE_START,
    PARAM_POOL, PARAM_RANDOM_START,
};

/// Widest hidden layer ([`crate::kernels::layout::HMAX`]), as an array length.
pub const HMAX: usize = crate::kernels::layout::HMAX as usize;
const _: () = assert!(HMAX == crate::nn::HMAX, "the small-network core's rows are HMAX lanes");

/// Words per stored transition ([`crate::kernels::layout::REPLAY_WORDS`]), as an index stride.
pub const REPLAY_WORDS: usize = crate::kernels::layout::REPLAY_WORDS as usize;

/// f32s of one agent's network region: online, target and gradient, then Adam's m and v.
pub fn net_region_len(p: &DqnParams, ap: &DqnAgentParams) -> usize {
    let copies = if ap.optimizer == OPT_ADAM { 5 } else { 3 };
    NetLayout::new(p.in_dim, ap.hidden).len * copies
}

/// Activations of one forward pass.
#[derive(Clone, Debug)]
pub struct Acts {
    /// Pre-activations of the first hidden layer (the first `h` entries are used).
    pub z1: [f32; HMAX],
    /// ReLU of `z1`.
    pub a1: [f32; HMAX],
    /// Pre-activations of the second hidden layer.
    pub z2: [f32; HMAX],
    /// ReLU of `z2`.
    pub a2: [f32; HMAX],
    /// The output layer: Q(s, a) of the four actions in action order (0 up, 1 down, 2 left, 3 right).
    pub q: [f32; 4],
}

impl Default for Acts {
    fn default() -> Self {
        Self { z1: [0.0; HMAX], a1: [0.0; HMAX], z2: [0.0; HMAX], a2: [0.0; HMAX], q: [0.0; 4] }
    }
}

/// What the network sees of a cell: a one-hot index, or a row of the feature table.
#[derive(Clone, Copy, Debug)]
pub enum Input<'a> {
    /// One-hot input: the cell index (the first layer reads row `cell` of `w1`).
    OneHot(usize),
    /// A dense input: the cell's `in_dim` features.
    Dense(&'a [f32]),
}

/// The input of `cell` of maze `maze`.
#[inline(always)]
pub fn input<'a>(p: &DqnParams, feat: &'a [f32], maze: u32, cell: u32) -> Input<'a> {
    if p.encoding == ENC_ONEHOT {
        Input::OneHot(cell as usize)
    } else {
        let d = p.in_dim as usize;
        let at = (maze as usize * p.cells as usize + cell as usize) * d;
        Input::Dense(&feat[at..at + d])
    }
}

/// The cell that the stored transition with first word `rec` (`cell | action << 24`) moved to
/// on maze `maze`: a record keeps its maze slot where the next cell would be (see
/// [`crate::kernels::layout::REPLAY_WORDS`]), so the cell is read back from the transition table.
// SYNC: shaders/dqn_train.wgsl (next_cell)
#[inline(always)]
pub fn next_cell(set: &Tables<'_>, maze: u32, rec: u32) -> u32 {
    let at = set.descs[maze as usize].trans_offset + (rec & ENTRY_CELL) * 4 + ((rec >> 24) & 3);
    set.trans[at as usize] & ENTRY_CELL
}

/// The maze (an index into the batch's set) of episode `episode` of agent `ap`: with
/// [`PARAM_POOL`] in `mode`, drawn from the agent's training set by the counter RNG of its seed,
/// stream and the episode, as an environment draws from its pool ([`pool_maze`]); otherwise the
/// set in turn.
// SYNC: shaders/dqn_train.wgsl (episode_maze)
#[inline(always)]
pub fn episode_maze(mode: u32, ap: &DqnAgentParams, episode: u32) -> u32 {
    if mode & PARAM_POOL != 0 {
        ap.maze + pool_maze(ap.maze_count, ap.seed, ap.stream, episode)
    } else {
        ap.maze + episode % ap.maze_count
    }
}

/// Whether episode `episode` starts on a random open cell: always with
/// [`PARAM_RANDOM_START`], every odd episode with [`PARAM_ALTERNATE_START`], and never from
/// episode `fixed_from` on (the fixed tail of training, the DQN `fixed_tail` setting).
// SYNC: shaders/dqn_train.wgsl (random_start)
#[inline(always)]
pub fn random_start(mode: u32, episode: u32, fixed_from: u32) -> bool {
    episode < fixed_from
        && (mode & PARAM_RANDOM_START != 0 || (mode & PARAM_ALTERNATE_START != 0 && episode % 2 == 1))
}

/// Everything an agent's step reads besides its own state and buffers.
#[derive(Clone, Copy, Debug)]
pub struct DqnCtx<'a> {
    /// The batch's uniform parameters.
    pub p: &'a DqnParams,
    /// This agent's settings and buffer offsets.
    pub ap: &'a DqnAgentParams,
    /// The batch's maze tables.
    pub set: Tables<'a>,
    /// The feature table of dense encodings (one unused entry for one-hot).
    pub feat: &'a [f32],
    /// Where each weight matrix and bias sits in the agent's network.
    pub l: NetLayout,
}

/// The network arithmetic of an agent's step: [`mirror::Workgroup`] computes it as the kernel
/// does, [`Scratch`] fast, with the same bits. The rest of the step (acting, storing the
/// transition, episode ends: [`mirror::dqn_step`]) is written once.
pub trait NetOps {
    /// Called before an agent's steps in a dispatch.
    fn start(&mut self);
    /// The Q-values of input `(maze, cell)` under the network `th` (laid out by `cx.l`).
    fn q(&mut self, th: &[f32], cx: &DqnCtx<'_>, maze: u32, cell: u32) -> [f32; 4];
    /// One minibatch gradient step (the kernel's `train_step`) of the agent's region `net`.
    fn train_step(&mut self, s: &mut DqnAgentState, net: &mut [f32], replay: &[u32], cx: &DqnCtx<'_>);
}

/// The kernel table's entry point (the CPU device): the bindings of `shaders/dqn_train.wgsl`, in
/// order, through the fast path.
pub fn run(a: &mut CpuArgs) {
    drive(a, |s, net, replay, curve, cx| {
        SCRATCH.with_borrow_mut(|sc| mirror::agent_steps(s, sc, net, replay, curve, cx))
    });
}

/// [`run`] through the plain mirror (the reference of the parity tests).
pub fn run_mirror(a: &mut CpuArgs) {
    drive(a, |s, net, replay, curve, cx| {
        mirror::agent_steps(s, &mut mirror::Workgroup::default(), net, replay, curve, cx)
    });
}

/// `params.k_steps` steps of every agent, by `steps`. Agent `i`'s regions of the `net`, `replay`
/// and `curve` bindings start at `agents[i].net_offset`, `agents[i].replay_offset` (in
/// transitions) and `i * curve_len`, and are laid out in agent order. Each agent's compute time
/// adds to `a.item_seconds`.
fn drive(
    a: &mut CpuArgs,
    steps: impl Fn(&mut DqnAgentState, &mut [f32], &mut [u32], &mut [[u32; 4]], &DqnCtx<'_>) + Sync,
) {
    let Named { params: p, descs, trans, open_cells: open, feat, agents, state, net, replay, curve } =
        Named::of(&mut a.bufs);
    let p: DqnParams = params(p);
    let agents: &[DqnAgentParams] = bytemuck::cast_slice(agents);
    a.item_seconds.resize(agents.len(), 0.0);
    let set = Tables { descs: bytemuck::cast_slice(descs), trans, open };
    let feat: &[f32] = bytemuck::cast_slice(feat);
    let state: &mut [DqnAgentState] = bytemuck::cast_slice_mut(state);
    let curve: &mut [[u32; 4]] = bytemuck::cast_slice_mut(curve);
    let curve_len = p.curve_len as usize;
    let nets = split_regions(bytemuck::cast_slice_mut(net), agents.iter().map(|ap| net_region_len(&p, ap)));
    let replays =
        split_regions(replay, agents.iter().map(|ap| REPLAY_WORDS * (ap.capacity + ap.holdout) as usize));
    state
        .par_iter_mut()
        .zip(nets)
        .zip(replays)
        .zip(curve.par_chunks_mut(curve_len.max(1)))
        .zip(agents.par_iter())
        .zip(a.item_seconds.par_iter_mut())
        .for_each(|(((((s, net), replay), curve), ap), secs)| {
            let t0 = std::time::Instant::now();
            let cx = DqnCtx { p: &p, ap, set, feat, l: NetLayout::new(p.in_dim, ap.hidden) };
            steps(s, net, replay, curve, &cx);
            *secs += t0.elapsed().as_secs_f64();
        });
}

thread_local! {
    /// Each thread's scratch memory, reused from agent to agent and from dispatch to dispatch.
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// `buf` cut into consecutive regions of the given lengths.
fn split_regions<T>(mut buf: &mut [T], lens: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for len in lens {
        let (head, tail) = buf.split_at_mut(len);
        out.push(head);
        buf = tail;
    }
    out
}
