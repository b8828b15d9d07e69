//! The kernel table, checked on any machine (no adapter needed): every shader parses and validates
//! with naga; its bindings are the table's, in order; the WGSL structs and device constants
//! generated from `src/kernels/layout.rs` read back as the Rust ones (offsets, sizes, values);
//! every shared WGSL file and kernel has its Rust mirror, and every `SYNC:` comment names a file
//! that exists.

use std::path::Path;

use mazerl::kernels::layout::{
    DEVICE_CONSTANTS, PARAM_ALTERNATE_START, PARAM_RANDOM_START, PARAM_SAME_STEP, PARAM_SUPPLIED_ACTIONS,
    STRUCTS,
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

/// The members of struct `name` in `m` (name, offset) and its size, if `m` has it.
fn struct_offsets(m: &naga::Module, name: &str) -> Option<(Vec<(String, u32)>, u32)> {
    m.types.iter().find_map(|(_, ty)| match &ty.inner {
        naga::TypeInner::Struct { members, span } if ty.name.as_deref() == Some(name) => {
            Some((members.iter().map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset)).collect(), *span))
        }
        _ => None,
    })
}

#[test]
fn generated_structs_have_the_rust_layout() {
    // Each struct as naga lays it out in the kernels that use it: WGSL's alignment rules must give
    // the offsets and size of the Rust #[repr(C)] struct.
    let modules: Vec<naga::Module> = KERNELS.iter().map(|k| module(&k.source(), k.name)).collect();
    for &(name, size, fields) in STRUCTS {
        let (members, span) = modules
            .iter()
            .find_map(|m| struct_offsets(m, name))
            .unwrap_or_else(|| panic!("struct {name} is used by no kernel"));
        assert_eq!(span as usize, size, "{name} size");
        let rust: Vec<(String, u32)> = fields.iter().map(|&(f, _, o)| (f.to_string(), o as u32)).collect();
        assert_eq!(members, rust, "{name} fields");
    }
    for name in ["MazeDesc", "EnvParams", "QParams", "DqnAgentState", "CopyParams", "RngTestParams"] {
        assert!(STRUCTS.iter().any(|s| s.0 == name), "{name} is not generated");
    }
}

/// Every constant naga reads from `src` (which must declare nothing but u32 constants), by name.
fn wgsl_constants(src: &str) -> Vec<(String, u32)> {
    let m = module(&format!("{src}\n@compute @workgroup_size(1) fn main() {{}}"), "constants");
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
        let src = kernel.source();
        assert!(src.starts_with("// ---- device constants"), "{}", kernel.name);
        assert!(src.contains(&mazerl::kernels::layout::wgsl_structs()), "{}", kernel.name);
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
