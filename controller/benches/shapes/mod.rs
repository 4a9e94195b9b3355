//! Test shapes the benchmarks share.

use controller::Vec3;

/// A UV sphere of about `n` triangles, of `radius` around `center`: its
/// vertices and counter-clockwise triangles.
pub fn uv_sphere(n: usize, center: Vec3, radius: f64) -> (Vec<Vec3>, Vec<[usize; 3]>) {
    let rings = ((n as f64 / 2.0).sqrt().round() as usize).max(2);
    let sectors = (n / (2 * rings)).max(3);
    let mut v = Vec::new();
    for i in 0..=rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..sectors {
            let ph = std::f64::consts::TAU * j as f64 / sectors as f64;
            v.push(center + Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * radius);
        }
    }
    let mut t = Vec::new();
    for i in 0..rings {
        for j in 0..sectors {
            let a = i * sectors + j;
            let b = i * sectors + (j + 1) % sectors;
            let c2 = (i + 1) * sectors + j;
            let d = (i + 1) * sectors + (j + 1) % sectors;
            if i > 0 {
                t.push([a, c2, b]);
            }
            if i + 1 < rings {
                t.push([b, c2, d]);
            }
        }
    }
    (v, t)
}
