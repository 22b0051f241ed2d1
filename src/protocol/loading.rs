//! The membrane as the engine's external loading: stress-controlled boundary forces of
//! Sec. II B, rebuilt every `interval` steps and carried rigidly by the particles in between.

use std::time::{Duration, Instant};

use crate::dynamics::{LoadContext, Loading, PointLoad};
use crate::math::{Isometry, Point, Real};
use crate::membrane::{BoundaryLoad, Membrane, boundary_loads_at, enclosed_area};

/// The membrane under an applied stress Σ = diag(σ3, σ1) (both divided by k_n).
pub struct MembraneLoading {
    /// Bending threshold θ_th of the refinement (Table I: 0.25π).
    pub theta_th: Real,
    /// Steps between rebuilds of the contour and membrane.
    pub interval: u32,
    /// Applied axial stress σ1/k_n.
    pub s1: Real,
    /// Applied lateral stress σ3/k_n.
    pub s3: Real,
    membrane: Option<Membrane>,
    since_build: u32,
    touching: Vec<u32>,
    poses: Vec<Isometry>,
    offsets: Vec<usize>,
    points: Vec<Point>,
    boundary: Vec<BoundaryLoad>,
    rebuilds: u64,
    time_in_membrane: Duration,
}

impl MembraneLoading {
    /// A membrane with no stress applied yet.
    pub fn new(theta_th: Real, interval: u32) -> Self {
        MembraneLoading {
            theta_th,
            interval: interval.max(1),
            s1: 0.0,
            s3: 0.0,
            membrane: None,
            since_build: 0,
            touching: Vec::new(),
            poses: Vec::new(),
            offsets: Vec::new(),
            points: Vec::new(),
            boundary: Vec::new(),
            rebuilds: 0,
            time_in_membrane: Duration::ZERO,
        }
    }

    /// The membrane of the last step, if one was built.
    pub fn membrane(&self) -> Option<&Membrane> {
        self.membrane.as_ref()
    }

    /// The membrane vertices where they were at the last step.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Area enclosed by the membrane at the last step.
    pub fn area(&self) -> Real {
        enclosed_area(&self.points)
    }

    /// How many times the membrane was rebuilt.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// Wall time spent building the membrane and computing its loads.
    pub fn time_in_membrane(&self) -> Duration {
        self.time_in_membrane
    }

    /// Forces a rebuild at the next step (the last membrane stays readable until then).
    pub fn invalidate(&mut self) {
        self.since_build = self.interval;
    }
}

impl Loading for MembraneLoading {
    fn loads(
        &mut self,
        ctx: &LoadContext<'_>,
        loads: &mut Vec<PointLoad>,
        damped: &mut Vec<u32>,
    ) -> Result<(), String> {
        let started = Instant::now();
        let p = ctx.particles;
        self.poses.clear();
        self.poses.extend((0..p.len()).map(|k| p.pose(k)));
        if self.membrane.is_none() || self.since_build >= self.interval {
            self.offsets.clear();
            self.offsets.extend(ctx.offsets.iter().map(|&o| o as usize));
            let m = Membrane::build(
                ctx.vertices,
                &self.offsets,
                &self.poses,
                ctx.pairs,
                self.theta_th,
            )
            .map_err(|e| format!("membrane: {e}"))?;
            self.touching = m.touching_particles();
            self.membrane = Some(m);
            self.since_build = 0;
            self.rebuilds += 1;
        }
        self.since_build += 1;
        let m = self.membrane.as_ref().expect("built above");
        m.place(&self.poses, &mut self.points);
        boundary_loads_at(m, &self.points, self.s3, self.s1, &mut self.boundary);
        loads.extend_from_slice(&self.boundary);
        damped.extend_from_slice(&self.touching);
        self.time_in_membrane += started.elapsed();
        Ok(())
    }
}
