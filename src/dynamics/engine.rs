//! One time step of Eq. (3): world vertices, broad phase, overlaps and contact forces (in
//! parallel), external loads, integration, energy ledger and the checks that stop a run that has
//! gone numerically wrong.
//!
//! Determinism: the per-pair work runs on rayon's pool, but each pair's result depends only on
//! the state, and forces are summed afterwards in the fixed order of the sorted pair list, so the
//! state after any number of steps is bit-identical whatever the thread count.
//!
//! # Layout
//! This file holds the engine's state and the order of a step; `passes` the two parallel
//! passes over blocks of particles (prediction with world vertices, force sums with
//! correction) and `pairs` the contact phase over chunks of candidate pairs with what it keeps
//! per pair. A step waits for its threads three times, once per parallel pass.

use std::sync::atomic::AtomicBool;
use std::sync::{Mutex, OnceLock};

use crate::contact::NeighbourList;
use crate::contact::law::{ContactForce, ContactHistory, ContactParameters};
use crate::geometry::{Overlap, Polygons, PolygonsView};
use crate::math::{Point, Real, Vector, spin_cross};

use super::energy::EnergyLedger;
use super::error::{DynamicsError, SnapshotMismatch};
use super::integrator::{IntegratorKind, IntegratorState};
use super::particles::Particles;
use super::timings::{Phase, StepTimings};

mod pairs;
mod passes;

use pairs::{ChunkContacts, PairForce};
use passes::PARTICLE_CHUNK;

/// Numerical settings of the engine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EngineConfig {
    /// The contact law's parameters (Table I).
    pub contact: ContactParameters,
    /// Which integrator.
    pub integrator: IntegratorKind,
    /// dt = λ / steps_per_period.
    pub steps_per_period: Real,
    /// Margin of the neighbour list's boxes, in units of ℓ0.
    pub skin: Real,
    /// A contact whose overlap area exceeds this fraction of the smaller polygon's area stops
    /// the run.
    pub max_overlap_fraction: Real,
    /// The run stops when the energy ledger's residual exceeds this fraction of its scale
    /// (energy appearing from nowhere: an unstable time step) at
    /// [`ENERGY_GROWTH_STEPS`] consecutive steps.
    pub max_energy_residual: Real,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            contact: ContactParameters::default(),
            integrator: IntegratorKind::Gear5,
            steps_per_period: DEFAULT_STEPS_PER_PERIOD,
            skin: 0.05,
            max_overlap_fraction: 0.1,
            max_energy_residual: 0.5,
        }
    }
}

/// Default steps per characteristic period λ (see `tests/integrator_accuracy.rs` for the
/// measurement it is chosen from).
pub const DEFAULT_STEPS_PER_PERIOD: Real = 20.0;

/// Consecutive steps the ledger's residual must exceed its bound before the run is stopped.
///
/// An unstable time step makes the energy grow at every step (by a factor ≈ 190 per step at
/// twice Verlet's limit, ω dt = 4), so waiting a few steps costs nothing. Two things exceed the
/// bound for a step or two without anything being wrong:
/// - the ledger's integrals are first order (the rectangle rule with the predicted velocities):
///   after n steps of a load applied to a packing at rest the residual is 1/n of the energy, so
///   a stage whose load jumps in one step reads ½ at its second step;
/// - a contact whose chord is at the floor √a/4 (a needle-shaped sliver between two nearly
///   coincident edges of the tiling, see geometry/overlap/mod.rs) holds ½δ² = 8a, not the work its
///   force did; it lasts one step. On the 10 × 10 sample of seed 1 compressed to 0.2 MPa one
///   such contact of area 2.7e-13 held 2.19e-12 at step 4, when the packing's energy was
///   2e-15, and the run stopped there before this count existed.
pub const ENERGY_GROWTH_STEPS: u32 = 4;

/// A particle's position and velocities at a force evaluation.
#[derive(Clone, Copy, Debug, Default)]
struct Predicted {
    position: Point,
    velocity: Vector,
    omega: Real,
}

/// The energies and powers of one force evaluation, for the ledger.
#[derive(Clone, Copy, Debug, Default)]
struct Budget {
    /// Σ ½ f_n,el² over the contacts.
    elastic_normal: Real,
    /// The tangential springs' energy.
    elastic_tangential: Real,
    /// The dashpots' power, contacts and boundary damping (positive: dissipated).
    viscous_power: Real,
    /// Energy lost to sliding this step.
    sliding_loss: Real,
    /// The normal springs' elastic power.
    elastic_power: Real,
    /// The external loads' power.
    external_power: Real,
}

