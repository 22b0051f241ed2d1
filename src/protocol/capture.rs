//! From a running scene to recorded frames (docs/design.md §4), and back from a checkpoint.
//!
//! The engine never sees this: a [`Recording`] observer reads the run after each step and hands
//! owned protobuf messages to the recorder's thread. A topic whose policy is `off` costs one
//! branch per step.

use std::collections::BTreeMap;
use std::path::Path;

use crate::contact::law::ContactHistory;
use crate::dynamics::{
    EnergyLedger, EngineSnapshot, IntegratorKind, IntegratorState, SnapshotMismatch,
    UnknownIntegrator,
};
use crate::math::{Isometry, Point, Real, Vector};
use crate::membrane::{SegmentKind, split_segment_force};
use crate::record::proto;
use crate::record::{
    Frame, RecordError, Recorder, RecordingInfo, RecordingStats, WriterOptions, topic,
};
use crate::scene::{Recording as Policy, Scene};
use nalgebra::{Complex, Translation2, UnitComplex};

use super::loading::{LoadingError, LoadingState, MembraneAtStageStart};
use super::runner::{Measurement, Observer, Run, StageOutcome, StageReport};

/// The static sample: shapes in their body frames, masses, initial poses.
pub fn sample_frame(run: &Run<'_>) -> proto::Sample {
    let p = &run.engine.particles;
    let mut m = proto::Sample {
        nx: run.scene.sample.nx,
        ny: run.scene.sample.ny,
        seed: run.scene.sample.seed,
        k_n_mpa: run.scene.material.k_n_mpa,
        lambda: run.scene.material.lambda,
        ..Default::default()
    };
    m.vertex_offset.push(0);
    for k in 0..p.len() {
        for v in p.shape[k].vertices() {
            m.vertex_x.push(v.x);
            m.vertex_y.push(v.y);
        }
        m.vertex_offset.push(m.vertex_x.len() as u32);
        m.mass.push(p.mass[k]);
        m.inertia.push(p.inertia[k]);
        m.x.push(p.position[k].x);
        m.y.push(p.position[k].y);
        m.angle.push(p.angle[k]);
        if p.is_fixed(k) {
            m.fixed.push(k as u32);
        }
    }
    m
}

/// Every particle's state.
pub fn particles_frame(run: &Run<'_>) -> proto::Particles {
    let e = &run.engine;
    let p = &e.particles;
    proto::Particles {
        step: e.step_count(),
        time: e.time(),
        x: p.position.iter().map(|q| q.x).collect(),
        y: p.position.iter().map(|q| q.y).collect(),
        angle: p.angle.clone(),
        vx: p.velocity.iter().map(|v| v.x).collect(),
        vy: p.velocity.iter().map(|v| v.y).collect(),
        omega: p.omega.clone(),
    }
}

