//! Synthetic recordings: frames of every type filled with seeded random contents of realistic
//! sizes and value ranges (a jittered `nx × ny` lattice), for tests and benchmarks of the
//! recorder and reader — and an example of filling the proto types. Not physics.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::frame::{Frame, topic};
use super::proto::{self, EventKind, SegmentKind};
use super::{RecordError, Recorder};

/// A seeded source of frames for an `nx × ny` sample.
pub struct Synthetic {
    rng: ChaCha8Rng,
    nx: u32,
    ny: u32,
}

impl Synthetic {
    pub fn new(nx: u32, ny: u32, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            nx,
            ny,
        }
    }

    pub fn len(&self) -> usize {
        (self.nx * self.ny) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn around(&mut self, n: usize, centre: impl Fn(usize) -> f64, spread: f64) -> Vec<f64> {
        (0..n)
            .map(|k| centre(k) + self.rng.random_range(-spread..spread))
            .collect()
    }

    fn cell_x(&self) -> impl Fn(usize) -> f64 + use<> {
        let nx = self.nx as usize;
        move |k| (k % nx) as f64 + 0.5
    }

    fn cell_y(&self) -> impl Fn(usize) -> f64 + use<> {
        let nx = self.nx as usize;
        move |k| (k / nx) as f64 + 0.5
    }

    pub fn sample(&mut self, seed: u64) -> proto::Sample {
        let n = self.len();
        let mut vertex_offset = vec![0u32];
        let (mut vertex_x, mut vertex_y) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let corners = self.rng.random_range(4..=8);
            for c in 0..corners {
                let angle = std::f64::consts::TAU * c as f64 / corners as f64;
                let r = self.rng.random_range(0.4..0.7);
                vertex_x.push(r * angle.cos());
                vertex_y.push(r * angle.sin());
            }
            vertex_offset.push(vertex_x.len() as u32);
        }
        let (cx, cy) = (self.cell_x(), self.cell_y());
        proto::Sample {
            nx: self.nx,
            ny: self.ny,
            seed,
            vertex_offset,
            vertex_x,
            vertex_y,
            mass: self.around(n, |_| 1.0, 0.3),
            inertia: self.around(n, |_| 0.16, 0.05),
            x: self.around(n, cx, 0.3),
            y: self.around(n, cy, 0.3),
            angle: self.around(n, |_| 0.0, 0.5),
            fixed: Vec::new(),
            k_n_mpa: 160.0,
            lambda: 8e-4,
        }
    }

    pub fn particles(&mut self, step: u64, time: f64) -> proto::Particles {
        let n = self.len();
        let (cx, cy) = (self.cell_x(), self.cell_y());
        proto::Particles {
            step,
            time,
            x: self.around(n, cx, 0.3),
            y: self.around(n, cy, 0.3),
            angle: self.around(n, |_| 0.0, 0.5),
            vx: self.around(n, |_| 0.0, 1e-3),
            vy: self.around(n, |_| 0.0, 1e-3),
            omega: self.around(n, |_| 0.0, 1e-2),
        }
    }

    /// About two contacts per particle.
    pub fn contacts(&mut self, step: u64, time: f64) -> proto::Contacts {
        let n = self.len() as u32;
        let m = 2 * n as usize;
        let mut c = proto::Contacts {
            step,
            time,
            ..Default::default()
        };
        for _ in 0..m {
            let i = self.rng.random_range(0..n.max(1));
            c.i.push(i);
            c.j.push((i + 1).min(n.saturating_sub(1)));
            let phi: f64 = self.rng.random_range(0.0..std::f64::consts::TAU);
            c.px.push(self.rng.random_range(0.0..f64::from(self.nx)));
            c.py.push(self.rng.random_range(0.0..f64::from(self.ny)));
            c.nx.push(phi.cos());
            c.ny.push(phi.sin());
            c.area.push(self.rng.random_range(0.0..1e-4));
            c.delta.push(self.rng.random_range(0.0..1e-3));
            c.xi.push(self.rng.random_range(-1e-4..1e-4));
            c.r#fn.push(self.rng.random_range(0.0..1e-3));
            c.ft.push(self.rng.random_range(-5e-4..5e-4));
            for v in [&mut c.c1x, &mut c.c1y, &mut c.c2x, &mut c.c2y] {
                v.push(self.rng.random_range(0.0..f64::from(self.nx)));
            }
            c.sliding.push(self.rng.random_bool(0.1));
        }
        c
    }

    /// A membrane of about `2 (nx + ny)` vertices.
    pub fn membrane(&mut self, step: u64, time: f64) -> proto::Membrane {
        let v = 2 * (self.nx + self.ny) as usize;
        let n = self.len() as u32;
        let mut m = proto::Membrane {
            step,
            time,
            ..Default::default()
        };
        for k in 0..v {
            let phi = std::f64::consts::TAU * k as f64 / v as f64;
            m.x.push(f64::from(self.nx) * (0.5 + 0.5 * phi.cos()));
            m.y.push(f64::from(self.ny) * (0.5 + 0.5 * phi.sin()));
            let p = self.rng.random_range(0..n.max(1));
            m.particle.push(p);
            m.body_x.push(self.rng.random_range(-0.5..0.5));
            m.body_y.push(self.rng.random_range(-0.5..0.5));
            let a = self.rng.random_bool(0.6);
            m.kind
                .push(if a { SegmentKind::A } else { SegmentKind::B } as i32);
            m.start_particle.push(p);
            m.end_particle.push(if a { p } else { (p + 1) % n.max(1) });
            m.fx.push(self.rng.random_range(-1e-3..1e-3));
            m.fy.push(self.rng.random_range(-1e-3..1e-3));
        }
        m
    }

    pub fn state(&mut self, step: u64, time: f64, stage: u32, name: &str) -> proto::SampleState {
        let mut r = || self.rng.random_range(0.0..1e-3);
        proto::SampleState {
            step,
            time,
            stage,
            stage_name: name.to_owned(),
            sigma1: r(),
            sigma3: r(),
            love_xx: r(),
            love_yy: r(),
            love_xy: r(),
            love_yx: r(),
            gxx: r(),
            gxy: r(),
            gyx: r(),
            gyy: r(),
            width: 10.0 - r(),
            height: 10.0 - r(),
            area: 100.0 - r(),
            coordination: 4.0 + r(),
            contacts: 200,
            contacts_sliding: 20,
            contacts_near_cap: 25,
            void_ratio: 0.01 + r(),
            unbalanced: r(),
            kinetic_translation: r(),
            kinetic_rotation: r(),
            elastic_normal: r(),
            elastic_tangential: r(),
            dissipated_viscous: r(),
            dissipated_sliding: r(),
            external_work: r(),
            elastic_normal_work: r(),
            relaxed: step.is_multiple_of(2),
        }
    }

    pub fn event(
        step: u64,
        time: f64,
        kind: EventKind,
        stage: u32,
        name: &str,
        message: &str,
    ) -> proto::Event {
        proto::Event {
            step,
            time,
            kind: kind as i32,
            stage,
            stage_name: name.to_owned(),
            message: message.to_owned(),
            diagnostic: (kind == EventKind::Failed || kind == EventKind::NotRelaxed)
                .then(Self::diagnostic),
        }
    }

    pub fn checkpoint(&mut self, step: u64, time: f64, stage: u32) -> proto::Checkpoint {
        let n = self.len();
        let contacts = self.contacts(step, time);
        proto::Checkpoint {
            step,
            time,
            particles: Some(self.particles(step, time)),
            integrator: "gear5".to_owned(),
            lin_x: self.around(4 * n, |_| 0.0, 1e-6),
            lin_y: self.around(4 * n, |_| 0.0, 1e-6),
            ang: self.around(4 * n, |_| 0.0, 1e-6),
            contact_i: contacts.i.clone(),
            contact_j: contacts.j.clone(),
            contact_xi: contacts.xi.clone(),
            contact_vt: contacts.ft.clone(),
            membrane: Some(self.membrane(step, time)),
            membrane_steps_since_build: 3,
            stage,
            stage_step: step,
            stage_start_sigma1: 1e-4,
            stage_start_sigma3: 1e-4,
            sigma1: 2e-4,
            sigma3: 1e-4,
            ledger: Some(self.state(step, time, stage, "ledger")),
            ledger_initial: self.rng.random_range(0.0..1e-3),
            initialized: true,
            membrane_state: Some(proto::MembraneLoadingState {
                built_x: self.around(n, |_| 0.0, 1.0),
                built_y: self.around(n, |_| 0.0, 1.0),
                built_cos: self.around(n, |_| 1.0, 1e-3),
                built_sin: self.around(n, |_| 0.0, 1e-3),
                pair_i: contacts.i.clone(),
                pair_j: contacts.j.clone(),
                steps_since_build: 3,
                window: 3,
                sum_x: self.around(n, |_| 0.0, 3.0),
                sum_y: self.around(n, |_| 0.0, 3.0),
                sum_angle: self.around(n, |_| 0.0, 3e-3),
                reference_x: self.around(4 * n.isqrt(), |_| 0.0, 5.0),
                reference_y: self.around(4 * n.isqrt(), |_| 0.0, 5.0),
            }),
        }
    }
}

