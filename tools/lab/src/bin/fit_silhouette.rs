//! Fits the core rasterizer's radius rules to the asset decoder: for each
//! candidate rule, the mean IoU between the core silhouette of a graph and
//! the renderer's mask of its decoded asset over training seeds; prints the
//! best per category and the IoU of the shipped constants.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin fit_silhouette -- 60`

use procgen3d::dataset;
use procgen3d::silhouette::iou;
use procgen3d_core::graph::{Category, MAX_NODES};
use procgen3d_core::raster::{Bitmask, RadiusRules, Silhouette};

fn mean_iou(samples: &[dataset::Sample], rules: RadiusRules) -> f32 {
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    drawer.rules = rules;
    let mut words = vec![0u64; Bitmask::words_for(128)];
    let mut total = 0.0;
    for s in samples {
        let mut mask = Bitmask::new(&mut words, 128).unwrap();
        drawer.draw_graph(&s.graph, &mut mask);
        let ours: Vec<bool> = (0..128 * 128).map(|i| mask.get(i % 128, i / 128)).collect();
        total += iou(&ours, &s.image.mask());
    }
    total / samples.len() as f32
}

fn main() -> anyhow::Result<()> {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(60);
    let base = RadiusRules::default();
    for category in [
        Category::Cactus,
        Category::Tree,
        Category::LeafyTree,
        Category::Pine,
        Category::Bridge,
    ] {
        let samples: Vec<_> = (0..n)
            .map(|seed| dataset::sample(category, seed, 128))
            .collect::<Result<_, _>>()?;
        let mut best = (mean_iou(&samples, base), base);
        println!("{}: shipped rules IoU {:.4}", category.name(), best.0);
        let mut candidates = Vec::new();
        match category {
            Category::Cactus => {
                for k in [0.95, 1.0, 1.04, 1.08, 1.12, 1.16] {
                    candidates.push(RadiusRules {
                        cactus_scale: k,
                        ..base
                    });
                }
            }
            Category::Pine => {
                for b in [0.006, 0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04] {
                    candidates.push(RadiusRules { needle_band: b, ..base });
                }
            }
            Category::LeafyTree => {
                for b in [0.02, 0.03, 0.035, 0.04, 0.045, 0.05, 0.06] {
                    candidates.push(RadiusRules { leaf_band: b, ..base });
                }
            }
            Category::Bridge => {
                for k in [0.9, 1.0, 1.1, 1.2, 1.3, 1.45] {
                    candidates.push(RadiusRules {
                        bridge_scale: k,
                        ..base
                    });
                }
            }
            _ => {}
        }
        for c in candidates {
            let v = mean_iou(&samples, c);
            if v > best.0 {
                best = (v, c);
            }
        }
        println!("{}: best IoU {:.4} with {:?}", category.name(), best.0, best.1);
    }
    Ok(())
}
