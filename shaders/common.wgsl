// Shared by every look: the frame's and the object's uniforms, the textures, the vertex shader
// (which also performs displacement mapping when the object asks for it) and lighting helpers.
// The renderer prepends this file to each look's file before compiling.

struct Globals {
    view_proj: mat4x4<f32>,
    // xyz: camera position
    eye: vec4<f32>,
    light_position: vec4<f32>,
    light_intensity: vec4<f32>,
    // ka, Ia, kd, ks
    coeffs: vec4<f32>,
    // shininess p, normal scale kn, height scale kh, unused
    params: vec4<f32>,
    // show ambient, diffuse, specular (1 or 0), unused
    show: vec4<f32>,
    // viewport width, height in pixels
    viewport: vec4<f32>,
};

struct Object {
    // linear RGB
    color: vec4<f32>,
    // y: 1 to displace vertices (the displacement look on cloth and solids); x, z, w unused
    flags: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var color_texture: texture_2d<f32>;
@group(0) @binding(2) var linear_sampler: sampler;
@group(0) @binding(3) var height_map: texture_2d<f32>;
@group(0) @binding(4) var environment: texture_cube<f32>;
@group(1) @binding(0) var<uniform> obj: Object;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) tangent: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) tangent: vec4<f32>,
};

// Height in 0..1 at uv (red channel of the height map).
fn height_at(uv: vec2<f32>) -> f32 {
    return textureSampleLevel(height_map, linear_sampler, uv, 0.0).r;
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    var p = v.position;
    if obj.flags.y > 0.5 {
        // Displacement mapping: move the vertex along its normal by h(uv) · kh.
        p = p + v.normal * height_at(v.uv) * g.params.z;
    }
    out.clip = g.view_proj * vec4<f32>(p, 1.0);
    out.world = p;
    out.normal = v.normal;
    out.uv = v.uv;
    out.tangent = v.tangent;
    return out;
}

// The interpolated normal, turned towards the viewer: cloth has two sides and both are lit.
fn facing_normal(n: vec3<f32>, world: vec3<f32>) -> vec3<f32> {
    let nn = normalize(n);
    let to_eye = g.eye.xyz - world;
    return select(-nn, nn, dot(nn, to_eye) >= 0.0);
}

// I / r² at a point: the light's intensity falls off with the squared distance.
fn irradiance(world: vec3<f32>) -> vec3<f32> {
    let d = g.light_position.xyz - world;
    return g.light_intensity.xyz / dot(d, d);
}

// L_d = kd (I / r²) max(0, n·l)
fn diffuse_term(n: vec3<f32>, world: vec3<f32>) -> vec3<f32> {
    let l = normalize(g.light_position.xyz - world);
    return g.coeffs.z * irradiance(world) * max(0.0, dot(n, l));
}

// L_s = ks (I / r²) max(0, n·h)^p with h the half vector of light and view directions.
fn specular_term(n: vec3<f32>, world: vec3<f32>) -> vec3<f32> {
    let l = normalize(g.light_position.xyz - world);
    let v = normalize(g.eye.xyz - world);
    let h = normalize(l + v);
    return g.coeffs.w * irradiance(world) * pow(max(0.0, dot(n, h)), g.params.x);
}

// L = ka Ia + L_s + L_d, each term switchable (the write-up shows them one at a time).
fn blinn_phong(n: vec3<f32>, world: vec3<f32>, albedo: vec3<f32>) -> vec3<f32> {
    let ambient = vec3<f32>(g.coeffs.x * g.coeffs.y) * albedo * g.show.x;
    let diffuse = diffuse_term(n, world) * albedo * g.show.y;
    let specular = specular_term(n, world) * g.show.z;
    return ambient + diffuse + specular;
}

// Bump mapping: perturb the normal by the height map's slope in the TBN frame.
// du = (h(u + 1/w, v) − h(u, v)) · kh · kn, dv likewise, n_o = (−du, −dv, 1), n_d = TBN n_o.
fn bumped_normal(in: VertexOut) -> vec3<f32> {
    let n = normalize(in.normal);
    let t = normalize(in.tangent.xyz - n * dot(n, in.tangent.xyz));
    let b = cross(n, t) * in.tangent.w;
    let size = vec2<f32>(textureDimensions(height_map));
    let h = height_at(in.uv);
    let k = g.params.z * g.params.y;
    let du = (height_at(in.uv + vec2<f32>(1.0 / size.x, 0.0)) - h) * k;
    let dv = (height_at(in.uv + vec2<f32>(0.0, 1.0 / size.y)) - h) * k;
    let n_o = vec3<f32>(-du, -dv, 1.0);
    let nd = mat3x3<f32>(t, b, n) * n_o;
    return facing_normal(nd, in.world);
}

// Plain objects (the plane, and colliders under the wireframe look): ambient + diffuse. They have
// a pipeline of their own rather than a branch in each look: on Mesa 22.3's lavapipe a fragment
// shader that branches on a uniform between two lit paths leaks memory on every draw.
fn plain_color(in: VertexOut) -> vec4<f32> {
    let n = facing_normal(in.normal, in.world);
    let albedo = obj.color.rgb;
    let c = vec3<f32>(g.coeffs.x * g.coeffs.y) * albedo + diffuse_term(n, in.world) * albedo;
    return vec4<f32>(c, 1.0);
}

@fragment
fn fs_plain(in: VertexOut) -> @location(0) vec4<f32> {
    return plain_color(in);
}
