//! The membrane as the engine's external loading: stress-controlled boundary forces of
//! Sec. II B.
//!
//! # The membrane follows the quasistatic shape, the loads act on the current one
//! Every `interval` steps the membrane is rebuilt — contour walk, hull, bending refinement, A/B
//! segments — on the **mean configuration** of the steps since the last rebuild: each particle
//! at the mean of its poses over that window (at the first step of a stage, after
//! [`MembraneLoading::invalidate`], on the poses of that step). Between rebuilds its vertices are
//! material points carried by their particles, and each segment carries
//! f = −p N^out − q D·N^out_ref ([`boundary_loads_split`]): the pressure p = (σ1 + σ3)/2 on the
//! segment as it is now, the deviatoric part q = (σ1 − σ3)/2, D = diag(−1, 1), on the segment in
//! the mean configuration it was built on. At rest the two coincide and f = −Σ·N^out.
//!
//! Why not the instantaneous configuration, as a literal reading of Sec. II B would: the membrane
//! is a loading device for quasistatic paths, and its loads must not respond to the particles'
//! vibrations at the contact time scale λ, or they can feed them (docs/membrane.md):
//! - a deviatoric traction on the current shape is a circulatory follower load (it has no
//!   potential; see [`boundary_loads_split`]); on a corner particle rocking on its contacts it
//!   did +2·10⁻² k_n ℓ0² of work per t0, all of it dissipated by the dashpots, and the sample never
//!   relaxed;
//! - a rebuild on the current configuration changes the membrane's topology when a vibrating
//!   particle's contour points cross the bending threshold θ_b = θ_th, where the membrane's area
//!   jumps by a finite triangle; with the rebuild interval as a delay, the switching is a
//!   hysteresis loop run in the direction that pumps (an extruded corner particle hanging by a
//!   vertex kept a vibration of 2·10⁻⁵ k_n ℓ0² going for 10 t0; with rebuilds stopped it decayed by
//!   22 decades in 0.16 t0).
//!
//! # Stage starts and the reference shape (`docs/probe.md`, "The stage start")
//! Two scene settings decide whether the loads ever jump. `membrane_at_stage_start`: under
//! "rebuild" (the default) every stage starts with a rebuild on its first step's configuration;
//! under "keep" the membrane carries over, and a stage-end checkpoint stores its
//! [`LoadingState`] so a restored run meets the same membrane. `membrane_reference`: under
//! "built" (the default) the deviatoric part acts on the mean configuration of the last build
//! until the next one; under "following" on the membrane's nodes averaged exponentially over
//! [`FOLLOW_PERIODS`] contact periods, updated every step. A probe needs both of the second
//! kind: a jump of the loads rings a relaxed packing and takes its sliding contacts off the
//! Coulomb cap, and a reference the sample leaves behind makes a held base creep.
//!
//! On a window of many contact periods the mean configuration does not vibrate, so neither load
//! can pump, while both follow the quasistatic deformation, which changes the shape by ~10⁻²
//! per t0: the default window of 10 contact periods (200 steps at 20 steps per period, 0.008 t0
//! at Table I's λ) lags it by ~10⁻⁴ of a stage's deformation. The pressure part stays on the
//! current shape because a pressure is conservative whatever the shape: its loads are exactly
//! −p ∂A/∂(vertex), so they only ever do the work −p dA.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::dynamics::{LoadContext, Loading, Particles, PointLoad};
use crate::geometry::PolygonsView;
use crate::math::{Isometry, Point, Real, Vector};
use crate::membrane::{BoundaryLoad, Membrane, MembraneError, boundary_loads_split, enclosed_area};

/// A particle on the membrane that has moved this far (units of ℓ0, at its farthest vertex)
/// since the configuration the membrane was built on makes the membrane rebuild at once, on the
/// current configuration: a rearrangement (a corner particle squeezed out moves 0.1 ℓ0 in a few
/// hundred steps) must not meet a membrane of the shape before it, while the vibrations the
/// mean configuration filters out have amplitudes of 10⁻⁴–10⁻³ ℓ0. Half the default skin of the
/// neighbour list.
pub const REBUILD_MOVE: Real = 0.025;

