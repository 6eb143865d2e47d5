//! Decoded assets and renders: every part closed and wound outward, the
//! exported formats well formed, the mask equal to the render's coverage, and
//! the silhouette fitted to 90% of the image.

use procgen3d::dataset;
use procgen3d::mesh::check::closed_and_outward;
use procgen3d::mesh::export::{glb, ply};
use procgen3d::mesh::{decode, DecodeOptions, Material};
use procgen3d::render::{render, Background, RenderOptions};
use procgen3d_core::graph::Category;

const PLANTS: [Category; 5] = Category::ALL;

#[test]
fn every_part_is_closed_and_outward() {
    for category in PLANTS {
        for seed in 0..12 {
            let s = dataset::sample(category, seed, 32).unwrap();
            let mesh = decode(&s.graph, &DecodeOptions::auto());
            assert!(mesh.triangle_count() > 0);
            for part in &mesh.parts {
                closed_and_outward(part).unwrap_or_else(|e| panic!("{} seed {seed}: {e}", category.name()));
            }
            let materials: Vec<Material> = mesh.parts.iter().map(|p| p.material).collect();
            let expected: &[Material] = match category {
                Category::Cactus => &[Material::CactusSkin, Material::Spine],
                Category::Tree => &[Material::Bark],
                Category::LeafyTree => &[Material::Bark, Material::Leaf],
                Category::Pine => &[Material::Bark, Material::Needle],
                Category::Bridge => &[],
            };
            if category == Category::Bridge {
                assert!(materials.contains(&Material::Concrete), "seed {seed}: {materials:?}");
            } else {
                assert_eq!(materials, expected, "{} seed {seed}", category.name());
            }
        }
    }
}