/// Every closed contact.
pub fn contacts_frame(run: &Run<'_>) -> proto::Contacts {
    let e = &run.engine;
    let cs = e.contacts();
    let n = cs.len();
    let mut m = proto::Contacts {
        step: e.step_count(),
        time: e.time(),
        i: Vec::with_capacity(n),
        j: Vec::with_capacity(n),
        px: Vec::with_capacity(n),
        py: Vec::with_capacity(n),
        nx: Vec::with_capacity(n),
        ny: Vec::with_capacity(n),
        area: Vec::with_capacity(n),
        delta: Vec::with_capacity(n),
        xi: Vec::with_capacity(n),
        r#fn: Vec::with_capacity(n),
        ft: Vec::with_capacity(n),
        c1x: Vec::with_capacity(n),
        c1y: Vec::with_capacity(n),
        c2x: Vec::with_capacity(n),
        c2y: Vec::with_capacity(n),
        sliding: Vec::with_capacity(n),
    };
    // One column at a time, each a tight loop with no capacity checks (recorded every step,
    // filling sixteen vectors per contact in one loop cost 19 ns per contact against 7 ns this
    // way, 10 × 10 sample), over blocks of contacts that stay in the cache between the columns
    // (2 929 contacts of 32 × 32 are 0.8 MB, more than a core's L2).
    for b in cs.chunks(CONTACTS_PER_BLOCK) {
        m.i.extend(b.iter().map(|c| c.i));
        m.j.extend(b.iter().map(|c| c.j));
        m.px.extend(b.iter().map(|c| c.overlap.point.x));
        m.py.extend(b.iter().map(|c| c.overlap.point.y));
        m.nx.extend(b.iter().map(|c| c.overlap.normal.x));
        m.ny.extend(b.iter().map(|c| c.overlap.normal.y));
        m.area.extend(b.iter().map(|c| c.overlap.area));
        m.delta.extend(b.iter().map(|c| c.overlap.delta));
        m.xi.extend(b.iter().map(|c| c.history.xi));
        m.r#fn.extend(b.iter().map(|c| c.force.normal));
        m.ft.extend(b.iter().map(|c| c.force.tangential));
        m.c1x.extend(b.iter().map(|c| c.overlap.c1.x));
        m.c1y.extend(b.iter().map(|c| c.overlap.c1.y));
        m.c2x.extend(b.iter().map(|c| c.overlap.c2.x));
        m.c2y.extend(b.iter().map(|c| c.overlap.c2.y));
        m.sliding.extend(b.iter().map(|c| c.force.sliding));
    }
    m
}

/// Contacts per block of [`contacts_frame`]: 256 of 280 B, 70 kB, in L2 beside the columns.
const CONTACTS_PER_BLOCK: usize = 256;

/// The membrane as it acts now (vertices carried by their particles since the last build).
pub fn membrane_frame(run: &Run<'_>) -> Option<proto::Membrane> {
    let mem = run.loading.membrane()?;
    let e = &run.engine;
    let pts = run.loading.points();
    let n = pts.len();
    let mut m = proto::Membrane {
        step: e.step_count(),
        time: e.time(),
        x: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        particle: Vec::with_capacity(n),
        body_x: Vec::with_capacity(n),
        body_y: Vec::with_capacity(n),
        kind: Vec::with_capacity(n),
        start_particle: Vec::with_capacity(n),
        end_particle: Vec::with_capacity(n),
        fx: Vec::with_capacity(n),
        fy: Vec::with_capacity(n),
    };
    let reference = run.loading.reference_points();
    let nodes = mem.material_points();
    let (s1, s3) = (run.loading.s1, run.loading.s3);
    for (a, seg) in mem.segments().iter().enumerate() {
        let c = &nodes[a];
        m.x.push(pts[a].x);
        m.y.push(pts[a].y);
        m.particle.push(c.particle);
        m.body_x.push(c.body.x);
        m.body_y.push(c.body.y);
        let (kind, start, end) = match seg.kind {
            SegmentKind::A { particle } => (proto::SegmentKind::A, particle, particle),
            SegmentKind::B {
                start_particle,
                end_particle,
            } => (proto::SegmentKind::B, start_particle, end_particle),
        };
        m.kind.push(kind as i32);
        m.start_particle.push(start);
        m.end_particle.push(end);
        // The load the engine applied: −p N_out − q D·N_out,ref (loading.rs).
        let f = split_segment_force(pts, reference, a, 0.5 * (s1 + s3), 0.5 * (s1 - s3));
        m.fx.push(f.x);
        m.fy.push(f.y);
    }
    Some(m)
}

