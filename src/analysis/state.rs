//! Per recorded state: the quantities the engine reported (`/state`) recomputed from the raw
//! frames of the same step (`/particles`, `/contacts`, `/membrane`), plus the contact fabric.
//!
//! The recomputation repeats the engine's operations in the engine's order (contacts in recorded
//! order, then membrane loads in membrane order; f = f_n n̂ + f_t t̂ with t̂ = rot_ccw(n̂), the
//! membrane loads −Σ·N_out of Sec. II B at segment midpoints (A) or half at each end (B)), so
//! replayed values equal the live ones bit for bit.

use nalgebra::Matrix2;
use serde::Serialize;

use crate::contact::law::ContactParameters;
use crate::math::{Isometry, Point, Real, Vector, rot_ccw};
use crate::membrane::{average_displacement_gradient, enclosed_area, extents};
use crate::record::proto;

use super::fabric::{Fabric, damage, fabric};
use super::friction::{FrictionCounts, friction_counts};
use super::replay::material_points;

/// The membrane's points of a recorded membrane frame.
pub fn membrane_points(m: &proto::Membrane) -> Vec<Point> {
    m.x.iter()
        .zip(&m.y)
        .map(|(x, y)| Point::new(*x, *y))
        .collect()
}

/// Area enclosed by a recorded membrane.
pub fn membrane_area(m: &proto::Membrane) -> Real {
    enclosed_area(&membrane_points(m))
}

/// The Love–Weber stress of a recorded state (compression positive, over k_n), as
/// `protocol::measure::love_stress` computes it live:
/// σ = (1/A)[Σ_c f^c ⊗ (x_j − x_i) + Σ_b f^b ⊗ (x_p − r_b)].
pub fn love_stress(
    particles: &proto::Particles,
    contacts: &proto::Contacts,
    membrane: &proto::Membrane,
) -> Matrix2<Real> {
    let position = |k: u32| Point::new(particles.x[k as usize], particles.y[k as usize]);
    let mut s = Matrix2::zeros();
    for c in 0..contacts.i.len() {
        let normal = Vector::new(contacts.nx[c], contacts.ny[c]);
        let force = normal * contacts.r#fn[c] + rot_ccw(&normal) * contacts.ft[c];
        let d = position(contacts.j[c]) - position(contacts.i[c]);
        s += force * d.transpose();
    }
    let points = membrane_points(membrane);
    let m = points.len();
    for a in 0..m {
        let force = Vector::new(membrane.fx[a], membrane.fy[a]);
        let (start, end) = (points[a], points[(a + 1) % m]);
        let mut add = |particle: u32, point: Point, f: Vector| {
            let d = position(particle) - point;
            s += f * d.transpose();
        };
        if membrane.kind[a] == proto::SegmentKind::A as i32 {
            add(
                membrane.start_particle[a],
                nalgebra::center(&start, &end),
                force,
            );
        } else {
            add(membrane.start_particle[a], start, force * 0.5);
            add(membrane.end_particle[a], end, force * 0.5);
        }
    }
    s / enclosed_area(&points)
}

/// Void ratio e = (A − A_solid)/A_solid (Sec. III A), A_solid the polygons' area (their mass at
/// density 1) minus the overlaps, as the engine computes it.
pub fn void_ratio(sample: &proto::Sample, contacts: &proto::Contacts, area: Real) -> Real {
    let solid = sample.mass.iter().sum::<Real>() - contacts.area.iter().sum::<Real>();
    (area - solid) / solid
}

/// The average displacement gradient since t = 0 of a recorded membrane, as the engine measures
/// it: the membrane's material points placed in the initial poses of `/sample` against the
/// membrane's recorded points. Row-major [G_xx, G_xy, G_yx, G_yy], extension positive.
pub fn gradient_since_start(sample: &proto::Sample, membrane: &proto::Membrane) -> [Real; 4] {
    let initial: Vec<Isometry> = (0..sample.x.len())
        .map(|k| Isometry::new(Vector::new(sample.x[k], sample.y[k]), sample.angle[k]))
        .collect();
    let reference: Vec<Point> = material_points(membrane)
        .iter()
        .map(|m| initial[m.particle as usize] * m.body)
        .collect();
    let g = average_displacement_gradient(&reference, &membrane_points(membrane));
    [g[(0, 0)], g[(0, 1)], g[(1, 0)], g[(1, 1)]]
}

/// Kinetic energy (translation, rotation) of a recorded particle state, in the engine's units:
/// Σ ½ λ² m |v|², Σ ½ λ² I ω² over the free particles.
pub fn kinetic_energy(sample: &proto::Sample, particles: &proto::Particles) -> (Real, Real) {
    let lambda2 = sample.lambda * sample.lambda;
    let (mut et, mut er) = (0.0, 0.0);
    for k in 0..particles.vx.len() {
        if sample.fixed.contains(&(k as u32)) {
            continue;
        }
        let v = Vector::new(particles.vx[k], particles.vy[k]);
        et += 0.5 * lambda2 * sample.mass[k] * v.norm_squared();
        er += 0.5 * lambda2 * sample.inertia[k] * particles.omega[k] * particles.omega[k];
    }
    (et, er)
}