/// An estimate of the steps per period λ that keep the stiffest mode resolved, from the
/// lightest particle's mass m: a particle between two neighbours on opposite faces (stiffness 2
/// in units of k_n) oscillates at ω = √(2/m)/λ, and the steps per period are (10/3)√(2/m_min),
/// i.e. ω dt = 0.3 on that scale.
///
/// The packing's stiffest mode is stiffer than that one particle's: the stability matrix
/// (docs/stability.md, 5 × 5 sample, m_min = 0.468) measured the limits at ω dt = 0.44 for
/// Gear5 and 0.58 for Verlet on this scale (Verlet's true limit is ω dt = 2, so k_eff ≈ 24 k_n),
/// i.e. 4.73 and 3.55 steps per period. The estimate, 6.9 there, keeps Gear5 at 0.68 and Verlet
/// at 0.52 of their limits. It leaves out the dashpots, whose rate ∝ γ/λ also bounds dt for
/// γ well above Table I's (docs/stability.md).
pub fn stable_steps_per_period(m_min: Real) -> Real {
    (10.0 / 3.0) * (2.0 / m_min).sqrt()
}

impl EngineConfig {
    /// The time step dt = λ / steps_per_period, in units of t0.
    pub fn dt(&self) -> Real {
        self.contact.lambda / self.steps_per_period
    }
}

/// One closed contact between particles i < j.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    pub overlap: Overlap,
    pub force: ContactForce,
    pub history: ContactHistory,
}

/// A force applied at a world point of one particle by something outside the packing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLoad {
    pub particle: u32,
    pub point: Point,
    pub force: Vector,
}

/// What a [`Loading`] sees when it is asked for its loads.
pub struct LoadContext<'a> {
    pub step: u64,
    pub time: Real,
    pub particles: &'a Particles,
    /// World vertices of all particles.
    pub polygons: PolygonsView<'a>,
    /// Candidate neighbour pairs (boxes touching), sorted.
    pub pairs: &'a [(u32, u32)],
}

/// External loads on the packing (the membrane of Sec. II B implements this).
pub trait Loading {
    /// Appends this step's point loads to `loads` and the particles that feel the boundary
    /// damping −λγ m v of Eq. (4) to `damped`.
    fn loads(
        &mut self,
        ctx: &LoadContext<'_>,
        loads: &mut Vec<PointLoad>,
        damped: &mut Vec<u32>,
    ) -> Result<(), String>;
}

/// No external loads.
pub struct Unloaded;

impl Loading for Unloaded {
    fn loads(
        &mut self,
        _: &LoadContext<'_>,
        _: &mut Vec<PointLoad>,
        _: &mut Vec<u32>,
    ) -> Result<(), String> {
        Ok(())
    }
}

/// Everything an engine needs, beyond its scene (shapes, masses, configuration), to continue
/// bit-identically: the state, the integrator's derivatives, the contacts' history and the
/// ledger's running sums. The neighbour list is not part of it: it is rebuilt on restore, and
/// the forces do not depend on which extra candidate pairs it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct EngineSnapshot {
    pub step: u64,
    pub time: Real,
    pub initialized: bool,
    pub position: Vec<Point>,
    pub angle: Vec<Real>,
    pub velocity: Vec<Vector>,
    pub omega: Vec<Real>,
    pub integrator: IntegratorState,
    /// (i, j, history) of every closed contact, sorted by pair.
    pub history: Vec<(u32, u32, ContactHistory)>,
    pub ledger: EnergyLedger,
}