/// What a stage start does to the membrane, a scene setting (`numerics.membrane_at_stage_start`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MembraneAtStageStart {
    /// The next stage (and a run restored from the checkpoint at the stage end) meets the
    /// membrane and loads the last stage ended with; rebuilds follow the interval and
    /// [`REBUILD_MOVE`] only. What a probe needs (`docs/probe.md`).
    Keep,
    /// Rebuild at the first step of every stage on that step's configuration
    /// ([`MembraneLoading::invalidate`]): every run before 2026-12-17, and still the default,
    /// because with `Keep` the 20 × 20 sample's axial stage to q = 0.5 p does not relax in
    /// 10 t0 (`docs/probe.md`, "The stage start").
    #[default]
    Rebuild,
}

/// Which shape the deviatoric part of the membrane's load acts on, a scene setting
/// (`numerics.membrane_reference`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MembraneReference {
    /// The mean configuration of the last build, fixed until the next: every earlier result.
    /// Between builds the sample leaves it behind; a held base that creeps keeps creeping
    /// until a rebuild resets it with a jump (`docs/probe.md`).
    #[default]
    Built,
    /// The membrane's nodes averaged exponentially over [`FOLLOW_PERIODS`] contact periods,
    /// every step: the shape follows the quasistatic deformation without lag building up and
    /// without jumps, while a vibration at the contact period moves it by ~2 % of itself.
    Following,
}

/// The time constant of [`MembraneReference::Following`], in contact periods (the default
/// window of the mean configuration: 200 steps at 20 steps per period).
pub const FOLLOW_PERIODS: Real = 10.0;

/// The membrane under an applied stress Σ = diag(σ3, σ1) (both divided by k_n).
pub struct MembraneLoading {
    /// Bending threshold θ_th of the refinement (Table I: 0.25π).
    pub theta_th: Real,
    /// Steps between rebuilds of the contour and membrane, and the window of the mean
    /// configuration each rebuild is made on (module documentation).
    pub interval: u32,
    /// Applied axial stress σ1/k_n.
    pub s1: Real,
    /// Applied lateral stress σ3/k_n.
    pub s3: Real,
    membrane: Option<Membrane>,
    since_build: u32,
    touching: Vec<u32>,
    poses: Vec<Isometry>,
    points: Vec<Point>,
    boundary: Vec<BoundaryLoad>,
    rebuilds: u64,
    time_in_membrane: Duration,
    /// The mean configuration the membrane was last built on: poses, world vertices, and the
    /// membrane's vertices placed on it (the deviatoric load's geometry).
    built_on: Vec<Isometry>,
    built_vertices: Vec<Point>,
    reference_points: Vec<Point>,
    /// With [`MembraneReference::Following`], the averaging weight per step 1/τ (τ in steps).
    follow: Option<Real>,
    /// The candidate neighbour pairs the membrane was last built with (kept for [`state`]).
    ///
    /// [`state`]: MembraneLoading::state
    build_pairs: Vec<(u32, u32)>,
    /// Sums of (x, y, angle) per particle over the steps since the last rebuild, and how many.
    pose_sums: Vec<[Real; 3]>,
    window: u32,
}

/// Why the membrane could not be built, or a membrane state not restored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadingError {
    /// The membrane state (from a checkpoint) is of another packing.
    #[error(
        "the membrane state has {poses} poses and {window_sums} window sums for {particles} \
         particles"
    )]
    StateParticles {
        poses: usize,
        window_sums: usize,
        particles: usize,
    },
    /// The state's reference nodes are not those of the membrane it rebuilds.
    #[error("the membrane state has {nodes} reference nodes for a membrane of {membrane}")]
    StateReference { nodes: usize, membrane: usize },
    /// The message includes the membrane's: it is not also a `source`, so that a chain
    /// printer does not say it twice.
    #[error("membrane: {0}")]
    Membrane(MembraneError),
}

/// What [`MembraneLoading`] carries from one step to the next, beyond the applied stress: enough
/// to rebuild the very membrane it had, so that a run restored from a checkpoint continues
/// bit-identically without a rebuild (a rebuild at a stage start is a jump of the loads:
/// [`MembraneLoading::invalidate`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LoadingState {
    /// The mean configuration the membrane was last built on.
    pub built_on: Vec<Isometry>,
    /// The candidate neighbour pairs of that build.
    pub pairs: Vec<(u32, u32)>,
    pub since_build: u32,
    /// Sums of (x, y, angle) per particle over the window's steps, and how many.
    pub pose_sums: Vec<[Real; 3]>,
    pub window: u32,
    /// The deviatoric load's reference nodes (they differ from the build's only with
    /// [`MembraneReference::Following`]).
    pub reference: Vec<Point>,
}

