//! What the lab's probes share: the shipped bank and model of a category,
//! the surface samples the Chamfer distances compare, and the tally of
//! variants' distances over seeds.

use anyhow::{anyhow, bail, Context, Result};
use glam::Vec3;
use procgen3d::bank::BankBytes;
use procgen3d::eval::chamfer;
use procgen3d::mesh::{decode, DecodeOptions};
use procgen3d_core::graph::{Category, ProcGraph};

/// `n` area-weighted surface samples of `g`'s decoded mesh (sub-stream
/// `seed`), normalised to the unit cube as `eval` compares them.
pub fn surface(g: &ProcGraph, n: usize, seed: u64) -> Vec<Vec3> {
    let mut s = chamfer::surface_samples(&decode(g, &DecodeOptions::auto()), n, seed);
    chamfer::normalise_unit_cube(&mut s);
    s
}

/// A probe's command line: `CATEGORY FIRST_SEED SEEDS` and then exactly
/// `extra` more arguments, as given; `usage` (the probe's name and its
/// arguments) is the error otherwise.
pub fn seed_args(usage: &str, extra: usize) -> Result<(Category, u64, u64, Vec<String>)> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 3 + extra {
        bail!("usage: {usage}");
    }
    let category = Category::from_name(&args[0]).context("unknown category")?;
    let first: u64 = args[1].parse().context("FIRST_SEED")?;
    let seeds: u64 = args[2].parse().context("SEEDS")?;
    Ok((category, first, seeds, args[3..].to_vec()))
}

/// The folder of `category`'s shipped model and bank (`models/<dir>`, from
/// the checkout's root).
pub fn model_dir(category: Category) -> std::path::PathBuf {
    std::path::Path::new("models").join(category.model_family().name())
}

/// The bytes of `category`'s shipped bank.
pub fn shipped_bank(category: Category) -> Result<BankBytes> {
    BankBytes::read(&model_dir(category).join(format!("{}.pgbk", category.name())))
}

