//! Structural similarity (Wang et al. 2004) of two renders: luma, 7×7
//! uniform windows (every full window, as scikit-image's default),
//! `C1 = (0.01·255)²`, `C2 = (0.03·255)²`, the mean over windows.

/// Luma (BT.601) of sRGB pixels, 0–255.
pub fn luma(rgb: &[[u8; 3]]) -> Vec<f64> {
    rgb.iter()
        .map(|p| 0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64)
        .collect()
}

/// Mean SSIM of two `size`×`size` grey images; `None` if their sizes differ
/// or are below one window.
pub fn ssim(a: &[f64], b: &[f64], size: usize) -> Option<f64> {
    const W: usize = 7;
    if a.len() != size * size || b.len() != size * size || size < W {
        return None;
    }
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let n = (W * W) as f64;
    let mut total = 0.0;
    let mut count = 0usize;
    for y in 0..=size - W {
        for x in 0..=size - W {
            let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for dy in 0..W {
                for dx in 0..W {
                    let i = (y + dy) * size + x + dx;
                    let (p, q) = (a[i], b[i]);
                    sa += p;
                    sb += q;
                    saa += p * p;
                    sbb += q * q;
                    sab += p * q;
                }
            }
            let (ma, mb) = (sa / n, sb / n);
            // Sample (co)variances, as scikit-image computes them.
            let k = n / (n - 1.0);
            let va = (saa / n - ma * ma) * k;
            let vb = (sbb / n - mb * mb) * k;
            let cov = (sab / n - ma * mb) * k;
            total += ((2.0 * ma * mb + c1) * (2.0 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            count += 1;
        }
    }
    Some(total / count as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_score_one_and_unrelated_ones_less() {
        let size = 16;
        let a: Vec<f64> = (0..size * size).map(|i| ((i * 37) % 256) as f64).collect();
        assert!((ssim(&a, &a, size).unwrap() - 1.0).abs() < 1e-12);
        let flat = vec![128.0; size * size];
        let s = ssim(&a, &flat, size).unwrap();
        assert!(s < 0.2, "{s}");
        // Inverting the image makes the structure term negative.
        let inv: Vec<f64> = a.iter().map(|v| 255.0 - v).collect();
        assert!(ssim(&a, &inv, size).unwrap() < 0.0);
        assert_eq!(ssim(&a, &a[..10], size), None);
    }

    #[test]
    fn a_constant_offset_costs_only_the_luminance_term() {
        // For x and x + c with equal variance the structure term is 1 and
        // SSIM is the luminance term (2 μa μb + C1) / (μa² + μb² + C1).
        let size = 7;
        let a = vec![100.0; size * size];
        let b = vec![120.0; size * size];
        let c1 = (0.01f64 * 255.0).powi(2);
        let want = (2.0 * 100.0 * 120.0 + c1) / (100.0f64 * 100.0 + 120.0 * 120.0 + c1);
        assert!((ssim(&a, &b, size).unwrap() - want).abs() < 1e-12);
    }
}
