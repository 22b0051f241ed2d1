//! A stage start is no event for the membrane (issue 15, `docs/probe.md`): the next stage meets
//! the membrane and the boundary loads the last one ended with, and a run restored from the
//! checkpoint at a stage end meets them too. Under `membrane_at_stage_start = "rebuild"` (every
//! run before 2026-12-17) the first step of a stage rebuilt the membrane on that step's
//! configuration: the deviatoric load moved from the mean configuration of the last build to the
//! current one, a jump of the loads that rang the relaxed packing and took the contacts that had
//! slid on the way up off their Coulomb cap.

use polypack::dynamics::PointLoad;
use polypack::math::Real;
use polypack::protocol::capture::{checkpoint_frame, restore_checkpoint};
use polypack::protocol::{Observer, Run, StageReport};
use polypack::scene::Scene;

fn scene(at_stage_start: &str) -> Scene {
    scene_with(at_stage_start, "built")
}

fn scene_with(at_stage_start: &str, reference: &str) -> Scene {
    let text = format!(
        r#"
[sample]
nx = 6
ny = 6
seed = 2

[numerics]
membrane_at_stage_start = "{at_stage_start}"
membrane_reference = "{reference}"

[[stages]]
kind = "isotropic"
pressure = 0.5
ramp_time = 0.5

[[stages]]
kind = "axial"
sigma1 = 0.8
ramp_time = 0.5

[[stages]]
kind = "relax"
"#
    );
    Scene::from_toml_str(&text, "<test>").expect("a valid scene")
}

/// The loads of the last step of each stage and of the first step of the next, and the
/// membrane's rebuild count at both.
#[derive(Default)]
struct Boundaries {
    last: Option<(usize, Vec<PointLoad>, u64)>,
    /// (stage, loads at its last step, loads at the next stage's first step, rebuilds between).
    seams: Vec<(usize, Vec<PointLoad>, Vec<PointLoad>, u64)>,
}

impl Observer for Boundaries {
    fn step(&mut self, run: &Run<'_>) {
        let Some(c) = run.cursor() else { return };
        let loads = run.engine.point_loads().to_vec();
        let rebuilds = run.loading.rebuilds();
        if let Some((stage, previous, before)) = self.last.take()
            && stage != c.stage
        {
            self.seams
                .push((stage, previous, loads.clone(), rebuilds - before));
        }
        self.last = Some((c.stage, loads, rebuilds));
    }
}

/// The largest change of a point load across a seam over the largest load, or ∞ when the
/// membrane's loaded points are not the same ones.
fn jump(before: &[PointLoad], after: &[PointLoad]) -> Real {
    if before.len() != after.len()
        || before
            .iter()
            .zip(after)
            .any(|(a, b)| a.particle != b.particle)
    {
        return Real::INFINITY;
    }
    let largest = before.iter().map(|l| l.force.norm()).fold(0.0, Real::max);
    let change = before
        .iter()
        .zip(after)
        .map(|(a, b)| (a.force - b.force).norm())
        .fold(0.0, Real::max);
    change / largest
}

fn seams(at_stage_start: &str) -> Vec<(usize, Real, u64)> {
    let s = scene(at_stage_start);
    let mut run = Run::new(&s).expect("a run");
    let mut b = Boundaries::default();
    let summary = run.run_all(&mut b).expect("the stages");
    assert!(summary.relaxed(), "every stage relaxes");
    b.seams
        .iter()
        .map(|(k, before, after, rebuilds)| (*k, jump(before, after), *rebuilds))
        .collect()
}

