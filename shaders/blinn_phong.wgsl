// The `blinn_phong` look: ambient + diffuse + specular (each can be shown alone via show_*).

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = facing_normal(in.normal, in.world);
    return vec4<f32>(blinn_phong(n, in.world, obj.color.rgb), 1.0);
}
