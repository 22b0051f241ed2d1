//! An engine restored from a snapshot continues bit-identically (model: rapier's
//! snapshot_roundtrip test): digests per part name the part that differs.

mod common;

use common::{Confinement, compressed_sample, config};
use polypack::dynamics::{Engine, EngineSnapshot, IntegratorKind, IntegratorState};
use polypack::math::{Point, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// FNV-1a over the bit patterns of a part of the state.
fn digest(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

fn parts(s: &EngineSnapshot) -> Vec<(&'static str, u64)> {
    let vec_bits = |v: &[Vector]| {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits()])
            .collect::<Vec<_>>()
    };
    let integrator = match &s.integrator {
        IntegratorState::Gear5 { lin, ang, .. } => digest(
            lin.iter()
                .flat_map(|a| vec_bits(a))
                .chain(ang.iter().flat_map(|a| a.iter().map(|x| x.to_bits()))),
        ),
        IntegratorState::Verlet { lin, ang, .. } => digest(
            vec_bits(lin)
                .into_iter()
                .chain(ang.iter().map(|x| x.to_bits())),
        ),
    };
    vec![
        ("step and time", digest([s.step, s.time.to_bits()])),
        (
            "positions",
            digest(
                s.position
                    .iter()
                    .flat_map(|p| [p.x.to_bits(), p.y.to_bits()]),
            ),
        ),
        ("angles", digest(s.angle.iter().map(|x| x.to_bits()))),
        ("velocities", digest(vec_bits(&s.velocity))),
        (
            "angular velocities",
            digest(s.omega.iter().map(|x| x.to_bits())),
        ),
        ("integrator derivatives", integrator),
        (
            "contact history",
            digest(
                s.history
                    .iter()
                    .flat_map(|(i, j, h)| [*i as u64, *j as u64, h.xi.to_bits(), h.vt.to_bits()]),
            ),
        ),
        (
            "energy ledger",
            digest([
                s.ledger.dissipated_viscous.to_bits(),
                s.ledger.dissipated_sliding.to_bits(),
                s.ledger.external_work.to_bits(),
                s.ledger.initial.to_bits(),
            ]),
        ),
    ]
}

#[test]
fn restored_engine_continues_bit_identically() {
    for integrator in IntegratorKind::ALL {
        let mut p = compressed_sample(6, 6, 9, 0.998);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for v in &mut p.velocity {
            *v = Vector::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
        }
        let fresh = p.clone();
        let confine = || Confinement {
            centre: Point::new(3.0, 3.0),
            g: 2e-3,
        };
        let mut a = Engine::new(p, config(integrator, 20.0));
        a.run(700, &mut confine()).unwrap();
        let snap = a.snapshot();
        assert!(
            snap.history.iter().any(|h| h.2.xi != 0.0),
            "no tangential history to carry"
        );
        a.run(1300, &mut confine()).unwrap();

        let mut b = Engine::new(fresh, config(integrator, 20.0));
        b.restore(&snap).unwrap();
        b.run(1300, &mut confine()).unwrap();

        let (pa, pb) = (parts(&a.snapshot()), parts(&b.snapshot()));
        let differing: Vec<&str> = pa
            .iter()
            .zip(&pb)
            .filter(|(x, y)| x.1 != y.1)
            .map(|(x, _)| x.0)
            .collect();
        assert!(
            differing.is_empty(),
            "{integrator}: resumed run differs in {differing:?}"
        );
    }
}

#[test]
fn restore_refuses_a_snapshot_of_another_packing() {
    let a = Engine::new(
        compressed_sample(4, 4, 1, 0.999),
        config(IntegratorKind::Gear5, 20.0),
    );
    let mut b = Engine::new(
        compressed_sample(5, 5, 1, 0.999),
        config(IntegratorKind::Gear5, 20.0),
    );
    let err = b.restore(&a.snapshot()).unwrap_err();
    assert!(err.contains("25 particles"), "{err}");
    let mut c = Engine::new(
        compressed_sample(4, 4, 1, 0.999),
        config(IntegratorKind::Verlet, 20.0),
    );
    let err = c.restore(&a.snapshot()).unwrap_err();
    assert!(err.contains("gear5") && err.contains("verlet"), "{err}");
}
