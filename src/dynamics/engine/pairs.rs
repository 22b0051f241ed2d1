//! The pair phase of a step: the overlaps and contact forces of every candidate pair of the
//! neighbour list (Sec. II A, Eq. (4)), in parallel over fixed chunks of the pair list, and what
//! is kept per pair between steps (history slots, forces, the per-particle incidence lists that
//! the force sums read), rebuilt with the list.

use rayon::prelude::*;

use crate::contact::law::{contact_force, reduced_mass};
use crate::geometry::{PairHint, overlap_with};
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
    /// Each closed contact, in pair order: what the step needs of it.
    pub(super) closed: Vec<Closed>,
    /// The closed contacts in full, when the evaluation kept them (see
    /// [`Engine::contacts`]); empty otherwise.
    pub(super) contacts: Vec<Contact>,
    /// Whether one of them fails the overlap-area bound (found again, in order, by
    /// `check_overlaps`).
    pub(super) too_large: bool,
}

/// What the step keeps of a closed contact: 56 B instead of a [`Contact`]'s 280 B, which,
/// written for every contact at every step, cost 6–14 % of a step (10³–10⁴, measured by not
/// writing them).
#[derive(Clone, Copy, Debug)]
pub(super) struct Closed {
    pub(super) i: u32,
    pub(super) j: u32,
    /// Its index in the candidate pair list.
    pub(super) pair: u32,
    /// Its terms of the contacts' energies and powers, in the order of [`Budget`]'s first
    /// five fields: ½ f_n,el², the tangential spring's energy, the viscous power, the normal
    /// springs' power, the sliding loss.
    pub(super) energy: [Real; 5],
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
    ///
    /// A step keeps of each contact only what it needs (`Closed`). The full list is made here,
    /// at the first call after an evaluation: joined from the chunks when that evaluation kept
    /// the contacts in full (it does when they were asked for after the evaluation before, as
    /// when every step is recorded), otherwise computed again from the evaluation's state —
    /// the same pure functions of the same inputs, so the same bits.
    pub fn contacts(&self) -> &[Contact] {
        self.contacts.get_or_init(|| {
            self.contacts_asked
                .store(true, std::sync::atomic::Ordering::Relaxed);
            let mut joined = std::mem::take(
                &mut *self
                    .spare_contacts
                    .lock()
                    .unwrap_or_else(|poisoned| poisoned.into_inner()),
            );
            joined.clear();
            if let Some(restored) = &self.restored {
                joined.extend(restored.iter().map(|&(i, j, history)| Contact {
                    i,
                    j,
                    overlap: Overlap::default(),
                    force: ContactForce::default(),
                    history,
                }));
            } else if self
                .chunk_contacts
                .iter()
                .all(|c| c.closed.len() == c.contacts.len())
            {
                for chunk in &self.chunk_contacts {
                    joined.extend_from_slice(&chunk.contacts);
                }
            } else {
                // In pair order: rayon's `par_extend` keeps the order of the chunks.
                joined.par_extend(
                    self.chunk_contacts
                        .par_iter()
                        .flat_map_iter(|chunk| chunk.closed.iter().map(|c| self.contact_again(c))),
                );
            }
            joined
        })
    }

    /// The closed contact `c` of the last evaluation in full, computed again from that
    /// evaluation's state (world vertices, the predicted positions and velocities, the history
    /// it started from and its dt).
    fn contact_again(&self, c: &Closed) -> Contact {
        let params = self.config.contact;
        let old = if params.has_friction() {
            self.history_before[c.pair as usize].as_ref()
        } else {
            None
        };
        let at = Evaluation {
            world: self.world.view(),
            state: &self.predicted,
            inv_mass: &self.particles.inv_mass,
            params: &params,
            dt: self.last_dt,
        };
        // It overlapped at that state: the hint only skips the near-miss test.
        let (ov, force, history) = at
            .contact(c.i, c.j, old, PairHint::Overlapped)
            .expect("a contact of the last evaluation overlaps at its state");
        Contact {
            i: c.i,
            j: c.j,
            overlap: ov,
            force,
            history,
        }
    }