/// The packing and everything needed to advance it.
pub struct Engine {
    pub config: EngineConfig,
    pub particles: Particles,
    integrator: IntegratorState,
    neighbours: NeighbourList,
    /// The history of each candidate pair of `neighbours` (same index), `None` when the pair was
    /// not in contact at the last force evaluation. Remapped from `contacts` at every rebuild of
    /// the list, so that a contact finds its history without a search.
    history: Vec<Option<ContactHistory>>,
    /// The same slots as they were before the last evaluation: what it started from (the
    /// tangential springs), kept so that its contacts can be computed again
    /// ([`Engine::contacts`]). The two are swapped at each evaluation.
    history_before: Vec<Option<ContactHistory>>,
    /// The contact histories of a restored snapshot, until the rebuild that maps them onto the
    /// neighbour list.
    restored: Option<Vec<(u32, u32, ContactHistory)>>,
    /// Whether [`Engine::contacts`] was asked for since the last evaluation: the next one then
    /// keeps its contacts in full instead of computing them again when asked.
    contacts_asked: AtomicBool,
    /// The position and velocities of each particle at the last evaluation (the predicted
    /// state), for computing its contacts again.
    predicted: Vec<Predicted>,
    /// The dt of the last evaluation.
    last_dt: Real,
    /// Each chunk's closed contacts of the last evaluation (buffers kept between steps); in
    /// chunk order they are the contacts sorted by pair.
    chunk_contacts: Vec<ChunkContacts>,
    /// The chunks' contacts joined into one list, made when [`Engine::contacts`] is first
    /// asked for after an evaluation (a step that nobody reads them at does not copy them:
    /// 280 B a contact, 6 % of a step when it was done every step).
    contacts: OnceLock<Vec<Contact>>,
    /// The buffer of the last joined list, for the next one.
    spare_contacts: Mutex<Vec<Contact>>,
    /// Per candidate pair, the force on its second particle and the torques on its first and
    /// second, `None` when it has no contact: what the per-particle sums read.
    pair_force: Vec<Option<PairForce>>,
    /// Per particle (CSR, `incidence[incidence_start[k]..incidence_start[k + 1]]`), the candidate
    /// pairs it belongs to in increasing pair index, as `2 · pair + (1 if it is the pair's second
    /// particle)`: the order in which a sum over the sorted contacts meets its forces.
    incidence_start: Vec<u32>,
    incidence: Vec<u32>,
    /// World vertices of all particles.
    world: Polygons,
    radii: Vec<Real>,
    force: Vec<Vector>,
    torque: Vec<Real>,
    acc: Vec<Vector>,
    alpha: Vec<Real>,
    loads: Vec<PointLoad>,
    damped: Vec<u32>,
    /// Indices into `loads` ordered by particle (stably: a particle's loads in their order).
    loads_by_particle: Vec<u32>,
    /// `damped`, sorted.
    damped_by_particle: Vec<u32>,
    /// f·v of each boundary damping force of `damped`, in its order.
    damping_power: Vec<Real>,
    /// Each particle's kinetic energies of translation and rotation after the last step (0 for
    /// a fixed particle), summed into the ledger.
    kinetic: Vec<[Real; 2]>,
    ledger: EnergyLedger,
    step: u64,
    time: Real,
    initialized: bool,
    timings: StepTimings,
    /// Consecutive steps the ledger's residual has exceeded its bound. Not part of the snapshot:
    /// checkpoints are taken at relaxed states, where it is 0.
    energy_excess_steps: u32,
}

impl Engine {
    /// An engine for `particles` at time 0.
    pub fn new(particles: Particles, config: EngineConfig) -> Self {
        let n = particles.len();
        let world = Polygons::with_counts(particles.shape.iter().map(|s| s.len()))
            .expect("a convex polygon has at least 3 vertices");
        Engine {
            integrator: IntegratorState::new(config.integrator, n),
            neighbours: NeighbourList::new(config.skin),
            history: Vec::new(),
            history_before: Vec::new(),
            restored: None,
            contacts_asked: AtomicBool::new(false),
            predicted: vec![Predicted::default(); n],
            last_dt: 0.0,
            chunk_contacts: Vec::new(),
            pair_force: Vec::new(),
            incidence_start: Vec::new(),
            incidence: Vec::new(),
            contacts: OnceLock::new(),
            spare_contacts: Mutex::new(Vec::new()),
            world,
            radii: particles.shape.iter().map(|s| s.radius()).collect(),
            force: vec![Vector::zeros(); n],
            torque: vec![0.0; n],
            acc: vec![Vector::zeros(); n],
            alpha: vec![0.0; n],
            loads: Vec::new(),
            damped: Vec::new(),
            loads_by_particle: Vec::new(),
            damped_by_particle: Vec::new(),
            damping_power: Vec::new(),
            kinetic: vec![[0.0; 2]; n],
            ledger: EnergyLedger::default(),
            step: 0,
            time: 0.0,
            initialized: false,
            timings: StepTimings::default(),
            energy_excess_steps: 0,
            config,
            particles,
        }
    }

