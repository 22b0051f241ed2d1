//! PLACEHOLDER (brute force) until the real neighbour list lands.
use crate::geometry::Aabb;
use crate::math::{Point, Real};

pub struct NeighbourList {
    skin: Real,
    pairs: Vec<(u32, u32)>,
    rebuilds: u64,
}

impl NeighbourList {
    pub fn new(skin: Real) -> Self {
        NeighbourList {
            skin,
            pairs: Vec::new(),
            rebuilds: 0,
        }
    }
    pub fn update(
        &mut self,
        vertices: &[Point],
        offsets: &[u32],
        _positions: &[Point],
        _angles: &[Real],
        _radii: &[Real],
    ) -> bool {
        let n = offsets.len() - 1;
        let boxes: Vec<Aabb> = (0..n)
            .map(|k| {
                Aabb::from_points(&vertices[offsets[k] as usize..offsets[k + 1] as usize])
                    .loosened(self.skin / 2.0)
            })
            .collect();
        self.pairs.clear();
        for i in 0..n {
            for j in i + 1..n {
                if boxes[i].intersects(&boxes[j]) {
                    self.pairs.push((i as u32, j as u32));
                }
            }
        }
        self.rebuilds += 1;
        true
    }
    pub fn invalidate(&mut self) {}
    pub fn pairs(&self) -> &[(u32, u32)] {
        &self.pairs
    }
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    pub fn skin(&self) -> Real {
        self.skin
    }
}
