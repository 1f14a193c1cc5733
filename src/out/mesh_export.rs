//! Meshes as files for other tools (Blender, figures): Wavefront OBJ (text) and PLY (binary,
//! little-endian), one file per cloth frame and one for the colliders, each written atomically.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use glam::DVec3;

use crate::lab::ViewSpec;
use crate::out::atomic::AtomicFile;
use crate::render::mesh::{collider_mesh, Mesh};
use crate::sim::Collider;

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Obj,
    Ply,
}

impl Format {
    /// The file extension, without the dot.
    pub fn ext(self) -> &'static str {
        match self {
            Format::Obj => "obj",
            Format::Ply => "ply",
        }
    }

    /// The name people know it by.
    pub fn name(self) -> &'static str {
        match self {
            Format::Obj => "OBJ",
            Format::Ply => "PLY",
        }
    }

    /// Writes `parts` (named meshes) as one file of this format, `comment` in its header.
    pub fn write(
        self,
        w: &mut impl Write,
        comment: &str,
        parts: &[(&str, &Mesh)],
    ) -> io::Result<()> {
        match self {
            Format::Obj => write_obj(w, comment, parts),
            Format::Ply => write_ply(w, comment, parts),
        }
    }
}

/// The texture coordinate a file stores: OBJ and PLY put v = 0 at the bottom of the image (as
/// Blender does), the renderer at the top, so v is flipped to keep the texture the same way up.
fn file_uv(uv: [f32; 2]) -> [f32; 2] {
    [uv[0], 1.0 - uv[1]]
}

/// OBJ text: one `o` object per part, then its `v`, `vt`, `vn` and `f` lines. Numbers are f32
/// `Display`, the shortest text that reads back as the same f32.
pub fn write_obj(w: &mut impl Write, comment: &str, parts: &[(&str, &Mesh)]) -> io::Result<()> {
    writeln!(w, "# {comment}")?;
    // OBJ indices count from 1 over the whole file, not per object.
    let mut base = 1;
    for (name, mesh) in parts {
        writeln!(w, "o {name}")?;
        for v in &mesh.vertices {
            let [x, y, z] = v.position;
            writeln!(w, "v {x} {y} {z}")?;
        }
        for v in &mesh.vertices {
            let [s, t] = file_uv(v.uv);
            writeln!(w, "vt {s} {t}")?;
        }
        for v in &mesh.vertices {
            let [x, y, z] = v.normal;
            writeln!(w, "vn {x} {y} {z}")?;
        }
        for t in mesh.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| i as usize + base);
            writeln!(w, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")?;
        }
        base += mesh.vertices.len();
    }
    Ok(())
}

/// Binary little-endian PLY: `x y z nx ny nz s t` as floats per vertex, triangles as
/// `list uchar int`. PLY has no objects, so the parts are one mesh; a header comment names each
/// part's vertex range.
pub fn write_ply(w: &mut impl Write, comment: &str, parts: &[(&str, &Mesh)]) -> io::Result<()> {
    let vertices: usize = parts.iter().map(|(_, m)| m.vertices.len()).sum();
    let faces: usize = parts.iter().map(|(_, m)| m.indices.len() / 3).sum();
    let mut header = format!("ply\nformat binary_little_endian 1.0\ncomment {comment}\n");
    let mut base = 0;
    for (name, mesh) in parts {
        let end = base + mesh.vertices.len();
        header += &format!("comment {name}: vertices {base}..{end}\n");
        base = end;
    }
    header += &format!("element vertex {vertices}\n");
    for p in ["x", "y", "z", "nx", "ny", "nz", "s", "t"] {
        header += &format!("property float {p}\n");
    }
    header +=
        &format!("element face {faces}\nproperty list uchar int vertex_indices\nend_header\n");
    w.write_all(header.as_bytes())?;
    for (_, mesh) in parts {
        for v in &mesh.vertices {
            let [s, t] = file_uv(v.uv);
            for x in v.position.iter().chain(&v.normal).chain(&[s, t]) {
                w.write_all(&x.to_le_bytes())?;
            }
        }
    }
    let mut base = 0;
    for (_, mesh) in parts {
        for t in mesh.indices.chunks_exact(3) {
            w.write_all(&[3])?;
            for &i in t {
                let i = i32::try_from(i as usize + base).map_err(|_| {
                    io::Error::new(io::ErrorKind::InvalidInput, "too many vertices for PLY")
                })?;
                w.write_all(&i.to_le_bytes())?;
            }
        }
        base += mesh.vertices.len();
    }
    Ok(())
}

