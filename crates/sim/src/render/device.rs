//! Choosing the adapter the renderer runs on and opening its device.

use super::camera::CameraIntrinsics;
use super::error::RenderError;

/// The device the renderer draws with, its queue, and what the adapter is and allows.
pub(super) struct Gpu {
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub(super) info: wgpu::AdapterInfo,
    pub(super) limits: wgpu::Limits,
}

/// Opens the device of [`pick_adapter`]'s adapter with all its limits; images larger than its
/// textures allow are refused.
pub(super) fn open_device(intrinsics: &CameraIntrinsics) -> Result<Gpu, RenderError> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    // no validation layers unless asked for (WGPU_VALIDATION=1, WGPU_DEBUG=1): they cost
    // several times the frame time on software rasterisers
    desc.flags = wgpu::InstanceFlags::empty().with_env();
    let forced = wgpu::Backends::from_env();
    desc.backends = forced.unwrap_or(
        wgpu::Backends::VULKAN | wgpu::Backends::GL | wgpu::Backends::METAL | wgpu::Backends::DX12,
    );
    let instance = wgpu::Instance::new(desc);
    let adapter = pick_adapter(&instance, forced.is_some())?;
    let info = adapter.get_info();
    let limits = adapter.limits();
    if intrinsics.width > limits.max_texture_dimension_2d
        || intrinsics.height > limits.max_texture_dimension_2d
    {
        return Err(RenderError::Limits(format!(
            "{}x{} images exceed this adapter's {} px texture limit",
            intrinsics.width, intrinsics.height, limits.max_texture_dimension_2d
        )));
    }
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("panonav"),
        required_features: wgpu::Features::empty(),
        required_limits: limits.clone(),
        experimental_features: Default::default(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: Default::default(),
    }))
    .map_err(RenderError::Device)?;
    Ok(Gpu {
        device,
        queue,
        info,
        limits,
    })
}

/// The adapter: a real GPU first (Vulkan, Metal, DX12, then GL); among software rasterisers
/// (lavapipe, llvmpipe) GL, as fast as lavapipe or faster (up to 1.4x) in every run of
/// `cargo bench -p panonav-sim --bench render` here.
/// With `WGPU_BACKEND` set, the first adapter of that backend.
pub(super) fn pick_adapter(
    instance: &wgpu::Instance,
    forced: bool,
) -> Result<wgpu::Adapter, RenderError> {
    let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    if adapters.is_empty() {
        return Err(RenderError::NoAdapter {
            detail: "no adapter on any backend".into(),
        });
    }
    let rank = |a: &wgpu::Adapter| {
        let i = a.get_info();
        let software = i.device_type == wgpu::DeviceType::Cpu;
        let backend = match i.backend {
            wgpu::Backend::Vulkan => 0,
            wgpu::Backend::Metal | wgpu::Backend::Dx12 => 1,
            wgpu::Backend::Gl => 2,
            _ => 3,
        };
        if forced {
            (0, backend)
        } else if software {
            (
                1,
                if i.backend == wgpu::Backend::Gl {
                    0
                } else {
                    1 + backend
                },
            )
        } else {
            (0, backend)
        }
    };
    Ok(adapters.into_iter().min_by_key(rank).expect("non-empty"))
}
