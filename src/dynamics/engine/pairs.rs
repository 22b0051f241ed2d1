//! The pair phase of a step: the overlaps and contact forces of every candidate pair of the
//! neighbour list (Sec. II A, Eq. (4)), in parallel over fixed chunks of the pair list, and what
//! is kept per pair between steps (history slots, forces, the per-particle incidence lists that
//! the force sums read), rebuilt with the list.

use rayon::prelude::*;

use crate::contact::law::{contact_force, reduced_mass};
use crate::geometry::overlap;
use crate::math::spin_cross;

use super::*;

/// Candidate pairs per parallel work item of the contact phase (the chunking does not change
/// the result, only how the work is shared).
pub(super) const CONTACT_CHUNK: usize = 256;

/// Candidate pairs from which the contact phase is shared between threads (≈ 75 µs of work).
/// Below that, waking a second thread costs more than it saves; the 10 × 10 sample's 261 pairs
/// were split 256 + 5. Above it every chunk is a task of its own, so that the threads finish
/// within about one chunk of each other (rayon's adaptive split left pieces of several chunks:
/// paired 2-thread segments at 10³ and 10⁴ ran 2–13 % faster with single-chunk tasks).
pub(super) const SHARED_FROM_PAIRS: usize = 2 * CONTACT_CHUNK;

/// The closed contacts of one chunk of the candidate pairs.
#[derive(Debug, Default)]
pub(super) struct ChunkContacts {
    pub(super) contacts: Vec<Contact>,
    /// Whether one of them fails the overlap-area bound (found again, in order, by
    /// `check_overlaps`).
    pub(super) too_large: bool,
}

/// A contact's force on its second particle and its torques, kept per candidate pair.
#[derive(Clone, Copy, Debug)]
pub(super) struct PairForce {
    pub(super) force: Vector,
    pub(super) torque_i: Real,
    pub(super) torque_j: Real,
}

impl Engine {
    /// The closed contacts after the last force evaluation, sorted by pair.
    pub fn contacts(&self) -> &[Contact] {
        self.contacts.get_or_init(|| {
            let mut joined = std::mem::take(
                &mut *self
                    .spare_contacts
                    .lock()
                    .unwrap_or_else(|poisoned| poisoned.into_inner()),
            );
            joined.clear();
            for chunk in &self.chunk_contacts {
                joined.extend_from_slice(&chunk.contacts);
            }
            joined
        })
    }

    /// The closed contacts after the last force evaluation, sorted by pair, without joining
    /// them into one list.
    pub(super) fn contacts_in_order(&self) -> impl Iterator<Item = &Contact> {
        self.chunk_contacts.iter().flat_map(|chunk| &chunk.contacts)
    }

    /// Forgets the joined contact list (the contacts are about to change), keeping its buffer.
    pub(super) fn forget_joined_contacts(&mut self) {
        if let Some(joined) = self.contacts.take() {
            *self
                .spare_contacts
                .get_mut()
                .unwrap_or_else(|poisoned| poisoned.into_inner()) = joined;
        }
    }

    /// Gives every candidate pair of the freshly rebuilt neighbour list the history of its
    /// contact at the last evaluation (a merge of the two sorted lists), `None` for the rest.
    pub(super) fn remap_history(&mut self) {
        let pairs = self.neighbours.pairs();
        self.history.clear();
        self.history.resize(pairs.len(), None);
        let mut old = self
            .chunk_contacts
            .iter()
            .flat_map(|chunk| &chunk.contacts)
            .peekable();
        for (slot, &pair) in self.history.iter_mut().zip(pairs) {
            while old.next_if(|c| (c.i, c.j) < pair).is_some() {}
            if let Some(c) = old.next_if(|c| (c.i, c.j) == pair) {
                *slot = Some(c.history);
            }
        }
    }

