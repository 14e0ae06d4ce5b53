//! The wgpu instance, adapter and device, created without a window or surface.

/// Camera and renderer errors.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// No adapter at all (no GPU driver and no software Vulkan / GL).
    #[error(
        "no graphics adapter found: install a GPU driver, or Mesa's software Vulkan (Debian: apt-get install mesa-vulkan-drivers libvulkan1)"
    )]
    NoAdapter,
    /// The device could not be created.
    #[error("cannot open the graphics device {adapter}: {message}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// wgpu's message.
        message: String,
    },
    /// A parameter is out of range (image size, intrinsics).
    #[error("{0}")]
    Invalid(String),
    /// Reading a frame back failed.
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
}

/// A headless GPU context.
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Adapter name, backend and type, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
    pub adapter_name: String,
    /// A software rasteriser on the CPU (lavapipe, llvmpipe), not a GPU.
    pub software: bool,
}

impl GpuContext {
    /// Picks an adapter automatically: a discrete or integrated GPU when there is one, else the
    /// CPU (lavapipe / llvmpipe). `WGPU_BACKEND=vulkan|gl` forces a backend.
    pub fn new() -> Result<Self, CameraError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        }))
        .map_err(|_| CameraError::NoAdapter)?;
        let info = adapter.get_info();
        let adapter_name = format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type);
        tracing::info!("camera renders on {adapter_name}");
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("simrig camera"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| CameraError::Device {
            adapter: adapter_name.clone(),
            message: e.to_string(),
        })?;
        Ok(Self {
            device,
            queue,
            adapter_name,
            software: info.device_type == wgpu::DeviceType::Cpu,
        })
    }
}
