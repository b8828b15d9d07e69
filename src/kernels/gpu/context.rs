//! The wgpu context: device, queue, the device's real limits and the compiled pipelines of one
//! adapter. Setup is split from work (as in wgpu's `hello_compute`): [`GpuContext::new`] finds an
//! adapter or returns an error value naming what was tried and the fix; kernels take the context,
//! so tests can bring their own. Validation errors are captured by a handler on the device and
//! turned into [`Error::Gpu`] at the next [`GpuContext::check`], instead of wgpu's default panic.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::kernels::table::{Kernel, WORKGROUP};

/// What is known about an adapter, for `mazerl devices` and logs.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterSummary {
    /// The adapter's name as the driver reports it (e.g. `llvmpipe (LLVM 15.0.7, 256 bits)`).
    pub name: String,
    /// The wgpu backend it runs on, as wgpu spells it (`Vulkan`, `Metal`, `Dx12`, `Gl`).
    pub backend: String,
    /// The wgpu device type (`DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Other`, `Cpu`).
    pub device_type: String,
    /// The driver's name and version info joined by a space (empty when the driver gives none).
    pub driver: String,
    /// True for CPU (software) adapters such as llvmpipe/lavapipe: fine for correctness, never
    /// for timing.
    pub software: bool,
}

impl AdapterSummary {
    fn of(info: &wgpu::AdapterInfo) -> Self {
        Self {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info).trim().to_string(),
            software: info.device_type == wgpu::DeviceType::Cpu,
        }
    }
}

fn instance() -> wgpu::Instance {
    quiet_runtime_dir();
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle())
}

/// The window-system code a Vulkan driver loads (libwayland, via Mesa's lavapipe among others)
/// prints `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` on every probe when
/// the variable is unset or not an absolute path (a fresh container, `sudo`, cron), which makes a
/// newcomer's first run look broken. mazerl draws on no display, so before the first probe it
/// points an unusable variable at a private folder of its own (mode 700, per user, in the temp
/// folder). A valid one is left as it is.
fn quiet_runtime_dir() {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let usable =
            std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_absolute());
        if usable {
            return;
        }
        let uid = std::fs::metadata("/proc/self").map_or(0, |m| m.uid());
        let dir = std::env::temp_dir().join(format!("mazerl-runtime-{uid}"));
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        // Only a folder of our own: another user's (or a link) is not used.
        let ours = std::fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir() && m.uid() == uid);
        if ours {
            // Set once, before the first GPU probe starts the driver's threads.
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    });
}

/// Preference order: discrete, integrated, virtual, other, software.
fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// Every adapter wgpu can see, best first.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let mut adapters = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters.iter().map(|a| AdapterSummary::of(&a.get_info())).collect()
}

/// The message for "no adapter", with the fixes.
pub fn no_adapter_message() -> String {
    format!(
        "no GPU adapter found (wgpu tried: {:?}). Use --backend cpu (or MAZERL_BACKEND=cpu) for the CPU \
         path, or install a Vulkan driver: for the software adapter, `apt-get install mesa-vulkan-drivers`.",
        wgpu::Instance::enabled_backend_features()
    )
}

/// Device, queue, limits and the compiled pipelines of one adapter.
pub struct GpuContext {
    /// The logical device: buffers, shader modules and pipelines are made on it.
    pub device: wgpu::Device,
    /// The device's queue: buffer writes and command submissions go through it.
    pub queue: wgpu::Queue,
    /// What the opened adapter is, for `mazerl devices`, logs and the software check.
    pub adapter: AdapterSummary,
    /// The device's real limits (requested as the adapter's own, not wgpu's defaults).
    pub limits: wgpu::Limits,
    errors: Arc<Mutex<Vec<String>>>,
    pipelines: Mutex<HashMap<&'static str, Arc<wgpu::ComputePipeline>>>,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext").field("adapter", &self.adapter).finish_non_exhaustive()
    }
}

