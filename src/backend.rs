//! Backend choice: `--backend auto|gpu|cpu` (or `MAZERL_BACKEND`).
//!
//! `auto` prefers a hardware GPU and otherwise runs the CPU path, saying why in one line. A
//! software adapter (llvmpipe/lavapipe) is used only when asked for with `gpu`, never silently
//! by `auto`: it is for correctness, not timing.

use std::str::FromStr;
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// What the user asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BackendRequest {
    #[default]
    Auto,
    Gpu,
    Cpu,
}

impl FromStr for BackendRequest {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" | "" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "cpu" => Ok(Self::Cpu),
            other => Err(Error::setting("--backend", format!("'{other}' is not one of auto, gpu, cpu"))),
        }
    }
}

impl BackendRequest {
    /// `MAZERL_BACKEND`, or `Auto` when unset.
    pub fn from_env() -> Result<Self> {
        match std::env::var("MAZERL_BACKEND") {
            Ok(v) => v
                .parse()
                .map_err(|_| Error::setting("MAZERL_BACKEND", format!("'{v}' is not one of auto, gpu, cpu"))),
            Err(_) => Ok(Self::Auto),
        }
    }
}

/// The backend chosen, with the one-line reason.
#[derive(Clone, Debug)]
pub struct Selected {
    /// `None` for the CPU path.
    pub gpu: Option<Arc<GpuContext>>,
    pub reason: String,
}

impl Selected {
    pub fn name(&self) -> &'static str {
        if self.gpu.is_some() {
            "gpu"
        } else {
            "cpu"
        }
    }

    /// The adapter's name, or the CPU path's.
    pub fn device_name(&self) -> String {
        match &self.gpu {
            Some(ctx) => ctx.adapter.name.clone(),
            None => crate::batch::cpu_name(),
        }
    }

    /// True when timings from this backend must be labelled as a software adapter's.
    pub fn is_software(&self) -> bool {
        self.gpu.as_ref().is_some_and(|g| g.is_software())
    }
}

/// Picks the backend for `request`.
pub fn select(request: BackendRequest) -> Result<Selected> {
    match request {
        BackendRequest::Cpu => {
            Ok(Selected { gpu: None, reason: format!("backend cpu: {}", crate::batch::cpu_name()) })
        }
        BackendRequest::Gpu => {
            let ctx = GpuContext::new(true)?;
            let reason = if ctx.is_software() {
                format!(
                    "backend gpu: {} (software adapter: for correctness, not for timing)",
                    ctx.adapter.name
                )
            } else {
                format!("backend gpu: {}", ctx.adapter.name)
            };
            Ok(Selected { gpu: Some(Arc::new(ctx)), reason })
        }
        BackendRequest::Auto => match GpuContext::new(false) {
            Ok(ctx) => {
                let reason = format!("backend auto -> gpu: {}", ctx.adapter.name);
                Ok(Selected { gpu: Some(Arc::new(ctx)), reason })
            }
            // Any failure to open a GPU (none, software only, a driver that will not open)
            // falls back to the CPU path, with the reason.
            Err(e) => {
                let why = e.to_string();
                let first = why.split(". ").next().unwrap_or(&why).to_string();
                Ok(Selected { gpu: None, reason: format!("backend auto -> cpu: {first}") })
            }
        },
    }
}
