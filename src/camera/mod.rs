//! The virtual camera: a headless wgpu renderer (a real GPU when present, else Mesa's software
//! Vulkan), an OpenCV pinhole model whose projection matrix is derived from K exactly, and a
//! metallic-roughness (GGX / Cook-Torrance) shader with reflections of a procedural studio
//! environment, so that brass looks like brass. Renders colour, depth and an instance-id target
//! (for masks) in one pass. A lens's plumb-bob distortion is applied to the pinhole render, and
//! taken out again (rectified) before the pose net.

mod context;
mod distortion;
mod environment;
mod intrinsics;
mod objects;
pub mod reference;
mod renderer;
mod resources;

pub use context::{CameraError, GpuContext};
pub use distortion::{Distortion, PixelMap};
pub use environment::prefetch as prefetch_environment;
pub use intrinsics::Intrinsics;
pub use renderer::{
    Background, Frame, Light, Material, Occluder, Pattern, PendingFrame, RenderObject, Renderer,
    SHADOW_SOFTNESS, SceneSetup, ShadowFocus, ToneCurve, bounding_sphere,
};
