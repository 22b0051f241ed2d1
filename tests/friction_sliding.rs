//! A square pressed onto a fixed block under a slowly growing tangential force sticks while the
//! force is below μ f_n and slides above it (Eq. 1 read with its sentence: ξ grows while
//! ζ|ξ| < μδ, and is held at the cap while sliding).

mod common;

use common::rectangle;
use polypack::contact::law::ContactParameters;
use polypack::dynamics::{Engine, EngineConfig, LoadContext, Loading, Particles, PointLoad};
use polypack::math::{Point, Real, Vector};

/// A normal load −f_n ŷ and a tangential load ramping as rate · t, applied at the middle of the
/// square's bottom face (the contact's level), so that the pull does not tip the square.
struct PushAndPull {
    f_n: Real,
    rate: Real,
    square: u32,
}

impl Loading for PushAndPull {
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
            force: Vector::new(self.rate * ctx.time, -self.f_n),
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
        rate,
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
