// The `diffuse` look: Lambertian shading, L_d = kd (I / r²) max(0, n·l), in the object's colour.

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = facing_normal(in.normal, in.world);
    return vec4<f32>(diffuse_term(n, in.world) * obj.color.rgb, 1.0);
}
