//! Where kernels run: [`Device::Cpu`] (the rayon mirrors) or [`Device::Gpu`] (a wgpu context), and
//! how `--backend auto|gpu|cpu` (or `MAZERL_BACKEND`) picks one.
//!
//! `auto` prefers a hardware GPU and otherwise runs the CPU path, saying why in one line. A
//! software adapter (llvmpipe/lavapipe) is used only when asked for with `gpu`, never silently
//! by `auto`: it is for correctness, not timing.

use std::str::FromStr;
use std::sync::Arc;

use super::gpu::GpuContext;
use crate::error::{Error, Result};

/// A device kernels run on, as candle's `Device`: cheap to clone (a GPU context is shared).
#[derive(Clone, Debug, Default)]
pub enum Device {
    /// The rayon CPU path.
    #[default]
    Cpu,
    /// A GPU through wgpu.
    Gpu(Arc<GpuContext>),
}

impl Device {
    /// The best GPU adapter; with `allow_software` false a software adapter is an error.
    pub fn gpu(allow_software: bool) -> Result<Self> {
        Ok(Device::Gpu(Arc::new(GpuContext::new(allow_software)?)))
    }

    /// `"cpu"` or `"gpu"`.
    pub fn kind(&self) -> &'static str {
        match self {
            Device::Cpu => "cpu",
            Device::Gpu(_) => "gpu",
        }
    }

    /// The adapter's name, or the CPU path's (`cpu (2 threads)`).
    pub fn name(&self) -> String {
        match self {
            Device::Cpu => cpu_name(),
            Device::Gpu(ctx) => ctx.adapter.name.clone(),
        }
    }

    /// True when timings on this device must be labelled as a software adapter's.
    pub fn is_software(&self) -> bool {
        matches!(self, Device::Gpu(ctx) if ctx.is_software())
    }

    /// The GPU context, if this is a GPU.
    pub fn gpu_context(&self) -> Option<&Arc<GpuContext>> {
        match self {
            Device::Cpu => None,
            Device::Gpu(ctx) => Some(ctx),
        }
    }

    /// Blocks until everything submitted has run (a no-op on the CPU, where work is synchronous).
    pub fn wait(&self) -> Result<()> {
        match self {
            Device::Cpu => Ok(()),
            Device::Gpu(ctx) => ctx.wait(),
        }
    }
}

/// "cpu (N threads)", the CPU path's name in tables.
pub fn cpu_name() -> String {
    format!("cpu ({} threads)", rayon::current_num_threads())
}

/// What the user asked for with `--backend`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DeviceRequest {
    /// A hardware GPU if there is one, else the CPU.
    #[default]
    Auto,
    /// Any GPU adapter, software included; an error when there is none.
    Gpu,
    /// The CPU path.
    Cpu,
}

impl FromStr for DeviceRequest {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" | "" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "cpu" => Ok(Self::Cpu),
            other => Err(Error::setting("backend", format!("'{other}' is not one of auto, gpu, cpu"))),
        }
    }
}

impl DeviceRequest {
    /// `MAZERL_BACKEND`, or `Auto` when unset; a bad value is an error naming the variable.
    pub fn from_env() -> Result<Self> {
        let bad = |v: &str| {
            Error::invalid(
                "MAZERL_BACKEND",
                format!("'{}' is not one of auto, gpu, cpu; set it to one, or unset it", v.escape_debug()),
            )
        };
        match std::env::var("MAZERL_BACKEND") {
            Ok(v) => v.parse().map_err(|_| bad(&v)),
            Err(std::env::VarError::NotPresent) => Ok(Self::Auto),
            Err(std::env::VarError::NotUnicode(v)) => Err(bad(&v.to_string_lossy())),
        }
    }
}

/// The device chosen for a request, with the one-line reason.
#[derive(Clone, Debug)]
pub struct Selection {
    /// The device.
    pub device: Device,
    /// Why it was chosen, for the log (`backend auto -> cpu: no GPU adapter found`).
    pub reason: String,
}

/// Picks the device for `request`.
pub fn select(request: DeviceRequest) -> Result<Selection> {
    match request {
        DeviceRequest::Cpu => {
            Ok(Selection { device: Device::Cpu, reason: format!("backend cpu: {}", cpu_name()) })
        }
        DeviceRequest::Gpu => {
            let ctx = GpuContext::new(true)?;
            let reason = if ctx.is_software() {
                format!(
                    "backend gpu: {} (software adapter: for correctness, not for timing)",
                    ctx.adapter.name
                )
            } else {
                format!("backend gpu: {}", ctx.adapter.name)
            };
            Ok(Selection { device: Device::Gpu(Arc::new(ctx)), reason })
        }
        DeviceRequest::Auto => match GpuContext::new(false) {
            Ok(ctx) => {
                let reason = format!("backend auto -> gpu: {}", ctx.adapter.name);
                Ok(Selection { device: Device::Gpu(Arc::new(ctx)), reason })
            }
            // Any failure to open a GPU (none, software only, a driver that will not open)
            // falls back to the CPU path, with the reason.
            Err(e) => {
                let why = e.to_string();
                let first = why.split(". ").next().unwrap_or(&why).to_string();
                Ok(Selection { device: Device::Cpu, reason: format!("backend auto -> cpu: {first}") })
            }
        },
    }
}