impl MembraneLoading {
    /// A membrane with no stress applied yet, rebuilt every `interval` steps on the mean
    /// configuration of those steps.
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
            points: Vec::new(),
            boundary: Vec::new(),
            rebuilds: 0,
            time_in_membrane: Duration::ZERO,
            built_on: Vec::new(),
            built_vertices: Vec::new(),
            reference_points: Vec::new(),
            follow: None,
            build_pairs: Vec::new(),
            pose_sums: Vec::new(),
            window: 0,
        }
    }

    /// The deviatoric load on a reference shape that follows the membrane's nodes with a time
    /// constant of `tau_steps` steps ([`MembraneReference::Following`]).
    pub fn following(mut self, tau_steps: Real) -> Self {
        self.follow = Some(1.0 / tau_steps.max(1.0));
        self
    }

    /// The membrane of the last step, if one was built.
    pub fn membrane(&self) -> Option<&Membrane> {
        self.membrane.as_ref()
    }

    /// The membrane vertices where they were at the last step.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// The membrane vertices in the mean configuration the membrane was last built on: the
    /// geometry of the deviatoric part of the loads (module documentation).
    pub fn reference_points(&self) -> &[Point] {
        &self.reference_points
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

    /// Forces a rebuild at the next step (the last membrane stays readable until then), on the
    /// configuration of that step. The loads jump there: the deviatoric part moves from the
    /// mean configuration of the last build to the current one, and the contour may change. At
    /// a relaxed state that jump rings the packing and takes the contacts that slid on the way
    /// off their Coulomb cap (docs/probe.md), so it is done only where there is no membrane
    /// state to carry over (`numerics.membrane_at_stage_start = "rebuild"`, old checkpoints).
    pub fn invalidate(&mut self) {
        self.since_build = self.interval;
        self.window = 0;
        self.pose_sums.clear();
    }

    /// The state to carry over (None before the first build).
    pub fn state(&self) -> Option<LoadingState> {
        self.membrane.as_ref()?;
        Some(LoadingState {
            built_on: self.built_on.clone(),
            pairs: self.build_pairs.clone(),
            since_build: self.since_build,
            pose_sums: self.pose_sums.clone(),
            window: self.window,
            reference: self.reference_points.clone(),
        })
    }

    /// Puts the loading in `state` for `particles`, whose world vertices are laid out as
    /// `polygons` (the engine's): the membrane is rebuilt on the state's configuration and pairs,
    /// which gives the membrane that state was taken from, and its schedule and window go on.
    pub fn restore(
        &mut self,
        state: &LoadingState,
        particles: &Particles,
        polygons: PolygonsView<'_>,
    ) -> Result<(), LoadingError> {
        let n = particles.len();
        if state.built_on.len() != n || state.pose_sums.len() != n {
            return Err(LoadingError::StateParticles {
                poses: state.built_on.len(),
                window_sums: state.pose_sums.len(),
                particles: n,
            });
        }
        self.built_on.clone_from(&state.built_on);
        self.build(particles, polygons, &state.pairs)?;
        self.since_build = state.since_build;
        self.pose_sums.clone_from(&state.pose_sums);
        self.window = state.window;
        if state.reference.len() == self.reference_points.len() {
            self.reference_points.clone_from(&state.reference);
        } else if !state.reference.is_empty() {
            return Err(LoadingError::StateReference {
                nodes: state.reference.len(),
                membrane: self.reference_points.len(),
            });
        }
        // Where the membrane is now, for what is measured before the next step.
        self.poses.clear();
        self.poses.extend((0..n).map(|k| particles.pose(k)));
        let m = self.membrane.as_ref().expect("built above");
        m.place(&self.poses, &mut self.points);
        Ok(())
    }

    /// Builds the membrane on `self.built_on` with the candidate pairs `pairs`; `polygons` are
    /// the particles' world vertices (only their layout is used).
    fn build(
        &mut self,
        particles: &Particles,
        polygons: PolygonsView<'_>,
        pairs: &[(u32, u32)],
    ) -> Result<(), LoadingError> {
        self.built_vertices.clear();
        for (k, pose) in self.built_on.iter().enumerate() {
            self.built_vertices
                .extend(particles.shape[k].vertices().iter().map(|v| pose * v));
        }
        let built = polygons
            .with_vertices(&self.built_vertices)
            .map_err(|e| LoadingError::Membrane(e.into()))?;
        let m = Membrane::from_polygons(built, &self.built_on, pairs, self.theta_th)
            .map_err(LoadingError::Membrane)?;
        m.place(&self.built_on, &mut self.reference_points);
        self.touching = m.touching_particles();
        self.membrane = Some(m);
        self.build_pairs.clear();
        self.build_pairs.extend_from_slice(pairs);
        self.since_build = 0;
        Ok(())
    }

    /// Whether a particle on the membrane has moved, since the configuration the membrane was
    /// built on, by more than [`REBUILD_MOVE`] at some vertex (translation plus its radius times
    /// the rotation, the neighbour list's bound).
    fn moved_since_build(&self, particles: &Particles) -> bool {
        if self.membrane.is_none() || self.built_on.len() != particles.len() {
            return false;
        }
        self.touching.iter().any(|&k| {
            let k = k as usize;
            let built = &self.built_on[k];
            let shift = (particles.position[k].coords - built.translation.vector).norm();
            let turn = (particles.angle[k] - built.rotation.angle()).abs();
            let turn = turn.min((turn - std::f64::consts::TAU).abs());
            !(shift + particles.shape[k].radius() * turn <= REBUILD_MOVE)
        })
    }

    /// Adds this step's poses to the window's sums.
    fn accumulate(&mut self, particles: &Particles) {
        let n = particles.len();
        if self.pose_sums.len() != n {
            self.pose_sums.clear();
            self.pose_sums.resize(n, [0.0; 3]);
            self.window = 0;
        }
        // The angles as the engine integrates them, unwrapped, so that their mean is the mean
        // rotation.
        for (k, s) in self.pose_sums.iter_mut().enumerate() {
            s[0] += particles.position[k].x;
            s[1] += particles.position[k].y;
            s[2] += particles.angle[k];
        }
        self.window += 1;
    }

    /// The configuration to build on: the window's mean poses, or this step's when the window
    /// is empty; the window is emptied.
    fn take_mean(&mut self) {
        self.built_on.clone_from(&self.poses);
        if self.window > 0 {
            let w = self.window as Real;
            for (pose, s) in self.built_on.iter_mut().zip(&self.pose_sums) {
                *pose = Isometry::new(Vector::new(s[0] / w, s[1] / w), s[2] / w);
            }
        }
        for s in &mut self.pose_sums {
            *s = [0.0; 3];
        }
        self.window = 0;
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
        let moved = self.moved_since_build(p);
        if self.membrane.is_none() || self.since_build >= self.interval || moved {
            if moved {
                // A rearrangement, not a vibration: build on the configuration as it is now.
                self.window = 0;
            }
            self.take_mean();
            // The engine's loading interface carries a message (tests implement it so).
            self.build(p, ctx.polygons, ctx.pairs)
                .map_err(|e| e.to_string())?;
            self.rebuilds += 1;
        }
        self.since_build += 1;
        self.accumulate(p);
        let m = self.membrane.as_ref().expect("built above");
        m.place(&self.poses, &mut self.points);
        if let Some(a) = self.follow {
            for (r, c) in self.reference_points.iter_mut().zip(&self.points) {
                *r += (c - *r) * a;
            }
        }
        boundary_loads_split(
            m,
            &self.points,
            &self.reference_points,
            0.5 * (self.s1 + self.s3),
            0.5 * (self.s1 - self.s3),
            &mut self.boundary,
        );
        loads.extend_from_slice(&self.boundary);
        damped.extend_from_slice(&self.touching);
        self.time_in_membrane += started.elapsed();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_membrane_state_of_another_packing_is_refused_with_its_counts() {
        let state = LoadingState {
            built_on: vec![Isometry::identity(); 2],
            pairs: Vec::new(),
            since_build: 0,
            pose_sums: vec![[0.0; 3]; 3],
            window: 0,
            reference: Vec::new(),
        };
        let mut loading = MembraneLoading::new(0.25 * std::f64::consts::PI, 200);
        let none = PolygonsView::new(&[], &[0]).expect("no polygons");
        let err = loading
            .restore(&state, &Particles::new(), none)
            .unwrap_err();
        assert_eq!(
            err,
            LoadingError::StateParticles {
                poses: 2,
                window_sums: 3,
                particles: 0
            }
        );
        assert_eq!(
            err.to_string(),
            "the membrane state has 2 poses and 3 window sums for 0 particles"
        );
    }
}