impl Synthetic {
    /// A probe state with every nested message filled.
    pub fn probe_state(&mut self, step: u64, time: f64) -> proto::ProbeState {
        proto::ProbeState {
            phase: proto::ProbePhase::Loaded as i32,
            direction: 3,
            directions: 16,
            theta: 3.0 * std::f64::consts::PI / 8.0,
            magnitude: 6.25e-7,
            outcome: "relaxed".to_owned(),
            state: Some(self.state(step, time, 2, "probe 3 load")),
            particles: Some(self.particles(step, time)),
            contacts: Some(self.contacts(step, time)),
            membrane: Some(self.membrane(step, time)),
            d_eps1: self.rng.random_range(-1e-6..1e-6),
            d_eps3: self.rng.random_range(-1e-6..1e-6),
        }
    }

    /// A failure-search trial.
    pub fn failure_trial(&mut self, step: u64, time: f64) -> proto::FailureTrial {
        proto::FailureTrial {
            p: 3.125e-3,
            q: 2.1e-3,
            pressure_index: 1,
            trial: 4,
            stable: false,
            outcome: "failed in axial loading: strain 0.107 exceeds the cap 0.1".to_owned(),
            q_lo: 2.0e-3,
            q_hi: 2.1e-3,
            state: Some(self.state(step, time, 1, "axial loading")),
            steps: step,
            diagnostic: Some(Self::diagnostic()),
        }
    }

