//! The trainer's layers, llm.c-style: each a forward that keeps what its
//! backward needs, and a hand-written backward. Row-major f32 throughout;
//! `n` rows (positions) of width `d`. Matches the float reference
//! (`crate::nn::reference`) operation for operation.

use super::scratch::{scratch, Buf};

/// `c[m×n] = a·b + beta·c` with explicit row/column strides, through
/// `matrixmultiply`: small and well kept, and as fast as `gemm` at the
/// trainer's shapes (within ±7%, 1.26× slower only for the 104×32×104
/// attention products; `tools/gemm-bench`, BENCHMARKS.md), for one crate
/// against gemm's dozens.
#[allow(clippy::too_many_arguments)]
fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    sa: (usize, usize),
    b: &[f32],
    sb: (usize, usize),
    beta: f32,
    c: &mut [f32],
) {
    sgemm_strided(m, k, n, a, sa, b, sb, beta, c, n);
}

/// [`sgemm`] writing rows of `c` `rsc` apart.
#[allow(clippy::too_many_arguments)]
fn sgemm_strided(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    (rsa, csa): (usize, usize),
    b: &[f32],
    (rsb, csb): (usize, usize),
    beta: f32,
    c: &mut [f32],
    rsc: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(
        k == 0 || (a.len() > last(m, k, rsa, csa) && b.len() > last(k, n, rsb, csb)),
        "sgemm operand too short"
    );
    assert!(c.len() > last(m, n, rsc, 1), "sgemm output too short");
    // SAFETY: the assertions above keep every element the strides address
    // inside `a`, `b` and `c`; `c` does not alias `a` or `b` (distinct borrows).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            1,
        );
    }
}

/// `y[n×out] = x[n×in] · wᵀ + b` (w is `[out×in]`, as in the model file).
pub fn linear_fwd(x: &[f32], w: &[f32], b: &[f32], n: usize, inp: usize, out: usize, y: &mut [f32]) {
    sgemm(n, inp, out, x, (inp, 1), w, (1, inp), 0.0, y);
    if !b.is_empty() {
        for row in y[..n * out].chunks_mut(out) {
            for (v, bias) in row.iter_mut().zip(b) {
                *v += bias;
            }
        }
    }
}

/// Backward of [`linear_fwd`]: accumulates `dx += dy·w`, `dw += dyᵀ·x`,
/// `db += Σ dy`. An empty `dx` skips the input gradient (the pixels of the
/// patch embedding need none).
#[allow(clippy::too_many_arguments)]
pub fn linear_bwd(
    x: &[f32],
    w: &[f32],
    dy: &[f32],
    n: usize,
    inp: usize,
    out: usize,
    dx: &mut [f32],
    dw: &mut [f32],
    db: &mut [f32],
) {
    if !dx.is_empty() {
        sgemm(n, out, inp, dy, (out, 1), w, (inp, 1), 1.0, dx);
    }
    sgemm(out, n, inp, dy, (1, out), x, (inp, 1), 1.0, dw);
    if !db.is_empty() {
        for row in dy[..n * out].chunks(out) {
            for (d, g) in db.iter_mut().zip(row) {
                *d += g;
            }
        }
    }
}

/// LayerNorm forward (eps 1e-5); returns per-row `(mean, 1/std)` for the backward.
pub fn layernorm_fwd(x: &[f32], g: &[f32], b: &[f32], n: usize, d: usize, y: &mut [f32]) -> Vec<(f32, f32)> {
    let mut stats = Vec::with_capacity(n);
    for i in 0..n {
        let xi = &x[i * d..(i + 1) * d];
        let mean = xi.iter().sum::<f32>() / d as f32;
        let var = xi.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d as f32;
        let rstd = 1.0 / (var + 1e-5).sqrt();
        for k in 0..d {
            y[i * d + k] = (xi[k] - mean) * rstd * g[k] + b[k];
        }
        stats.push((mean, rstd));
    }
    stats
}

