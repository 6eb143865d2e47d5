//! Bridge families: acceptance, and vertex counts (min / median / max) of
//! accepted draws over N seeds per family, after normalisation and snapping.
//!
//! `cargo run --release --manifest-path tools/lab/Cargo.toml --bin bridge_stats -- 1000`

use procgen3d::generators::bridge::{grow_family, Family};
use procgen3d_core::rng::Rng;

fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1000);
    println!("| family | seeds | accepted first draw | min | median | max |");
    println!("|---|---|---|---|---|---|");
    for family in Family::ALL {
        let mut counts = Vec::new();
        let mut accepted = 0;
        for seed in 0..n {
            // Redraw a rejected seed from its next sub-stream, as `sample` does.
            for attempt in 0..64 {
                let mut rng = Rng::derive(seed, attempt);
                if let Some(b) = grow_family(&mut rng, family) {
                    if (20..=140).contains(&b.pos.len()) {
                        accepted += (attempt == 0) as u32;
                        counts.push(b.pos.len());
                        break;
                    }
                }
            }
        }
        counts.sort_unstable();
        if counts.is_empty() {
            println!("| {} | {n} | 0 | - | - | - |", family.name());
            continue;
        }
        println!(
            "| {} | {n} | {:.0}% | {} | {} | {} |",
            family.name(),
            100.0 * accepted as f64 / n as f64,
            counts[0],
            counts[counts.len() / 2],
            counts[counts.len() - 1]
        );
    }
}