/// The bytes of `category`'s shipped model.
pub fn shipped_model(category: Category) -> Result<Vec<u8>> {
    let path = model_dir(category).join("model.pg3d");
    std::fs::read(&path).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// The reduced-mask IoU of every sample of `bank` with the mask of `input`
/// (a model input), in bank order: what retrieval ranks by.
pub fn mask_ious(bank: &procgen3d_core::retrieval::Bank<'_>, input: &[u8]) -> Result<Vec<f64>> {
    use procgen3d_core::retrieval::{reduce_input, words_for};
    let mut query = vec![0u64; words_for(bank.side())];
    reduce_input(input, bank.side(), &mut query).ok_or_else(|| anyhow!("the input does not reduce"))?;
    Ok((0..bank.len())
        .map(|i| {
            let (mut inter, mut union) = (0u32, 0u32);
            for (w, q) in query.iter().enumerate() {
                let m = bank.mask_word(i, w);
                inter += (m & q).count_ones();
                union += (m | q).count_ones();
            }
            inter as f64 / union.max(1) as f64
        })
        .collect())
}

/// Per-variant sums of CD² over seeds, and how often each variant beat a
/// reference variant: what a probe prints per seed and in the end.
pub struct Tally {
    sums: Vec<f64>,
    wins: Vec<usize>,
    reference: usize,
    seeds: usize,
}

impl Tally {
    /// A tally of `variants` columns whose wins count against column
    /// `reference`.
    pub fn new(variants: usize, reference: usize) -> Tally {
        Tally {
            sums: vec![0.0; variants],
            wins: vec![0; variants],
            reference,
            seeds: 0,
        }
    }

    /// Adds one seed's CD² per variant and prints them (×10³).
    pub fn add(&mut self, seed: u64, cds: &[f64]) {
        let reference = cds.get(self.reference).copied().unwrap_or(f64::NAN);
        for (i, c) in cds.iter().enumerate().take(self.sums.len()) {
            self.sums[i] += c;
            self.wins[i] += usize::from(*c < reference);
        }
        self.seeds += 1;
        let row: Vec<String> = cds.iter().map(|c| format!("{:.3}", c * 1e3)).collect();
        println!("{seed}: {}", row.join("  "));
    }

    /// Prints each variant's mean CD² (×10³) and its wins against the
    /// reference, called `reference` in the lines.
    pub fn print(&self, names: &[&str], reference: &str) {
        for ((name, sum), w) in names.iter().zip(&self.sums).zip(&self.wins) {
            println!(
                "{name}: {:.3} ({w} better than {reference})",
                sum / self.seeds.max(1) as f64 * 1e3
            );
        }
    }
}

/// Each of `picks`' bank samples as a graph, its CD² by `cd`, unfitted
/// and then fitted to `input` with `fit` (two rows of `picks.len()`): what
/// the neighbour-choice probes compare.
pub fn unfitted_then_fitted(
    bank: &procgen3d_core::retrieval::Bank<'_>,
    picks: &[procgen3d_core::retrieval::Match],
    input: &[u8],
    fit: &procgen3d_core::fit::FitConfig,
    search: &mut procgen3d::reconstruct::OwnedSearch,
    cd: impl Fn(&ProcGraph) -> f64,
) -> Result<Vec<f64>> {
    let mut cds = Vec::with_capacity(2 * picks.len());
    for fitted in [false, true] {
        for m in picks {
            let mut g = ProcGraph::new(bank.category());
            bank.graph_into(m.index, &mut g).map_err(|e| anyhow!("{e}"))?;
            if fitted {
                procgen3d_core::fit::fit(input, &mut g, fit, &mut search.view()).map_err(|e| anyhow!("{e}"))?;
            }
            cds.push(cd(&g));
        }
    }
    Ok(cds)
}

/// The column names of [`unfitted_then_fitted`]: `names`, then each with
/// " + fit".
pub fn unfitted_then_fitted_names<S: AsRef<str>>(names: &[S]) -> Vec<String> {
    ["", " + fit"]
        .iter()
        .flat_map(|suffix| names.iter().map(move |n| format!("{}{suffix}", n.as_ref())))
        .collect()
}

/// A test picture as the fit probes use it: the model input, and the
/// truth's surface to measure a graph's CD² against (4,000 samples a side).
pub struct Picture {
    /// The model input (128×128×4, the mask in channel 3).
    pub input: Vec<u8>,
    /// The dataset sample (its graph is the truth; its image the picture).
    pub sample: procgen3d::dataset::Sample,
    truth: Vec<Vec3>,
}

impl Picture {
    /// Seed `seed` of `category`, rendered at 128².
    pub fn of(category: Category, seed: u64) -> Result<Picture> {
        let sample = procgen3d::dataset::sample(category, seed, 128)?;
        let input = sample.image.model_input().into_iter().flatten().collect();
        let truth = surface(&sample.graph, 4000, seed);
        Ok(Picture { input, sample, truth })
    }

    /// CD² of `g` against the truth (NaN where either has no surface).
    pub fn cd(&self, g: &ProcGraph) -> f64 {
        chamfer::chamfer(&surface(g, 4000, 1), &self.truth).map_or(f64::NAN, |c| c.0)
    }
}

/// A plant graph as a tree grown from its lowest vertex (the root the
/// drawer and the decoders grow from): each vertex's parent and how many
/// children it has.
pub struct PlantTree {
    /// Each vertex's parent (`None` for the root and unreached vertices).
    pub parent: Vec<Option<usize>>,
    /// The lowest vertex.
    pub root: usize,
    /// Each vertex's children.
    pub children: Vec<usize>,
}

impl PlantTree {
    /// The tree of `g`.
    pub fn of(g: &ProcGraph) -> PlantTree {
        let n = g.nodes().len();
        let root = lowest(g);
        let mut adj = vec![Vec::new(); n];
        for e in g.edges() {
            adj[e.a as usize].push(e.b as usize);
            adj[e.b as usize].push(e.a as usize);
        }
        let mut parent = vec![None; n];
        let mut seen = vec![false; n];
        let mut queue = std::collections::VecDeque::from([root]);
        if n > 0 {
            seen[root] = true;
        }
        while let Some(u) = queue.pop_front().filter(|_| n > 0) {
            for &w in &adj[u] {
                if !seen[w] {
                    seen[w] = true;
                    parent[w] = Some(u);
                    queue.push_back(w);
                }
            }
        }
        let mut children = vec![0usize; n];
        for p in parent.iter().flatten() {
            children[*p] += 1;
        }
        PlantTree { parent, root, children }
    }

    /// `v` and the vertices that hang off it.
    pub fn hanging(&self, v: usize) -> Vec<usize> {
        (0..self.parent.len())
            .filter(|&u| {
                let mut w = Some(u);
                while let Some(x) = w {
                    if x == v {
                        return true;
                    }
                    w = self.parent[x];
                }
                false
            })
            .collect()
    }

    /// The vertices that start a branch (their parent has another child),
    /// each with its parent and what hangs off it; with `tips`, every tip
    /// too, alone.
    pub fn movers(&self, tips: bool) -> Vec<(usize, Vec<usize>)> {
        (0..self.parent.len())
            .filter_map(|v| {
                let p = self.parent[v]?;
                if tips && self.children[v] == 0 {
                    Some((p, vec![v]))
                } else if self.children[p] >= 2 {
                    Some((p, self.hanging(v)))
                } else {
                    None
                }
            })
            .collect()
    }
}

/// The lowest vertex of `g` (smallest y, then index).
pub fn lowest(g: &ProcGraph) -> usize {
    (0..g.nodes().len())
        .min_by(|&a, &b| g.nodes()[a].pos[1].total_cmp(&g.nodes()[b].pos[1]).then(a.cmp(&b)))
        .unwrap_or(0)
}

/// A rigid move: a vertex's new position from its position and the
/// pivot's, or `None` where it leaves the coordinates' range.
pub type RigidMove = Box<dyn Fn([f32; 3], [f32; 3]) -> Option<[f32; 3]>>;

/// Coordinate descent of rigid moves, as the core fit's (a move stays when
/// it raises the silhouette IoU by more than 10⁻⁴; up to three passes a
/// step while one keeps a move; at most `max_trials` silhouettes): at each
/// step, each of `movers` (a pivot vertex and the vertices moved about it)
/// tries `moves(step)` in turn. Positions land on bin centres; a move that
/// changes the lowest vertex is refused. Returns the moves kept.
pub fn rigid_descent(
    input: &[u8],
    g: &mut ProcGraph,
    search: &mut procgen3d::reconstruct::OwnedSearch,
    movers: &[(usize, Vec<usize>)],
    steps: &[f32],
    moves: &dyn Fn(f32) -> Vec<RigidMove>,
    max_trials: u32,
) -> Result<u32> {
    use procgen3d_core::graph::{dequantize_coord, quantize_coord};
    let snap = |x: f32| dequantize_coord(quantize_coord(x));
    let root = lowest(g);
    let mut view = search.view();
    let mut lane = procgen3d_core::fit::Lane::new(input, &mut view).map_err(|e| anyhow!("{e}"))?;
    let mut best = lane.draw(g);
    let (mut kept, mut trials) = (0, 0);
    for &step in steps {
        let tries = moves(step);
        for _pass in 0..3 {
            let mut improved = false;
            for (pivot, moved) in movers {
                let about = g.nodes()[*pivot].pos;
                for mv in &tries {
                    if trials >= max_trials {
                        return Ok(kept);
                    }
                    let saved: Vec<[f32; 3]> = moved.iter().map(|&u| g.nodes()[u].pos).collect();
                    let mut ok = true;
                    for &u in moved {
                        match mv(g.nodes()[u].pos, about) {
                            Some(p) => g.nodes_mut()[u].pos = p.map(snap),
                            None => ok = false,
                        }
                    }
                    if ok && lowest(g) == root {
                        trials += 1;
                        let iou = lane.draw(g);
                        if iou > best + 1e-4 {
                            best = iou;
                            kept += 1;
                            improved = true;
                            break;
                        }
                    }
                    for (&u, pos) in moved.iter().zip(&saved) {
                        g.nodes_mut()[u].pos = *pos;
                    }
                }
            }
            if !improved {
                break;
            }
        }
    }
    Ok(kept)
}