    /// (i, j, history) of every closed contact after the last evaluation, in pair order.
    pub(super) fn histories(&self) -> Vec<(u32, u32, ContactHistory)> {
        if let Some(restored) = &self.restored {
            return restored.clone();
        }
        self.chunk_contacts
            .iter()
            .flat_map(|chunk| &chunk.closed)
            .map(|c| {
                let history = self.history[c.pair as usize].expect("a closed contact's history");
                (c.i, c.j, history)
            })
            .collect()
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

    /// Gives every candidate pair of the freshly rebuilt neighbour list, in `history_before`,
    /// the history of its contact at the last evaluation (a merge of the two sorted lists),
    /// `None` for the rest.
    pub(super) fn remap_history(&mut self) {
        let old = self.histories();
        self.restored = None;
        let pairs = self.neighbours.pairs();
        self.history_before.clear();
        self.history_before.resize(pairs.len(), None);
        let mut old = old.into_iter().peekable();
        for (slot, &pair) in self.history_before.iter_mut().zip(pairs) {
            while old.next_if(|c| (c.0, c.1) < pair).is_some() {}
            if let Some(c) = old.next_if(|c| (c.0, c.1) == pair) {
                *slot = Some(c.2);
            }
        }
        self.history.clear();
        self.history.resize(pairs.len(), None);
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
        self.last_dt = dt;
        let keep = std::mem::take(self.contacts_asked.get_mut());
        let Engine {
            particles,
            world,
            neighbours,
            chunk_contacts,
            history,
            history_before,
            pair_force,
            predicted,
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
            history_before,
            pair_force,
            keep,
        };
        if pairs.len() < SHARED_FROM_PAIRS || rayon::current_num_threads() == 1 {
            // Too few pairs to share: waking a second thread would cost more than it saves.
            contact_phase(particles, predicted, world, pairs, config, state, dt, false);
            return loading.loads(&ctx, loads, damped);
        }
        rayon::in_place_scope(|s| {
            s.spawn(move |_| {
                contact_phase(particles, predicted, world, pairs, config, state, dt, true);
            });
            loading.loads(&ctx, loads, damped)
        })
    }

    #[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN area must fail the test
    pub(super) fn check_overlaps(&self) -> Result<(), DynamicsError> {
        if !self.chunk_contacts.iter().any(|c| c.too_large) {
            return Ok(());
        }
        let limit = self.config.max_overlap_fraction;
        for c in self.contacts() {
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
    /// Each pair's history after this evaluation (written).
    history: &'a mut [Option<ContactHistory>],
    /// Each pair's history before it (read).
    history_before: &'a [Option<ContactHistory>],
    pair_force: &'a mut [Option<PairForce>],
    /// Whether to keep the contacts in full.
    keep: bool,
}

/// The overlaps and contact forces of every candidate pair over fixed chunks of the pair list,
/// in parallel if `shared` (else on this thread: a parallel loop of two chunks would wake a
/// second thread, which then spins for work on a core the recorder could use); each pair reads
/// and updates its own history slot, and the chunks' contacts are kept in pair order, so the
/// result does not depend on the thread count.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: a NaN area must fail the test
#[allow(clippy::too_many_arguments)]
fn contact_phase(
    p: &Particles,
    predicted: &[Predicted],
    world: PolygonsView<'_>,
    pairs: &[(u32, u32)],
    config: &EngineConfig,
    state: PairState<'_>,
    dt: Real,
    shared: bool,
) {
    let params = config.contact;
    let friction = params.has_friction();
    debug_assert_eq!(pairs.len(), state.history.len());
    let chunks = pairs.len().div_ceil(CONTACT_CHUNK);
    state
        .chunk_contacts
        .resize_with(chunks, ChunkContacts::default);
    let limit = config.max_overlap_fraction;
    let keep = state.keep;
    let at = Evaluation {
        world,
        state: predicted,
        inv_mass: &p.inv_mass,
        params: &params,
        dt,
    };
    let evaluate = |(((((chunk, out), pairs), history), before), forces): ChunkWork<'_>| {
        out.closed.clear();
        out.contacts.clear();
        out.too_large = false;
        let first = chunk * CONTACT_CHUNK;
        let slots = history.iter_mut().zip(before).zip(forces);
        for (k, (&(i, j), ((slot, before), pair_force))) in pairs.iter().zip(slots).enumerate() {
            let old = if friction { before.as_ref() } else { None };
            let Some((ov, force, history)) = at.contact(i, j, old, hint_after(before)) else {
                *slot = None;
                *pair_force = None;
                continue;
            };
            *slot = Some(history);
            *pair_force = Some(PairForce {
                force: force.force,
                torque_i: force.torque_i,
                torque_j: force.torque_j,
            });
            let smaller = p.mass[i as usize].min(p.mass[j as usize]);
            out.too_large |= !(ov.area / smaller <= limit);
            let elastic_normal = 0.5 * force.fn_elastic * force.fn_elastic;
            out.closed.push(Closed {
                i,
                j,
                pair: (first + k) as u32,
                energy: [
                    elastic_normal,
                    force.elastic_energy - elastic_normal,
                    force.viscous_power,
                    force.elastic_power,
                    force.sliding_loss,
                ],
            });
            if keep {
                out.contacts.push(Contact {
                    i,
                    j,
                    overlap: ov,
                    force,
                    history,
                });
            }
        }
    };
    if shared {
        state
            .chunk_contacts
            .par_iter_mut()
            .enumerate()
            .zip(pairs.par_chunks(CONTACT_CHUNK))
            .zip(state.history.par_chunks_mut(CONTACT_CHUNK))
            .zip(state.history_before.par_chunks(CONTACT_CHUNK))
            .zip(state.pair_force.par_chunks_mut(CONTACT_CHUNK))
            .with_max_len(1)
            .for_each(evaluate);
    } else {
        state
            .chunk_contacts
            .iter_mut()
            .enumerate()
            .zip(pairs.chunks(CONTACT_CHUNK))
            .zip(state.history.chunks_mut(CONTACT_CHUNK))
            .zip(state.history_before.chunks(CONTACT_CHUNK))
            .zip(state.pair_force.chunks_mut(CONTACT_CHUNK))
            .for_each(evaluate);
    }
}

/// One chunk of the contact phase: its index, its contacts (written), its pairs, their
/// histories after and before, their forces (written).
type ChunkWork<'a> = (
    (
        (
            ((usize, &'a mut ChunkContacts), &'a [(u32, u32)]),
            &'a mut [Option<ContactHistory>],
        ),
        &'a [Option<ContactHistory>],
    ),
    &'a mut [Option<PairForce>],
);

/// The contacts' elastic energies and powers (Eq. (4)), summed in pair order (the chunks' order).
pub(super) fn contact_budget(chunks: &[ChunkContacts]) -> Budget {
    let mut b = Budget::default();
    for c in chunks.iter().flat_map(|chunk| &chunk.closed) {
        let [
            elastic_normal,
            elastic_tangential,
            viscous,
            elastic_power,
            sliding,
        ] = c.energy;
        b.elastic_normal += elastic_normal;
        b.elastic_tangential += elastic_tangential;
        b.viscous_power += viscous;
        b.elastic_power += elastic_power;
        b.sliding_loss += sliding;
    }
    b
}

/// The state one force evaluation sees: what a pair's contact is a function of.
struct Evaluation<'a> {
    world: PolygonsView<'a>,
    /// Each particle's position and velocities (the predicted state).
    state: &'a [Predicted],
    inv_mass: &'a [Real],
    params: &'a ContactParameters,
    dt: Real,
}

impl Evaluation<'_> {
    /// The contact of the candidate pair (i, j), if the two overlap: its geometry (Sec. II A),
    /// force (Eq. (4)) and the history after this evaluation, from `old`, the history before
    /// it. The contact phase and [`Engine::contacts`]' recomputation both call this, which is
    /// what makes the two agree to the last bit. `hint` only orders the overlap's tests.
    #[inline(always)]
    fn contact(
        &self,
        i: u32,
        j: u32,
        old: Option<&ContactHistory>,
        hint: PairHint,
    ) -> Option<(Overlap, ContactForce, ContactHistory)> {
        let (iu, ju) = (i as usize, j as usize);
        let (a, b) = (&self.state[iu], &self.state[ju]);
        let ov = overlap_with(
            self.world.get(iu),
            &a.position,
            self.world.get(ju),
            &b.position,
            hint,
        )?;
        let v_i = a.velocity + spin_cross(a.omega, &ov.branch_a);
        let v_j = b.velocity + spin_cross(b.omega, &ov.branch_b);
        let m_eff = reduced_mass(self.inv_mass[iu], self.inv_mass[ju]);
        let (force, history) = contact_force(&ov, &(v_i - v_j), m_eff, self.params, old, self.dt);
        Some((ov, force, history))
    }
}

/// The overlap's hint for a pair from the history it starts from: a pair with one was in
/// contact at the last evaluation (with or without friction, the contact phase keeps a history
/// for every closed contact).
#[inline(always)]
fn hint_after(before: &Option<ContactHistory>) -> PairHint {
    if before.is_some() {
        PairHint::Overlapped
    } else {
        PairHint::Unknown
    }
}
