//! One time step of Eq. (3): world vertices, broad phase, overlaps and contact forces (in
//! parallel), external loads, integration, energy ledger and the checks that stop a run that has
//! gone numerically wrong.
//!
//! Determinism: the per-pair work runs on rayon's pool, but each pair's result depends only on
//! the state, and forces are summed afterwards in the fixed order of the sorted pair list, so the
//! state after any number of steps is bit-identical whatever the thread count.

use rayon::prelude::*;

use crate::contact::NeighbourList;
use crate::contact::law::{
    ContactForce, ContactHistory, ContactParameters, contact_force, reduced_mass,
};
use crate::geometry::{Overlap, Polygons, PolygonsView, overlap};
use crate::math::{Point, Real, Vector, cross, spin_cross};

use super::energy::EnergyLedger;
use super::error::{DynamicsError, SnapshotMismatch};
use super::integrator::{IntegratorKind, IntegratorState};
use super::particles::Particles;
use super::timings::{Phase, StepTimings};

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

/// Candidate pairs per parallel work item of the contact phase (the chunking does not change
/// the result, only how the work is shared).
const CONTACT_CHUNK: usize = 256;

/// Fewest chunks a thread takes in the contact phase: the phase is shared only from 512
/// candidate pairs on (≈ 75 µs of work). Below that, waking a second thread costs more than it
/// saves; the 10 × 10 sample's 261 pairs were split 256 + 5.
const CONTACT_CHUNKS_PER_TASK: usize = 2;

/// The closed contacts of one chunk of the candidate pairs.
#[derive(Debug, Default)]
struct ChunkContacts {
    contacts: Vec<Contact>,
    /// Whether one of them fails the overlap-area bound (found again, in order, by
    /// `check_overlaps`).
    too_large: bool,
}

/// A contact's force on its second particle and its torques, kept per candidate pair.
#[derive(Clone, Copy, Debug)]
struct PairForce {
    force: Vector,
    torque_i: Real,
    torque_j: Real,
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

/// Particles per parallel work item of the per-particle loops.
const PARTICLE_CHUNK: usize = 256;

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
    /// The closed contacts, sorted by pair.
    pub contacts: &'a [Contact],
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
    /// Each chunk's closed contacts of the last evaluation (buffers kept between steps).
    chunk_contacts: Vec<ChunkContacts>,
    /// Per candidate pair, the force on its second particle and the torques on its first and
    /// second, `None` when it has no contact: what the per-particle sums read.
    pair_force: Vec<Option<PairForce>>,
    /// Per particle (CSR, `incidence[incidence_start[k]..incidence_start[k + 1]]`), the candidate
    /// pairs it belongs to in increasing pair index, as `2 · pair + (1 if it is the pair's second
    /// particle)`: the order in which a sum over the sorted contacts meets its forces.
    incidence_start: Vec<u32>,
    incidence: Vec<u32>,
    contacts: Vec<Contact>,
    /// World vertices of all particles.
    world: Polygons,
    radii: Vec<Real>,
    force: Vec<Vector>,
    torque: Vec<Real>,
    acc: Vec<Vector>,
    alpha: Vec<Real>,
    loads: Vec<PointLoad>,
    damped: Vec<u32>,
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
            chunk_contacts: Vec::new(),
            pair_force: Vec::new(),
            incidence_start: Vec::new(),
            incidence: Vec::new(),
            contacts: Vec::new(),
            world,
            radii: particles.shape.iter().map(|s| s.radius()).collect(),
            force: vec![Vector::zeros(); n],
            torque: vec![0.0; n],
            acc: vec![Vector::zeros(); n],
            alpha: vec![0.0; n],
            loads: Vec::new(),
            damped: Vec::new(),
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

    /// The closed contacts after the last force evaluation, sorted by pair.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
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
            history: self
                .contacts
                .iter()
                .map(|c| (c.i, c.j, c.history))
                .collect(),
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
        self.contacts = snapshot
            .history
            .iter()
            .map(|&(i, j, history)| Contact {
                i,
                j,
                overlap: Overlap::default(),
                force: ContactForce::default(),
                history,
            })
            .collect();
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
    pub fn step(&mut self, loading: &mut dyn Loading) -> Result<(), DynamicsError> {
        if !self.initialized {
            self.initialize(loading)?;
        }
        let dt = self.dt();
        self.timed(Phase::Integration, |e| e.predict(dt));
        self.time += dt;
        self.step += 1;
        self.evaluate(loading, dt)?;
        self.timed(Phase::Integration, |e| e.correct(dt))
    }