/// The colliders' true surfaces, as the renderer meshes them but without its inset, named by
/// kind and place in the lab (`sphere_0`, `plane_1`, ...). An infinite plane is cut to the
/// renderer's square around the point of the plane nearest `focus`.
pub fn collider_parts(
    colliders: &[Collider],
    view: &ViewSpec,
    focus: DVec3,
) -> Vec<(String, Mesh)> {
    colliders
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let kind = c.shape().table();
            let mesh = collider_mesh(c, view.sphere_lat, view.sphere_lon, focus);
            (format!("{kind}_{k}"), mesh)
        })
        .collect()
}

/// The colliders' file in an export folder, without its extension.
pub const COLLIDERS_STEM: &str = "colliders";

/// A folder receiving one format's files: `cloth_0000.EXT` … one per frame, numbered with as
/// many digits as the last frame needs (at least 4) so that they sort, and `colliders.EXT`.
pub struct ExportDir {
    dir: PathBuf,
    format: Format,
    digits: usize,
    frames: u32,
    files: u32,
    bytes: u64,
}

impl ExportDir {
    /// Creates the folder (and its parents) when missing, for `frames` frames.
    pub fn create(dir: &Path, format: Format, frames: u32) -> Result<ExportDir, String> {
        if dir.exists() && !dir.is_dir() {
            return Err(format!("{}: not a folder", dir.display()));
        }
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(ExportDir {
            dir: dir.to_path_buf(),
            format,
            digits: frames.saturating_sub(1).to_string().len().max(4),
            frames,
            files: 0,
            bytes: 0,
        })
    }