#[test]
fn a_stage_start_keeps_the_membrane_and_its_loads() {
    let keep = seams("keep");
    let rebuild = seams("rebuild");
    eprintln!("keep: {keep:?}\nrebuild: {rebuild:?}");
    assert_eq!(keep.len(), 2, "two seams between three stages");
    assert_eq!(rebuild.len(), 2);
    for (stage, _, rebuilds) in &keep {
        assert_eq!(
            *rebuilds,
            0,
            "keep: a rebuild at the start of stage {}",
            stage + 1
        );
    }
    for (stage, _, rebuilds) in &rebuild {
        assert_eq!(
            *rebuilds,
            1,
            "rebuild: stage {} starts with a rebuild",
            stage + 1
        );
    }
    // Into the hold (stage 2 holds the stress of stage 1; the seam after stage 0 is the first
    // step of a ramp): one step of a relaxed packing changes the loads by far less than 10⁻⁶
    // of themselves (measured 4e-8), while the rebuild moves the deviatoric part to the current
    // shape (measured 3e-5).
    let (kept, rebuilt) = (keep[1].1, rebuild[1].1);
    assert!(
        kept < 1e-6,
        "keep: the loads jump by {kept:e} into the hold"
    );
    assert!(
        rebuilt > 1e-5 && rebuilt > 100.0 * kept,
        "rebuild: the loads change by only {rebuilt:e} into the hold (keep: {kept:e})"
    );
}

/// The checkpoint at a stage end carries the membrane: the restored run's first loads are the
/// ones the uninterrupted run had at that step, bit for bit.
#[test]
fn a_restored_run_meets_the_same_membrane() {
    restored_run_meets_the_same_loads("built");
}

/// The same with the deviatoric load on the following reference shape, whose nodes move every
/// step and must come back from the checkpoint as they were.
#[test]
fn a_restored_run_meets_the_same_following_reference() {
    restored_run_meets_the_same_loads("following");
}

fn restored_run_meets_the_same_loads(reference: &str) {
    struct Capture {
        checkpoint: Option<polypack::record::proto::Checkpoint>,
        first_loads: Option<Vec<PointLoad>>,
        armed: bool,
    }
    impl Observer for Capture {
        fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
            if r.index == 1 {
                self.checkpoint = Some(checkpoint_frame(run, r.index + 1));
                self.armed = true;
            }
        }
        fn step(&mut self, run: &Run<'_>) {
            if self.armed {
                self.first_loads = Some(run.engine.point_loads().to_vec());
                self.armed = false;
            }
        }
    }
    /// The checkpoint after stage 1 and the loads of the step after it.
    fn run_capturing(s: &Scene) -> Capture {
        let mut run = Run::new(s).expect("a run");
        let mut cap = Capture {
            checkpoint: None,
            first_loads: None,
            armed: false,
        };
        run.run_all(&mut cap).expect("the stages");
        cap
    }
    let s = scene_with("keep", reference);
    let cap = run_capturing(&s);
    let cp = cap.checkpoint.expect("a checkpoint after stage 1");
    assert!(
        cp.membrane_state.is_some(),
        "the checkpoint keeps the membrane"
    );
    let expected = cap.first_loads.expect("a step after the checkpoint");

    struct First(Option<Vec<PointLoad>>);
    impl Observer for First {
        fn step(&mut self, run: &Run<'_>) {
            if self.0.is_none() {
                self.0 = Some(run.engine.point_loads().to_vec());
            }
        }
    }
    let mut resumed = Run::new(&s).expect("a run");
    let next = restore_checkpoint(&mut resumed, &cp).expect("a restore");
    assert_eq!(next, 2);
    let mut first = First(None);
    resumed.run_from(next, &mut first).expect("the last stage");
    let got = first.0.expect("a step");
    assert_eq!(got.len(), expected.len());
    for (a, b) in got.iter().zip(&expected) {
        assert_eq!(a.particle, b.particle);
        assert_eq!(a.force.x.to_bits(), b.force.x.to_bits());
        assert_eq!(a.force.y.to_bits(), b.force.y.to_bits());
        assert_eq!(a.point.x.to_bits(), b.point.x.to_bits());
    }

    // Under "rebuild" the checkpoint has no membrane: a restore rebuilds, as the run did.
    let cap = run_capturing(&scene_with("rebuild", reference));
    assert!(
        cap.checkpoint
            .expect("a checkpoint")
            .membrane_state
            .is_none()
    );
}
