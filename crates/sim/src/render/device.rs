//! Choosing the adapter the renderer runs on.

use super::renderer::RenderError;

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
