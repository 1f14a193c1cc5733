// The `texture` look: the colour texture sampled at the vertex UVs, unlit (as the course does).

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return vec4<f32>(textureSample(color_texture, linear_sampler, in.uv).rgb, 1.0);
}
