//! The core silhouette rasterizer: agreement with the host renderer's masks,
//! with embedded-graphics primitives, incremental drawing equal to a full
//! redraw, and degenerate input that draws nothing (or everything) without
//! panicking.

use embedded_graphics::pixelcolor::BinaryColor;
use embedded_graphics::prelude::*;
use embedded_graphics::primitives::{Circle, PrimitiveStyle, Triangle};
use procgen3d::dataset::{self, Split};
use procgen3d::silhouette::{iou, silhouette};
use procgen3d_core::graph::{Category, MAX_NODES};
use procgen3d_core::raster::fill::{fill_capsule, fill_convex};
use procgen3d_core::raster::{Bitmask, Point, Silhouette};
use procgen3d_core::rng::Rng;

/// Mean IoU of the core silhouette against the renderer's mask over 100 test
/// seeds. Targets of the design: ≥ 0.90 for cacti and bridges, ≥ 0.85 for
/// bare trees and pines.
#[test]
fn silhouette_agrees_with_the_renderer() {
    for (category, bound) in [
        (Category::Cactus, 0.90),
        (Category::Tree, 0.85),
        (Category::Pine, 0.85),
        (Category::Bridge, 0.90),
    ] {
        let mut sum = 0.0;
        let mut worst = 1.0f32;
        for seed in Split::Test.seeds().take(100) {
            let s = dataset::sample(category, seed, 128).unwrap();
            let v = iou(&silhouette(&s.graph, 128).unwrap(), &s.image.mask());
            sum += v;
            worst = worst.min(v);
        }
        let mean = sum / 100.0;
        println!("{}: mean IoU {mean:.3}, worst {worst:.3}", category.name());
        assert!(
            mean >= bound,
            "{}: mean IoU {mean:.3} < {bound} (worst {worst:.3})",
            category.name()
        );
    }
}

#[test]
fn scanline_capsules_match_embedded_graphics() {
    let mut rng = Rng::new(11);
    // On 256×256 with radii of 12–32 px: embedded-graphics' triangle fill
    // also sets the pixels its edge lines touch (ours sets pixels whose
    // centres are inside), a one-pixel rim whose share shrinks with size;
    // circles agree pixel for pixel.
    let (mut wa, mut wb) = (vec![0u64; Bitmask::words_for(256)], vec![0u64; Bitmask::words_for(256)]);
    let (mut both, mut either) = (0u32, 0u32);
    for _ in 0..200 {
        let mut ours = Bitmask::new(&mut wa, 256).unwrap();
        let mut theirs = Bitmask::new(&mut wb, 256).unwrap();
        let p = |rng: &mut Rng| Point::new(32.0 + rng.f32() * 192.0, 32.0 + rng.f32() * 192.0);
        let (a, b) = (p(&mut rng), p(&mut rng));
        let r = 12.0 + rng.f32() * 20.0;
        // Integer end points, and the same points for our filler.
        let (ia, ib) = (eg_point(a), eg_point(b));
        let (a, b) = (
            Point::new(ia.x as f32 + 0.5, ia.y as f32 + 0.5),
            Point::new(ib.x as f32 + 0.5, ib.y as f32 + 0.5),
        );
        // Odd widths: embedded-graphics centres odd-diameter circles and
        // odd-width strokes on a pixel centre.
        let width = 2 * (r.round() as u32) + 1;
        let r = width as f32 / 2.0;
        // The body as two filled triangles (embedded-graphics' thick lines
        // approximate their width on diagonals; its triangle fill does not).
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len = (dx * dx + dy * dy).sqrt().max(1e-6);
        let (nx, ny) = (-dy / len * r, dx / len * r);
        let corner = |p: Point, s: f32| eg_point(Point::new(p.x + s * nx, p.y + s * ny));
        let (c0, c1, c2, c3) = (corner(a, 1.0), corner(b, 1.0), corner(b, -1.0), corner(a, -1.0));
        let fill = PrimitiveStyle::with_fill(BinaryColor::On);
        Triangle::new(c0, c1, c2).into_styled(fill).draw(&mut theirs).unwrap();
        Triangle::new(c0, c2, c3).into_styled(fill).draw(&mut theirs).unwrap();
        for c in [ia, ib] {
            Circle::with_center(c, width)
                .into_styled(PrimitiveStyle::with_fill(BinaryColor::On))
                .draw(&mut theirs)
                .unwrap();
        }
        // Ours: the same shape from the same integer corners, through the
        // scanline filler (end discs as zero-length capsules).
        let centre = |p: embedded_graphics::prelude::Point| Point::new(p.x as f32 + 0.5, p.y as f32 + 0.5);
        fill_convex(&mut ours, &[centre(c0), centre(c1), centre(c2), centre(c3)]);
        fill_capsule(&mut ours, a, r, a, r);
        fill_capsule(&mut ours, b, r, b, r);
        let b = ours.intersection(&theirs);
        both += b;
        either += ours.count() + theirs.count() - b;
    }
    let v = both as f32 / either as f32;
    println!("IoU with embedded-graphics over 200 capsules: {v:.4}");
    assert!(v >= 0.98, "IoU with embedded-graphics {v:.4}");
}

