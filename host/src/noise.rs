//! Deterministic hash-based value noise, for textures, bark and backgrounds.
//! Integer hashing and plain arithmetic only, so it is identical everywhere.

/// Hash of three lattice coordinates and a seed to [0, 1).
pub fn hash3(x: i32, y: i32, z: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8DA6_B343)
        ^ (y as u32).wrapping_mul(0xD816_3841)
        ^ (z as u32).wrapping_mul(0xCB1A_B31F)
        ^ seed.wrapping_mul(0x1656_67B1);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5BD1_E995);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// Smooth value noise in [0, 1) at `p` (lattice spacing 1).
pub fn value3(p: [f32; 3], seed: u32) -> f32 {
    let f = [libm::floorf(p[0]), libm::floorf(p[1]), libm::floorf(p[2])];
    let (x, y, z) = (f[0] as i32, f[1] as i32, f[2] as i32);
    let (tx, ty, tz) = (smooth(p[0] - f[0]), smooth(p[1] - f[1]), smooth(p[2] - f[2]));
    let c = |dx: i32, dy: i32, dz: i32| hash3(x + dx, y + dy, z + dz, seed);
    let x00 = lerp(c(0, 0, 0), c(1, 0, 0), tx);
    let x10 = lerp(c(0, 1, 0), c(1, 1, 0), tx);
    let x01 = lerp(c(0, 0, 1), c(1, 0, 1), tx);
    let x11 = lerp(c(0, 1, 1), c(1, 1, 1), tx);
    lerp(lerp(x00, x10, ty), lerp(x01, x11, ty), tz)
}

/// Two octaves of value noise in [0, 1).
pub fn fbm3(p: [f32; 3], seed: u32) -> f32 {
    let a = value3(p, seed);
    let b = value3([p[0] * 2.03, p[1] * 2.03, p[2] * 2.03], seed ^ 0x9E37);
    (a * 2.0 + b) / 3.0
}