/// The sample-level measurements.
pub fn state_frame(run: &Run<'_>, m: &Measurement, relaxed: bool) -> proto::SampleState {
    let (stage, stage_name) = match run.cursor() {
        Some(c) => (c.stage as u32, run.scene.stages[c.stage].name.clone()),
        None => (0, String::new()),
    };
    let l = &m.ledger;
    proto::SampleState {
        step: m.step,
        time: m.time,
        stage,
        stage_name,
        sigma1: m.applied.0,
        sigma3: m.applied.1,
        love_xx: m.love[(0, 0)],
        love_yy: m.love[(1, 1)],
        love_xy: m.love[(0, 1)],
        love_yx: m.love[(1, 0)],
        gxx: m.gradient[(0, 0)],
        gxy: m.gradient[(0, 1)],
        gyx: m.gradient[(1, 0)],
        gyy: m.gradient[(1, 1)],
        width: m.extents.0,
        height: m.extents.1,
        area: m.area,
        coordination: m.coordination,
        contacts: m.contacts as u32,
        contacts_sliding: m.mobilization.sliding as u32,
        contacts_near_cap: m.mobilization.near_cap as u32,
        void_ratio: m.void_ratio,
        unbalanced: m.unbalanced,
        relaxed,
        ..ledger_state(l)
    }
}

/// The energy ledger's fields of a sample state (the rest left at their defaults).
fn ledger_state(l: &EnergyLedger) -> proto::SampleState {
    proto::SampleState {
        kinetic_translation: l.kinetic_translation,
        kinetic_rotation: l.kinetic_rotation,
        elastic_normal: l.elastic_normal,
        elastic_tangential: l.elastic_tangential,
        dissipated_viscous: l.dissipated_viscous,
        dissipated_sliding: l.dissipated_sliding,
        external_work: l.external_work,
        elastic_normal_work: l.elastic_normal_work,
        ..Default::default()
    }
}

/// The inverse of [`ledger_state`], with the ledger's starting energy, which the state lacks.
fn ledger_from_state(s: &proto::SampleState, initial: Real) -> EnergyLedger {
    EnergyLedger {
        kinetic_translation: s.kinetic_translation,
        kinetic_rotation: s.kinetic_rotation,
        elastic_normal: s.elastic_normal,
        elastic_tangential: s.elastic_tangential,
        dissipated_viscous: s.dissipated_viscous,
        dissipated_sliding: s.dissipated_sliding,
        external_work: s.external_work,
        elastic_normal_work: s.elastic_normal_work,
        initial,
    }
}

/// An event at the run's current step and time.
pub fn event(run: &Run<'_>, kind: proto::EventKind, stage: usize, message: String) -> proto::Event {
    proto::Event {
        step: run.engine.step_count(),
        time: run.engine.time(),
        kind: kind as i32,
        stage: stage as u32,
        stage_name: run
            .scene
            .stages
            .get(stage)
            .map(|s| s.name.clone())
            .unwrap_or_default(),
        message,
        diagnostic: None,
    }
}

/// Everything needed to continue from here (taken at a stage end, where the runner has just
/// made the membrane rebuild at the next step, so the membrane need not be stored).
pub fn checkpoint_frame(run: &Run<'_>, next_stage: usize) -> proto::Checkpoint {
    let snap = run.engine.snapshot();
    let mut cp = proto::Checkpoint {
        step: snap.step,
        time: snap.time,
        particles: Some(particles_frame(run)),
        integrator: snap.integrator.kind().name().to_string(),
        stage: next_stage as u32,
        stage_step: 0,
        stage_start_sigma1: run.loading.s1,
        stage_start_sigma3: run.loading.s3,
        sigma1: run.loading.s1,
        sigma3: run.loading.s3,
        ledger_initial: snap.ledger.initial,
        initialized: snap.initialized,
        ..Default::default()
    };
    match &snap.integrator {
        IntegratorState::Gear5 { lin, ang, .. } => {
            for d in lin {
                cp.lin_x.extend(d.iter().map(|v| v.x));
                cp.lin_y.extend(d.iter().map(|v| v.y));
            }
            for d in ang {
                cp.ang.extend_from_slice(d);
            }
        }
        IntegratorState::Verlet { lin, ang, .. } => {
            cp.lin_x.extend(lin.iter().map(|v| v.x));
            cp.lin_y.extend(lin.iter().map(|v| v.y));
            cp.ang.extend_from_slice(ang);
        }
    }
    for (i, j, h) in &snap.history {
        cp.contact_i.push(*i);
        cp.contact_j.push(*j);
        cp.contact_xi.push(h.xi);
        cp.contact_vt.push(h.vt);
    }
    cp.ledger = Some(ledger_state(&snap.ledger));
    if run.scene.numerics.membrane_at_stage_start == MembraneAtStageStart::Keep {
        cp.membrane_state = run.loading.state().map(|s| loading_state_frame(&s));
    }
    cp
}

