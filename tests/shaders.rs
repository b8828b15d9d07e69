//! Every shader parses and validates with naga on any machine (no adapter needed), and the WGSL
//! structs and constants agree with their Rust twins in `src/layout.rs` and `src/env.rs`.

use std::mem::offset_of;

use mazerl::env;
use mazerl::gpu::shaders::{COMMON, KERNELS};
use mazerl::layout::{
    AgentParams, AgentState, DqnAgentParams, DqnAgentState, DqnParams, EnvParams, MazeDesc, QParams,
};
use wgpu::naga;

fn module(src: &str, name: &str) -> naga::Module {
    let module =
        naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: validation: {e:?}"));
    module
}

#[test]
fn every_kernel_validates() {
    for kernel in KERNELS {
        let m = module(&kernel.source(), kernel.name);
        assert!(m.entry_points.iter().any(|e| e.name == "main"), "{}: no entry point main", kernel.name);
    }
}

fn struct_offsets(m: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    for (_, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (
                    members.iter().map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset)).collect(),
                    *span,
                );
            }
        }
    }
    panic!("struct {name} not found in layout.wgsl");
}

#[test]
fn wgsl_structs_match_rust_layout() {
    let layout = COMMON.iter().find(|(p, _)| *p == "common/layout.wgsl").unwrap().1;
    // A module that uses both structs, so naga keeps them.
    let src = format!(
        "{layout}\n@group(0) @binding(0) var<uniform> p: EnvParams;\n\
         @group(0) @binding(1) var<storage, read> d: array<MazeDesc>;\n\
         @compute @workgroup_size(1) fn main() {{ _ = p.n_envs; _ = d[0].start; }}"
    );
    let m = module(&src, "layout.wgsl");

    let (members, span) = struct_offsets(&m, "EnvParams");
    let rust = [
        ("n_envs", offset_of!(EnvParams, n_envs)),
        ("k_steps", offset_of!(EnvParams, k_steps)),
        ("seed", offset_of!(EnvParams, seed)),
        ("max_steps", offset_of!(EnvParams, max_steps)),
        ("reward_goal", offset_of!(EnvParams, reward_goal)),
        ("reward_step", offset_of!(EnvParams, reward_step)),
        ("reward_wall", offset_of!(EnvParams, reward_wall)),
        ("mode", offset_of!(EnvParams, mode)),
        ("stream_offset", offset_of!(EnvParams, stream_offset)),
        ("row_width", offset_of!(EnvParams, row_width)),
        ("_pad0", offset_of!(EnvParams, _pad0)),
        ("_pad1", offset_of!(EnvParams, _pad1)),
    ];
    assert_eq!(span as usize, std::mem::size_of::<EnvParams>(), "EnvParams size");
    assert_eq!(members, rust.map(|(n, o)| (n.to_string(), o as u32)).to_vec(), "EnvParams fields");

    let (members, span) = struct_offsets(&m, "MazeDesc");
    let rust = [
        ("trans_offset", offset_of!(MazeDesc, trans_offset)),
        ("open_offset", offset_of!(MazeDesc, open_offset)),
        ("n_open", offset_of!(MazeDesc, n_open)),
        ("start", offset_of!(MazeDesc, start)),
        ("cells", offset_of!(MazeDesc, cells)),
        ("width", offset_of!(MazeDesc, width)),
        ("height", offset_of!(MazeDesc, height)),
        ("shortest", offset_of!(MazeDesc, shortest)),
    ];
    assert_eq!(span as usize, std::mem::size_of::<MazeDesc>(), "MazeDesc size");
    assert_eq!(members, rust.map(|(n, o)| (n.to_string(), o as u32)).to_vec(), "MazeDesc fields");
}

macro_rules! fields {
    ($t:ty: $($f:ident),* $(,)?) => {
        vec![$((stringify!($f).to_string(), offset_of!($t, $f) as u32)),*]
    };
}