    /// Frame files in the folder that this export did not write (left by a longer or older
    /// one), sorted: a sequence import would take them for frames of this one.
    pub fn stale_frames(&self) -> Vec<String> {
        let ours: std::collections::HashSet<String> =
            (0..self.frames).map(|k| self.frame_name(k)).collect();
        let ext = format!(".{}", self.format.ext());
        let mut stale: Vec<String> = std::fs::read_dir(&self.dir)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|n| {
                let number = n.strip_prefix("cloth_").and_then(|n| n.strip_suffix(&ext));
                number.is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
                    && !ours.contains(n)
            })
            .collect();
        stale.sort();
        stale
    }

    /// The name of frame `k`'s file.
    pub fn frame_name(&self, k: u32) -> String {
        format!("cloth_{k:0w$}.{}", self.format.ext(), w = self.digits)
    }

    /// The name of the colliders' file.
    pub fn colliders_name(&self) -> String {
        format!("{COLLIDERS_STEM}.{}", self.format.ext())
    }

    /// Writes frame `k`, showing time `t`, as the file `frame_name(k)`.
    pub fn write_frame(&mut self, k: u32, t: f64, cloth: &Mesh) -> Result<(), String> {
        let comment = format!("clothlab cloth, frame {k}, t = {t} s");
        self.write(&self.frame_name(k), &comment, &[("cloth", cloth)])
    }

    /// Writes the colliders as the file `colliders_name()`.
    pub fn write_colliders(&mut self, parts: &[(String, Mesh)]) -> Result<(), String> {
        let parts: Vec<(&str, &Mesh)> = parts.iter().map(|(n, m)| (n.as_str(), m)).collect();
        self.write(&self.colliders_name(), "clothlab colliders", &parts)
    }

    fn write(&mut self, name: &str, comment: &str, parts: &[(&str, &Mesh)]) -> Result<(), String> {
        let path = self.dir.join(name);
        let why = |e: io::Error| format!("{}: {e}", path.display());
        let mut file = AtomicFile::create(&path).map_err(why)?;
        self.format.write(&mut file, comment, parts).map_err(why)?;
        file.commit().map_err(why)?;
        self.files += 1;
        self.bytes += std::fs::metadata(&path).map_or(0, |m| m.len());
        Ok(())
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The format.
    pub fn format(&self) -> Format {
        self.format
    }

    /// Files written so far.
    pub fn files(&self) -> u32 {
        self.files
    }

    /// Bytes written so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::mesh::Vertex;

    /// One triangle with distinct, awkward numbers (a third has no short decimal form).
    fn triangle() -> Mesh {
        let v = |p: [f32; 3], uv: [f32; 2]| Vertex {
            position: p,
            normal: [0.0, 0.0, 1.0],
            uv,
            tangent: [1.0, 0.0, 0.0, 1.0],
        };
        Mesh {
            vertices: vec![
                v([1.0 / 3.0, -0.0, 1e-8], [0.0, 0.0]),
                v([1.0, 0.0, 0.0], [1.0, 0.25]),
                v([0.0, 1.0, 0.0], [0.0, 1.0]),
            ],
            indices: vec![0, 1, 2],
        }
    }

    #[test]
    fn obj_numbers_round_trip_and_indices_count_over_the_file() {
        let (a, b) = (triangle(), triangle());
        let mut out = Vec::new();
        write_obj(&mut out, "test", &[("a", &a), ("b", &b)]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let first_v = text.lines().find(|l| l.starts_with("v ")).unwrap();
        let xyz: Vec<f32> = first_v[2..]
            .split(' ')
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(xyz, a.vertices[0].position);
        assert!(text.contains("\nvt 1 0.75\n"), "v flipped: {text}");
        let faces: Vec<&str> = text.lines().filter(|l| l.starts_with("f ")).collect();
        assert_eq!(faces, ["f 1/1/1 2/2/2 3/3/3", "f 4/4/4 5/5/5 6/6/6"]);
        assert_eq!(text.matches("\no ").count(), 2);
    }

    #[test]
    fn ply_is_a_header_then_exactly_the_binary_body() {
        let m = triangle();
        let mut out = Vec::new();
        write_ply(&mut out, "test", &[("cloth", &m)]).unwrap();
        let end = b"end_header\n";
        let at = out.windows(end.len()).position(|w| w == end).unwrap() + end.len();
        let header = std::str::from_utf8(&out[..at]).unwrap();
        assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
        assert!(header.contains("element vertex 3\n") && header.contains("element face 1\n"));
        let body = &out[at..];
        assert_eq!(body.len(), 3 * 8 * 4 + (1 + 3 * 4));
        let x = f32::from_le_bytes(body[0..4].try_into().unwrap());
        assert_eq!(x, 1.0 / 3.0);
        assert_eq!(&body[96..], [3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    }

    #[test]
    fn frame_names_sort_with_enough_digits() {
        let dir = tempfile::tempdir().unwrap();
        let small = ExportDir::create(dir.path(), Format::Obj, 19).unwrap();
        assert_eq!(small.frame_name(7), "cloth_0007.obj");
        let big = ExportDir::create(&dir.path().join("new/deeper"), Format::Ply, 12_001).unwrap();
        assert_eq!(big.frame_name(7), "cloth_00007.ply");
        assert_eq!(big.colliders_name(), "colliders.ply");
        assert!(dir.path().join("new/deeper").is_dir());
        let file = dir.path().join("file");
        std::fs::write(&file, "").unwrap();
        let e = ExportDir::create(&file, Format::Obj, 1).err().unwrap();
        assert_eq!(e, format!("{}: not a folder", file.display()));
    }

    #[test]
    fn frames_left_by_an_earlier_export_are_found() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "cloth_0001.obj",
            "cloth_0002.obj",
            "cloth_12.obj",
            "cloth_0003.ply",
        ] {
            std::fs::write(dir.path().join(name), "").unwrap();
        }
        std::fs::write(dir.path().join("cloth_notes.obj"), "").unwrap();
        let d = ExportDir::create(dir.path(), Format::Obj, 2).unwrap();
        assert_eq!(d.stale_frames(), ["cloth_0002.obj", "cloth_12.obj"]);
    }
}