/// The membrane loading's state as Checkpoint field 23.
fn loading_state_frame(s: &LoadingState) -> proto::MembraneLoadingState {
    let mut m = proto::MembraneLoadingState {
        steps_since_build: s.since_build,
        window: s.window,
        ..Default::default()
    };
    for pose in &s.built_on {
        m.built_x.push(pose.translation.x);
        m.built_y.push(pose.translation.y);
        m.built_cos.push(pose.rotation.re);
        m.built_sin.push(pose.rotation.im);
    }
    for (i, j) in &s.pairs {
        m.pair_i.push(*i);
        m.pair_j.push(*j);
    }
    for [x, y, a] in &s.pose_sums {
        m.sum_x.push(*x);
        m.sum_y.push(*y);
        m.sum_angle.push(*a);
    }
    for r in &s.reference {
        m.reference_x.push(r.x);
        m.reference_y.push(r.y);
    }
    m
}

/// Checkpoint field 23 back as the loading's state.
fn loading_state_from_frame(m: &proto::MembraneLoadingState) -> Result<LoadingState, RestoreError> {
    let n = m.built_x.len();
    if [m.built_y.len(), m.built_cos.len(), m.built_sin.len()] != [n; 3]
        || m.pair_i.len() != m.pair_j.len()
        || [m.sum_x.len(), m.sum_y.len(), m.sum_angle.len()] != [m.sum_x.len(); 3]
        || m.reference_x.len() != m.reference_y.len()
    {
        return Err(RestoreError::MembraneArrays);
    }
    let built_on = (0..n)
        .map(|k| {
            let rotation = UnitComplex::new_unchecked(Complex::new(m.built_cos[k], m.built_sin[k]));
            Isometry::from_parts(Translation2::new(m.built_x[k], m.built_y[k]), rotation)
        })
        .collect();
    Ok(LoadingState {
        built_on,
        pairs: m
            .pair_i
            .iter()
            .copied()
            .zip(m.pair_j.iter().copied())
            .collect(),
        since_build: m.steps_since_build,
        pose_sums: (0..m.sum_x.len())
            .map(|k| [m.sum_x[k], m.sum_y[k], m.sum_angle[k]])
            .collect(),
        window: m.window,
        reference: points(&m.reference_x, &m.reference_y),
    })
}

/// The points of two coordinate columns (as long as the shorter).
fn points(xs: &[Real], ys: &[Real]) -> Vec<Point> {
    xs.iter().zip(ys).map(|(x, y)| Point::new(*x, *y)).collect()
}

