//! The software renderer: a supersampled z-buffer rasterizer under the
//! canonical camera, Lambert plus ambient light, per-material colours with
//! procedural texture noise, random backgrounds, and the exact object mask.
//!
//! Rasterisation is deferred: the first pass keeps, per subsample, the
//! nearest triangle and its perspective-correct barycentrics; the second
//! shades each visible subsample once. A pixel's colour averages its
//! subsamples over the background; it belongs to the mask when at least half
//! of its subsamples are covered (the same rule [`Render::coverage`] exposes).

use glam::Vec3;
use procgen3d_core::camera::Camera;
use procgen3d_core::rng::Rng;

use crate::mesh::{Material, Mesh};
use crate::noise;

/// What lies behind the object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Background {
    /// One colour.
    Solid([f32; 3]),
    /// Vertical gradient from top to bottom colour.
    Gradient([f32; 3], [f32; 3]),
    /// Value noise between two colours at a spatial frequency (cycles per image).
    Noise([f32; 3], [f32; 3], f32, u32),
}

/// Render settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Output width and height in pixels.
    pub size: u32,
    /// Subsamples per pixel side (2 → 4 samples per pixel).
    pub supersample: u32,
    /// Background.
    pub background: Background,
    /// Direction towards the light (normalised inside).
    pub light: Vec3,
    /// Ambient term.
    pub ambient: f32,
    /// Diffuse intensity.
    pub diffuse: f32,
    /// Multiplies every material colour (colour jitter).
    pub tint: [f32; 3],
    /// Seed of the texture noise.
    pub texture_seed: u32,
}

impl RenderOptions {
    /// A neutral studio setup: light grey gradient, light from the upper left front.
    pub fn studio(size: u32) -> RenderOptions {
        RenderOptions {
            size,
            supersample: 2,
            background: Background::Gradient([0.85, 0.86, 0.88], [0.60, 0.62, 0.65]),
            light: Vec3::new(-0.5, 0.8, 0.6),
            ambient: 0.35,
            diffuse: 0.75,
            tint: [1.0; 3],
            texture_seed: 1,
        }
    }

    /// A random setup for training data: background kind and colours, light
    /// direction and strength, and colour jitter all drawn from `rng`.
    pub fn random(rng: &mut Rng, size: u32) -> RenderOptions {
        let colour = |rng: &mut Rng| [rng.f32(), rng.f32(), rng.f32()];
        let background = match rng.range(0, 3) {
            0 => Background::Solid(colour(rng)),
            1 => Background::Gradient(colour(rng), colour(rng)),
            _ => Background::Noise(colour(rng), colour(rng), 2.0 + 8.0 * rng.f32(), rng.next_u32()),
        };
        let light = Vec3::new(rng.f32() * 1.6 - 0.8, 0.5 + rng.f32() * 0.5, 0.2 + rng.f32() * 0.8);
        let jitter = |rng: &mut Rng| 0.85 + 0.3 * rng.f32();
        RenderOptions {
            size,
            supersample: 2,
            background,
            light,
            ambient: 0.25 + 0.2 * rng.f32(),
            diffuse: 0.6 + 0.35 * rng.f32(),
            tint: [jitter(rng), jitter(rng), jitter(rng)],
            texture_seed: rng.next_u32(),
        }
    }
}

/// A rendered image with its mask.
#[derive(Clone, Debug, PartialEq)]
pub struct Render {
    /// Width and height.
    pub size: u32,
    /// sRGB pixels, row-major from the top.
    pub rgb: Vec<[u8; 3]>,
    /// Covered subsamples per pixel (0 ..= supersample²).
    pub coverage: Vec<u8>,
    /// Subsamples per pixel.
    pub samples: u8,
}

impl Render {
    /// The object mask: at least half of a pixel's subsamples covered.
    pub fn mask(&self) -> Vec<bool> {
        self.coverage
            .iter()
            .map(|&c| 2 * c as u32 >= self.samples as u32 && c > 0)
            .collect()
    }

    /// The model's input: RGB with the background zeroed, and the mask as
    /// the fourth channel (0 or 255).
    pub fn model_input(&self) -> Vec<[u8; 4]> {
        self.rgb
            .iter()
            .zip(self.mask())
            .map(|(c, m)| if m { [c[0], c[1], c[2], 255] } else { [0, 0, 0, 0] })
            .collect()
    }
}

fn to_srgb(v: f32) -> u8 {
    (v.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + 0.5) as u8
}

fn background_at(bg: &Background, x: f32, y: f32) -> [f32; 3] {
    let mix = |a: [f32; 3], b: [f32; 3], t: f32| {
        [
            a[0] + (b[0] - a[0]) * t,
            a[1] + (b[1] - a[1]) * t,
            a[2] + (b[2] - a[2]) * t,
        ]
    };
    match *bg {
        Background::Solid(c) => c,
        Background::Gradient(a, b) => mix(a, b, y),
        Background::Noise(a, b, f, seed) => mix(a, b, noise::fbm3([x * f, y * f, 0.5], seed)),
    }
}

/// Texture frequency (cycles per normalised unit) and contrast of a material.
fn texture(m: Material) -> (f32, f32) {
    match m {
        Material::CactusSkin => (14.0, 0.35),
        Material::Spine => (40.0, 0.2),
        Material::Bark => (30.0, 0.5),
        Material::Leaf => (6.0, 0.45),
        Material::Needle => (9.0, 0.35),
        Material::Concrete => (25.0, 0.25),
        Material::Steel => (8.0, 0.15),
        Material::Cable => (4.0, 0.1),
    }
}

