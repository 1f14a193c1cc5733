// The `mirror` look: reflect the view ray about the normal and sample the environment cube map
// in that direction (the environment is treated as infinitely far away).

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = facing_normal(in.normal, in.world);
    let incoming = normalize(in.world - g.eye.xyz);
    let r = reflect(incoming, n);
    return vec4<f32>(textureSample(environment, linear_sampler, r).rgb, 1.0);
}