    /// The forces and the ledger of the first state, before the first step.
    fn initialize(&mut self, loading: &mut dyn Loading) -> Result<(), DynamicsError> {
        self.evaluate(loading, 0.0)?;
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

    /// The world vertices of every particle, in parallel over blocks of particles.
    fn update_world_vertices(&mut self) {
        let p = &self.particles;
        let (mut rest, offsets) = self.world.parts_mut();
        let mut blocks = Vec::with_capacity(p.len().div_ceil(PARTICLE_CHUNK));
        for first in (0..p.len()).step_by(PARTICLE_CHUNK) {
            let last = (first + PARTICLE_CHUNK).min(p.len());
            let (block, tail) = rest.split_at_mut(offsets[last] - offsets[first]);
            blocks.push((first..last, block));
            rest = tail;
        }
        blocks.into_par_iter().for_each(|(range, block)| {
            let base = offsets[range.start];
            for k in range {
                let pose = p.pose(k);
                let (a, b) = (offsets[k] - base, offsets[k + 1] - base);
                for (out, v) in block[a..b].iter_mut().zip(p.shape[k].vertices()) {
                    *out = pose * v;
                }
            }
        });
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

    /// The predictor: the state advanced by `dt` from its derivatives.
    fn predict(&mut self, dt: Real) {
        self.integrator.predict(&mut self.particles, dt);
    }

    /// The corrector with the accelerations of the predicted state, then the kinetic energy
    /// and the checks that stop a run gone wrong.
    fn correct(&mut self, dt: Real) -> Result<(), DynamicsError> {
        self.integrator
            .correct(&mut self.particles, &self.acc, &self.alpha, dt);
        self.update_ledger_state();
        self.check_state()
    }

    /// Forces at the current (predicted) state; `dt` is the time since the previous evaluation
    /// (0 for the initial one), used for the tangential springs and the ledger's integrals.
    fn evaluate(&mut self, loading: &mut dyn Loading, dt: Real) -> Result<(), DynamicsError> {
        self.timed(Phase::WorldVertices, Self::update_world_vertices);
        let rebuilt = self.timed(Phase::NeighbourSearch, Self::update_neighbours);
        if rebuilt {
            self.rebuild_pair_slots();
        }
        self.timed(Phase::Contacts, |e| e.evaluate_contacts(dt));
        let mut budget = self.timed(Phase::Accumulation, |e| {
            e.gather_contact_forces();
            let budget = e.contact_budget();
            e.check_overlaps().map(|()| budget)
        })?;
        self.timed(Phase::ExternalLoads, |e| {
            e.apply_loads(loading, &mut budget)
        })?;
        self.update_accelerations();
        self.book(&budget, dt);
        Ok(())
    }

    /// The neighbour list at the new world vertices; whether it was rebuilt.
    fn update_neighbours(&mut self) -> bool {
        self.neighbours.update(
            self.world.view(),
            &self.particles.position,
            &self.particles.angle,
            &self.radii,
        )
    }

    /// The contacts' elastic energies and powers (Eq. (4)), summed in pair order.
    fn contact_budget(&self) -> Budget {
        let mut b = Budget::default();
        for c in &self.contacts {
            b.elastic_normal += 0.5 * c.force.fn_elastic * c.force.fn_elastic;
            b.elastic_tangential +=
                c.force.elastic_energy - 0.5 * c.force.fn_elastic * c.force.fn_elastic;
            b.viscous_power += c.force.viscous_power;
            b.elastic_power += c.force.elastic_power;
            b.sliding_loss += c.force.sliding_loss;
        }
        b
    }

    /// The external loads of Eq. (3) (the membrane's, Sec. II B) and the boundary damping
    /// −λγ m v of Eq. (4), added to the contact forces; their powers go to `budget`.
    fn apply_loads(
        &mut self,
        loading: &mut dyn Loading,
        budget: &mut Budget,
    ) -> Result<(), DynamicsError> {
        let params = self.config.contact;
        self.loads.clear();
        self.damped.clear();
        {
            let ctx = LoadContext {
                step: self.step,
                time: self.time,
                particles: &self.particles,
                polygons: self.world.view(),
                pairs: self.neighbours.pairs(),
                contacts: &self.contacts,
            };
            loading
                .loads(&ctx, &mut self.loads, &mut self.damped)
                .map_err(|message| DynamicsError::Loading {
                    step: self.step,
                    time: self.time,
                    message,
                })?;
        }
        let p = &self.particles;
        for l in &self.loads {
            let k = l.particle as usize;
            let r = l.point - p.position[k];
            self.force[k] += l.force;
            self.torque[k] += cross(&r, &l.force);
            budget.external_power += l.force.dot(&(p.velocity[k] + spin_cross(p.omega[k], &r)));
        }
        let boundary_damping = params.lambda * params.gamma;
        for &k in &self.damped {
            let k = k as usize;
            let f = -p.velocity[k] * (boundary_damping * p.mass[k]);
            self.force[k] += f;
            budget.viscous_power -= f.dot(&p.velocity[k]);
        }
        Ok(())
    }

    /// Eq. (3) solved for the accelerations: a = f / (λ² m), α = τ / (λ² I).
    fn update_accelerations(&mut self) {
        let params = self.config.contact;
        let p = &self.particles;
        let lambda2 = params.lambda * params.lambda;
        for k in 0..p.len() {
            self.acc[k] = self.force[k] * (p.inv_mass[k] / lambda2);
            self.alpha[k] = self.torque[k] * (p.inv_inertia[k] / lambda2);
        }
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

    /// Gives every candidate pair of the freshly rebuilt neighbour list the history of its
    /// contact at the last evaluation (a merge of the two sorted lists), `None` for the rest.
    fn remap_history(&mut self) {
        let pairs = self.neighbours.pairs();
        self.history.clear();
        self.history.resize(pairs.len(), None);
        let mut old = self.contacts.iter().peekable();
        for (slot, &pair) in self.history.iter_mut().zip(pairs) {
            while old.next_if(|c| (c.i, c.j) < pair).is_some() {}
            if let Some(c) = old.next_if(|c| (c.i, c.j) == pair) {
                *slot = Some(c.history);
            }
        }
    }

    /// The per-pair slots and the per-particle incidence lists of the freshly rebuilt neighbour
    /// list: its pair indices are new, so everything indexed by them is made again.
    fn rebuild_pair_slots(&mut self) {
        self.remap_history();
        let pairs = self.neighbours.pairs();
        self.pair_force.clear();
        self.pair_force.resize(pairs.len(), None);

        let n = self.particles.len();
        assert!(
            pairs.len() < (1 << 31),
            "{} candidate pairs: more than the contact phase indexes",
            pairs.len()
        );
        self.incidence_start.clear();
        self.incidence_start.resize(n + 1, 0);
        for &(i, j) in pairs {
            self.incidence_start[i as usize + 1] += 1;
            self.incidence_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.incidence_start[k + 1] += self.incidence_start[k];
        }
        self.incidence.clear();
        self.incidence.resize(2 * pairs.len(), 0);
        let mut next: Vec<u32> = self.incidence_start[..n].to_vec();
        for (index, &(i, j)) in pairs.iter().enumerate() {
            let e = 2 * index as u32;
            self.incidence[next[i as usize] as usize] = e;
            next[i as usize] += 1;
            self.incidence[next[j as usize] as usize] = e + 1;
            next[j as usize] += 1;
        }
    }

    /// The net contact force and torque on every particle, in parallel over particles. Each
    /// particle adds its contacts' forces in increasing pair order, the order of a serial sum
    /// over the sorted contacts, so the result is the same to the last bit for any thread
    /// count (and the same as that serial sum).
    fn gather_contact_forces(&mut self) {
        let pair_force = &self.pair_force;
        let incidence = &self.incidence;
        let incidence_start = &self.incidence_start;
        self.force
            .par_iter_mut()
            .zip(self.torque.par_iter_mut())
            .enumerate()
            .with_min_len(PARTICLE_CHUNK)
            .for_each(|(k, (force, torque))| {
                let mut f = Vector::zeros();
                let mut t = 0.0;
                let range = incidence_start[k] as usize..incidence_start[k + 1] as usize;
                for &e in &incidence[range] {
                    let Some(c) = &pair_force[(e >> 1) as usize] else {
                        continue;
                    };
                    if e & 1 == 0 {
                        f -= c.force;
                        t += c.torque_i;
                    } else {
                        f += c.force;
                        t += c.torque_j;
                    }
                }
                *force = f;
                *torque = t;
            });
    }

    /// The overlaps and contact forces of every candidate pair, in parallel over fixed chunks of
    /// the pair list; each pair reads and updates its own history slot, and the chunks' contacts
    /// are joined in pair order, so the result does not depend on the thread count.
    fn evaluate_contacts(&mut self, dt: Real) {
        let p = &self.particles;
        let params = self.config.contact;
        let friction = params.has_friction();
        let world = self.world.view();
        let pairs = self.neighbours.pairs();
        debug_assert_eq!(pairs.len(), self.history.len());
        let chunks = pairs.len().div_ceil(CONTACT_CHUNK);
        self.chunk_contacts
            .resize_with(chunks, ChunkContacts::default);
        let limit = self.config.max_overlap_fraction;
        self.chunk_contacts
            .par_iter_mut()
            .zip(pairs.par_chunks(CONTACT_CHUNK))
            .zip(self.history.par_chunks_mut(CONTACT_CHUNK))
            .zip(self.pair_force.par_chunks_mut(CONTACT_CHUNK))
            .with_min_len(CONTACT_CHUNKS_PER_TASK)
            .for_each(|(((out, pairs), history), forces)| {
                out.contacts.clear();
                out.too_large = false;
                for ((&(i, j), slot), pair_force) in pairs.iter().zip(history).zip(forces) {
                    let (iu, ju) = (i as usize, j as usize);
                    let (va, vb) = (world.get(iu), world.get(ju));
                    let Some(ov) = overlap(va, &p.position[iu], vb, &p.position[ju]) else {
                        *slot = None;
                        *pair_force = None;
                        continue;
                    };
                    let v_i = p.velocity[iu] + spin_cross(p.omega[iu], &ov.branch_a);
                    let v_j = p.velocity[ju] + spin_cross(p.omega[ju], &ov.branch_b);
                    let m_eff = reduced_mass(p.inv_mass[iu], p.inv_mass[ju]);
                    let old = if friction { slot.as_ref() } else { None };
                    let (force, history) =
                        contact_force(&ov, &(v_i - v_j), m_eff, &params, old, dt);
                    *slot = Some(history);
                    *pair_force = Some(PairForce {
                        force: force.force,
                        torque_i: force.torque_i,
                        torque_j: force.torque_j,
                    });
                    let smaller = p.mass[iu].min(p.mass[ju]);
                    out.too_large |= !(ov.area / smaller <= limit);
                    out.contacts.push(Contact {
                        i,
                        j,
                        overlap: ov,
                        force,
                        history,
                    });
                }
            });
        self.contacts.clear();
        for out in &self.chunk_contacts {
            self.contacts.extend_from_slice(&out.contacts);
        }
    }

    fn update_ledger_state(&mut self) {
        let p = &self.particles;
        let lambda2 = self.config.contact.lambda * self.config.contact.lambda;
        let mut et = 0.0;
        let mut er = 0.0;
        for k in 0..p.len() {
            if p.is_fixed(k) {
                continue;
            }
            et += 0.5 * lambda2 * p.mass[k] * p.velocity[k].norm_squared();
            er += 0.5 * lambda2 * p.inertia[k] * p.omega[k] * p.omega[k];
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

    fn check_overlaps(&self) -> Result<(), DynamicsError> {
        if !self.chunk_contacts.iter().any(|c| c.too_large) {
            return Ok(());
        }
        let limit = self.config.max_overlap_fraction;
        for c in &self.contacts {
            let (i, j) = (c.i as usize, c.j as usize);
            let smaller = self.particles.mass[i].min(self.particles.mass[j]);
            let fraction = c.overlap.area / smaller;
            if !(fraction <= limit) {
                let cause = if c.overlap.crossings == 0 {
                    "one polygon has passed into the other: the time step is too large or the \
                     applied stress too high for k_n"
                        .to_string()
                } else {
                    format!(
                        "the applied stress is too high for k_n (σ/k_n should stay below 1 %), \
                         or the time step is too large — try steps_per_period ≥ {}",
                        self.suggest()
                    )
                };
                return Err(DynamicsError::OverlapTooLarge {
                    step: self.step,
                    time: self.time,
                    i: c.i,
                    j: c.j,
                    area: c.overlap.area,
                    fraction,
                    limit,
                    cause,
                });
            }
        }
        Ok(())
    }

    fn check_state(&mut self) -> Result<(), DynamicsError> {
        let p = &self.particles;
        for k in 0..p.len() {
            let bad = if !(p.position[k].x.is_finite() && p.position[k].y.is_finite()) {
                Some("position")
            } else if !p.angle[k].is_finite() {
                Some("angle")
            } else if !(p.velocity[k].x.is_finite() && p.velocity[k].y.is_finite()) {
                Some("velocity")
            } else if !p.omega[k].is_finite() {
                Some("angular velocity")
            } else {
                None
            };
            if let Some(quantity) = bad {
                return Err(DynamicsError::NonFinite {
                    step: self.step,
                    time: self.time,
                    particle: k,
                    quantity,
                    suggest: self.suggest(),
                });
            }
        }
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
