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

/// A [`COMMON`] entry: the file `shaders/common/<name>` (its text embedded) and its Rust twin.
macro_rules! common {
    ($($name:literal => $mirror:literal,)*) => {
        &[$(Common {
            wgsl: concat!("common/", $name),
            text: include_str!(concat!("../../shaders/common/", $name)),
            mirror: $mirror,
        }),*]
    };
}

/// Shared WGSL files, in the order kernels import them, each with its Rust twin.
pub const COMMON: &[Common] = common! {
    "rng.wgsl" => "src/rng.rs",
    "env.wgsl" => "src/kernels/cpu/common/env.rs",
    "policy.wgsl" => "src/kernels/cpu/common/policy.rs",
    "qlearn.wgsl" => "src/kernels/cpu/common/qlearn.rs",
};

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

/// Declares every kernel once: `NAME = name { imports, threads_per_item, bindings }` makes the
/// [`Kernel`] `NAME` (its source `shaders/<name>.wgsl`, its mirror `cpu::<name>::run`), its place in
/// [`KERNELS`], and `bind::<name>`: the table's list of bindings (`BINDINGS`), an index per binding
/// named as in the WGSL (`bind::q_learn::state`, what the host wrapper reads and writes) and
/// `Named<T>`, one `T` per binding by name: the host buffers and their parts built by name
/// (`into_vec` puts them in binding order) and a mirror's buffers taken apart by name (`of`).
macro_rules! kernels {
    ($(
        $(#[$doc:meta])*
        $konst:ident = $kernel:ident {
            imports: [$($import:literal),* $(,)?],
            threads_per_item: $threads:expr,
            bindings: { $($name:ident: $access:ident),* $(,)? } $(,)?
        }
    )*) => {
        /// Every kernel's bindings by name, one module per kernel.
        pub mod bind {$(
            #[allow(non_upper_case_globals)]
            #[doc = concat!("The bindings of `shaders/", stringify!($kernel), ".wgsl`, by name.")]
            pub mod $kernel {
                use super::super::{Access, Binding};
                /// The kernel's bindings in binding order: the table's list.
                pub const BINDINGS: &[Binding] =
                    &[$(Binding { name: stringify!($name), access: Access::$access }),*];
                binding_indices!(0usize; $($name)*);
                pub use self::named::Named;
                mod named {
                    /// One value per binding, by name.
                    #[derive(Clone, Debug, Default)]
                    pub struct Named<T> {
                        $(#[allow(missing_docs)] pub $name: T,)*
                    }
                    impl<T> Named<T> {
                        /// The values in binding order.
                        pub fn into_vec(self) -> Vec<T> {
                            vec![$(self.$name),*]
                        }
                        /// `items`, one per binding in binding order, by name.
                        pub fn of(items: &mut [T]) -> Named<&mut T> {
                            let [$($name),*] = items else {
                                panic!(concat!(stringify!($kernel), ": one buffer per binding"))
                            };
                            Named { $($name),* }
                        }
                    }
                }
            }
        )*}

        $(
            $(#[$doc])*
            pub const $konst: Kernel = Kernel {
                name: stringify!($kernel),
                imports: &[$($import),*],
                body: include_str!(concat!("../../shaders/", stringify!($kernel), ".wgsl")),
                bindings: bind::$kernel::BINDINGS,
                threads_per_item: $threads,
                cpu: cpu::$kernel::run,
            };
        )*

        /// Every kernel.
        pub const KERNELS: &[Kernel] = &[$($konst),*];
    };
}

/// `pub const <binding>: usize = <its index>;` for each binding in order.
macro_rules! binding_indices {
    ($i:expr;) => {};
    ($i:expr; $head:ident $($tail:ident)*) => {
        #[doc = concat!("The index of binding `", stringify!($head), "`.")]
        pub const $head: usize = $i;
        binding_indices!($i + 1; $($tail)*);
    };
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
    /// The complete WGSL module: the device constants and structs (generated from
    /// `src/kernels/layout.rs`), the imports, then the body.
    pub fn source(&self) -> String {
        let mut src = format!(
            "// ---- device constants (src/kernels/layout.rs)\n{}\n// ---- structs (src/kernels/layout.rs)\n{}",
            super::layout::wgsl_constants(),
            super::layout::wgsl_structs()
        );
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
}

/// Workgroup size of every kernel (keep equal to `@workgroup_size` in the shaders; a test checks).
pub const WORKGROUP: u32 = 64;
const _: () = assert!(super::layout::DQN_THREADS == WORKGROUP);

kernels! {
    /// Random-action (or supplied-action) environment stepping.
    ENV_STEP = env_step {
        imports: ["common/rng.wgsl", "common/env.wgsl"],
        threads_per_item: 1,
        bindings: {
            params: Uniform, descs: Read, trans: Read, open_cells: Read, actions: Read,
            state: ReadWrite, env_seed: Read,
        },
    }

    /// Tabular Q-learning, one invocation per agent.
    Q_LEARN = q_learn {
        imports: [
            "common/rng.wgsl",
            "common/env.wgsl",
            "common/policy.wgsl",
            "common/qlearn.wgsl",
        ],
        threads_per_item: 1,
        bindings: {
            params: Uniform, descs: Read, trans: Read, open_cells: Read, agents: Read, recip: Read,
            state: ReadWrite, q_table: ReadWrite, curve: ReadWrite,
        },
    }

    /// DQN training, one workgroup per agent.
    DQN_TRAIN = dqn_train {
        imports: ["common/rng.wgsl", "common/env.wgsl", "common/policy.wgsl"],
        threads_per_item: WORKGROUP,
        bindings: {
            params: Uniform, descs: Read, trans: Read, open_cells: Read, feat: Read, agents: Read,
            state: ReadWrite, net: ReadWrite, replay: ReadWrite, curve: ReadWrite,
        },
    }

    /// A tiny kernel that writes `rng_hash` for a grid of keys: the RNG parity test and nothing else.
    RNG_TEST = rng_test {
        imports: ["common/rng.wgsl"],
        threads_per_item: 1,
        bindings: { params: Uniform, out: ReadWrite },
    }

    /// Whole items copied within one buffer: population-based training's exploit step, run on a
    /// learner's own Q-table or network buffer (`Exec::copy_items`).
    COPY_ITEMS = copy_items {
        imports: [],
        threads_per_item: 1,
        bindings: { params: Uniform, ops: Read, data: ReadWrite },
    }
}

/// [`DQN_TRAIN`] with the plain mirror as its CPU side instead of the fast path: the reference
/// the parity tests hold the GPU and the fast path to (`DqnTrain::reference`).
pub const DQN_TRAIN_MIRROR: Kernel = Kernel { cpu: cpu::dqn_train::run_mirror, ..DQN_TRAIN };