    /// Simulated time in units of t0.
    pub fn time(&self) -> Real {
        self.time
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// The time step.
    pub fn dt(&self) -> Real {
        self.config.dt()
    }

    /// The energy ledger after the last step.
    pub fn ledger(&self) -> &EnergyLedger {
        &self.ledger
    }

    /// World vertices at the last force evaluation.
    pub fn world_vertices(&self) -> PolygonsView<'_> {
        self.world.view()
    }

    /// Candidate pairs of the neighbour list.
    pub fn candidate_pairs(&self) -> &[(u32, u32)] {
        self.neighbours.pairs()
    }

    /// Number of neighbour-list rebuilds so far.
    pub fn neighbour_rebuilds(&self) -> u64 {
        self.neighbours.rebuilds()
    }

    /// Net force and torque on each particle at the last force evaluation.
    pub fn net_forces(&self) -> (&[Vector], &[Real]) {
        (&self.force, &self.torque)
    }

    /// The external loads of the last force evaluation.
    pub fn point_loads(&self) -> &[PointLoad] {
        &self.loads
    }

    /// The state needed to continue this run later (see [`EngineSnapshot`]).
    pub fn snapshot(&self) -> EngineSnapshot {
        let p = &self.particles;
        EngineSnapshot {
            step: self.step,
            time: self.time,
            initialized: self.initialized,
            position: p.position.clone(),
            angle: p.angle.clone(),
            velocity: p.velocity.clone(),
            omega: p.omega.clone(),
            integrator: self.integrator.clone(),
            history: self.histories(),
            ledger: self.ledger,
        }
    }

    /// Whether `snapshot` can be restored here: taken from an engine with as many particles
    /// and the same integrator.
    pub fn check_snapshot(&self, snapshot: &EngineSnapshot) -> Result<(), SnapshotMismatch> {
        let particles = self.particles.len();
        let lengths = [
            snapshot.position.len(),
            snapshot.angle.len(),
            snapshot.velocity.len(),
            snapshot.omega.len(),
        ];
        if lengths.iter().any(|&l| l != particles) {
            return Err(SnapshotMismatch::Particles { lengths, particles });
        }
        if snapshot.integrator.kind() != self.config.integrator {
            return Err(SnapshotMismatch::Integrator {
                snapshot: snapshot.integrator.kind(),
                scene: self.config.integrator,
            });
        }
        Ok(())
    }

    /// Continues from `snapshot`, taken from an engine with the same particles and
    /// configuration. Fails (changing nothing) when the particle count or integrator differ,
    /// with the message of [`check_snapshot`](Self::check_snapshot)'s reason (a caller that
    /// matches on the reason calls that first).
    pub fn restore(&mut self, snapshot: &EngineSnapshot) -> Result<(), String> {
        self.check_snapshot(snapshot).map_err(|e| e.to_string())?;
        self.step = snapshot.step;
        self.time = snapshot.time;
        self.initialized = snapshot.initialized;
        self.particles.position.clone_from(&snapshot.position);
        self.particles.angle.clone_from(&snapshot.angle);
        self.particles.velocity.clone_from(&snapshot.velocity);
        self.particles.omega.clone_from(&snapshot.omega);
        self.integrator = snapshot.integrator.clone();
        self.forget_joined_contacts();
        self.chunk_contacts.clear();
        self.restored = Some(snapshot.history.clone());
        self.ledger = snapshot.ledger;
        self.energy_excess_steps = 0;
        self.neighbours.invalidate();
        Ok(())
    }

    /// Where the wall time of the steps so far went.
    pub fn timings(&self) -> &StepTimings {
        &self.timings
    }

