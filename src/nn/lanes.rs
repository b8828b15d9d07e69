//! Eight-lane helpers of the small-network core (candle keeps its SIMD helpers apart the same way):
//! rows of `HMAX` lanes, loads and stores of blocks of eight with a padded or overlapping last
//! block, and the register-blocked products of a batch's passes. Every product is rounded on its
//! own before its add (wide's `f32x8` multiplies and adds are separate instructions; nothing here
//! is fused), and every sum keeps the DQN kernel thread's order.

use wide::f32x8;

use super::HMAX;

/// [`relu`] of each lane.
#[inline(always)]
pub fn relu8(z: f32x8) -> f32x8 {
    z.simd_gt(f32x8::ZERO).select(z, f32x8::ZERO)
}

/// `z[j] = b[j] + w[0][j] x[0] + w[1][j] x[1] + ...` (in order of `k`, the kernel thread's order)
/// for the `z.len()` outputs, `w[k][j]` at `k * stride + j`. Outputs go in blocks of 16, then of 8,
/// held in registers across the whole `k` loop; each output still sees its sum in the same order.
/// The last block reads 8 lanes and keeps the first few, so `w` must run at least 8 floats past
/// the start of its last row's last block (callers pass the network region to its end, or padded
/// scratch).
#[inline(always)]
pub fn affine(w: &[f32], stride: usize, x: &[f32], b: &[f32], z: &mut [f32]) {
    let n = z.len();
    let mut j = 0;
    while j + 16 <= n {
        let acc = block::<16>(w, stride, x, &b[j..j + 16], j);
        z[j..j + 16].copy_from_slice(&acc);
        j += 16;
    }
    while j < n {
        let r = (n - j).min(8);
        let mut init = [0.0f32; 8];
        init[..r].copy_from_slice(&b[j..j + r]);
        let acc = block::<8>(w, stride, x, &init, j);
        z[j..j + r].copy_from_slice(&acc[..r]);
        j += 8;
    }
}

#[inline(always)]
pub fn block<const N: usize>(w: &[f32], stride: usize, x: &[f32], init: &[f32], j: usize) -> [f32; N] {
    let mut acc = [0.0f32; N];
    acc.copy_from_slice(&init[..N]);
    for (k, &xk) in x.iter().enumerate() {
        let row = &w[k * stride + j..k * stride + j + N];
        for l in 0..N {
            // The product rounded on its own, then the add (Rust never fuses them).
            acc[l] += row[l] * xk;
        }
    }
    acc
}

/// One per-sample vector, `HMAX` lanes wide.
pub type Row = [f32; HMAX];

/// Rows of per-sample vectors.
pub type Rows = Vec<Row>;

/// `[f(0), f(1), ...]`, as `std::array::from_fn`, which LLVM was seen to leave out of line (a
/// call per register block, 1.6% of the instructions at h = 10) once these helpers moved to a
/// module of their own.
#[inline(always)]
fn array<T: Copy, const N: usize>(fill: T, f: impl Fn(usize) -> T) -> [T; N] {
    let mut a = [fill; N];
    for (i, x) in a.iter_mut().enumerate() {
        *x = f(i);
    }
    a
}

/// Lanes of one register block (AVX2's eight floats).
pub const LANES: usize = 8;

/// `h` rounded up to whole register blocks (at most `HMAX`, a multiple of [`LANES`]).
#[inline(always)]
pub fn padded(h: usize) -> usize {
    h.div_ceil(LANES) * LANES
}

/// `dst[j] = src[at + j]` for the lanes `j < len`, zero for `len <= j < hp` (a multiple of
/// [`LANES`]); lanes from `hp` on are left alone (no pass reads them). In blocks of eight lanes,
/// masked where a block reads past `len` (reading on into the rest of `src` where it can).
#[inline(always)]
pub fn pad_row(dst: &mut Row, src: &[f32], at: usize, len: usize, hp: usize) {
    for j in (0..hp).step_by(LANES) {
        dst[j..j + LANES].copy_from_slice(&row_block(src, at, len, j).to_array());
    }
}

/// Lanes `j..j + 8` of the row of `len` lanes at `src[at..]`, zero from lane `len` on: one load,
/// masked where the block runs past `len` (reading on into the rest of `src` where it can).
#[inline(always)]
pub fn row_block(src: &[f32], at: usize, len: usize, j: usize) -> f32x8 {
    const IDX: [f32; LANES] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
    if j >= len {
        f32x8::ZERO
    } else if len - j >= LANES {
        lanes(src, at + j)
    } else if at + j + LANES <= src.len() {
        let keep = (f32x8::from(IDX) + f32x8::splat(j as f32)).simd_lt(f32x8::splat(len as f32));
        keep.select(lanes(src, at + j), f32x8::ZERO)
    } else {
        get8(src, at + j, len - j)
    }
}

