//! The engine at 10⁵ particles' scale: a 300 × 300 sample (90 000 polygons) is generated,
//! compressed and stepped under the membrane, and the invariants that a parallel contact phase
//! or force sum would break at scale hold.
//!
//! It is not relaxed here. A ramp rings the whole sample in its breathing mode, whose period
//! grows with the sample (0.16 t0 at 128 × 128, ≈ 0.38 t0 here) while it loses a fixed 60 % of
//! its energy per period: relaxing 128 × 128 to rest after a 0.1 t0 ramp took 54 800 steps, and
//! this sample would need ≈ 75 000 steps even after a smooth ramp of four periods, 7·10⁹
//! particle-steps (docs/relaxation.md): about an hour on two cores today, 20 minutes at issue
//! 16's speed goal.

use polypack::dynamics::{Engine, EngineConfig, Particles};
use polypack::math::{Point, Real, Vector};
use polypack::protocol::MembraneLoading;
use polypack::sample::{Sample, SampleSpec};

const SIDE: u32 = 300;
const STEPS: u64 = 100;

#[test]
fn a_300_by_300_sample_is_generated_compressed_and_stepped() {
    let sample = Sample::generate(&SampleSpec {
        nx: SIDE,
        ny: SIDE,
        seed: 1,
    })
    .expect("a 300 × 300 sample");
    let n = (SIDE * SIDE) as usize;
    assert_eq!(sample.polygons.len(), n);
    // The cells tile the 300 × 300 rectangle: their areas add up to it.
    let area: Real = sample.polygons.iter().map(|p| p.area()).sum();
    assert!(
        (area - n as Real).abs() < 1e-9 * n as Real,
        "the cells cover {area}, not {n}"
    );

    // Compressed by 0.1 % about the centre, every Voronoi neighbour overlaps its neighbours; the
    // membrane holds it at σ/k_n = 10⁻³ (the step bench's dense packing).
    let mut particles = Particles::from_sample(&sample);
    let centre = Point::new(SIDE as Real / 2.0, SIDE as Real / 2.0);
    for x in &mut particles.position {
        *x = centre + (*x - centre) * 0.999;
    }
    let mut e = Engine::new(particles, EngineConfig::default());
    let mut membrane = MembraneLoading::new(0.25 * std::f64::consts::PI, 200);
    membrane.s1 = 1e-3;
    membrane.s3 = 1e-3;
    e.run(STEPS, &mut membrane).expect("a stable run");

    let contacts = e.contacts().len();
    assert!(
        contacts > (2.8 * n as Real) as usize,
        "{contacts} contacts for {n} particles"
    );
    // The per-particle sums, made in parallel, equal an independent serial sum over the sorted
    // contacts to the last bit, for every particle the membrane does not load or damp.
    let p = &e.particles;
    let mut force = vec![Vector::zeros(); n];
    let mut torque = vec![0.0; n];
    for c in e.contacts() {
        let (i, j) = (c.i as usize, c.j as usize);
        force[i] -= c.force.force;
        force[j] += c.force.force;
        torque[i] += c.force.torque_i;
        torque[j] += c.force.torque_j;
    }
    let mut loaded = vec![false; n];
    for l in e.point_loads() {
        loaded[l.particle as usize] = true;
    }
    for k in membrane.membrane().expect("built").touching_particles() {
        loaded[k as usize] = true;
    }
    let (net, net_torque) = e.net_forces();
    let inside = (0..n).filter(|&k| !loaded[k]).count();
    assert!(
        inside > n * 9 / 10,
        "only {inside} particles away from the membrane"
    );
    for k in (0..n).filter(|&k| !loaded[k]) {
        assert!(
            net[k].x.to_bits() == force[k].x.to_bits()
                && net[k].y.to_bits() == force[k].y.to_bits()
                && net_torque[k].to_bits() == torque[k].to_bits(),
            "particle {k}: the engine's sums {:?}, {} differ from the serial ones {:?}, {}",
            net[k],
            net_torque[k],
            force[k],
            torque[k]
        );
    }
    assert!(
        (0..p.len()).all(|k| p.position[k].x.is_finite() && p.velocity[k].x.is_finite()),
        "a state is not finite"
    );
}
