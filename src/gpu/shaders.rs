//! The shader table: every kernel's WGSL, embedded at compile time, with the shared files it
//! needs prepended (WGSL has no `#include`). Each kernel's name is its file name, its pipeline
//! label (`mazerl.<name>`) and the name of its CPU mirror in `src/cpu/`.

/// Shared WGSL files, by path under `shaders/`.
pub const COMMON: &[(&str, &str)] = &[
    ("common/rng.wgsl", include_str!("../../shaders/common/rng.wgsl")),
    ("common/layout.wgsl", include_str!("../../shaders/common/layout.wgsl")),
    ("common/env.wgsl", include_str!("../../shaders/common/env.wgsl")),
    ("common/policy.wgsl", include_str!("../../shaders/common/policy.wgsl")),
    ("common/qlearn.wgsl", include_str!("../../shaders/common/qlearn.wgsl")),
];

/// One compute kernel (entry point `main`).
#[derive(Clone, Copy, Debug)]
pub struct Kernel {
    /// Kernel name = `shaders/<name>.wgsl` = `src/cpu/<name>.rs`.
    pub name: &'static str,
    /// Shared files prepended, in order.
    pub imports: &'static [&'static str],
    /// The kernel file itself.
    pub body: &'static str,
}

impl Kernel {
    /// The complete WGSL module: imports, then the body.
    pub fn source(&self) -> String {
        let mut src = String::new();
        for import in self.imports {
            let (_, text) = COMMON.iter().find(|(path, _)| path == import).copied().unwrap_or((import, ""));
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

pub const ENV_STEP: Kernel = Kernel {
    name: "env_step",
    imports: &["common/rng.wgsl", "common/layout.wgsl", "common/env.wgsl"],
    body: include_str!("../../shaders/env_step.wgsl"),
};

pub const Q_LEARN: Kernel = Kernel {
    name: "q_learn",
    imports: &[
        "common/rng.wgsl",
        "common/layout.wgsl",
        "common/env.wgsl",
        "common/policy.wgsl",
        "common/qlearn.wgsl",
    ],
    body: include_str!("../../shaders/q_learn.wgsl"),
};

pub const DQN_TRAIN: Kernel = Kernel {
    name: "dqn_train",
    imports: &["common/rng.wgsl", "common/layout.wgsl", "common/env.wgsl", "common/policy.wgsl"],
    body: include_str!("../../shaders/dqn_train.wgsl"),
};

/// A tiny kernel that writes `rng_hash` for a grid of keys: the RNG parity test and nothing else.
pub const RNG_TEST: Kernel = Kernel {
    name: "rng_test",
    imports: &["common/rng.wgsl"],
    body: include_str!("../../shaders/rng_test.wgsl"),
};

/// Every kernel, for validation tests.
pub const KERNELS: &[Kernel] = &[ENV_STEP, Q_LEARN, DQN_TRAIN, RNG_TEST];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imports_exist() {
        for k in KERNELS {
            for import in k.imports {
                assert!(COMMON.iter().any(|(p, _)| p == import), "{}: missing import {import}", k.name);
            }
        }
    }
}
