// q_learn: one invocation per agent; up to k_steps Q-learning steps in a loop (fewer once the
// agent's episode budget is spent). The agent's state is loaded once and stored once; its Q-table
// and learning curve stay in device memory. Prepended by the kernel table (src/kernels/table.rs):
// the layout block (src/kernels/layout.rs), common/rng.wgsl, common/env.wgsl, common/policy.wgsl, common/qlearn.wgsl.
// SYNC: src/kernels/cpu/q_learn.rs

@group(0) @binding(0) var<uniform> params: QParams;
@group(0) @binding(1) var<storage, read> descs: array<MazeDesc>;
@group(0) @binding(2) var<storage, read> trans: array<u32>;
@group(0) @binding(3) var<storage, read> open_cells: array<u32>;
@group(0) @binding(4) var<storage, read> agents: array<AgentParams>;
@group(0) @binding(5) var<storage, read> recip: array<f32>;
@group(0) @binding(6) var<storage, read_write> state: array<AgentState>;
@group(0) @binding(7) var<storage, read_write> q_table: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> curve: array<vec2<u32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.y * params.row_width + gid.x;
    if (i < params.n_agents) {
        run_agent(i);
    }
}

fn run_agent(i: u32) {
    let p = params;
    let ap = agents[i];
    let desc = descs[ap.maze];
    let q_base = i * p.cells;
    let curve_base = i * p.curve_len;
    var s = state[i];
    for (var k = 0u; k < p.k_steps; k = k + 1u) {
        if (s.done != 0u) {
            break;
        }
        q_step(&s, q_base, curve_base, p, ap, desc);
    }
    state[i] = s;
}