/// One recorded state, replayed.
#[derive(Clone, Debug, Serialize)]
pub struct StateAnalysis {
    pub step: u64,
    pub time: Real,
    pub stage: u32,
    pub stage_name: String,
    pub relaxed: bool,
    /// Applied (σ1, σ3) / k_n and (p, q) / k_n.
    pub sigma1: Real,
    pub sigma3: Real,
    pub p: Real,
    pub q: Real,
    /// Axial and lateral strain since t = 0, compression positive (−G_yy, −G_xx).
    pub eps1: Real,
    pub eps3: Real,
    /// As recorded live.
    pub coordination: Real,
    /// (N0 − N)/N0 with N0 of the tiling (Eq. (16)).
    pub damage: Real,
    /// The contact fabric, when contacts were recorded at this step.
    pub fabric: Option<Fabric>,
    /// Love stress σ_yy, σ_xx (↔ σ1, σ3) and σ_xy as recorded live and as replayed (when
    /// particles, contacts and membrane were recorded at this step).
    pub love_live: [Real; 3],
    pub love_replayed: Option<[Real; 3]>,
    pub void_ratio_live: Real,
    pub void_ratio_replayed: Option<Real>,
    pub coordination_replayed: Option<Real>,
    /// The displacement gradient since t = 0 [G_xx, G_xy, G_yx, G_yy], the membrane's extents
    /// (W, H) and area, live and replayed (when the membrane was recorded at this step).
    pub gradient_live: [Real; 4],
    pub gradient_replayed: Option<[Real; 4]>,
    pub extents_live: (Real, Real, Real),
    pub extents_replayed: Option<(Real, Real, Real)>,
    /// Kinetic energy (translation, rotation), live and replayed from the particle velocities.
    pub kinetic_live: (Real, Real),
    pub kinetic_replayed: Option<(Real, Real)>,
    /// Contacts sliding at the Coulomb cap and near it, as recorded live, and counted from the
    /// recorded contacts of this step (with the recording's contact law) with the margins'
    /// histogram.
    pub sliding_live: u32,
    pub near_cap_live: u32,
    pub friction_replayed: Option<FrictionCounts>,
    /// Energy dissipated by sliding since t = 0 and external work, as recorded live.
    pub dissipated_sliding: Real,
    pub external_work: Real,
}

/// Analyses one `/state` message with whatever raw frames of the same step there are.
pub fn analyse_state(
    state: &proto::SampleState,
    sample: &proto::Sample,
    n0: Real,
    particles: Option<&proto::Particles>,
    contacts: Option<&proto::Contacts>,
    membrane: Option<&proto::Membrane>,
    law: Option<&ContactParameters>,
    bins: usize,
) -> StateAnalysis {
    let n = sample.x.len();
    let fabric = contacts.map(|c| fabric(c, n, bins));
    let love_replayed = match (particles, contacts, membrane) {
        (Some(p), Some(c), Some(m)) if !m.x.is_empty() => {
            let l = love_stress(p, c, m);
            Some([l[(1, 1)], l[(0, 0)], l[(0, 1)]])
        }
        _ => None,
    };
    let void_ratio_replayed = match (contacts, membrane) {
        (Some(c), Some(m)) if !m.x.is_empty() => Some(void_ratio(sample, c, membrane_area(m))),
        _ => None,
    };
    StateAnalysis {
        step: state.step,
        time: state.time,
        stage: state.stage,
        stage_name: state.stage_name.clone(),
        relaxed: state.relaxed,
        sigma1: state.sigma1,
        sigma3: state.sigma3,
        p: 0.5 * (state.sigma1 + state.sigma3),
        q: 0.5 * (state.sigma1 - state.sigma3),
        eps1: -state.gyy,
        eps3: -state.gxx,
        coordination: state.coordination,
        damage: damage(n0, state.coordination),
        coordination_replayed: fabric.as_ref().map(|f| f.coordination),
        fabric,
        love_live: [state.love_yy, state.love_xx, state.love_xy],
        love_replayed,
        void_ratio_live: state.void_ratio,
        void_ratio_replayed,
        gradient_live: [state.gxx, state.gxy, state.gyx, state.gyy],
        gradient_replayed: membrane
            .filter(|m| !m.x.is_empty())
            .map(|m| gradient_since_start(sample, m)),
        extents_live: (state.width, state.height, state.area),
        extents_replayed: membrane.filter(|m| !m.x.is_empty()).map(|m| {
            let (w, h) = extents(&membrane_points(m));
            (w, h, membrane_area(m))
        }),
        kinetic_live: (state.kinetic_translation, state.kinetic_rotation),
        kinetic_replayed: particles.map(|p| kinetic_energy(sample, p)),
        sliding_live: state.contacts_sliding,
        near_cap_live: state.contacts_near_cap,
        friction_replayed: contacts.zip(law).map(|(c, p)| friction_counts(c, p)),
        dissipated_sliding: state.dissipated_sliding,
        external_work: state.external_work,
    }
}
