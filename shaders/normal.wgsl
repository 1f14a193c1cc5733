// The `normal` look: the surface normal as a colour, rgb = n · 0.5 + 0.5 (no lighting). Like the
// lit looks it shows the normal of the side facing the eye, so cloth reads the same from both sides.

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(facing_normal(in.normal, in.world) * 0.5 + vec3<f32>(0.5), 1.0);
}
