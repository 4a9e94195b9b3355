//! The vertices of a collision mesh file (Wavefront OBJ, STL binary or
//! ASCII): all the arm's radii need (a capsule that covers a link covers its
//! vertices' convex hull, hence the link's mesh).

use crate::Vec3;
use std::path::{Path, PathBuf};

/// At most this many vertices are read from one file (a collision mesh of
/// a robot link has hundreds to a few thousand).
pub const MAX_VERTICES: usize = 2_000_000;

/// Why a mesh file gave no vertices.
#[derive(Debug, thiserror::Error)]
pub enum MeshFileError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a mesh this reader knows, or is broken.
    #[error("{file}: {reason}")]
    Format {
        /// The file.
        file: String,
        /// What is wrong.
        reason: String,
    },
}

/// Where a URDF's `filename` points: `package://NAME/REST` is looked for as
/// `DIR/NAME/REST`, then `DIR/REST`, in the URDF's folder and its parents
/// (how pybullet and most tools resolve it without a ROS workspace);
/// `file://PATH` and plain paths are taken relative to the URDF's folder.
pub fn resolve(filename: &str, urdf_dir: &Path) -> PathBuf {
    if let Some(rest) = filename.strip_prefix("package://") {
        let tail = rest.split_once('/').map(|(_, t)| t);
        let mut dir = Some(urdf_dir);
        while let Some(d) = dir {
            let whole = d.join(rest);
            if whole.exists() {
                return whole;
            }
            if let Some(t) = tail
                && d.join(t).exists()
            {
                return d.join(t);
            }
            dir = d.parent();
        }
        return urdf_dir.join(rest);
    }
    let path = filename.strip_prefix("file://").unwrap_or(filename);
    urdf_dir.join(path)
}

/// The vertices of the mesh at `path`, scaled per axis.
pub fn vertices(path: &Path, scale: Vec3) -> Result<Vec<Vec3>, MeshFileError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| MeshFileError::Io { file: file.clone(), source })?;
    let fmt = |reason: String| MeshFileError::Format { file: file.clone(), reason };
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let v = match ext.as_deref() {
        Some("obj") => obj(&bytes).map_err(fmt)?,
        Some("stl") => stl(&bytes).map_err(fmt)?,
        _ => {
            return Err(fmt(
                "not an .obj or .stl mesh (convert it, or give the radii beside the URDF)".into()
            ));
        }
    };
    if v.is_empty() {
        return Err(fmt("has no vertices".into()));
    }
    Ok(v.into_iter().map(|p| p.component_mul(&scale)).collect())
}

fn finite3(x: [f64; 3]) -> Option<Vec3> {
    x.iter().all(|c| c.is_finite()).then(|| Vec3::new(x[0], x[1], x[2]))
}

/// OBJ: every `v x y z` line.
fn obj(bytes: &[u8]) -> Result<Vec<Vec3>, String> {
    let text = String::from_utf8_lossy(bytes);
    let mut out = Vec::new();
    text_vertices(&text, "v", &mut out)?;
    Ok(out)
}

/// Every line `KEYWORD x y z` of a text mesh, into `out`.
fn text_vertices(text: &str, keyword: &str, out: &mut Vec<Vec3>) -> Result<(), String> {
    for (n, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        if it.next() != Some(keyword) {
            continue;
        }
        let mut c = [0.0; 3];
        for x in &mut c {
            *x = it
                .next()
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| format!("line {}: a vertex needs three numbers", n + 1))?;
        }
        let v = finite3(c).ok_or_else(|| format!("line {}: a vertex is not finite", n + 1))?;
        if out.len() == MAX_VERTICES {
            return Err(format!("more than {MAX_VERTICES} vertices"));
        }
        out.push(v);
    }
    Ok(())
}

/// STL: ASCII (`vertex x y z` lines) when it reads as such, else binary
/// (80-byte header, a u32 count, 50 bytes per triangle).
fn stl(bytes: &[u8]) -> Result<Vec<Vec3>, String> {
    let binary_len = |n: usize| n.checked_mul(50).and_then(|b| b.checked_add(84));
    let count = bytes.get(80..84).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize);
    let is_binary = count.is_some_and(|n| binary_len(n) == Some(bytes.len()));
    if !is_binary {
        let text = String::from_utf8_lossy(bytes);
        if text.trim_start().starts_with("solid") {
            return stl_ascii(&text);
        }
        return Err(
            "neither a binary STL (its length does not match its triangle count) nor an ASCII one".into()
        );
    }
    let n = count.unwrap_or(0);
    if n.saturating_mul(3) > MAX_VERTICES {
        return Err(format!("more than {MAX_VERTICES} vertices"));
    }
    let mut out = Vec::with_capacity(3 * n);
    for t in 0..n {
        // Each triangle: a normal, three vertices (f32 × 3 each), 2 bytes.
        let base = 84 + 50 * t + 12;
        for k in 0..3 {
            let at = base + 12 * k;
            let f = |i: usize| {
                let b = &bytes[at + 4 * i..at + 4 * i + 4];
                f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            };
            out.push(
                finite3([f(0), f(1), f(2)]).ok_or_else(|| format!("triangle {t}: a vertex is not finite"))?,
            );
        }
    }
    Ok(out)
}

fn stl_ascii(text: &str) -> Result<Vec<Vec3>, String> {
    let mut out = Vec::new();
    text_vertices(text, "vertex", &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_and_both_stls_give_their_vertices_and_broken_files_say_why() {
        let v = obj(b"# a\nv 1 2 3\nvn 0 0 1\nv -1 0.5 2e-1\nf 1 2 1\n").unwrap_or_default();
        assert_eq!(v, vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(-1.0, 0.5, 0.2)]);
        assert!(obj(b"v 1 2\n").is_err_and(|e| e.contains("line 1")));
        assert!(obj(b"v 1 nan 2\n").is_err());
        let ascii = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n";
        assert_eq!(stl(ascii.as_bytes()).map(|v| v.len()), Ok(3));
        let mut bin = vec![0u8; 80];
        bin.extend_from_slice(&1u32.to_le_bytes());
        for x in [0.0f32, 0.0, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0] {
            bin.extend_from_slice(&x.to_le_bytes());
        }
        bin.extend_from_slice(&[0, 0]);
        let v = stl(&bin).unwrap_or_default();
        assert_eq!(v, vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0), Vec3::new(7.0, 8.0, 9.0)]);
        bin.pop();
        assert!(stl(&bin).is_err(), "a truncated binary STL");
    }
}