#[test]
fn q_learning_structs_match_rust_layout() {
    let layout = COMMON.iter().find(|(p, _)| *p == "common/layout.wgsl").unwrap().1;
    let src = format!(
        "{layout}\n@group(0) @binding(0) var<uniform> p: QParams;\n\
         @group(0) @binding(1) var<storage, read> a: array<AgentParams>;\n\
         @group(0) @binding(2) var<storage, read_write> s: array<AgentState>;\n\
         @compute @workgroup_size(1) fn main() {{ _ = p.cells; _ = a[0].maze; s[0].pos = 0u; }}"
    );
    let m = module(&src, "layout.wgsl");
    let (members, span) = struct_offsets(&m, "QParams");
    assert_eq!(span as usize, std::mem::size_of::<QParams>());
    assert_eq!(
        members,
        fields!(QParams: n_agents, k_steps, reward_goal, reward_step, reward_wall, mode, row_width, check_every,
            curve_len, curve_full, curve_stride, cells, zero, _pad0, _pad1, _pad2)
    );
    let (members, span) = struct_offsets(&m, "AgentParams");
    assert_eq!(span as usize, std::mem::size_of::<AgentParams>());
    assert_eq!(
        members,
        fields!(AgentParams: alpha, gamma, epsilon, alpha_beta, alpha_min, gamma_eta, gamma_min, gamma_max,
            eps_mode, eps_param, eps_min, max_steps, episodes, seed, stream, maze)
    );
    let (members, span) = struct_offsets(&m, "AgentState");
    assert_eq!(span as usize, std::mem::size_of::<AgentState>());
    assert_eq!(
        members,
        fields!(AgentState: pos, t, clock, episodes, goals, done, ret, prev_ret, alpha, gamma, epsilon, dq_sum,
            first_goal_step, conv_episode, conv_step, greedy_len)
    );
}

#[test]
fn dqn_structs_match_rust_layout() {
    let layout = COMMON.iter().find(|(p, _)| *p == "common/layout.wgsl").unwrap().1;
    let src = format!(
        "{layout}\n@group(0) @binding(0) var<uniform> p: DqnParams;\n\
         @group(0) @binding(1) var<storage, read> a: array<DqnAgentParams>;\n\
         @group(0) @binding(2) var<storage, read_write> s: array<DqnAgentState>;\n\
         @compute @workgroup_size(1) fn main() {{ _ = p.cells; _ = a[0].maze; s[0].pos = 0u; }}"
    );
    let m = module(&src, "layout.wgsl");
    let (members, span) = struct_offsets(&m, "DqnParams");
    assert_eq!(span as usize, std::mem::size_of::<DqnParams>());
    assert_eq!(
        members,
        fields!(DqnParams: n_agents, k_steps, reward_goal, reward_step, reward_wall, mode, row_groups,
            check_every, curve_len, curve_full, curve_stride, encoding, in_dim, cells, holdout_every, zero)
    );
    let (members, span) = struct_offsets(&m, "DqnAgentParams");
    assert_eq!(span as usize, std::mem::size_of::<DqnAgentParams>());
    assert_eq!(
        members,
        fields!(DqnAgentParams: hidden, batch, capacity, holdout, learn_start, train_every, target_every,
            tau, gamma, epsilon, eps_mode, eps_param, eps_min, lr, optimizer, beta1, beta2, adam_eps, loss,
            huber_delta, grad_clip, weight_decay, flags, inv_batch, max_steps, episodes, seed, stream,
            maze, maze_count, net_offset, replay_offset, n_step, updates_per_step, lr_min, lr_slope, fixed_from)
    );
    let (members, span) = struct_offsets(&m, "DqnAgentState");
    assert_eq!(span as usize, std::mem::size_of::<DqnAgentState>());
    assert_eq!(
        members,
        fields!(DqnAgentState: pos, t, clock, episodes, goals, done, ret, prev_ret, epsilon, stored, held,
            updates, loss_sum, ep_updates, beta1_t, beta2_t, maze_cur, first_goal_step, conv_episode,
            conv_step, greedy_len, _pad0, _pad1, _pad2)
    );
}

/// `const NAME: u32 = VALUEu;` lines of a WGSL file.
fn wgsl_consts(src: &str) -> Vec<(String, u32)> {
    src.lines()
        .filter_map(|l| {
            let rest = l.trim().strip_prefix("const ")?;
            let (name, value) = rest.split_once(": u32 = ")?;
            let value = value.split(';').next()?.trim().trim_end_matches('u');
            let v = match value.strip_prefix("0x") {
                Some(hex) => u32::from_str_radix(hex, 16).ok()?,
                None => value.parse().ok()?,
            };
            Some((name.to_string(), v))
        })
        .collect()
}