/// Backward of [`layernorm_fwd`]: accumulates into `dx`, `dg`, `db`.
#[allow(clippy::too_many_arguments)]
pub fn layernorm_bwd(
    x: &[f32],
    g: &[f32],
    stats: &[(f32, f32)],
    dy: &[f32],
    n: usize,
    d: usize,
    dx: &mut [f32],
    dg: &mut [f32],
    db: &mut [f32],
) {
    for i in 0..n {
        let (mean, rstd) = stats[i];
        let xi = &x[i * d..(i + 1) * d];
        let dyi = &dy[i * d..(i + 1) * d];
        let (mut sum_dn, mut sum_dn_xhat) = (0.0f32, 0.0f32);
        for k in 0..d {
            let xhat = (xi[k] - mean) * rstd;
            let dn = dyi[k] * g[k];
            sum_dn += dn;
            sum_dn_xhat += dn * xhat;
            dg[k] += dyi[k] * xhat;
            db[k] += dyi[k];
        }
        let (m1, m2) = (sum_dn / d as f32, sum_dn_xhat / d as f32);
        for k in 0..d {
            let xhat = (xi[k] - mean) * rstd;
            dx[i * d + k] += (dyi[k] * g[k] - m1 - xhat * m2) * rstd;
        }
    }
}

const GELU_C: f32 = 0.797_884_6;

/// `e^x` for the trainer's loops: `x = k·ln 2 + r` with `|r| ≤ ln 2 / 2`,
/// `e^r` by its degree-6 Taylor polynomial (relative error below 2e-7, about
/// one f32 ulp), `2^k` written into the exponent bits. No branch and no
/// library call, so the loops over it vectorise (`expf` calls were 7% of a
/// training step). Inputs are clamped to [−87, 88], the normal range.
#[inline]
pub fn exp_fast(x: f32) -> f32 {
    const LOG2E: f32 = core::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4; // 355/512: few bits, so k·LN2_HI is exact
    const LN2_LO: f32 = -2.121_944_4e-4; // ln 2 − LN2_HI
    const ROUND: f32 = 12_582_912.0; // 1.5·2^23: adding it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let k = (x * LOG2E + ROUND) - ROUND;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(((k as i32 + 127) as u32) << 23)
}

/// tanh through [`exp_fast`] (training needs speed, not the core's
/// cross-platform bit-exactness; the two agree to a few ulps).
fn tanh_fast(x: f32) -> f32 {
    let x = x.clamp(-15.0, 15.0);
    1.0 - 2.0 / (exp_fast(2.0 * x) + 1.0)
}

/// GELU (tanh form), elementwise.
pub fn gelu_fwd(x: &[f32], y: &mut [f32]) {
    for (o, &v) in y.iter_mut().zip(x) {
        *o = 0.5 * v * (1.0 + tanh_fast(GELU_C * (v + 0.044_715 * v * v * v)));
    }
}

/// Backward of [`gelu_fwd`]: accumulates `dx += gelu'(x)·dy`.
pub fn gelu_bwd(x: &[f32], dy: &[f32], dx: &mut [f32]) {
    for ((d, &v), &g) in dx.iter_mut().zip(x).zip(dy) {
        let u = GELU_C * (v + 0.044_715 * v * v * v);
        let t = tanh_fast(u);
        let du = GELU_C * (1.0 + 3.0 * 0.044_715 * v * v);
        *d += g * (0.5 * (1.0 + t) + 0.5 * v * (1.0 - t * t) * du);
    }
}

/// The prefix mask: row `i` of `n` attends to keys `0..visible_keys` — the
/// prefix within itself, later positions causally (prefix included).
pub fn visible_keys(i: usize, prefix: usize, n: usize) -> usize {
    if i < prefix {
        prefix.min(n)
    } else {
        (i + 1).min(n)
    }
}

