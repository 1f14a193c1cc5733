// The `displacement` look: the vertex shader (common.wgsl) moves vertices along their normals by
// the height map, and the surface is shaded like `bump`. Coarse meshes deform; fine ones show the
// bricks standing out of the silhouette.

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let n = bumped_normal(in);
    return vec4<f32>(blinn_phong(n, in.world, obj.color.rgb), 1.0);
}
