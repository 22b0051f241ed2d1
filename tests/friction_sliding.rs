//! A square pressed onto a fixed block under a slowly growing tangential force sticks while the
//! force is below μ f_n and slides above it (Eq. 1 read with its sentence: ξ grows while
//! ζ|ξ| < μδ, and is held at the cap while sliding).

mod common;

use common::rectangle;
use polypack::contact::law::{ContactParameters, friction_margin};
use polypack::dynamics::{Engine, EngineConfig, LoadContext, Loading, Particles, PointLoad};
use polypack::math::{Point, Real, Vector};
use polypack::protocol::measure::{Mobilization, mobilization};

/// A normal load −f_n ŷ and a tangential load f_t(t), applied at the middle of the square's
/// bottom face (the contact's level), so that the pull does not tip the square.
struct PushAndPull<F: Fn(Real) -> Real> {
    f_n: Real,
    f_t: F,
    square: u32,
}

impl<F: Fn(Real) -> Real> Loading for PushAndPull<F> {
    fn loads(
        &mut self,
        ctx: &LoadContext<'_>,
        loads: &mut Vec<PointLoad>,
        _damped: &mut Vec<u32>,
    ) -> Result<(), String> {
        let k = self.square as usize;
        loads.push(PointLoad {
            particle: self.square,
            point: ctx.particles.position[k] - Vector::new(0.0, 0.5),
            force: Vector::new((self.f_t)(ctx.time), -self.f_n),
        });
        Ok(())
    }
}

#[test]
fn sticks_below_coulomb_and_slides_above() {
    let params = ContactParameters::default();
    let mut p = Particles::new();
    let block = p.push(rectangle(20.0, 1.0), Point::new(0.0, -0.5), 0.0);
    p.fix(block);
    let f_n = 0.005;
    // Start at the equilibrium depth δ = f_n.
    let square = p.push(rectangle(1.0, 1.0), Point::new(0.0, 0.5 - f_n), 0.0);
    let ramp_time = 2.0;
    let rate = 2.0 * params.mu * f_n / ramp_time;
    let mut loading = PushAndPull {
        f_n,
        f_t: |t: Real| rate * t,
        square: square as u32,
    };
    let mut e = Engine::new(p, EngineConfig::default());
    let mut x_at_stick_end = None;
    let mut first_slide_load: Option<Real> = None;
    let steps = (ramp_time / e.dt()) as u64;
    for _ in 0..steps {
        e.step(&mut loading).expect("a stable run");
        let f_t = rate * e.time();
        for c in e.contacts() {
            let cap = params.mu * c.overlap.delta;
            assert!(
                params.zeta * c.history.xi.abs() <= cap * (1.0 + 1e-12),
                "ξ beyond the Coulomb cap: ζ|ξ| = {} > μδ = {cap}",
                params.zeta * c.history.xi.abs()
            );
            if c.force.sliding && first_slide_load.is_none() {
                first_slide_load = Some(f_t);
            }
        }
        let v = e.particles.velocity[square].x;
        let x = e.particles.position[square].x;
        if f_t < 0.9 * params.mu * f_n {
            // Sticking: the square only moves by the spring's elastic stretch ξ ≤ μδ/ζ.
            assert!(
                x.abs() <= 1.01 * params.mu * f_n / params.zeta,
                "moved {x} while sticking at f_t = {f_t}"
            );
            x_at_stick_end = Some(x);
        }
        if f_t > 1.2 * params.mu * f_n {
            assert!(v > 0.0, "not sliding at f_t = {f_t}");
        }
    }
    let slide_at = first_slide_load.expect("the square never slid");
    let ratio = slide_at / (params.mu * f_n);
    eprintln!("sliding starts at f_t = {ratio:.4} μ f_n");
    assert!(
        (ratio - 1.0).abs() < 0.02,
        "sliding started at {ratio} μ f_n"
    );
    let x_end = e.particles.position[square].x;
    assert!(
        x_end > 10.0 * x_at_stick_end.unwrap().abs(),
        "the square did not slide away: x = {x_end}"
    );
}

/// The sliding and near-cap counts recorded in /state (`measure::mobilization`, issue 15) on
/// a block whose answer is known: held below μ f_n it sticks (0 sliding), with a friction margin
/// 1 − f_t/(μ f_n) at rest, so it is near the cap exactly when that is below 1e-4; pushed past
/// μ f_n its one contact slides at every step once it has started (for 0.5 t0, in which it
/// accelerates along a few ℓ0 of the block).
#[test]
fn mobilization_counts_a_block_held_below_and_pushed_past_coulomb() {
    let params = ContactParameters::default();
    let f_n = 0.005;
    for (ratio, sliding, near_cap) in [
        (0.5, false, false),
        (1.0 - 2e-4, false, false),
        (1.0 - 5e-5, false, true),
        (1.02, true, true),
    ] {
        let mut p = Particles::new();
        let block = p.push(rectangle(20.0, 1.0), Point::new(0.0, -0.5), 0.0);
        p.fix(block);
        let square = p.push(rectangle(1.0, 1.0), Point::new(0.0, 0.5 - f_n), 0.0);
        // f_t ramps to ratio · μ f_n over 0.5 t0 and then stays.
        let f_t = ratio * params.mu * f_n;
        let mut loading = PushAndPull {
            f_n,
            f_t: |t: Real| f_t * (t / 0.5).min(1.0),
            square: square as u32,
        };
        let mut e = Engine::new(p, EngineConfig::default());
        let steps = ((if sliding { 1.0 } else { 1.5 }) / e.dt()) as u64;
        let ramp_steps = (0.5 / e.dt()) as u64;
        let mut slid_after_ramp = 0;
        let mut last = Mobilization::default();
        for n in 0..steps {
            e.step(&mut loading).expect("a stable run");
            last = mobilization(e.contacts(), &params);
            assert_eq!(e.contacts().len(), 1, "one contact at step {n}");
            if n > ramp_steps + 100 {
                slid_after_ramp += last.sliding;
            }
        }
        let after = (steps - ramp_steps - 101) as usize;
        if sliding {
            assert_eq!(
                slid_after_ramp, after,
                "f_t = {ratio} μ f_n slides at every step"
            );
        } else {
            assert_eq!(
                last.sliding, 0,
                "f_t = {ratio} μ f_n: no contact slides at rest"
            );
        }
        let c = &e.contacts()[0];
        let margin = friction_margin(c.overlap.delta, c.history.xi, &params).expect("friction");
        eprintln!("f_t = {ratio} μ f_n: margin {margin:.3e}, {last:?}");
        if !sliding {
            // At rest ζξ carries f_t and δ carries f_n: the margin is 1 − ratio, to the
            // square's tilt under the load's offset from the contact point (measured: 7e-5 of
            // the ratio at 0.5, 8e-7 at 0.99995).
            assert!(
                (margin - (1.0 - ratio)).abs() < 1e-4 * ratio,
                "margin {margin} against 1 − {ratio}"
            );
        }
        assert_eq!(
            last.near_cap == 1,
            near_cap,
            "f_t = {ratio} μ f_n near the cap"
        );
    }
}