    /// Advances the packing by one time step under `loading`: predict, evaluate the forces at
    /// the predicted state, correct.
    ///
    /// The per-particle work is fused into two parallel passes over blocks of particles, so
    /// that a step waits for its threads three times (twice here, once in the contact phase):
    /// [`predict_and_place`](Self::predict_and_place) (prediction, world vertices, the neighbour
    /// list's displacement test) and [`sum_and_correct`](Self::sum_and_correct) (force sums,
    /// accelerations, correction). Each particle's arithmetic is what it was in separate loops.
    pub fn step(&mut self, loading: &mut dyn Loading) -> Result<(), DynamicsError> {
        if !self.initialized {
            self.initialize(loading)?;
        }
        let dt = self.dt();
        let moved = self.timed(Phase::WorldVertices, |e| e.predict_and_place(Some(dt)));
        self.time += dt;
        self.step += 1;
        let not_finite = self.evaluate(loading, dt, moved, Some(dt))?;
        self.timed(Phase::Integration, |e| {
            e.update_ledger_state();
            e.check_state(not_finite)
        })
    }

    /// The forces and the ledger of the first state, before the first step.
    fn initialize(&mut self, loading: &mut dyn Loading) -> Result<(), DynamicsError> {
        let moved = self.predict_and_place(None);
        self.evaluate(loading, 0.0, moved, None)?;
        self.integrator.set_acceleration(&self.acc, &self.alpha);
        self.update_ledger_state();
        self.ledger.initial = self.ledger.mechanical();
        // The normal springs hold their ½δ² at the start, whatever work made them.
        self.ledger.elastic_normal_work = self.ledger.elastic_normal;
        self.initialized = true;
        Ok(())
    }

    /// Runs `steps` steps.
    pub fn run(&mut self, steps: u64, loading: &mut dyn Loading) -> Result<(), DynamicsError> {
        for _ in 0..steps {
            self.step(loading)?;
        }
        Ok(())
    }

    /// Runs `f` on the engine and adds its wall time to `phase`'s in [`StepTimings`] (also when
    /// it fails: a failure ends the run).
    #[inline(always)]
    fn timed<R>(&mut self, phase: Phase, f: impl FnOnce(&mut Self) -> R) -> R {
        let started = std::time::Instant::now();
        let r = f(self);
        *self.timings.of(phase) += started.elapsed();
        r
    }

    /// Forces at the current (predicted) state, and the correction when `correct` gives the
    /// step (the initial evaluation has none); `dt` is the time since the previous evaluation
    /// (0 for the initial one), used for the tangential springs and the ledger's integrals, and
    /// `moved` is [`predict_and_place`](Self::predict_and_place)'s displacement test. Returns
    /// the first particle whose state is not finite.
    fn evaluate(
        &mut self,
        loading: &mut dyn Loading,
        dt: Real,
        moved: bool,
        correct: Option<Real>,
    ) -> Result<Option<(usize, &'static str)>, DynamicsError> {
        let rebuilt = self.timed(Phase::NeighbourSearch, |e| e.update_neighbours(moved));
        if rebuilt {
            self.rebuild_pair_slots();
        } else {
            // Last evaluation's histories are this one's starting point.
            std::mem::swap(&mut self.history, &mut self.history_before);
        }
        let loaded = self.timed(Phase::Contacts, |e| e.contacts_beside_loads(loading, dt));
        self.timed(Phase::Accumulation, |e| e.check_overlaps())?;
        loaded.map_err(|message| DynamicsError::Loading {
            step: self.step,
            time: self.time,
            message,
        })?;
        let external_power = self.timed(Phase::ExternalLoads, Self::load_powers);
        // The contacts' energies are summed (serially: their order is their value) while the
        // pool sums the forces and corrects the state; neither reads what the other writes.
        let chunks = std::mem::take(&mut self.chunk_contacts);
        let (mut budget, not_finite) = self.timed(Phase::Integration, |e| {
            if e.particles.len() <= PARTICLE_CHUNK || rayon::current_num_threads() == 1 {
                // One block of particles: nothing to share.
                (pairs::contact_budget(&chunks), e.sum_and_correct(correct))
            } else {
                rayon::join(
                    || pairs::contact_budget(&chunks),
                    || e.sum_and_correct(correct),
                )
            }
        });
        self.chunk_contacts = chunks;
        budget.external_power = external_power;
        for term in &self.damping_power {
            budget.viscous_power -= term;
        }
        self.book(&budget, dt);
        Ok(not_finite)
    }

    /// The neighbour list at the new world vertices; whether it was rebuilt.
    fn update_neighbours(&mut self, moved: bool) -> bool {
        self.neighbours.update_checked(
            moved,
            self.world.view(),
            &self.particles.position,
            &self.particles.angle,
            &self.radii,
        )
    }