/// `t[j][k] = rows[k][j]` for the lanes `k < kp` and the rows `j < jp` of `t` that exist (`kp`
/// and `jp` multiples of [`LANES`]), rows `k >= n` of `rows` taken as zero: in 8 x 8 blocks, each
/// eight row loads, wide's shuffles and eight stores.
#[inline(always)]
pub fn transpose_rows(rows: &[Row], n: usize, kp: usize, jp: usize, t: &mut [Row]) {
    for k0 in (0..kp).step_by(LANES) {
        for j0 in (0..jp).step_by(LANES) {
            let block =
                array(f32x8::ZERO, |q| if k0 + q < n { lanes(&rows[k0 + q], j0) } else { f32x8::ZERO });
            for (row, col) in t.iter_mut().skip(j0).zip(f32x8::transpose(block)) {
                row[k0..k0 + LANES].copy_from_slice(&col.to_array());
            }
        }
    }
}

/// `dst = src[..dst.len()]`, in blocks of eight lanes ([`in_blocks`]).
#[inline(always)]
pub fn copy_lanes(dst: &mut [f32], src: &Row) {
    let n = dst.len();
    in_blocks(dst, n, |_, at, len| get8(src, at, len), put8);
}

/// `row[j] = base[j] + d[j]` for the lanes of `row`, where `base` is `row` itself, or zero when
/// `fresh` (the row's first sample of a minibatch: the sum starts from zero), in blocks of eight
/// lanes ([`in_blocks`]).
#[inline(always)]
pub fn add_row(row: &mut [f32], d: &Row, fresh: bool) {
    // A lane mask rather than a branch on `fresh` (half the rows of a minibatch are new).
    let keep = f32x8::splat(f32::from_bits((fresh as u32).wrapping_sub(1)));
    let n = row.len();
    in_blocks(row, n, |row, at, len| keep.select(get8(row, at, len), f32x8::ZERO) + get8(d, at, len), put8);
}

/// An element-wise update of the lanes `0..n` of `s` in blocks of eight: `step(s, at, len)`
/// computes lanes `at..at + len` from their old values alone, `put` stores them. A length under
/// eight is one short block (`len = n`, through [`get8`] and [`put8`]'s padding). Otherwise a
/// length that is not a multiple of eight ends with the last eight lanes, which overlap the whole
/// block before them: they are computed before any block is stored, so the shared lanes get the
/// values that block stores.
#[inline(always)]
pub fn in_blocks<S: ?Sized, T>(
    s: &mut S,
    n: usize,
    step: impl Fn(&S, usize, usize) -> T,
    put: impl Fn(&mut S, usize, usize, T),
) {
    if n < LANES {
        let x = step(s, 0, n);
        put(s, 0, n, x);
        return;
    }
    let last = (n % LANES != 0).then(|| step(s, n - LANES, LANES));
    for at in (0..n - n % LANES).step_by(LANES) {
        let x = step(s, at, LANES);
        put(s, at, LANES, x);
    }
    if let Some(x) = last {
        put(s, n - LANES, LANES, x);
    }
}

/// Rows of a register block: samples in [`gemm`], outputs in [`gemm_xt`]. With two vectors of
/// eight lanes per row, 12 accumulators, the two vectors of `w` and a broadcast fill 15 of AVX2's
/// 16 ymm registers; each step of the `k` loop is then 2 loads of `w`, 6 broadcasts and 24 vector
/// multiplies and adds (4 rows were 2, 4 and 16: more loads and loop per multiply).
pub const BS: usize = 6;

/// `out[s][j] = init[j] + w[0][j] x[s][0] + w[1][j] x[s][1] + ... + w[n-1][j] x[s][n-1]` for the
/// lanes `j < hp` (a multiple of [`LANES`]), `n = w.len()`, each product rounded on its own and
/// added in order of `k` (the kernel thread's order), through ReLU when `RELU`. Blocks of [`BS`]
/// samples x 16 (or 8) lanes stay in registers over the whole `k` loop, each row of `w` loaded
/// once per block.
#[inline(always)]
pub fn gemm<const RELU: bool>(w: &[Row], x: &[Row], init: &Row, hp: usize, out: &mut [Row]) {
    let w = &w[..w.len().min(HMAX)];
    let ns = x.len();
    for (s0, out) in (0..ns).step_by(BS).zip(out.chunks_mut(BS)) {
        // Missing samples of a short block repeat the last one; their results are dropped.
        let r: [&Row; BS] = array(&x[s0], |q| &x[(s0 + q).min(ns - 1)]);
        let mut j = 0;
        while j + 16 <= hp {
            let acc = block_rows::<2>(w, r, init, j);
            store::<2, RELU>(out, j, &acc);
            j += 16;
        }
        if j < hp {
            let acc = block_rows::<1>(w, r, init, j);
            store::<1, RELU>(out, j, &acc);
        }
    }
}