/// Why a checkpoint cannot be restored: it is incomplete, or of another scene.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RestoreError {
    #[error("the checkpoint has no particle states")]
    NoParticles,
    #[error(transparent)]
    Integrator(#[from] UnknownIntegrator),
    #[error("the checkpoint's integrator state has {values} values, {expected} expected")]
    IntegratorState { values: usize, expected: usize },
    #[error("the checkpoint's angular state has {values} values, {expected} expected")]
    AngularState { values: usize, expected: usize },
    /// Of another packing, or taken with another integrator.
    #[error(transparent)]
    Snapshot(#[from] SnapshotMismatch),
    #[error("the checkpoint's membrane state has arrays of unequal lengths")]
    MembraneArrays,
    /// The membrane state does not fit, or its membrane cannot be rebuilt.
    #[error(transparent)]
    Membrane(#[from] LoadingError),
}

/// Puts `run` (made fresh from the same scene) in the state of checkpoint `cp`; returns the
/// index of the stage to run next.
pub fn restore_checkpoint(
    run: &mut Run<'_>,
    cp: &proto::Checkpoint,
) -> Result<usize, RestoreError> {
    let n = run.engine.particles.len();
    let p = cp.particles.as_ref().ok_or(RestoreError::NoParticles)?;
    let kind: IntegratorKind = cp.integrator.parse()?;
    let split =
        |xs: &[Real], ys: &[Real], parts: usize| -> Result<Vec<Vec<Vector>>, RestoreError> {
            if xs.len() != parts * n || ys.len() != parts * n {
                return Err(RestoreError::IntegratorState {
                    values: xs.len(),
                    expected: parts * n,
                });
            }
            Ok((0..parts)
                .map(|d| {
                    (0..n)
                        .map(|k| Vector::new(xs[d * n + k], ys[d * n + k]))
                        .collect()
                })
                .collect())
        };
    let chunks = |xs: &[Real], parts: usize| -> Result<Vec<Vec<Real>>, RestoreError> {
        if xs.len() != parts * n {
            return Err(RestoreError::AngularState {
                values: xs.len(),
                expected: parts * n,
            });
        }
        Ok((0..parts)
            .map(|d| xs[d * n..(d + 1) * n].to_vec())
            .collect())
    };
    let integrator = match kind {
        IntegratorKind::Gear5 => {
            let lin = split(&cp.lin_x, &cp.lin_y, 4)?;
            let ang = chunks(&cp.ang, 4)?;
            IntegratorState::Gear5 {
                lin: [
                    lin[0].clone(),
                    lin[1].clone(),
                    lin[2].clone(),
                    lin[3].clone(),
                ],
                ang: [
                    ang[0].clone(),
                    ang[1].clone(),
                    ang[2].clone(),
                    ang[3].clone(),
                ],
                lin_pred: vec![Vector::zeros(); n],
                ang_pred: vec![0.0; n],
            }
        }
        IntegratorKind::Verlet => IntegratorState::Verlet {
            lin: split(&cp.lin_x, &cp.lin_y, 1)?.remove(0),
            ang: chunks(&cp.ang, 1)?.remove(0),
            v0: vec![Vector::zeros(); n],
            w0: vec![0.0; n],
        },
    };
    let l = cp.ledger.clone().unwrap_or_default();
    let snapshot = EngineSnapshot {
        step: cp.step,
        time: cp.time,
        initialized: cp.initialized,
        position: points(&p.x, &p.y),
        angle: p.angle.clone(),
        velocity: p
            .vx
            .iter()
            .zip(&p.vy)
            .map(|(x, y)| Vector::new(*x, *y))
            .collect(),
        omega: p.omega.clone(),
        integrator,
        history: cp
            .contact_i
            .iter()
            .zip(&cp.contact_j)
            .zip(cp.contact_xi.iter().zip(&cp.contact_vt))
            .map(|((i, j), (xi, vt))| (*i, *j, ContactHistory { xi: *xi, vt: *vt }))
            .collect(),
        ledger: ledger_from_state(&l, cp.ledger_initial),
    };
    run.engine.check_snapshot(&snapshot)?;
    run.engine
        .restore(&snapshot)
        .expect("the snapshot fits the engine: checked above");
    run.loading.s1 = cp.sigma1;
    run.loading.s3 = cp.sigma3;
    match &cp.membrane_state {
        // The membrane the checkpointed run had, so the next stage meets the same loads.
        Some(m) => {
            let state = loading_state_from_frame(m)?;
            let polygons = run.engine.world_vertices();
            run.loading
                .restore(&state, &run.engine.particles, polygons)?;
        }
        // Written before the membrane state was kept, or under membrane_at_stage_start =
        // "rebuild": a rebuild on the restored configuration, as the checkpointed run did.
        None => run.loading.invalidate(),
    }
    Ok(cp.stage as usize)
}

/// How the scene's `[recording]` table asks for its file to be written.
pub fn writer_options(policy: &Policy) -> WriterOptions {
    WriterOptions {
        compression: policy.compression,
        chunk_size: u64::from(policy.chunk_kib) << 10,
        buffer_bytes: u64::from(policy.buffer_mib) << 20,
        drop_when_behind: policy
            .drop_when_behind
            .iter()
            .map(|t| format!("/{t}"))
            .collect(),
        direct_io: policy.direct_io,
        ..WriterOptions::default()
    }
}

/// Writes a run into an MCAP recording according to the scene's per-topic policy.
pub struct RecordingObserver {
    recorder: Option<Recorder>,
    policy: Policy,
    error: Option<RecordError>,
}

impl RecordingObserver {
    /// Creates the recording file (header, metadata, scene attachment) before the run starts.
    pub fn create(
        path: &Path,
        scene: &Scene,
        extra: BTreeMap<String, String>,
    ) -> Result<Self, RecordError> {
        let info = RecordingInfo {
            scene_name: Path::new(&scene.origin)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene.toml".into()),
            scene_toml: scene.source.clone(),
            resolved_config: scene.resolved_toml(),
            seed: scene.sample.seed,
            extra,
        };
        let recorder = Recorder::create(path, &info, writer_options(&scene.recording))?;
        Ok(RecordingObserver {
            recorder: Some(recorder),
            policy: scene.recording.clone(),
            error: None,
        })
    }

    /// Logs one frame on `topic` at simulated time `time` (protocols use it for their own
    /// topics, e.g. `/probe`); a write error is kept and reported by [`Self::error`].
    pub fn log(&mut self, topic: &'static str, time: Real, frame: Frame) {
        if self.error.is_some() {
            return;
        }
        if let Some(r) = self.recorder.as_mut()
            && let Err(e) = r.log(topic, time, frame)
        {
            self.error = Some(e);
        }
    }

    /// The first write error, if one happened (the run goes on; the caller decides).
    pub fn error(&self) -> Option<&RecordError> {
        self.error.as_ref()
    }

    /// Logs the static sample and the run-start event.
    pub fn start(&mut self, run: &Run<'_>) {
        let t = run.engine.time();
        self.log(topic::SAMPLE, t, Frame::Sample(sample_frame(run)));
        // The file name only: the same scene run from another directory records the same.
        let name = Path::new(&run.scene.origin).file_name().map_or_else(
            || run.scene.origin.clone(),
            |f| f.to_string_lossy().into_owned(),
        );
        let msg = format!("scene {name}");
        self.log(
            topic::EVENTS,
            t,
            Frame::Event(event(run, proto::EventKind::RunStart, 0, msg)),
        );
    }

    /// Logs an error event (the run stopped on numerical trouble).
    pub fn error_event(&mut self, run: &Run<'_>, stage: usize, message: String) {
        let t = run.engine.time();
        self.log(
            topic::EVENTS,
            t,
            Frame::Event(event(run, proto::EventKind::Error, stage, message)),
        );
    }

    /// Logs the run-end event and closes the file cleanly.
    pub fn finish(mut self, run: &Run<'_>, message: String) -> Result<RecordingStats, RecordError> {
        let t = run.engine.time();
        let stage = run.scene.stages.len().saturating_sub(1);
        self.log(
            topic::EVENTS,
            t,
            Frame::Event(event(run, proto::EventKind::RunEnd, stage, message)),
        );
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.recorder.take().expect("finished once").finish()
    }

    fn frames_at(&mut self, run: &Run<'_>, particles: bool, contacts: bool, membrane: bool) {
        let t = run.engine.time();
        if particles {
            self.log(topic::PARTICLES, t, Frame::Particles(particles_frame(run)));
        }
        if contacts {
            self.log(topic::CONTACTS, t, Frame::Contacts(contacts_frame(run)));
        }
        if membrane && let Some(m) = membrane_frame(run) {
            self.log(topic::MEMBRANE, t, Frame::Membrane(m));
        }
    }
}

impl Observer for RecordingObserver {
    fn halt(&self) -> Option<String> {
        self.error
            .as_ref()
            .map(|e| format!("the recording cannot be written: {e}"))
    }

    fn stage_start(&mut self, run: &Run<'_>, stage: usize) {
        let msg = format!(
            "target σ1/k_n = {:.6e}, σ3/k_n = {:.6e}",
            run.cursor().map_or(0.0, |c| c.target.0),
            run.cursor().map_or(0.0, |c| c.target.1)
        );
        let t = run.engine.time();
        self.log(
            topic::EVENTS,
            t,
            Frame::Event(event(run, proto::EventKind::StageStart, stage, msg)),
        );
    }

    fn step(&mut self, run: &Run<'_>) {
        let n = run.engine.step_count();
        let (pp, pc, pm, ps) = (
            self.policy.particles.at_step(n),
            self.policy.contacts.at_step(n),
            self.policy.membrane.at_step(n),
            self.policy.state.at_step(n),
        );
        if pp || pc || pm {
            self.frames_at(run, pp, pc, pm);
        }
        if ps {
            let m = run.measure();
            self.log(
                topic::STATE,
                m.time,
                Frame::State(state_frame(run, &m, false)),
            );
        }
    }

    fn stage_end(&mut self, run: &Run<'_>, r: &StageReport) {
        let (pp, pc, pm, ps, pk) = (
            self.policy.particles.at_stage_end(),
            self.policy.contacts.at_stage_end(),
            self.policy.membrane.at_stage_end(),
            self.policy.state.at_stage_end(),
            self.policy.checkpoint.at_stage_end(),
        );
        self.frames_at(run, pp, pc, pm);
        let relaxed = r.outcome == StageOutcome::Relaxed;
        if ps {
            self.log(
                topic::STATE,
                r.end.time,
                Frame::State(state_frame_at_end(run, r, relaxed)),
            );
        }
        let (kind, msg) = match &r.outcome {
            StageOutcome::Relaxed => (proto::EventKind::Relaxed, "relaxed".to_string()),
            StageOutcome::NotRelaxed => (
                proto::EventKind::NotRelaxed,
                "no equilibrium within the time limit".to_string(),
            ),
            StageOutcome::Failed { reason } => (proto::EventKind::Failed, reason.clone()),
        };
        let mut ev = event(run, kind, r.index, msg);
        // A stage that did not relax says how (a relaxed one has nothing to diagnose; its
        // event stays as it was, and so do the golden recordings).
        if !relaxed {
            ev.diagnostic = Some(r.diagnostic.clone());
        }
        self.log(topic::EVENTS, r.end.time, Frame::Event(ev));
        if pk && relaxed {
            let cp = checkpoint_frame(run, r.index + 1);
            self.log(
                topic::CHECKPOINT,
                r.end.time,
                Frame::Checkpoint(Box::new(cp)),
            );
            let msg = format!("checkpoint before stage {}", r.index + 1);
            self.log(
                topic::EVENTS,
                r.end.time,
                Frame::Event(event(run, proto::EventKind::Checkpoint, r.index, msg)),
            );
        }
        if self.error.is_none()
            && let Some(rec) = self.recorder.as_mut()
            && let Err(e) = rec.end_chunk()
        {
            self.error = Some(e);
        }
    }
}

/// The end state of a stage, labelled with that stage (the cursor is gone by then).
pub fn state_frame_at_end(run: &Run<'_>, r: &StageReport, relaxed: bool) -> proto::SampleState {
    let mut s = state_frame(run, &r.end, relaxed);
    s.stage = r.index as u32;
    s.stage_name = r.name.clone();
    s
}
