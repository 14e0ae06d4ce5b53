// simrig camera: the key light's shadow map, depth only, drawn before the frame.

struct ShadowU {
    light_clip_from_camera: mat4x4<f32>,
};

struct ObjectU {
    camera_from_object: mat4x4<f32>,
};

@group(0) @binding(0) var<uniform> shadow: ShadowU;
@group(1) @binding(0) var<uniform> obj: ObjectU;

@vertex
fn vs_shadow(@location(0) pos: vec3<f32>) -> @builtin(position) vec4<f32> {
    return shadow.light_clip_from_camera * obj.camera_from_object * vec4<f32>(pos, 1.0);
}
