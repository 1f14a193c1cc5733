// The `bump` look: Blinn-Phong with the normal perturbed by the height map; geometry unchanged.

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = bumped_normal(in);
    return vec4<f32>(blinn_phong(n, in.world, obj.color.rgb), 1.0);
}