    /// A failure diagnostic with every field set.
    pub fn diagnostic() -> proto::FailureDiagnostic {
        proto::FailureDiagnostic {
            kinetic_rate: 3.25,
            kinetic_rate_std_error: 0.125,
            rate_checks: 250,
            rate_start: 2.0,
            rate_end: 3.0,
            rate_in_ramp: false,
            rate_note: "synthetic".to_owned(),
            kinetic: 1.5e-7,
            top_share: 0.75,
            top_particles: vec![9],
            top_kinetic: vec![1.125e-7],
            top_touching: 1,
            top_detached: 0,
            localization: proto::Localization::AtMembrane as i32,
        }
    }
}

impl Synthetic {
    /// A gap of dropped /contacts frames ending at `step`, `time` (a recorder logs these itself
    /// when the scene lets it drop frames; here for tests of readers).
    pub fn gap(&mut self, step: u64, time: f64) -> proto::Gap {
        let frames = self.rng.random_range(1..50u64);
        proto::Gap {
            topic: topic::CONTACTS.to_owned(),
            frames,
            bytes: frames * 24 * self.len() as u64 * 8,
            first_step: step.saturating_sub(frames - 1),
            last_step: step,
            first_time: time * 0.99,
            last_time: time,
        }
    }
}

/// What a synthetic run logged, in order: `(topic, time, frame)`.
pub type Logged = Vec<(&'static str, f64, Frame)>;

/// Logs a synthetic run: the sample, then `stages` stages of `frames` frames each (particles,
/// contacts, membrane, state), events at every stage start and end, a checkpoint and an
/// `end_chunk` at every stage end, then a probe state, a failure trial and a gap. Returns what
/// was logged.
pub fn write_run(
    recorder: &mut Recorder,
    synthetic: &mut Synthetic,
    stages: u32,
    frames: u32,
) -> Result<Logged, RecordError> {
    let mut logged: Logged = Vec::new();
    let mut log = |recorder: &mut Recorder, topic: &'static str, time: f64, frame: Frame| {
        logged.push((topic, time, frame.clone()));
        recorder.log(topic, time, frame)
    };
    let dt = 1.0 / f64::from(frames + 1);
    let mut step = 0u64;
    log(recorder, topic::SAMPLE, 0.0, synthetic.sample(7).into())?;
    let start = Synthetic::event(0, 0.0, EventKind::RunStart, 0, "", "synthetic run");
    log(recorder, topic::EVENTS, 0.0, start.into())?;
    for stage in 0..stages {
        let name = ["compress", "shear", "relax"][stage as usize % 3];
        let t0 = f64::from(stage);
        let ev = Synthetic::event(step, t0, EventKind::StageStart, stage, name, "");
        log(recorder, topic::EVENTS, t0, ev.into())?;
        for k in 0..frames {
            let t = t0 + f64::from(k) * dt;
            log(
                recorder,
                topic::PARTICLES,
                t,
                synthetic.particles(step, t).into(),
            )?;
            log(
                recorder,
                topic::CONTACTS,
                t,
                synthetic.contacts(step, t).into(),
            )?;
            log(
                recorder,
                topic::MEMBRANE,
                t,
                synthetic.membrane(step, t).into(),
            )?;
            let state = synthetic.state(step, t, stage, name);
            log(recorder, topic::STATE, t, state.into())?;
            step += 100;
        }
        let t = t0 + f64::from(frames) * dt;
        let outcome = if stage % 4 == 3 {
            EventKind::NotRelaxed
        } else {
            EventKind::Relaxed
        };
        let ev = Synthetic::event(step, t, outcome, stage, name, "unbalanced 3.1e-5");
        log(recorder, topic::EVENTS, t, ev.into())?;
        log(
            recorder,
            topic::CHECKPOINT,
            t,
            synthetic.checkpoint(step, t, stage).into(),
        )?;
        recorder.end_chunk()?;
    }
    let t = f64::from(stages);
    let probe = synthetic.probe_state(step, t);
    log(recorder, topic::PROBE, t, Frame::Probe(Box::new(probe)))?;
    let trial = synthetic.failure_trial(step, t);
    log(recorder, topic::FAILURE, t, Frame::Trial(Box::new(trial)))?;
    log(recorder, topic::GAPS, t, synthetic.gap(step, t).into())?;
    let end = Synthetic::event(step, t, EventKind::RunEnd, stages, "", "done");
    log(recorder, topic::EVENTS, t, end.into())?;
    Ok(logged)
}
