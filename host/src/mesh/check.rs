//! Mesh sanity: every connected piece of a part is closed (each edge shared
//! by exactly two triangles, in opposite directions, i.e. consistently
//! wound) and encloses positive volume (wound outward).

use std::collections::HashMap;

use super::Part;

/// Checks `part`; the error says which rule failed where.
pub fn closed_and_outward(part: &Part) -> Result<(), String> {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &part.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    for (&(a, b), &count) in &directed {
        if count != 1 {
            return Err(format!(
                "{}: edge {a}->{b} is used {count} times in one direction",
                part.material.name()
            ));
        }
        if directed.get(&(b, a)) != Some(&1) {
            return Err(format!(
                "{}: edge {a}->{b} has no opposite half (open or inconsistently wound)",
                part.material.name()
            ));
        }
    }
    // Signed volume per connected piece (union-find over shared vertices).
    let n = part.positions.len();
    let mut up: Vec<usize> = (0..n).collect();
    fn find(up: &mut [usize], mut x: usize) -> usize {
        while up[x] != x {
            up[x] = up[up[x]];
            x = up[x];
        }
        x
    }
    for t in &part.triangles {
        let r0 = find(&mut up, t[0] as usize);
        for &v in &t[1..] {
            let r = find(&mut up, v as usize);
            up[r] = r0;
        }
    }
    let mut volume: HashMap<usize, f64> = HashMap::new();
    for t in &part.triangles {
        let [a, b, c] = t.map(|i| part.positions[i as usize].as_dvec3());
        let root = find(&mut up, t[0] as usize);
        *volume.entry(root).or_insert(0.0) += a.dot(b.cross(c)) / 6.0;
    }
    for (root, v) in volume {
        if v <= 0.0 {
            return Err(format!(
                "{}: the piece at vertex {root} has volume {v:e} (wound inward or flat)",
                part.material.name()
            ));
        }
    }
    Ok(())
}