    /// The per-pair slots and the per-particle incidence lists of the freshly rebuilt neighbour
    /// list: its pair indices are new, so everything indexed by them is made again.
    pub(super) fn rebuild_pair_slots(&mut self) {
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

    /// The overlaps and contact forces of every candidate pair (see [`contact_phase`]) and,
    /// beside them on this thread, `loading`'s loads and damped particles into `self.loads`
    /// and `self.damped`: the two read the same predicted state and write nothing the other
    /// reads, so a second thread works through the pairs while the first computes the
    /// membrane's loads, and neither result depends on which thread did what.
    pub(super) fn contacts_beside_loads(
        &mut self,
        loading: &mut dyn Loading,
        dt: Real,
    ) -> Result<(), String> {
        self.forget_joined_contacts();
        self.loads.clear();
        self.damped.clear();
        let Engine {
            particles,
            world,
            neighbours,
            chunk_contacts,
            history,
            pair_force,
            loads,
            damped,
            config,
            step,
            time,
            ..
        } = self;
        let (particles, world, pairs) = (&*particles, world.view(), neighbours.pairs());
        let ctx = LoadContext {
            step: *step,
            time: *time,
            particles,
            polygons: world,
            pairs,
        };
        let state = PairState {
            chunk_contacts,
            history,
            pair_force,
        };
        if pairs.len() < SHARED_FROM_PAIRS || rayon::current_num_threads() == 1 {
            // Too few pairs to share: waking a second thread would cost more than it saves.
            contact_phase(particles, world, pairs, config, state, dt);
            return loading.loads(&ctx, loads, damped);
        }
        rayon::in_place_scope(|s| {
            s.spawn(move |_| contact_phase(particles, world, pairs, config, state, dt));
            loading.loads(&ctx, loads, damped)
        })
    }

    #[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN area must fail the test
    pub(super) fn check_overlaps(&self) -> Result<(), DynamicsError> {
        if !self.chunk_contacts.iter().any(|c| c.too_large) {
            return Ok(());
        }
        let limit = self.config.max_overlap_fraction;
        for c in self.contacts_in_order() {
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
}

/// What the contact phase keeps per candidate pair and per chunk.
struct PairState<'a> {
    chunk_contacts: &'a mut Vec<ChunkContacts>,
    history: &'a mut [Option<ContactHistory>],
    pair_force: &'a mut [Option<PairForce>],
}

/// The overlaps and contact forces of every candidate pair, in parallel over fixed chunks of
/// the pair list; each pair reads and updates its own history slot, and the chunks' contacts
/// are kept in pair order, so the result does not depend on the thread count.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN area must fail the test
fn contact_phase(
    p: &Particles,
    world: PolygonsView<'_>,
    pairs: &[(u32, u32)],
    config: &EngineConfig,
    state: PairState<'_>,
    dt: Real,
) {
    let params = config.contact;
    let friction = params.has_friction();
    debug_assert_eq!(pairs.len(), state.history.len());
    let chunks = pairs.len().div_ceil(CONTACT_CHUNK);
    state
        .chunk_contacts
        .resize_with(chunks, ChunkContacts::default);
    let limit = config.max_overlap_fraction;
    state
        .chunk_contacts
        .par_iter_mut()
        .zip(pairs.par_chunks(CONTACT_CHUNK))
        .zip(state.history.par_chunks_mut(CONTACT_CHUNK))
        .zip(state.pair_force.par_chunks_mut(CONTACT_CHUNK))
        .with_max_len(1)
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
                let (force, history) = contact_force(&ov, &(v_i - v_j), m_eff, &params, old, dt);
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
}

/// The contacts' elastic energies and powers (Eq. (4)), summed in pair order (the chunks' order).
pub(super) fn contact_budget(chunks: &[ChunkContacts]) -> Budget {
    let mut b = Budget::default();
    for c in chunks.iter().flat_map(|chunk| &chunk.contacts) {
        b.elastic_normal += 0.5 * c.force.fn_elastic * c.force.fn_elastic;
        b.elastic_tangential +=
            c.force.elastic_energy - 0.5 * c.force.fn_elastic * c.force.fn_elastic;
        b.viscous_power += c.force.viscous_power;
        b.elastic_power += c.force.elastic_power;
        b.sliding_loss += c.force.sliding_loss;
    }
    b
}