struct Vert {
    sx: f32,
    sy: f32,
    inv_z: f32,
}

/// Renders `mesh` under the canonical camera.
pub fn render(mesh: &Mesh, opts: &RenderOptions) -> Render {
    let cam = Camera::canonical();
    let ss = opts.supersample.max(1);
    let big = (opts.size * ss) as usize;
    let mut depth = vec![0.0f32; big * big]; // 1/z, 0 = empty
    let mut hit = vec![(u32::MAX, 0u32, 0.0f32, 0.0f32); big * big]; // (part, triangle, b1, b2)
    let verts: Vec<Vec<Option<Vert>>> = mesh
        .parts
        .iter()
        .map(|part| {
            part.positions
                .iter()
                .map(|p| {
                    cam.project(*p).map(|q| {
                        let (sx, sy) = Camera::ndc_to_pixel(q.x, q.y, big as u32);
                        Vert {
                            sx,
                            sy,
                            inv_z: 1.0 / q.depth,
                        }
                    })
                })
                .collect()
        })
        .collect();
    for (pi, part) in mesh.parts.iter().enumerate() {
        for (ti, t) in part.triangles.iter().enumerate() {
            let (Some(a), Some(b), Some(c)) = (
                &verts[pi][t[0] as usize],
                &verts[pi][t[1] as usize],
                &verts[pi][t[2] as usize],
            ) else {
                continue;
            };
            let area = (b.sx - a.sx) * (c.sy - a.sy) - (b.sy - a.sy) * (c.sx - a.sx);
            if area.abs() < 1e-12 {
                continue;
            }
            let x0 = a.sx.min(b.sx).min(c.sx).floor().max(0.0) as usize;
            let x1 = (a.sx.max(b.sx).max(c.sx).ceil() as isize).clamp(0, big as isize) as usize;
            let y0 = a.sy.min(b.sy).min(c.sy).floor().max(0.0) as usize;
            let y1 = (a.sy.max(b.sy).max(c.sy).ceil() as isize).clamp(0, big as isize) as usize;
            let inv_area = 1.0 / area;
            for y in y0..y1 {
                let py = y as f32 + 0.5;
                for x in x0..x1 {
                    let px = x as f32 + 0.5;
                    let w0 = ((b.sx - px) * (c.sy - py) - (b.sy - py) * (c.sx - px)) * inv_area;
                    let w1 = ((c.sx - px) * (a.sy - py) - (c.sy - py) * (a.sx - px)) * inv_area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let iz = w0 * a.inv_z + w1 * b.inv_z + w2 * c.inv_z;
                    let k = y * big + x;
                    if iz > depth[k] {
                        depth[k] = iz;
                        // Perspective-correct weights of vertices b and c.
                        let pb = w1 * b.inv_z / iz;
                        let pc = w2 * c.inv_z / iz;
                        hit[k] = (pi as u32, ti as u32, pb, pc);
                    }
                }
            }
        }
    }
    let normals: Vec<Vec<Vec3>> = mesh.parts.iter().map(|p| p.normals()).collect();
    let light = opts.light.normalize_or(Vec3::Y);
    let size = opts.size as usize;
    let mut rgb = vec![[0u8; 3]; size * size];
    let mut coverage = vec![0u8; size * size];
    for py in 0..size {
        for px in 0..size {
            let (mut acc, mut covered) = ([0.0f32; 3], 0u8);
            for sy in 0..ss as usize {
                for sx in 0..ss as usize {
                    let k = (py * ss as usize + sy) * big + px * ss as usize + sx;
                    let (pi, ti, pb, pc) = hit[k];
                    if pi == u32::MAX {
                        continue;
                    }
                    covered += 1;
                    let part = &mesh.parts[pi as usize];
                    let t = part.triangles[ti as usize];
                    let pa = 1.0 - pb - pc;
                    let [p0, p1, p2] = t.map(|i| part.positions[i as usize]);
                    let [n0, n1, n2] = t.map(|i| normals[pi as usize][i as usize]);
                    let pos = p0 * pa + p1 * pb + p2 * pc;
                    let mut n = (n0 * pa + n1 * pb + n2 * pc).normalize_or(Vec3::Y);
                    if n.dot(cam.eye - pos) < 0.0 {
                        n = -n; // two-sided lighting for thin parts
                    }
                    let (freq, contrast) = texture(part.material);
                    let q = pos * freq;
                    let tex = 1.0 + contrast * (noise::fbm3(q.to_array(), opts.texture_seed) - 0.5);
                    let shade = opts.ambient + opts.diffuse * n.dot(light).max(0.0);
                    let base = part.material.base_color();
                    for ch in 0..3 {
                        acc[ch] += base[ch] * opts.tint[ch] * tex * shade;
                    }
                }
            }
            let total = (ss * ss) as f32;
            let bg = background_at(
                &opts.background,
                (px as f32 + 0.5) / size as f32,
                (py as f32 + 0.5) / size as f32,
            );
            let empty = total - covered as f32;
            let i = py * size + px;
            rgb[i] = [0, 1, 2].map(|ch| to_srgb((acc[ch] + bg[ch] * empty) / total));
            coverage[i] = covered;
        }
    }
    Render {
        size: opts.size,
        rgb,
        coverage,
        samples: (ss * ss) as u8,
    }
}