    /// The power of the external loads of Eq. (3) (the membrane's, Sec. II B, computed beside
    /// the contacts) and, into `damping_power`, each boundary damping force's f·v (the
    /// damping −λγ m v of Eq. (4)), both at the predicted state; and the order in which
    /// [`sum_and_correct`](Self::sum_and_correct) adds the loads to the particles.
    fn load_powers(&mut self) -> Real {
        let params = self.config.contact;
        let p = &self.particles;
        let mut external = 0.0;
        for l in &self.loads {
            let k = l.particle as usize;
            let r = l.point - p.position[k];
            external += l.force.dot(&(p.velocity[k] + spin_cross(p.omega[k], &r)));
        }
        let boundary_damping = params.lambda * params.gamma;
        self.damping_power.clear();
        for &k in &self.damped {
            let k = k as usize;
            let f = -p.velocity[k] * (boundary_damping * p.mass[k]);
            self.damping_power.push(f.dot(&p.velocity[k]));
        }
        // Each particle's loads in the order they came, then its damping.
        self.loads_by_particle.clear();
        self.loads_by_particle.extend(0..self.loads.len() as u32);
        let loads = &self.loads;
        self.loads_by_particle
            .sort_by_key(|&l| loads[l as usize].particle);
        self.damped_by_particle.clone_from(&self.damped);
        self.damped_by_particle.sort_unstable();
        external
    }

    /// The energies of this evaluation into the ledger, and its powers integrated over `dt`.
    fn book(&mut self, budget: &Budget, dt: Real) {
        self.ledger.elastic_normal = budget.elastic_normal;
        self.ledger.elastic_tangential = budget.elastic_tangential;
        self.ledger.dissipated_viscous += budget.viscous_power * dt;
        self.ledger.dissipated_sliding += budget.sliding_loss;
        self.ledger.elastic_normal_work += budget.elastic_power * dt;
        self.ledger.external_work += budget.external_power * dt;
    }

    /// The kinetic energies of the state into the ledger: the particles' terms (left by
    /// [`sum_and_correct`](Self::sum_and_correct)) summed in particle order.
    fn update_ledger_state(&mut self) {
        let mut et = 0.0;
        let mut er = 0.0;
        for &[t, r] in &self.kinetic {
            et += t;
            er += r;
        }
        self.ledger.kinetic_translation = et;
        self.ledger.kinetic_rotation = er;
    }

    /// Suggested steps per period after a failure: the larger of twice the current value and
    /// [`stable_steps_per_period`] for the lightest particle.
    fn suggest(&self) -> Real {
        let m_min = self.particles.smallest_mass();
        let estimate = if m_min.is_finite() {
            stable_steps_per_period(m_min)
        } else {
            0.0
        };
        (2.0 * self.config.steps_per_period).max(estimate).ceil()
    }

    /// Stops a run whose state is not finite (`not_finite`: the first such particle and
    /// quantity) or whose energy grows from nowhere.
    fn check_state(
        &mut self,
        not_finite: Option<(usize, &'static str)>,
    ) -> Result<(), DynamicsError> {
        if let Some((particle, quantity)) = not_finite {
            return Err(DynamicsError::NonFinite {
                step: self.step,
                time: self.time,
                particle,
                quantity,
                suggest: self.suggest(),
            });
        }
        let p = &self.particles;
        let l = &self.ledger;
        let scale = l.scale();
        // The absolute floor keeps round-off of a packing at rest from counting as growth.
        let floor = 1e-14 * p.len() as Real;
        if l.residual() > self.config.max_energy_residual * scale + floor {
            self.energy_excess_steps += 1;
        } else {
            self.energy_excess_steps = 0;
        }
        if self.energy_excess_steps >= ENERGY_GROWTH_STEPS {
            let particle = (0..p.len())
                .filter(|&k| !p.is_fixed(k))
                .max_by(|&a, &b| {
                    (p.mass[a] * p.velocity[a].norm_squared())
                        .total_cmp(&(p.mass[b] * p.velocity[b].norm_squared()))
                })
                .unwrap_or(0);
            return Err(DynamicsError::EnergyGrowth {
                step: self.step,
                time: self.time,
                residual: l.residual(),
                relative: l.residual() / scale,
                scale,
                particle,
                suggest: self.suggest(),
            });
        }
        Ok(())
    }
}
