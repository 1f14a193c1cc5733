// The `comic` look: light quantised into a few flat bands, plus halftone dots laid out evenly in
// screen space whose darkness follows the band (the darker the band, the darker the dots), and a
// dark outline where the surface turns away from the eye.

const BANDS: f32 = 4.0;

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = facing_normal(in.normal, in.world);
    let l = normalize(g.light_position.xyz - in.world);
    let v = normalize(g.eye.xyz - in.world);
    // Light level 0..1 from the diffuse cosine: bands are uniform in it.
    let level = clamp(dot(n, l), 0.0, 1.0);
    let band = min(floor(level * BANDS), BANDS - 1.0) / (BANDS - 1.0);
    let tone = 0.25 + 0.75 * band;
    var c = obj.color.rgb * tone;
    // Halftone: one dot per cell; cells scale with the image so the pattern reads at any size.
    let cell = max(3.0, g.viewport.y / 40.0);
    let q = fract(in.clip.xy / cell) - vec2<f32>(0.5);
    let radius = 0.42 * (1.0 - 0.6 * band);
    if length(q) < radius {
        c = c * (0.35 + 0.45 * band);
    }
    if dot(n, v) < 0.2 {
        c = c * 0.15;
    }
    return vec4<f32>(c, 1.0);
}
