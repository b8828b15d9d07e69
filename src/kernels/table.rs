//! The kernel table: for every compute kernel its WGSL (embedded at compile time, with the shared
//! files it needs prepended, since WGSL has no `#include`), its bindings in order, and its CPU
//! mirror, as vello's `add_shader!` pairs each shader with its CPU stage. A kernel's name is its
//! file name (`shaders/<name>.wgsl`, `src/kernels/cpu/<name>.rs`), its pipeline label
//! (`mazerl.<name>`) and its host wrapper's module (`src/kernels/<name>.rs`).
//!
//! Tests read every kernel through naga and check its bindings against this table, every shared
//! file against its Rust twin in [`COMMON`], and every `SYNC:` comment against these pairs.

use super::cpu::{self, CpuArgs};

/// A shared WGSL file and its Rust twin.
#[derive(Clone, Copy, Debug)]
pub struct Common {
    /// Path under `shaders/`.
    pub wgsl: &'static str,
    /// The file's text.
    pub text: &'static str,
    /// The Rust file that mirrors it, from the repository root.
    pub mirror: &'static str,
}

/// Shared WGSL files, in the order kernels import them, each with its Rust twin.
pub const COMMON: &[Common] = &[
    Common {
        wgsl: "common/layout.wgsl",
        text: include_str!("../../shaders/common/layout.wgsl"),
        mirror: "src/kernels/layout.rs",
    },
    Common {
        wgsl: "common/rng.wgsl",
        text: include_str!("../../shaders/common/rng.wgsl"),
        mirror: "src/rng.rs",
    },
    Common {
        wgsl: "common/env.wgsl",
        text: include_str!("../../shaders/common/env.wgsl"),
        mirror: "src/kernels/cpu/common/env.rs",
    },
    Common {
        wgsl: "common/policy.wgsl",
        text: include_str!("../../shaders/common/policy.wgsl"),
        mirror: "src/kernels/cpu/common/policy.rs",
    },
    Common {
        wgsl: "common/qlearn.wgsl",
        text: include_str!("../../shaders/common/qlearn.wgsl"),
        mirror: "src/kernels/cpu/common/qlearn.rs",
    },
];

/// How a kernel uses one binding.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// The per-dispatch parameter block (always binding 0).
    Uniform,
    /// A storage buffer the kernel only reads.
    Read,
    /// A storage buffer the kernel writes (read back by the host).
    ReadWrite,
}

/// One binding of group 0: its WGSL variable name and access.
#[derive(Clone, Copy, Debug)]
pub struct Binding {
    /// The WGSL variable.
    pub name: &'static str,
    /// How the kernel uses it.
    pub access: Access,
}

const fn uniform(name: &'static str) -> Binding {
    Binding { name, access: Access::Uniform }
}
const fn read(name: &'static str) -> Binding {
    Binding { name, access: Access::Read }
}
const fn read_write(name: &'static str) -> Binding {
    Binding { name, access: Access::ReadWrite }
}

/// One compute kernel (entry point `main`).
#[derive(Clone, Copy)]
pub struct Kernel {
    /// `shaders/<name>.wgsl` = `src/kernels/cpu/<name>.rs` = `src/kernels/<name>.rs`.
    pub name: &'static str,
    /// Shared files prepended, in order (paths under `shaders/`).
    pub imports: &'static [&'static str],
    /// The kernel file itself.
    pub body: &'static str,
    /// Group 0's bindings, in binding order; the host buffers of a kernel follow this order.
    pub bindings: &'static [Binding],
    /// Invocations per item (environment, agent): 1, or a workgroup per agent.
    pub threads_per_item: u32,
    /// The CPU mirror: computes from the same buffers (in binding order) what the kernel does.
    pub cpu: fn(&mut CpuArgs),
}

impl std::fmt::Debug for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kernel").field("name", &self.name).finish_non_exhaustive()
    }
}

impl Kernel {
    /// The complete WGSL module: imports, then the body.
    pub fn source(&self) -> String {
        let mut src = String::new();
        for import in self.imports {
            let text = COMMON.iter().find(|c| c.wgsl == *import).map_or("", |c| c.text);
            src.push_str(&format!("// ---- {import}\n{text}\n"));
        }
        src.push_str(&format!("// ---- {}.wgsl\n{}", self.name, self.body));
        src
    }

