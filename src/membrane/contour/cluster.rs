//! Which particles the contour walks: the candidate pairs that really touch, their connected
//! components, the main cluster, and the touching relation as adjacency rows.

use crate::geometry::PolygonsView;
use crate::geometry::predicates::touch;
use crate::math::Real;

use super::MembraneError;

/// The candidate pairs whose polygons touch within `tol`, normalised to i < j, sorted, unique.
pub(super) fn touching_pairs(
    polys: PolygonsView<'_>,
    pairs: &[(u32, u32)],
    tol: Real,
) -> Result<Vec<(u32, u32)>, MembraneError> {
    let n = polys.len();
    let mut normalised = Vec::with_capacity(pairs.len());
    for &(i, j) in pairs {
        if i == j || i as usize >= n || j as usize >= n {
            return Err(MembraneError::BadPair { i, j, particles: n });
        }
        normalised.push((i.min(j), i.max(j)));
    }
    normalised.sort_unstable();
    normalised.dedup();
    normalised.retain(|&(i, j)| touch(polys.get(i as usize), polys.get(j as usize), tol));
    Ok(normalised)
}

/// The particles of the largest connected cluster (ties: the one holding the smallest id) as a
/// membership mask, and the other particles, ascending.
pub(super) fn main_cluster(n: usize, touching: &[(u32, u32)]) -> (Vec<bool>, Vec<u32>) {
    let roots = components(n, touching);
    let mut size = vec![0usize; n];
    for &r in &roots {
        size[r as usize] += 1;
    }
    // Roots are the smallest id of their cluster, so the first maximum is the tie-break.
    let mut best = 0;
    for r in 0..n {
        if size[r] > size[best] {
            best = r;
        }
    }
    let member: Vec<bool> = roots.iter().map(|&r| r as usize == best).collect();
    let detached = (0..n as u32).filter(|&k| !member[k as usize]).collect();
    (member, detached)
}

/// The connected components of the touching relation: for each particle the smallest id in its
/// component.
pub(super) fn components(n: usize, touching: &[(u32, u32)]) -> Vec<u32> {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut k: u32) -> u32 {
        while parent[k as usize] != k {
            let up = parent[parent[k as usize] as usize];
            parent[k as usize] = up;
            k = up;
        }
        k
    }
    for &(i, j) in touching {
        let (ri, rj) = (root(&mut parent, i), root(&mut parent, j));
        if ri != rj {
            let (lo, hi) = (ri.min(rj), ri.max(rj));
            parent[hi as usize] = lo;
        }
    }
    (0..n as u32).map(|k| root(&mut parent, k)).collect()
}

/// Compressed rows of the touching relation, both directions.
pub(super) struct Adjacency {
    start: Vec<u32>,
    cells: Vec<u32>,
}

impl Adjacency {
    pub(super) fn new(n: usize, touching: &[(u32, u32)]) -> Self {
        let mut count = vec![0u32; n + 1];
        for &(i, j) in touching {
            count[i as usize + 1] += 1;
            count[j as usize + 1] += 1;
        }
        for k in 0..n {
            count[k + 1] += count[k];
        }
        let start = count.clone();
        let mut fill = count;
        let mut cells = vec![0u32; touching.len() * 2];
        for &(i, j) in touching {
            cells[fill[i as usize] as usize] = j;
            fill[i as usize] += 1;
            cells[fill[j as usize] as usize] = i;
            fill[j as usize] += 1;
        }
        Adjacency { start, cells }
    }

    pub(super) fn of(&self, k: u32) -> &[u32] {
        &self.cells[self.start[k as usize] as usize..self.start[k as usize + 1] as usize]
    }
}