#[test]
fn wgsl_constants_match_rust() {
    let all: Vec<(String, u32)> = COMMON.iter().flat_map(|(_, src)| wgsl_consts(src)).collect();
    let get = |name: &str| {
        all.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{name} missing in WGSL")).1
    };
    let rust: [(&str, u32); 25] = [
        ("FIELD_POS", env::FIELD_POS as u32),
        ("FIELD_T", env::FIELD_T as u32),
        ("FIELD_CLOCK", env::FIELD_CLOCK as u32),
        ("FIELD_EPISODES", env::FIELD_EPISODES as u32),
        ("FIELD_GOALS", env::FIELD_GOALS as u32),
        ("FIELD_FLAGS", env::FIELD_FLAGS as u32),
        ("FIELD_RET", env::FIELD_RET as u32),
        ("FIELD_LAST_RET", env::FIELD_LAST_RET as u32),
        ("FIELD_REWARD", env::FIELD_REWARD as u32),
        ("N_FIELDS", env::N_FIELDS as u32),
        ("ENTRY_CELL", env::ENTRY_CELL),
        ("ENTRY_GOAL", env::ENTRY_GOAL),
        ("ENTRY_BUMP", env::ENTRY_BUMP),
        ("FLAG_TERMINATED", env::FLAG_TERMINATED),
        ("FLAG_TRUNCATED", env::FLAG_TRUNCATED),
        ("FLAG_BUMPED", env::FLAG_BUMPED),
        ("FLAG_NEEDS_RESET", env::FLAG_NEEDS_RESET),
        ("PARAM_RANDOM_START", env::PARAM_RANDOM_START),
        ("PARAM_SAME_STEP", env::PARAM_SAME_STEP),
        ("PARAM_SUPPLIED_ACTIONS", env::PARAM_SUPPLIED_ACTIONS),
        ("DRAW_ACTION", mazerl::rng::draw::ACTION),
        ("DRAW_START", mazerl::rng::draw::START),
        ("DRAW_HOST", mazerl::rng::draw::HOST),
        ("DRAW_EXPLORE", mazerl::rng::draw::EXPLORE),
        ("DRAW_TIE", mazerl::rng::draw::TIE),
    ];
    for (name, value) in rust {
        assert_eq!(get(name), value, "{name}: WGSL vs Rust");
    }
    assert_eq!(get("DRAW_EXPLORE_ACTION"), mazerl::rng::draw::EXPLORE_ACTION);
    use mazerl::qlearn::rules;
    for (name, value) in [
        ("EPS_FIXED", rules::EPS_FIXED),
        ("EPS_NONE", rules::EPS_NONE),
        ("EPS_DECAY", rules::EPS_DECAY),
        ("EPS_LINEAR", rules::EPS_LINEAR),
        ("EPS_ADAPTIVE", rules::EPS_ADAPTIVE),
        ("NEVER", rules::NEVER),
    ] {
        assert_eq!(get(name), value, "{name}: WGSL vs Rust");
    }
    assert_eq!(get("DRAW_INIT"), mazerl::rng::draw::INIT);
    assert_eq!(get("DRAW_SAMPLE"), mazerl::rng::draw::SAMPLE);
    // The DQN kernel's own constants (declared in its body).
    let dqn: Vec<(String, u32)> = wgsl_consts(mazerl::gpu::shaders::DQN_TRAIN.body);
    let dget = |name: &str| dqn.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{name} missing")).1;
    assert_eq!(dget("ENC_ONEHOT"), mazerl::dqn::ENC_ONEHOT);
    assert_eq!(dget("OPT_ADAM"), mazerl::dqn::OPT_ADAM);
    assert_eq!(dget("LOSS_HUBER"), mazerl::dqn::LOSS_HUBER);
    assert_eq!(dget("FLAG_DOUBLE_Q"), mazerl::dqn::FLAG_DOUBLE_Q);
    assert_eq!(dget("FLAG_STOP_CONVERGED"), mazerl::dqn::FLAG_STOP_CONVERGED);
    assert_eq!(dget("HMAX") as usize, mazerl::dqn::HMAX);
    assert_eq!(dget("REPLAY_WORDS") as usize, mazerl::dqn::REPLAY_WORDS);
    assert_eq!(dget("ENTRY_LAST"), mazerl::dqn::ENTRY_LAST);
    assert_eq!(dget("PARAM_ALTERNATE_START"), mazerl::dqn::PARAM_ALTERNATE_START);
    for bit in [env::PARAM_RANDOM_START, env::PARAM_SAME_STEP, env::PARAM_SUPPLIED_ACTIONS] {
        assert_eq!(bit & mazerl::dqn::PARAM_ALTERNATE_START, 0, "mode bits overlap");
    }
    assert!(mazerl::dqn::MAX_BATCH as usize <= mazerl::dqn::HMAX, "one sampling thread per minibatch entry");
    assert_eq!(mazerl::gpu::WORKGROUP, 64);
    for kernel in KERNELS {
        assert!(
            kernel.body.contains("@workgroup_size(64)"),
            "{}: workgroup size differs from gpu::WORKGROUP",
            kernel.name
        );
    }
}
