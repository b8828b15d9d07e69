// copy_items: copies whole items (agents' Q-tables or networks) within one buffer, the exploit
// step of population-based training. Op j is (src, dst, len, first): `len` words from word `src`
// to word `dst` of `data`, and `first`, the op's first word when the ops are laid end to end.
// Invocation w copies flat word w; no op's source overlaps another's destination (the host
// checks), so the invocations are independent.
// Prepended by the kernel table: the constants and structs of src/kernels/layout.rs.
// SYNC: src/kernels/cpu/copy_items.rs

@group(0) @binding(0) var<uniform> params: CopyParams;
@group(0) @binding(1) var<storage, read> ops: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read_write> data: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = gid.y * params.row_width + gid.x;
    if (w >= params.words) {
        return;
    }
    // The last op that starts at or before flat word w (ops[0].w is 0).
    var lo = 0u;
    var hi = params.n_ops;
    while (hi - lo > 1u) {
        let mid = (lo + hi) / 2u;
        if (ops[mid].w <= w) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let op = ops[lo];
    let k = w - op.w;
    data[op.y + k] = data[op.x + k];
}