impl GpuContext {
    /// Opens the best adapter. With `allow_software` false, a software adapter is an error (the
    /// caller then falls back to the CPU path).
    pub fn new(allow_software: bool) -> Result<Self> {
        let mut adapters = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
        adapters.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(adapter) = adapters.into_iter().next() else {
            return Err(Error::NoGpu(no_adapter_message()));
        };
        let info = adapter.get_info();
        if info.device_type == wgpu::DeviceType::Cpu && !allow_software {
            return Err(Error::NoGpu(format!(
                "only a software adapter ({}) was found; it is used for correctness only, never \
                 silently for timing. Use --backend gpu to run on it anyway, or --backend cpu.",
                info.name
            )));
        }
        let limits = adapter.limits();
        let desc = wgpu::DeviceDescriptor {
            label: Some("mazerl.device"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| Error::Gpu(format!("could not open {}: {e}", info.name)))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        Ok(Self {
            device,
            queue,
            adapter: AdapterSummary::of(&info),
            limits,
            errors,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// True for a software adapter (llvmpipe/lavapipe).
    pub fn is_software(&self) -> bool {
        self.adapter.software
    }

    /// Returns the first validation / out-of-memory error wgpu reported since the last check.
    pub fn check(&self) -> Result<()> {
        let mut errors = self.errors.lock().map_err(|_| Error::Gpu("error log poisoned".into()))?;
        if errors.is_empty() {
            Ok(())
        } else {
            let all = errors.join("\n");
            errors.clear();
            Err(Error::Gpu(all))
        }
    }

    /// The compiled pipeline of `kernel` (layout inferred from the shader), built once.
    pub fn pipeline(&self, kernel: &Kernel) -> Result<Arc<wgpu::ComputePipeline>> {
        let mut cache = self.pipelines.lock().map_err(|_| Error::Gpu("pipeline cache poisoned".into()))?;
        if let Some(p) = cache.get(kernel.name) {
            return Ok(p.clone());
        }
        let label = kernel.label();
        let module = self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(&label),
            source: wgpu::ShaderSource::Wgsl(kernel.source().into()),
        });
        let pipeline = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&label),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        self.check()?;
        let pipeline = Arc::new(pipeline);
        cache.insert(kernel.name, pipeline.clone());
        Ok(pipeline)
    }

    /// A storage buffer holding `data`, checked against the binding limit first.
    pub fn storage_buffer(&self, label: &str, data: &[u8], writable: bool) -> Result<wgpu::Buffer> {
        let buffer = self.zeroed_buffer(label, data.len() as u64, writable)?;
        if !data.is_empty() {
            self.queue.write_buffer(&buffer, 0, data);
        }
        Ok(buffer)
    }

    /// A zero-filled storage buffer of `bytes` (wgpu zero-initialises new buffers), checked against
    /// the binding limit first. `readable` adds COPY_SRC for readback.
    pub fn zeroed_buffer(&self, label: &str, bytes: u64, readable: bool) -> Result<wgpu::Buffer> {
        // A binding may not be empty: pad to one word.
        let size = bytes.max(4).next_multiple_of(4);
        self.check_binding(label, size)?;
        let mut usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        if readable {
            usage |= wgpu::BufferUsages::COPY_SRC;
        }
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        });
        self.check()?;
        Ok(buffer)
    }

    /// A uniform buffer of `size` bytes, written later with `queue.write_buffer`.
    pub fn uniform_buffer(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Errors when one binding of `size` bytes would pass the device's limits.
    pub fn check_binding(&self, label: &str, size: u64) -> Result<()> {
        let limit = self.max_binding();
        if size > limit {
            return Err(Error::TooLarge(format!(
                "{label} needs {size} bytes in one binding, but {} allows {limit}; use a smaller batch",
                self.adapter.name
            )));
        }
        Ok(())
    }

    /// The largest storage binding, in bytes.
    pub fn max_binding(&self) -> u64 {
        self.limits.max_storage_buffer_binding_size.min(self.limits.max_buffer_size)
    }

    /// Workgroup counts `(x, y)` covering `n` invocations of a 1-D kernel, and the invocations per
    /// row (`x * WORKGROUP`) the kernel needs to rebuild its linear index.
    pub fn grid(&self, n: u32) -> (u32, u32, u32) {
        let groups = n.div_ceil(WORKGROUP).max(1);
        let max_x = self.limits.max_compute_workgroups_per_dimension.max(1);
        let x = groups.min(max_x);
        let y = groups.div_ceil(x);
        (x, y, x * WORKGROUP)
    }

    /// Submits one dispatch of `pipeline` over `n` invocations (a 2-D grid when `n` needs more
    /// workgroups than one dimension allows; kernels rebuild their index from the row width the
    /// caller put in its parameters, see [`Self::grid`]).
    pub fn dispatch(&self, pipeline: &wgpu::ComputePipeline, bind: &wgpu::BindGroup, n: u32, label: &str) {
        let (x, y, _) = self.grid(n);
        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        // Submission order is execution order on one queue, and a queue.write_buffer lands before
        // the next submit, so each dispatch sees the parameters written just before it.
        self.queue.submit([encoder.finish()]);
    }

    /// Copies `size` bytes of `src` to the host. Blocks until the GPU is done with everything
    /// submitted before.
    pub fn read_buffer(&self, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("mazerl.staging"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("mazerl.readback") });
        encoder.copy_buffer_to_buffer(src, 0, &staging, 0, size);
        self.queue.submit([encoder.finish()]);
        // map_async only queues the request; the callback fires inside poll, which we make wait for
        // the copy (and everything before it) to finish.
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the GPU: {e}")))?;
        rx.recv()
            .map_err(|_| Error::Gpu("readback callback dropped".into()))?
            .map_err(|e| Error::Gpu(format!("mapping the readback buffer: {e}")))?;
        let bytes = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| Error::Gpu(format!("reading the mapped buffer: {e}")))?;
            view.to_vec()
        };
        staging.unmap();
        self.check()?;
        Ok(bytes)
    }

    /// Waits until the GPU has finished all submitted work (for timing through completion).
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the GPU: {e}")))?;
        self.check()
    }
}