/// Multi-head attention over `qkv[n×3d]` (Q, K, V blocks per row) with the
/// prefix mask; returns the softmax probabilities `[heads × n × n]`. The
/// products run through `sgemm` on strided views of `qkv`.
pub fn attention_fwd(qkv: &[f32], n: usize, d: usize, heads: usize, prefix: usize, out: &mut [f32]) -> Buf {
    let hd = d / heads;
    let scale = 1.0 / (hd as f32).sqrt();
    let mut probs = scratch(heads * n * n);
    for h in 0..heads {
        let p = &mut probs[h * n * n..(h + 1) * n * n];
        // S = Q Kᵀ
        sgemm(
            n,
            hd,
            n,
            &qkv[h * hd..],
            (3 * d, 1),
            &qkv[d + h * hd..],
            (1, 3 * d),
            0.0,
            p,
        );
        for (i, row) in p.chunks_mut(n).enumerate() {
            let seen = visible_keys(i, prefix, n);
            let (live, masked) = row.split_at_mut(seen);
            let mut max = f32::NEG_INFINITY;
            for v in live.iter_mut() {
                *v *= scale;
                max = max.max(*v);
            }
            let mut sum = 0.0;
            for v in live.iter_mut() {
                *v = exp_fast(*v - max);
                sum += *v;
            }
            let inv = 1.0 / sum;
            for v in live.iter_mut() {
                *v *= inv;
            }
            masked.fill(0.0);
        }
        // O = P V, written into the head's columns of `out`.
        sgemm_strided(
            n,
            n,
            hd,
            p,
            (n, 1),
            &qkv[2 * d + h * hd..],
            (3 * d, 1),
            0.0,
            &mut out[h * hd..],
            d,
        );
    }
    probs
}

/// Backward of [`attention_fwd`]: accumulates into `dqkv`.
pub fn attention_bwd(qkv: &[f32], probs: &[f32], dout: &[f32], n: usize, d: usize, heads: usize, dqkv: &mut [f32]) {
    let hd = d / heads;
    let scale = 1.0 / (hd as f32).sqrt();
    let mut ds = scratch(n * n);
    for h in 0..heads {
        let p = &probs[h * n * n..(h + 1) * n * n];
        let dout_h = &dout[h * hd..];
        // dV += Pᵀ dO
        sgemm_strided(
            n,
            n,
            hd,
            p,
            (1, n),
            dout_h,
            (d, 1),
            1.0,
            &mut dqkv[2 * d + h * hd..],
            3 * d,
        );
        // dP = dO Vᵀ
        sgemm(
            n,
            hd,
            n,
            dout_h,
            (d, 1),
            &qkv[2 * d + h * hd..],
            (1, 3 * d),
            0.0,
            &mut ds,
        );
        // dS = P ⊙ (dP − rowsum(P ⊙ dP)) · scale
        for (row_p, row_d) in p.chunks(n).zip(ds.chunks_mut(n)) {
            let dot: f32 = row_p.iter().zip(row_d.iter()).map(|(a, b)| a * b).sum();
            for (g, &pv) in row_d.iter_mut().zip(row_p) {
                *g = pv * (*g - dot) * scale;
            }
        }
        // dQ += dS K ; dK += dSᵀ Q
        sgemm_strided(
            n,
            n,
            hd,
            &ds,
            (n, 1),
            &qkv[d + h * hd..],
            (3 * d, 1),
            1.0,
            &mut dqkv[h * hd..],
            3 * d,
        );
        sgemm_strided(
            n,
            n,
            hd,
            &ds,
            (1, n),
            &qkv[h * hd..],
            (3 * d, 1),
            1.0,
            &mut dqkv[d + h * hd..],
            3 * d,
        );
    }
}

/// What one row of logits is trained towards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// This class: loss −log pₜ.
    Is(usize),
    /// Any class but this one: loss −log(1 − pₜ), the "do not stop yet" of
    /// an on-policy stop sequence (its gradient is p − q, with q the
    /// softmax renormalised without class t).
    Not(usize),
}

