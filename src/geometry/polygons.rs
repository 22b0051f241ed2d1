//! Many polygons in one flat vertex array (struct of arrays): polygon k owns the vertices
//! `offsets[k]..offsets[k + 1]`. The engine's world vertices, the neighbour list, the membrane
//! and the viewer all pass them this way.
//!
//! The offsets are checked once, where the polygons are put together ([`Polygons::new`],
//! [`PolygonsView::new`], [`PolygonsView::with_vertices`]); afterwards [`PolygonsView::get`] slices
//! with them as they are, so a loop over contacts pays the same as slicing by hand.
//!
//! Offsets are `usize`, the type Rust indexes with: no cast at any slice. What it costs is 4
//! bytes per polygon more than `u32` would, next to the ~100 bytes of its vertices.

use std::ops::Range;

use crate::math::{Point, Real};

use super::Aabb;

/// Why a flat vertex array and its offsets are not polygons. Each variant that concerns one
/// polygon names it (its particle id).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonsError {
    #[error(
        "vertex offsets must have one entry per polygon plus one, start at 0 and end at the \
         vertex count {vertices}; got {got} entries ({problem})"
    )]
    BadOffsets {
        vertices: usize,
        got: usize,
        problem: &'static str,
    },
    #[error("particle {particle} has {count} vertices; a polygon needs at least 3")]
    TooFewVertices { particle: u32, count: usize },
    #[error("the vertex offsets of particle {particle} decrease, from {start} to {end}")]
    DecreasingOffsets {
        particle: u32,
        start: usize,
        end: usize,
    },
    #[error("{got} vertices given for polygons laid out for {expected}")]
    VertexCount { expected: usize, got: usize },
}

/// Checks that `offsets` lay out polygons of at least 3 vertices each over `vertices` vertices.
fn check(vertices: usize, offsets: &[usize]) -> Result<(), PolygonsError> {
    let bad = |problem| PolygonsError::BadOffsets {
        vertices,
        got: offsets.len(),
        problem,
    };
    match (offsets.first(), offsets.last()) {
        (None, _) => return Err(bad("no entries")),
        (Some(&first), _) if first != 0 => return Err(bad("the first offset is not 0")),
        (_, Some(&last)) if last != vertices => {
            return Err(bad("the last offset is not the vertex count"));
        }
        _ => {}
    }
    for (k, w) in offsets.windows(2).enumerate() {
        let particle = k as u32;
        let (start, end) = (w[0], w[1]);
        if end < start {
            return Err(PolygonsError::DecreasingOffsets {
                particle,
                start,
                end,
            });
        }
        if end - start < 3 {
            return Err(PolygonsError::TooFewVertices {
                particle,
                count: end - start,
            });
        }
    }
    Ok(())
}

/// Polygons that own their flat vertex array, e.g. the engine's world vertices: the layout
/// (the offsets) is fixed and checked at construction, the vertices may be rewritten in place.
/// `V` is the vertex type ([`Point`] but for the viewer's plain pairs).
#[derive(Clone, Debug, PartialEq)]
pub struct Polygons<V = Point> {
    vertices: Vec<V>,
    offsets: Vec<usize>,
}

impl<V> Default for Polygons<V> {
    /// No polygons.
    fn default() -> Self {
        Polygons {
            vertices: Vec::new(),
            offsets: vec![0],
        }
    }
}

impl<V> Polygons<V> {
    /// The polygons `vertices[offsets[k]..offsets[k + 1]]`, if the offsets start at 0, end at
    /// the vertex count and give every polygon at least 3 vertices.
    pub fn new(vertices: Vec<V>, offsets: Vec<usize>) -> Result<Self, PolygonsError> {
        check(vertices.len(), &offsets)?;
        Ok(Polygons { vertices, offsets })
    }

    /// The borrowed view that functions take, and that reads the polygons.
    #[inline]
    pub fn view(&self) -> PolygonsView<'_, V> {
        PolygonsView {
            vertices: &self.vertices,
            offsets: &self.offsets,
        }
    }

    /// The vertices, to be overwritten in place, and the offsets that lay them out (which stay).
    #[inline]
    pub fn parts_mut(&mut self) -> (&mut [V], &[usize]) {
        (&mut self.vertices, &self.offsets)
    }
}

impl<V: Clone + Default> Polygons<V> {
    /// Polygons with the vertex counts `counts`, every vertex `V::default()` (the origin) until
    /// it is written through [`parts_mut`](Self::parts_mut).
    pub fn with_counts(counts: impl IntoIterator<Item = usize>) -> Result<Self, PolygonsError> {
        let mut offsets = vec![0];
        for count in counts {
            offsets.push(offsets[offsets.len() - 1] + count);
        }
        let vertices = vec![V::default(); offsets[offsets.len() - 1]];
        Polygons::new(vertices, offsets)
    }
}

/// Polygons in a flat vertex array owned elsewhere: what the engine hands to the neighbour
/// list, the membrane and the loads. Cheap to copy; its offsets were checked when it was made.
#[derive(Debug, PartialEq)]
pub struct PolygonsView<'a, V = Point> {
    vertices: &'a [V],
    offsets: &'a [usize],
}

impl<V> Clone for PolygonsView<'_, V> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<V> Copy for PolygonsView<'_, V> {}