/// A pixel-centre point rounded to embedded-graphics integer coordinates.
fn eg_point(p: Point) -> embedded_graphics::prelude::Point {
    embedded_graphics::prelude::Point::new((p.x - 0.5).round() as i32, (p.y - 0.5).round() as i32)
}

#[test]
fn incremental_drawing_equals_a_full_redraw() {
    for category in [Category::Cactus, Category::Tree, Category::Pine, Category::Bridge] {
        let g = procgen3d::generators::sample(category, 9610).unwrap();
        let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
        let (mut wf, mut wb, mut ws) = (
            vec![0u64; Bitmask::words_for(128)],
            vec![0u64; Bitmask::words_for(128)],
            vec![0u64; Bitmask::words_for(128)],
        );
        let mut full = Bitmask::new(&mut wf, 128).unwrap();
        drawer.draw_graph(&g, &mut full);
        // The committed prefix once, then the remaining edges into a copy.
        let split = g.edges().len() / 2;
        let mut base = Bitmask::new(&mut wb, 128).unwrap();
        drawer.prepare(&g);
        for i in 0..split {
            drawer.draw_edge(&g, i, &mut base);
        }
        let mut sim = Bitmask::new(&mut ws, 128).unwrap();
        sim.copy_from(&base).unwrap();
        for i in split..g.edges().len() {
            drawer.draw_edge(&g, i, &mut sim);
        }
        assert_eq!(sim.words(), full.words(), "{}", category.name());
        assert!(base.count() < full.count());
    }
}

#[test]
fn degenerate_shapes_never_panic() {
    let mut w = vec![0u64; Bitmask::words_for(256)];
    let mut m = Bitmask::new(&mut w, 256).unwrap();
    let c = Point::new(100.0, 100.0);
    fill_capsule(&mut m, c, 0.0, c, 0.0);
    assert_eq!(m.count(), 0, "a zero-radius point covers no pixel centre");
    fill_capsule(&mut m, c, 3.0, c, 3.0);
    assert!(m.count() > 20 && m.count() < 40, "zero length is a disc: {}", m.count());
    m.clear();
    fill_capsule(&mut m, Point::new(f32::NAN, 0.0), 5.0, c, 5.0);
    fill_capsule(&mut m, c, f32::INFINITY, c, 1.0);
    fill_capsule(&mut m, Point::new(-1e9, 0.0), 5.0, Point::new(1e9, 0.0), 5.0);
    fill_capsule(
        &mut m,
        Point::new(-500.0, -500.0),
        10.0,
        Point::new(-400.0, -450.0),
        10.0,
    );
    assert_eq!(m.count(), 0, "NaN, infinite, absurd and off-screen shapes draw nothing");
    fill_capsule(&mut m, c, 1e12, c, 1e12);
    assert_eq!(m.count(), 256 * 256, "a huge radius covers the image");
    // Behind the camera: a tree moved wholly behind the eye draws nothing;
    // one laid along the view axis through the eye draws only its part in
    // front, some pixels but not the whole image.
    let cam = procgen3d_core::camera::Camera::canonical();
    let tree = procgen3d::generators::sample(Category::Tree, 1).unwrap();
    let mut drawer = Box::new(Silhouette::<MAX_NODES>::new());
    for behind in [true, false] {
        let mut g = tree.clone();
        for n in g.nodes_mut() {
            if behind {
                n.pos[2] += 5.0;
            } else {
                n.pos = [n.pos[0], -0.3, n.pos[1] * 4.0];
            }
        }
        let in_front = g
            .nodes()
            .iter()
            .filter(|n| cam.project(glam::Vec3::from(n.pos)).is_some())
            .count();
        m.clear();
        drawer.draw_graph(&g, &mut m);
        if behind {
            assert_eq!(in_front, 0);
            assert_eq!(m.count(), 0, "a graph behind the eye drew {} pixels", m.count());
        } else {
            assert!(
                in_front > 0 && in_front < g.nodes().len(),
                "{in_front} of {}",
                g.nodes().len()
            );
            assert!(m.count() > 0 && m.count() < 256 * 256, "{} pixels", m.count());
        }
    }
}