    /// The wgpu label of this kernel's objects.
    pub fn label(&self) -> String {
        format!("mazerl.{}", self.name)
    }

    /// The index of binding `name`.
    pub fn binding(&self, name: &str) -> usize {
        self.bindings.iter().position(|b| b.name == name).unwrap_or(usize::MAX)
    }
}

/// Workgroup size of every kernel (keep equal to `@workgroup_size` in the shaders; a test checks).
pub const WORKGROUP: u32 = 64;
const _: () = assert!(super::layout::DQN_THREADS == WORKGROUP);

/// Random-action (or supplied-action) environment stepping.
pub const ENV_STEP: Kernel = Kernel {
    name: "env_step",
    imports: &["common/layout.wgsl", "common/rng.wgsl", "common/env.wgsl"],
    body: include_str!("../../shaders/env_step.wgsl"),
    bindings: &[
        uniform("params"),
        read("descs"),
        read("trans"),
        read("open_cells"),
        read("actions"),
        read_write("state"),
        read("env_seed"),
    ],
    threads_per_item: 1,
    cpu: cpu::env_step::run,
};

/// Tabular Q-learning, one invocation per agent.
pub const Q_LEARN: Kernel = Kernel {
    name: "q_learn",
    imports: &[
        "common/layout.wgsl",
        "common/rng.wgsl",
        "common/env.wgsl",
        "common/policy.wgsl",
        "common/qlearn.wgsl",
    ],
    body: include_str!("../../shaders/q_learn.wgsl"),
    bindings: &[
        uniform("params"),
        read("descs"),
        read("trans"),
        read("open_cells"),
        read("agents"),
        read("recip"),
        read_write("state"),
        read_write("q_table"),
        read_write("curve"),
    ],
    threads_per_item: 1,
    cpu: cpu::q_learn::run,
};

/// DQN training, one workgroup per agent.
pub const DQN_TRAIN: Kernel = Kernel {
    name: "dqn_train",
    imports: &["common/layout.wgsl", "common/rng.wgsl", "common/env.wgsl", "common/policy.wgsl"],
    body: include_str!("../../shaders/dqn_train.wgsl"),
    bindings: &[
        uniform("params"),
        read("descs"),
        read("trans"),
        read("open_cells"),
        read("feat"),
        read("agents"),
        read_write("state"),
        read_write("net"),
        read_write("replay"),
        read_write("curve"),
    ],
    threads_per_item: WORKGROUP,
    cpu: cpu::dqn_train::run,
};

/// [`DQN_TRAIN`] with the plain mirror as its CPU side instead of the fast path: the reference
/// the parity tests hold the GPU and the fast path to (`DqnTrain::reference`).
pub const DQN_TRAIN_MIRROR: Kernel = Kernel { cpu: cpu::dqn_train::run_mirror, ..DQN_TRAIN };

/// A tiny kernel that writes `rng_hash` for a grid of keys: the RNG parity test and nothing else.
pub const RNG_TEST: Kernel = Kernel {
    name: "rng_test",
    imports: &["common/layout.wgsl", "common/rng.wgsl"],
    body: include_str!("../../shaders/rng_test.wgsl"),
    bindings: &[uniform("params"), read_write("out")],
    threads_per_item: 1,
    cpu: cpu::rng_test::run,
};

/// Whole items copied within one buffer: population-based training's exploit step, run on a
/// learner's own Q-table or network buffer (`Exec::copy_items`).
pub const COPY_ITEMS: Kernel = Kernel {
    name: "copy_items",
    imports: &["common/layout.wgsl"],
    body: include_str!("../../shaders/copy_items.wgsl"),
    bindings: &[uniform("params"), read("ops"), read_write("data")],
    threads_per_item: 1,
    cpu: cpu::copy_items::run,
};

/// Every kernel.
pub const KERNELS: &[Kernel] = &[ENV_STEP, Q_LEARN, DQN_TRAIN, RNG_TEST, COPY_ITEMS];