/// Weighted mean cross-entropy of `logits[n×v]`: row i has target
/// `targets[i].0` and weight `targets[i].1` (0 leaves the row out). Returns
/// Σ wᵢ·CEᵢ / Σ wᵢ and writes its gradient into `dlogits`.
pub fn cross_entropy(logits: &[f32], targets: &[(Target, f32)], v: usize, dlogits: &mut [f32]) -> f32 {
    let total: f32 = targets.iter().map(|t| t.1).sum();
    let total = if total > 0.0 { total } else { 1.0 };
    let mut loss = 0.0;
    dlogits.fill(0.0);
    for (i, &(t, w)) in targets.iter().enumerate() {
        if w == 0.0 {
            continue;
        }
        let row = &logits[i * v..(i + 1) * v];
        let max = row.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = row.iter().map(|x| exp_fast(x - max)).sum();
        let grad = &mut dlogits[i * v..(i + 1) * v];
        match t {
            Target::Is(t) => {
                loss += -(row[t] - max - sum.ln()) * w;
                for k in 0..v {
                    let p = exp_fast(row[k] - max) / sum;
                    grad[k] = w * (p - if k == t { 1.0 } else { 0.0 }) / total;
                }
            }
            Target::Not(t) => {
                // The mass off class t, summed without it (no 1 − pₜ
                // cancellation when pₜ is near 1).
                let rest: f32 = (0..v).filter(|&k| k != t).map(|k| exp_fast(row[k] - max)).sum();
                loss += -(rest.ln() - sum.ln()) * w;
                for k in 0..v {
                    let e = exp_fast(row[k] - max);
                    let q = if k == t { 0.0 } else { e / rest };
                    grad[k] = w * (e / sum - q) / total;
                }
            }
        }
    }
    loss / total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visible_keys_is_the_prefix_mask() {
        // The mask key by key: the prefix sees the prefix, later rows see up to themselves.
        let visible = |i: usize, j: usize, prefix: usize| if i < prefix { j < prefix } else { j <= i };
        for (n, prefix) in [(10, 4), (4, 4), (3, 4), (7, 0)] {
            for i in 0..n {
                let seen = visible_keys(i, prefix, n);
                for j in 0..n {
                    assert_eq!(j < seen, visible(i, j, prefix), "n {n} prefix {prefix} i {i} j {j}");
                }
            }
        }
    }

    #[test]
    fn exp_fast_is_within_two_ulps_of_exp() {
        let mut worst = 0.0f64;
        for i in -86_900..87_900 {
            let x = i as f32 * 1e-3;
            let (got, want) = (exp_fast(x) as f64, (x as f64).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 2.5e-7, "relative error {worst}");
        assert_eq!(exp_fast(0.0), 1.0);
        assert!(exp_fast(-1e9) > 0.0 && exp_fast(1e9).is_finite());
    }
    use procgen3d_core::rng::Rng;

    fn randv(rng: &mut Rng, n: usize, s: f32) -> Vec<f32> {
        (0..n).map(|_| (rng.f32() * 2.0 - 1.0) * s).collect()
    }

    /// Central differences of `f` at `x` against `grad`, on a few coordinates.
    fn check(name: &str, x: &mut [f32], grad: &[f32], f: &dyn Fn(&[f32]) -> f64) {
        let eps = 1e-2f32;
        let mut worst = 0.0f64;
        for i in (0..x.len()).step_by((x.len() / 17).max(1)) {
            let old = x[i];
            x[i] = old + eps;
            let up = f(x);
            x[i] = old - eps;
            let down = f(x);
            x[i] = old;
            let numeric = (up - down) / (2.0 * eps as f64);
            let analytic = grad[i] as f64;
            let rel = (numeric - analytic).abs() / (numeric.abs() + analytic.abs()).max(1e-2);
            worst = worst.max(rel);
        }
        assert!(worst <= 1e-2, "{name}: relative gradient error {worst:e}");
    }

    fn dot(a: &[f32], b: &[f32]) -> f64 {
        a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
    }

    #[test]
    #[should_panic(expected = "relative gradient error")]
    fn the_check_catches_a_wrong_gradient() {
        let mut rng = Rng::new(9);
        let mut x = randv(&mut rng, 8, 1.0);
        let r = randv(&mut rng, 8, 1.0);
        let mut wrong = vec![0.0; 8];
        gelu_bwd(&x, &r, &mut wrong);
        for g in &mut wrong {
            *g *= -1.0;
        }
        check("negated gelu", &mut x, &wrong, &|x| {
            let mut y = vec![0.0; x.len()];
            gelu_fwd(x, &mut y);
            dot(&y, &r)
        });
    }

    #[test]
    fn linear_gradients() {
        let mut rng = Rng::new(1);
        let (n, i, o) = (3, 5, 4);
        let (mut x, mut w, mut b) = (
            randv(&mut rng, n * i, 1.0),
            randv(&mut rng, o * i, 1.0),
            randv(&mut rng, o, 1.0),
        );
        let r = randv(&mut rng, n * o, 1.0);
        let (mut dx, mut dw, mut db) = (vec![0.0; n * i], vec![0.0; o * i], vec![0.0; o]);
        linear_bwd(&x, &w, &r, n, i, o, &mut dx, &mut dw, &mut db);
        let loss = |x: &[f32], w: &[f32], b: &[f32]| {
            let mut y = vec![0.0; n * o];
            linear_fwd(x, w, b, n, i, o, &mut y);
            dot(&y, &r)
        };
        let (w0, b0) = (w.clone(), b.clone());
        check("linear dx", &mut x, &dx, &|x| loss(x, &w0, &b0));
        let x0 = x.clone();
        check("linear dw", &mut w, &dw, &|w| loss(&x0, w, &b0));
        let w1 = w.clone();
        check("linear db", &mut b, &db, &|b| loss(&x0, &w1, b));
    }

    #[test]
    fn layernorm_and_gelu_gradients() {
        let mut rng = Rng::new(2);
        let (n, d) = (3, 8);
        let (mut x, mut g, b) = (
            randv(&mut rng, n * d, 2.0),
            randv(&mut rng, d, 1.0),
            randv(&mut rng, d, 1.0),
        );
        let r = randv(&mut rng, n * d, 1.0);
        let mut y = vec![0.0; n * d];
        let stats = layernorm_fwd(&x, &g, &b, n, d, &mut y);
        let (mut dx, mut dg, mut db) = (vec![0.0; n * d], vec![0.0; d], vec![0.0; d]);
        layernorm_bwd(&x, &g, &stats, &r, n, d, &mut dx, &mut dg, &mut db);
        let loss = |x: &[f32], g: &[f32]| {
            let mut y = vec![0.0; n * d];
            layernorm_fwd(x, g, &b, n, d, &mut y);
            dot(&y, &r)
        };
        let g0 = g.clone();
        check("layernorm dx", &mut x, &dx, &|x| loss(x, &g0));
        let x0 = x.clone();
        check("layernorm dg", &mut g, &dg, &|g| loss(&x0, g));
        let mut dgx = vec![0.0; n * d];
        gelu_bwd(&x, &r, &mut dgx);
        check("gelu", &mut x, &dgx, &|x| {
            let mut y = vec![0.0; x.len()];
            gelu_fwd(x, &mut y);
            dot(&y, &r)
        });
    }

    #[test]
    fn attention_and_cross_entropy_gradients() {
        let mut rng = Rng::new(3);
        let (n, d, heads, prefix) = (6, 8, 2, 3);
        let mut qkv = randv(&mut rng, n * 3 * d, 1.0);
        let r = randv(&mut rng, n * d, 1.0);
        let mut out = vec![0.0; n * d];
        let probs = attention_fwd(&qkv, n, d, heads, prefix, &mut out);
        // The prefix never sees later positions.
        // Head 0, query 0 (prefix) never sees key 4 (an edge position).
        assert_eq!(probs[4], 0.0);
        let mut dqkv = vec![0.0; n * 3 * d];
        attention_bwd(&qkv, &probs, &r, n, d, heads, &mut dqkv);
        check("attention", &mut qkv, &dqkv, &|q| {
            let mut o = vec![0.0; n * d];
            attention_fwd(q, n, d, heads, prefix, &mut o);
            dot(&o, &r)
        });
        let v = 7;
        let targets = [
            (Target::Is(1), 1.0),
            (Target::Is(3), 0.0),
            (Target::Not(6), 2.5),
            (Target::Is(0), 1.0),
            (Target::Not(2), 1.0),
        ];
        let mut logits = randv(&mut rng, 5 * v, 2.0);
        let mut dl = vec![0.0; 5 * v];
        cross_entropy(&logits, &targets, v, &mut dl);
        check("cross entropy", &mut logits, &dl, &|l| {
            let mut tmp = vec![0.0; 5 * v];
            cross_entropy(l, &targets, v, &mut tmp) as f64
        });
    }
}