impl<'a, V> PolygonsView<'a, V> {
    /// The polygons `vertices[offsets[k]..offsets[k + 1]]`, if the offsets start at 0, end at
    /// the vertex count and give every polygon at least 3 vertices.
    pub fn new(vertices: &'a [V], offsets: &'a [usize]) -> Result<Self, PolygonsError> {
        check(vertices.len(), offsets)?;
        Ok(PolygonsView { vertices, offsets })
    }

    /// The same polygons with other vertices laid out alike (e.g. at other poses): only their
    /// number is checked.
    pub fn with_vertices<'b>(self, vertices: &'b [V]) -> Result<PolygonsView<'b, V>, PolygonsError>
    where
        'a: 'b,
    {
        if vertices.len() != self.vertices.len() {
            return Err(PolygonsError::VertexCount {
                expected: self.vertices.len(),
                got: vertices.len(),
            });
        }
        Ok(PolygonsView {
            vertices,
            offsets: self.offsets,
        })
    }

    /// Number of polygons.
    #[inline]
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Whether there are no polygons.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The vertices of polygon `k`. Panics if there is no polygon `k`.
    #[inline]
    pub fn get(&self, k: usize) -> &'a [V] {
        &self.vertices[self.offsets[k]..self.offsets[k + 1]]
    }

    /// Where the vertices of polygon `k` are in [`vertices`](Self::vertices).
    #[inline]
    pub fn range(&self, k: usize) -> Range<usize> {
        self.offsets[k]..self.offsets[k + 1]
    }

    /// Every polygon's vertices, in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &'a [V]> + DoubleEndedIterator + 'a {
        let vertices = self.vertices;
        self.offsets.windows(2).map(move |w| &vertices[w[0]..w[1]])
    }

    /// All vertices, polygon after polygon.
    #[inline]
    pub fn vertices(&self) -> &'a [V] {
        self.vertices
    }

    /// The offsets: polygon k owns `vertices()[offsets[k]..offsets[k + 1]]`.
    #[inline]
    pub fn offsets(&self) -> &'a [usize] {
        self.offsets
    }
}

impl PolygonsView<'_, Point> {
    /// The mean bounding-box diagonal: the length scale of tolerances on these polygons
    /// ([`Tolerance`](super::Tolerance)). 1 when it is not positive (points only, or no
    /// polygons), so that a tolerance on that scale stays defined.
    pub fn mean_size(&self) -> Real {
        let total: Real = self.iter().map(|p| Aabb::from_points(p).diagonal()).sum();
        let mean = total / self.len() as Real;
        if mean > 0.0 { mean } else { 1.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn squares() -> (Vec<Point>, Vec<usize>) {
        let unit = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
        let mut vertices: Vec<Point> = unit.iter().map(|&(x, y)| Point::new(x, y)).collect();
        vertices.extend(
            unit.iter()
                .map(|&(x, y)| Point::new(2.0 * x + 5.0, 2.0 * y)),
        );
        (vertices, vec![0, 4, 8])
    }

    #[test]
    fn slices_by_offset_and_iterates_in_order() {
        let (v, o) = squares();
        let polys = PolygonsView::new(&v, &o).unwrap();
        assert_eq!(polys.len(), 2);
        assert_eq!(polys.get(1), &v[4..8]);
        assert_eq!(polys.range(1), 4..8);
        let all: Vec<&[Point]> = polys.iter().collect();
        assert_eq!(all, [&v[..4], &v[4..]]);
        let mean = 0.5 * (2f64.sqrt() + 2.0 * 2f64.sqrt());
        assert_eq!(polys.mean_size(), mean);
    }

    #[test]
    fn bad_layouts_are_refused_naming_the_polygon() {
        let (v, _) = squares();
        let err = |o: &[usize]| PolygonsView::new(&v, o).unwrap_err();
        assert!(matches!(err(&[]), PolygonsError::BadOffsets { .. }));
        assert!(matches!(err(&[1, 4, 8]), PolygonsError::BadOffsets { .. }));
        assert!(matches!(err(&[0, 4, 7]), PolygonsError::BadOffsets { .. }));
        assert_eq!(
            err(&[0, 6, 2, 8]),
            PolygonsError::DecreasingOffsets {
                particle: 1,
                start: 6,
                end: 2
            }
        );
        let short = err(&[0, 4, 6, 8]);
        assert_eq!(
            short,
            PolygonsError::TooFewVertices {
                particle: 1,
                count: 2
            }
        );
        assert!(short.to_string().contains("particle 1"), "{short}");
        let polys = PolygonsView::new(&v, &[0, 4, 8]).unwrap();
        assert!(matches!(
            polys.with_vertices(&v[..7]),
            Err(PolygonsError::VertexCount {
                expected: 8,
                got: 7
            })
        ));
        assert!(PolygonsView::<Point>::new(&[], &[0]).unwrap().is_empty());
    }

    #[test]
    fn owned_polygons_keep_their_layout() {
        let mut polys: Polygons = Polygons::with_counts([3, 4]).unwrap();
        assert_eq!(polys.view().offsets(), &[0, 3, 7]);
        let (vertices, offsets) = polys.parts_mut();
        vertices[offsets[1]] = Point::new(1.0, 2.0);
        assert_eq!(polys.view().get(1)[0], Point::new(1.0, 2.0));
        assert!(Polygons::<Point>::with_counts([3, 2]).is_err());
        assert!(Polygons::<Point>::default().view().is_empty());
    }
}
