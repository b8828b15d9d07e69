//! The kernel table, checked on any machine (no adapter needed): every shader parses and validates
//! with naga; its bindings are the table's, in order; the WGSL structs and every device constant
//! agree with their Rust twins in `src/kernels/layout.rs`, both ways; every shared WGSL file and
//! kernel has its Rust mirror, and every `SYNC:` comment names a file that exists.

use std::mem::offset_of;
use std::path::Path;

use mazerl::kernels::layout::{
    AgentParams, AgentState, DqnAgentParams, DqnAgentState, DqnParams, EnvParams, MazeDesc, QParams,
    RngTestParams, DEVICE_CONSTANTS, PARAM_ALTERNATE_START, PARAM_RANDOM_START, PARAM_SAME_STEP,
    PARAM_SUPPLIED_ACTIONS,
};
use mazerl::kernels::table::{Access, COMMON, KERNELS, WORKGROUP};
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
    let layout = COMMON.iter().find(|c| c.wgsl == "common/layout.wgsl").unwrap().text;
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
        ("pool", offset_of!(EnvParams, pool)),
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
    let layout = COMMON.iter().find(|c| c.wgsl == "common/layout.wgsl").unwrap().text;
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
    let layout = COMMON.iter().find(|c| c.wgsl == "common/layout.wgsl").unwrap().text;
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

#[test]
fn rng_test_params_match_rust_layout() {
    let layout = COMMON.iter().find(|c| c.wgsl == "common/layout.wgsl").unwrap().text;
    let src = format!(
        "{layout}\n@group(0) @binding(0) var<uniform> p: RngTestParams;\n\
         @compute @workgroup_size(1) fn main() {{ _ = p.count; }}"
    );
    let m = module(&src, "layout.wgsl");
    let (members, span) = struct_offsets(&m, "RngTestParams");
    assert_eq!(span as usize, std::mem::size_of::<RngTestParams>());
    assert_eq!(members, fields!(RngTestParams: count, seed, counter, draws, n, row_width, _pad0, _pad1));
}

/// Every constant naga reads from `src` (which must declare nothing but u32 constants), by name.
fn wgsl_constants(src: &str) -> Vec<(String, u32)> {
    let m = module(&format!("{src}\n@compute @workgroup_size(1) fn main() {{}}"), "layout.wgsl");
    m.constants
        .iter()
        .map(|(_, c)| {
            let name = c.name.clone().unwrap_or_default();
            let value = match m.global_expressions[c.init] {
                naga::Expression::Literal(naga::Literal::U32(v)) => v,
                ref other => panic!("{name}: not a u32 literal after constant evaluation: {other:?}"),
            };
            (name, value)
        })
        .collect()
}

#[test]
fn device_constants_are_generated_from_the_rust_table_only() {
    // naga reads back exactly DEVICE_CONSTANTS from the generated block, names and values.
    let wgsl = wgsl_constants(&mazerl::kernels::layout::wgsl_constants());
    let rust: Vec<(String, u32)> = DEVICE_CONSTANTS.iter().map(|&(n, v)| (n.to_string(), v)).collect();
    assert_eq!(wgsl, rust);
    for kernel in KERNELS {
        assert!(kernel.source().starts_with("// ---- device constants"), "{}", kernel.name);
    }
    // No shader file declares a constant of its own.
    for file in COMMON.iter().map(|c| (c.wgsl, c.text)).chain(KERNELS.iter().map(|k| (k.name, k.body))) {
        for (i, line) in file.1.lines().enumerate() {
            let l = line.trim_start();
            assert!(!l.starts_with("const ") && !l.starts_with("override "), "{}:{}: {line}", file.0, i + 1);
        }
    }
    for bit in [PARAM_RANDOM_START, PARAM_SAME_STEP, PARAM_SUPPLIED_ACTIONS] {
        assert_eq!(bit & PARAM_ALTERNATE_START, 0, "mode bits overlap");
    }
}

#[test]
fn bindings_are_the_tables() {
    for kernel in KERNELS {
        let m = module(&kernel.source(), kernel.name);
        let mut found: Vec<(u32, String, Access)> = m
            .global_variables
            .iter()
            .filter_map(|(_, v)| {
                let b = v.binding.as_ref()?;
                assert_eq!(b.group, 0, "{}: only group 0", kernel.name);
                let access = match v.space {
                    naga::AddressSpace::Uniform => Access::Uniform,
                    naga::AddressSpace::Storage { access } if access.contains(naga::StorageAccess::STORE) => {
                        Access::ReadWrite
                    }
                    naga::AddressSpace::Storage { .. } => Access::Read,
                    other => panic!("{}: binding in {other:?}", kernel.name),
                };
                Some((b.binding, v.name.clone().unwrap_or_default(), access))
            })
            .collect();
        found.sort_by_key(|f| f.0);
        let want: Vec<(u32, String, Access)> = kernel
            .bindings
            .iter()
            .enumerate()
            .map(|(i, b)| (i as u32, b.name.to_string(), b.access))
            .collect();
        assert_eq!(found, want, "{}: the shader's bindings differ from the kernel table", kernel.name);
        assert!(
            kernel.body.contains(&format!("@workgroup_size({WORKGROUP})")),
            "{}: workgroup size differs from the table's WORKGROUP",
            kernel.name
        );
    }
}

/// The Rust file and WGSL file of every pair: the shared files and each kernel's mirror.
fn pairs() -> Vec<(String, String)> {
    let mut p: Vec<(String, String)> =
        COMMON.iter().map(|c| (c.mirror.to_string(), format!("shaders/{}", c.wgsl))).collect();
    for k in KERNELS {
        p.push((format!("src/kernels/cpu/{}.rs", k.name), format!("shaders/{}.wgsl", k.name)));
    }
    p
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel))
        .unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The paths `SYNC:` comments of `text` name.
fn sync_targets(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| l.split_once("SYNC: ").map(|(_, rest)| rest))
        .flat_map(|rest| rest.split(", ").map(|p| p.split_whitespace().next().unwrap_or("").to_string()))
        .filter(|p| p.starts_with("src/") || p.starts_with("shaders/"))
        .collect()
}

#[test]
fn every_mirror_names_its_twin_and_every_sync_comment_a_real_file() {
    for (rust, wgsl) in pairs() {
        let (r, w) = (read(&rust), read(&wgsl));
        assert!(sync_targets(&r).contains(&wgsl), "{rust} has no `SYNC: {wgsl}` comment");
        assert!(sync_targets(&w).contains(&rust), "{wgsl} has no `SYNC: {rust}` comment");
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut stack = vec![root.join("src"), root.join("shaders")];
    let mut files = 0;
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let Ok(text) = std::fs::read_to_string(&path) else { continue };
            for target in sync_targets(&text) {
                assert!(
                    root.join(&target).is_file(),
                    "{}: SYNC names {target}, which does not exist",
                    path.display()
                );
                files += 1;
            }
        }
    }
    assert!(files > 20, "only {files} SYNC comments found");
}