/// A closedness check written apart from the decoder's own
/// ([`closed_and_outward`] works on vertex indices): vertices are welded by
/// their exact position first, so two solids that share faces, edges or a
/// ring (which no index check sees) fail. Then every directed edge of a
/// part must be used once and its reverse once (closed, consistently
/// wound), no triangle may be degenerate after welding, and each welded
/// piece must enclose positive volume (wound outward).
fn welded_closed(part: &procgen3d::mesh::Part) -> Result<(), String> {
    use std::collections::HashMap;
    let mut id: HashMap<[u32; 3], u32> = HashMap::new();
    let welded: Vec<u32> = part
        .positions
        .iter()
        .map(|p| {
            let n = id.len() as u32;
            *id.entry(p.to_array().map(f32::to_bits)).or_insert(n)
        })
        .collect();
    let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &part.triangles {
        let w = t.map(|i| welded[i as usize]);
        if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
            return Err(format!("triangle {t:?} is degenerate after welding"));
        }
        for k in 0..3 {
            *uses.entry((w[k], w[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &uses {
        let back = uses.get(&(b, a)).copied().unwrap_or(0);
        if n != 1 || back != 1 {
            return Err(format!(
                "welded edge {a}->{b} is used {n} times, its reverse {back} times"
            ));
        }
    }
    let mut up: Vec<u32> = (0..id.len() as u32).collect();
    fn root(up: &mut [u32], mut x: u32) -> u32 {
        while up[x as usize] != x {
            up[x as usize] = up[up[x as usize] as usize];
            x = up[x as usize];
        }
        x
    }
    for t in &part.triangles {
        let r = root(&mut up, welded[t[0] as usize]);
        for &v in &t[1..] {
            let q = root(&mut up, welded[v as usize]);
            up[q as usize] = r;
        }
    }
    let mut volume: HashMap<u32, f64> = HashMap::new();
    for t in &part.triangles {
        let [a, b, c] = t.map(|i| part.positions[i as usize].as_dvec3());
        *volume.entry(root(&mut up, welded[t[0] as usize])).or_default() += a.dot(b.cross(c)) / 6.0;
    }
    match volume.values().find(|&&v| v <= 0.0) {
        Some(v) => Err(format!("a welded piece has volume {v:e}")),
        None => Ok(()),
    }
}

/// Checks every part of seed `seed`'s decoded asset with [`welded_closed`].
fn assert_welded_closed(category: Category, seed: u64) {
    let graph = procgen3d::generators::sample(category, seed).unwrap();
    let mesh = decode(&graph, &DecodeOptions::auto());
    assert!(mesh.triangle_count() > 0, "{} seed {seed}: empty mesh", category.name());
    for part in &mesh.parts {
        welded_closed(part)
            .unwrap_or_else(|e| panic!("{} seed {seed}, {}: {e}", category.name(), part.material.name()));
    }
}

/// 200 fixed seeds of every category (the test split's first 200, which
/// hold bridge 9601, once decoded with coincident caps), plus one seed drawn
/// afresh each run and printed, so a failure names what to rerun.
#[test]
fn every_part_of_200_assets_per_category_is_closed_when_welded() {
    let extra = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64 % 9_600);
    eprintln!("welded closedness: seeds 9600..9800 and train seed {extra}");
    for category in Category::ALL {
        for seed in (9600..9800).chain([extra]) {
            assert_welded_closed(category, seed);
        }
    }
}

#[test]
fn the_welded_checker_rejects_coincident_solids() {
    let graph = procgen3d::generators::sample(Category::Cactus, 3).unwrap();
    let mesh = decode(&graph, &DecodeOptions::auto());
    let mut part = mesh.parts[0].clone();
    assert!(welded_closed(&part).is_ok());
    // A copy of the whole part on top of itself: closed by indices, but
    // every welded edge is used twice.
    let n = part.positions.len() as u32;
    part.positions.extend_from_within(..);
    let copies: Vec<[u32; 3]> = part.triangles.iter().map(|t| t.map(|i| i + n)).collect();
    part.triangles.extend(copies);
    assert!(closed_and_outward(&part).is_ok());
    assert!(welded_closed(&part).unwrap_err().contains("used 2 times"));
}

#[test]
fn the_checker_rejects_open_and_inverted_meshes() {
    let s = dataset::sample(Category::Cactus, 5, 32).unwrap();
    let mesh = decode(&s.graph, &DecodeOptions::auto());
    let mut open = mesh.parts[0].clone();
    open.triangles.pop();
    assert!(closed_and_outward(&open).is_err());
    let mut inverted = mesh.parts[0].clone();
    for t in &mut inverted.triangles {
        t.swap(1, 2);
    }
    assert!(closed_and_outward(&inverted).unwrap_err().contains("volume"));
}

#[test]
fn mask_is_the_render_coverage() {
    // Render the same asset over black and over white: a pixel's colour moves
    // with the background by exactly its uncovered fraction, so the mask (at
    // least half covered) is where the two renders differ by at most half.
    for category in PLANTS {
        let s = dataset::sample(category, 7, 96).unwrap();
        let mesh = decode(&s.graph, &DecodeOptions::auto());
        let mut opts = RenderOptions::studio(96);
        opts.background = Background::Solid([0.0; 3]);
        let black = render(&mesh, &opts);
        opts.background = Background::Solid([1.0; 3]);
        let white = render(&mesh, &opts);
        assert_eq!(black.coverage, white.coverage);
        let mask = black.mask();
        let mut inside = 0;
        for (i, &inside_mask) in mask.iter().enumerate() {
            let spread = (0..3)
                .map(|c| white.rgb[i][c] as i32 - black.rgb[i][c] as i32)
                .max()
                .unwrap();
            assert!((0..=255).contains(&spread));
            if black.coverage[i] == 0 {
                assert_eq!(
                    spread,
                    255,
                    "{}: empty pixel {i} is not pure background",
                    category.name()
                );
            }
            if black.coverage[i] == black.samples {
                assert_eq!(spread, 0, "{}: covered pixel {i} shows the background", category.name());
            }
            assert_eq!(
                inside_mask,
                2 * black.coverage[i] >= black.samples && black.coverage[i] > 0
            );
            // Partly covered pixels move with the background, but less than empty ones.
            if black.coverage[i] > 0 && black.coverage[i] < black.samples {
                assert!(
                    spread > 0 && spread < 255,
                    "{}: pixel {i} spread {spread}",
                    category.name()
                );
            }
            inside += inside_mask as usize;
        }
        assert!(inside > 50, "{}: only {inside} mask pixels", category.name());
        // The model input zeroes the background.
        for (px, m) in black.model_input().iter().zip(&mask) {
            assert_eq!(px[3] == 255, *m);
            if !m {
                assert_eq!(*px, [0, 0, 0, 0]);
            }
        }
    }
}

#[test]
fn silhouette_spans_ninety_percent_and_is_centred() {
    for category in PLANTS {
        for seed in 0..6 {
            let s = dataset::sample(category, seed, 128).unwrap();
            let mask = s.image.mask();
            let (mut x0, mut y0, mut x1, mut y1) = (128, 128, 0, 0);
            for (i, &m) in mask.iter().enumerate() {
                if m {
                    let (x, y) = (i % 128, i / 128);
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                }
            }
            let span = (x1 - x0 + 1).max(y1 - y0 + 1) as f32 / 128.0;
            assert!(
                (0.84..=0.96).contains(&span),
                "{} seed {seed}: span {span}",
                category.name()
            );
            let (cx, cy) = ((x0 + x1) as f32 / 2.0 / 128.0, (y0 + y1) as f32 / 2.0 / 128.0);
            assert!(
                (cx - 0.5).abs() < 0.05 && (cy - 0.5).abs() < 0.05,
                "{} seed {seed}: centre {cx} {cy}",
                category.name()
            );
        }
    }
}

#[test]
fn glb_and_ply_are_well_formed() {
    let s = dataset::sample(Category::Pine, 3, 32).unwrap();
    let mesh = decode(&s.graph, &DecodeOptions::auto());
    let bytes = glb(&mesh);
    assert_eq!(&bytes[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes(bytes[4..8].try_into().unwrap()), 2);
    assert_eq!(
        u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
        bytes.len()
    );
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    assert_eq!(&bytes[16..20], b"JSON");
    assert_eq!(json_len % 4, 0);
    let doc: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    assert_eq!(doc["asset"]["version"], "2.0");
    assert_eq!(
        doc["meshes"][0]["primitives"].as_array().unwrap().len(),
        mesh.parts.len()
    );
    let bin = &bytes[20 + json_len..];
    assert_eq!(&bin[4..8], b"BIN\0");
    assert_eq!(
        u32::from_le_bytes(bin[0..4].try_into().unwrap()) as usize,
        bin.len() - 8
    );
    let p = ply(&mesh);
    let header_end = p.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let nv: usize = mesh.parts.iter().map(|p| p.positions.len()).sum();
    assert_eq!(p.len() - header_end, nv * 27 + mesh.triangle_count() * 13);
}