/// Lanes `j..j + 8`.
#[inline(always)]
pub fn lanes(row: &[f32], j: usize) -> f32x8 {
    let a: [f32; LANES] = row[j..j + LANES].try_into().expect("a whole block");
    f32x8::from(a)
}

/// One block of [`gemm`]: [`BS`] samples x `V` vectors of 8 lanes from lane `j` on. The
/// accumulators are vector values, not an array in memory, so they stay in registers.
#[inline(always)]
pub fn block_rows<const V: usize>(w: &[Row], r: [&Row; BS], init: &Row, j: usize) -> [[f32x8; V]; BS] {
    let start: [f32x8; V] = array(f32x8::ZERO, |v| lanes(init, j + v * LANES));
    let mut acc = [start; BS];
    for (k, wr) in w.iter().enumerate() {
        let wv: [f32x8; V] = array(f32x8::ZERO, |v| lanes(wr, j + v * LANES));
        for (a, x) in acc.iter_mut().zip(r) {
            let x = f32x8::splat(x[k]);
            for v in 0..V {
                // The product rounded on its own, then the add (no fma).
                a[v] += wv[v] * x;
            }
        }
    }
    acc
}

/// `out[k][j] = w[0][j] x[r0][k] + w[1][j] x[r1][k] + ...` (the sum over `i` from zero in order,
/// `ri = rows[i]`, `n = w.len()` terms) for `k < nk` and the lanes `j < hp`: [`gemm`] with `x`
/// read transposed, through `rows`, so that no transposed copy is built. Blocks of [`BS`] `k` x
/// 16 (or 8) lanes, each step broadcasting [`BS`] consecutive entries of one row of `x`.
#[inline(always)]
pub fn gemm_xt(w: &[Row], x: &[Row], rows: &[usize], nk: usize, hp: usize, out: &mut [Row]) {
    let mut k0 = 0;
    while k0 < nk {
        let m = (nk - k0).min(BS);
        let mut j = 0;
        while j + 16 <= hp {
            let acc = block_xt::<2>(w, x, rows, k0, j);
            store::<2, false>(&mut out[k0..k0 + m], j, &acc);
            j += 16;
        }
        if j < hp {
            let acc = block_xt::<1>(w, x, rows, k0, j);
            store::<1, false>(&mut out[k0..k0 + m], j, &acc);
        }
        k0 += BS;
    }
}

/// One block of [`gemm_xt`]: outputs `k0..k0 + BS` x `V` vectors of 8 lanes from lane `j` on.
/// Outputs past `nk` read lanes of `x` past its width (the last lane, past `HMAX`); they are
/// dropped.
#[inline(always)]
pub fn block_xt<const V: usize>(
    w: &[Row],
    x: &[Row],
    rows: &[usize],
    k0: usize,
    j: usize,
) -> [[f32x8; V]; BS] {
    let mut acc = [[f32x8::ZERO; V]; BS];
    let ks: [usize; BS] = array(0, |q| (k0 + q).min(HMAX - 1));
    for (wr, &r) in w.iter().zip(rows) {
        let wv: [f32x8; V] = array(f32x8::ZERO, |v| lanes(wr, j + v * LANES));
        let xr = &x[r];
        for (a, &k) in acc.iter_mut().zip(&ks) {
            let xk = f32x8::splat(xr[k]);
            for v in 0..V {
                a[v] += wv[v] * xk;
            }
        }
    }
    acc
}

#[inline(always)]
pub fn store<const V: usize, const RELU: bool>(out: &mut [Row], j: usize, acc: &[[f32x8; V]; BS]) {
    for (o, a) in out.iter_mut().zip(acc) {
        for v in 0..V {
            let z = if RELU { relu8(a[v]) } else { a[v] };
            o[j + v * LANES..j + (v + 1) * LANES].copy_from_slice(&z.to_array());
        }
    }
}

/// Lanes `at..at + len` of `s` (`len <= 8`), zero past `len`.
#[inline(always)]
pub fn get8(s: &[f32], at: usize, len: usize) -> f32x8 {
    if len == LANES {
        lanes(s, at)
    } else {
        let mut a = [0.0f32; LANES];
        a[..len].copy_from_slice(&s[at..at + len]);
        f32x8::from(a)
    }
}

/// The first `len` lanes of `x` into `s[at..at + len]`.
#[inline(always)]
pub fn put8(s: &mut [f32], at: usize, len: usize, x: f32x8) {
    s[at..at + len].copy_from_slice(&x.to_array()[..len]);
}
