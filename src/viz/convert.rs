//! From recorded messages to drawable items ([`super::item`]): world-frame polygons, force
//! chains, contacts, membrane and loads, plot values, event lines. Pure data, no Rerun: the sink
//! ([`super::Sink`]) decides how to show them.

use crate::analysis::fabric::{damage, tiling_coordination};
use crate::geometry::{Polygons, area_centroid};
use crate::math::Point;
use crate::record::proto::{self, EventKind, SegmentKind};
use crate::record::{Frame, log_time};

use super::colour::{self, Rgba};
use super::item::{Arrows, Item, Level, Plot, Points, Radii, Stamp, Strips, palette};

/// What a particle's outline colour shows (`polypack view --color`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorBy {
    /// A hue of its own per particle (follow grains through the run).
    #[default]
    Id,
    /// Translational speed |v|, on a log scale over three decades below the frame's fastest.
    Speed,
    /// Particle pressure p = −(1/2A) Σ_c f^c·ℓ^c from the latest contacts, over twice the
    /// applied mean stress (σ1 + σ3)/2: the middle of the scale is the applied mean stress.
    Pressure,
    /// Number of contacts in the latest contacts frame; grey for a rattler.
    Coordination,
}

impl ColorBy {
    pub const ALL: [ColorBy; 4] = [
        ColorBy::Id,
        ColorBy::Speed,
        ColorBy::Pressure,
        ColorBy::Coordination,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ColorBy::Id => "id",
            ColorBy::Speed => "speed",
            ColorBy::Pressure => "pressure",
            ColorBy::Coordination => "coordination",
        }
    }

    pub fn parse(name: &str) -> Option<ColorBy> {
        ColorBy::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Mean force-chain radius in lattice cells; a chain's radius is this times f_n / ⟨f_n⟩ of its
/// frame, up to [`CHAIN_MAX_RADIUS`].
pub const CHAIN_MEAN_RADIUS: f64 = 0.02;
pub const CHAIN_MAX_RADIUS: f64 = 0.1;

/// An A segment's load arrow is this fraction of the segment's length at the reference stress
/// (the largest target stress of the scene); B loads are split over two arrows of half the size.
pub const LOAD_ARROW_FRACTION: f64 = 0.5;

/// The state of a conversion: shapes, the latest particle state and contacts, and the frame
/// being assembled.
pub struct Converter {
    color_by: ColorBy,
    /// Body-frame vertices of every particle.
    shapes: Polygons<[f64; 2]>,
    area: Vec<f64>,
    k_n_mpa: f64,
    /// Stress (over k_n) at which a load arrow is [`LOAD_ARROW_FRACTION`] of its segment.
    load_reference: Option<f64>,
    /// Latest particle state (initially the sample's).
    x: Vec<f64>,
    y: Vec<f64>,
    angle: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    /// From the latest contacts frame: contacts and pressure per particle.
    contact_count: Option<Vec<u32>>,
    pressure: Option<Vec<f64>>,
    /// Latest applied mean stress (σ1 + σ3)/2 over k_n.
    applied_mean: f64,
    /// N0 of the damage: the tiling's coordination (as `polypack analyze`); `None` when the
    /// polygons share no edge.
    n0: Option<f64>,
    /// Polygons wait for the other messages of their time point, so that they are coloured by
    /// the contacts of the same step.
    pending: Option<Stamp>,
}

/// Why a message cannot be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConvertError {
    #[error("the /sample message is malformed: {0}")]
    BadSample(String),
    #[error(
        "a {what} message at step {step} holds {found} particles' entries but the sample has {expected}"
    )]
    WrongCount {
        what: &'static str,
        step: u64,
        found: usize,
        expected: usize,
    },
    #[error("a /contacts message at step {step} names particle {particle}, past the sample's {n}")]
    BadParticle { step: u64, particle: u32, n: usize },
}

impl Converter {
    /// A conversion of the recording whose static sample is `sample`. `load_reference` is the
    /// stress (over k_n) that scales the load arrows; `None` takes it from the first loaded
    /// membrane frame.
    pub fn new(
        sample: &proto::Sample,
        color_by: ColorBy,
        load_reference: Option<f64>,
    ) -> Result<Converter, ConvertError> {
        let n = sample.x.len();
        let offsets: Vec<usize> = sample.vertex_offset.iter().map(|&o| o as usize).collect();
        let vertices = sample.vertex_x.len();
        if sample.vertex_y.len() != vertices {
            return Err(ConvertError::BadSample(format!(
                "{} vertex x but {} vertex y",
                vertices,
                sample.vertex_y.len()
            )));
        }
        if offsets.len() != n + 1
            || offsets.first() != Some(&0)
            || offsets.last() != Some(&vertices)
            || offsets.windows(2).any(|w| w[0] > w[1])
        {
            return Err(ConvertError::BadSample(format!(
                "vertex_offset has {} entries for {n} particles and {vertices} vertices; it must \
                 rise from 0 to {vertices} in {} entries",
                offsets.len(),
                n + 1
            )));
        }
        if sample.y.len() != n || sample.angle.len() != n {
            return Err(ConvertError::BadSample(format!(
                "{n} x, {} y and {} angles",
                sample.y.len(),
                sample.angle.len()
            )));
        }
        let body: Vec<[f64; 2]> = sample
            .vertex_x
            .iter()
            .zip(&sample.vertex_y)
            .map(|(&x, &y)| [x, y])
            .collect();
        let area = offsets
            .windows(2)
            .map(|w| {
                let corners: Vec<Point> = body[w[0]..w[1]]
                    .iter()
                    .map(|&[x, y]| Point::new(x, y))
                    .collect();
                area_centroid(&corners, Point::origin()).0
            })
            .collect();
        Ok(Converter {
            color_by,
            shapes: Polygons::new(body, offsets)
                .map_err(|e| ConvertError::BadSample(e.to_string()))?,
            area,
            k_n_mpa: if sample.k_n_mpa > 0.0 {
                sample.k_n_mpa
            } else {
                1.0
            },
            load_reference: load_reference.filter(|s| *s > 0.0 && s.is_finite()),
            x: sample.x.clone(),
            y: sample.y.clone(),
            angle: sample.angle.clone(),
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            contact_count: None,
            pressure: None,
            applied_mean: 0.0,
            n0: Some(tiling_coordination(sample)).filter(|n0| *n0 > 0.0),
            pending: None,
        })
    }

    pub fn particle_count(&self) -> usize {
        self.x.len()
    }

    /// The polygons as in the static sample (for a recording without /particles).
    pub fn initial_polygons(&mut self, emit: &mut impl FnMut(Stamp, Item)) {
        emit(
            Stamp {
                step: 0,
                log_time: 0,
            },
            Item::Polygons(self.polygons()),
        );
    }

    /// Takes the next message (in time order) and emits what it draws. Polygons are emitted
    /// once every message of their time point has been seen, or at [`Converter::finish`].
    pub fn push(
        &mut self,
        log_time: u64,
        frame: &Frame,
        emit: &mut impl FnMut(Stamp, Item),
    ) -> Result<(), ConvertError> {
        if let Some(p) = self.pending
            && log_time > p.log_time
        {
            self.flush(emit);
        }
        match frame {
            Frame::Particles(m) => self.particles(log_time, m)?,
            Frame::Contacts(m) => self.contacts(log_time, m, emit)?,
            Frame::Membrane(m) => self.membrane(log_time, m, emit),
            Frame::State(m) => self.state(log_time, m, emit),
            Frame::Event(m) => emit(
                Stamp {
                    step: m.step,
                    log_time,
                },
                event_item(m),
            ),
            // The sample is read once at the start; checkpoints and any other topic draw
            // nothing.
            _ => {}
        }
        Ok(())
    }

    /// Emits what is still waiting.
    pub fn finish(&mut self, emit: &mut impl FnMut(Stamp, Item)) {
        self.flush(emit);
    }

    fn flush(&mut self, emit: &mut impl FnMut(Stamp, Item)) {
        if let Some(stamp) = self.pending.take() {
            emit(stamp, Item::Polygons(self.polygons()));
        }
    }

    fn particles(&mut self, log_time: u64, m: &proto::Particles) -> Result<(), ConvertError> {
        let n = self.particle_count();
        for (len, _) in [
            (m.x.len(), "x"),
            (m.y.len(), "y"),
            (m.angle.len(), "angle"),
            (m.vx.len(), "vx"),
            (m.vy.len(), "vy"),
        ] {
            if len != n {
                return Err(ConvertError::WrongCount {
                    what: "/particles",
                    step: m.step,
                    found: len,
                    expected: n,
                });
            }
        }
        self.x.clone_from(&m.x);
        self.y.clone_from(&m.y);
        self.angle.clone_from(&m.angle);
        self.vx.clone_from(&m.vx);
        self.vy.clone_from(&m.vy);
        self.pending = Some(Stamp {
            step: m.step,
            log_time,
        });
        Ok(())
    }

    fn contacts(
        &mut self,
        log_time: u64,
        m: &proto::Contacts,
        emit: &mut impl FnMut(Stamp, Item),
    ) -> Result<(), ConvertError> {
        let n = self.particle_count();
        let count = m.i.len();
        let fields = [
            m.j.len(),
            m.px.len(),
            m.py.len(),
            m.nx.len(),
            m.ny.len(),
            m.r#fn.len(),
            m.ft.len(),
            m.sliding.len(),
        ];
        if let Some(&bad) = fields.iter().find(|&&len| len != count) {
            return Err(ConvertError::WrongCount {
                what: "/contacts",
                step: m.step,
                found: bad,
                expected: count,
            });
        }
        if let Some(&particle) = m.i.iter().chain(&m.j).find(|&&k| k as usize >= n) {
            return Err(ConvertError::BadParticle {
                step: m.step,
                particle,
                n,
            });
        }
        let stamp = Stamp {
            step: m.step,
            log_time,
        };

        let mut counts = vec![0u32; n];
        let mut pressure = vec![0.0; n];
        let mut chains = Vec::with_capacity(count);
        let mut chain_colors = Vec::with_capacity(count);
        let mut points = Vec::with_capacity(count);
        let mut sliding = Vec::new();
        let mean_fn = {
            let (sum, k) = m
                .r#fn
                .iter()
                .filter(|f| **f > 0.0)
                .fold((0.0, 0usize), |(s, k), f| (s + f, k + 1));
            if k > 0 { sum / k as f64 } else { 0.0 }
        };
        let mut radii = Vec::with_capacity(count);
        for c in 0..count {
            let (i, j) = (m.i[c] as usize, m.j[c] as usize);
            counts[i] += 1;
            counts[j] += 1;
            // Force on j, f = f_n n̂ + f_t t̂ with t̂ = n̂ rotated counter-clockwise; i gets −f.
            let (nx, ny) = (m.nx[c], m.ny[c]);
            let f = [m.r#fn[c] * nx - m.ft[c] * ny, m.r#fn[c] * ny + m.ft[c] * nx];
            let (px, py) = (m.px[c], m.py[c]);
            // p_k = −(1/2A_k) Σ f_on_k · ℓ_k, ℓ_k from k's centroid to the contact point.
            pressure[j] -= f[0] * (px - self.x[j]) + f[1] * (py - self.y[j]);
            pressure[i] += f[0] * (px - self.x[i]) + f[1] * (py - self.y[i]);

            chains.push(vec![
                [self.x[i] as f32, self.y[i] as f32],
                [self.x[j] as f32, self.y[j] as f32],
            ]);
            let r = if mean_fn > 0.0 {
                (CHAIN_MEAN_RADIUS * m.r#fn[c].max(0.0) / mean_fn).min(CHAIN_MAX_RADIUS)
            } else {
                0.0
            };
            radii.push(r as f32);
            chain_colors.push(if m.sliding[c] {
                palette::FORCE_CHAIN_SLIDING
            } else {
                palette::FORCE_CHAIN
            });
            points.push([px as f32, py as f32]);
            if m.sliding[c] {
                sliding.push([px as f32, py as f32]);
            }
        }
        for (p, a) in pressure.iter_mut().zip(&self.area) {
            *p = if *a > 0.0 { *p / (2.0 * a) } else { 0.0 };
        }
        self.contact_count = Some(counts);
        self.pressure = Some(pressure);

        emit(
            stamp,
            Item::ForceChains(Strips {
                strips: chains,
                colors: chain_colors,
                radii: Radii::Each(radii),
            }),
        );
        emit(
            stamp,
            Item::ContactPoints(Points {
                positions: points,
                color: palette::CONTACT_POINT,
                radius: 1.5,
            }),
        );
        emit(
            stamp,
            Item::SlidingContacts(Points {
                positions: sliding,
                color: palette::SLIDING,
                radius: 4.0,
            }),
        );
        Ok(())
    }

    fn membrane(&mut self, log_time: u64, m: &proto::Membrane, emit: &mut impl FnMut(Stamp, Item)) {
        let stamp = Stamp {
            step: m.step,
            log_time,
        };
        let n = m.x.len().min(m.y.len());
        let point = |k: usize| [m.x[k % n], m.y[k % n]];
        if self.load_reference.is_none() {
            // No scene to say the largest stress: the first loaded frame's largest traction.
            let traction = (0..n.min(m.fx.len()).min(m.fy.len()))
                .map(|k| {
                    let (a, b) = (point(k), point(k + 1));
                    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                    if len > 0.0 {
                        m.fx[k].hypot(m.fy[k]) / len
                    } else {
                        0.0
                    }
                })
                .fold(0.0, f64::max);
            if traction > 0.0 && traction.is_finite() {
                self.load_reference = Some(traction);
            }
        }
        let scale = self.load_reference.map_or(0.0, |s| LOAD_ARROW_FRACTION / s);
        let mut a = Vec::new();
        let mut b = Vec::new();
        let mut arrows = Arrows {
            origins: Vec::new(),
            vectors: Vec::new(),
            colors: Vec::new(),
        };
        let f32s = |p: [f64; 2]| [p[0] as f32, p[1] as f32];
        for k in 0..n {
            let (p, q) = (point(k), point(k + 1));
            let kind = m.kind.get(k).copied().unwrap_or_default();
            let f = [
                m.fx.get(k).copied().unwrap_or(0.0) * scale,
                m.fy.get(k).copied().unwrap_or(0.0) * scale,
            ];
            if kind == SegmentKind::B as i32 {
                b.push(vec![f32s(p), f32s(q)]);
                let half = [f[0] / 2.0, f[1] / 2.0];
                for end in [p, q] {
                    arrows.origins.push(f32s(end));
                    arrows.vectors.push(f32s(half));
                    arrows.colors.push(palette::LOAD_B);
                }
            } else {
                a.push(vec![f32s(p), f32s(q)]);
                arrows
                    .origins
                    .push(f32s([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]));
                arrows.vectors.push(f32s(f));
                arrows.colors.push(palette::LOAD_A);
            }
        }
        let strips = |strips, color| Strips {
            strips,
            colors: vec![color],
            radii: Radii::UiPoints(2.0),
        };
        emit(stamp, Item::MembraneA(strips(a, palette::MEMBRANE_A)));
        emit(stamp, Item::MembraneB(strips(b, palette::MEMBRANE_B)));
        emit(stamp, Item::MembraneLoads(arrows));
    }

    fn state(&mut self, log_time: u64, s: &proto::SampleState, emit: &mut impl FnMut(Stamp, Item)) {
        let stamp = Stamp {
            step: s.step,
            log_time,
        };
        let k = self.k_n_mpa;
        self.applied_mean = (s.sigma1 + s.sigma3) / 2.0;
        emit(
            stamp,
            Item::Series(
                Plot::Stress,
                vec![s.sigma1 * k, s.sigma3 * k, s.love_yy * k, s.love_xx * k],
            ),
        );
        emit(
            stamp,
            Item::Series(Plot::Strain, vec![s.gyy, s.gxx, s.gyy + s.gxx]),
        );
        emit(
            stamp,
            Item::Series(
                Plot::Energy,
                vec![
                    s.kinetic_translation + s.kinetic_rotation,
                    s.elastic_normal + s.elastic_tangential,
                    s.dissipated_viscous,
                    s.dissipated_sliding,
                    s.external_work,
                ],
            ),
        );
        emit(
            stamp,
            Item::Series(Plot::Coordination, vec![s.coordination]),
        );
        if let Some(n0) = self.n0 {
            emit(
                stamp,
                Item::Series(Plot::Damage, vec![damage(n0, s.coordination)]),
            );
        }
    }

    /// Every particle's outline in the world frame, closed, coloured by the chosen field.
    fn polygons(&self) -> Strips {
        let n = self.particle_count();
        let mut strips = Vec::with_capacity(n);
        for k in 0..n {
            let (s, c) = self.angle[k].sin_cos();
            let (x, y) = (self.x[k], self.y[k]);
            let vertices = self.shapes.view().get(k);
            let mut strip: Vec<[f32; 2]> = vertices
                .iter()
                .map(|&[bx, by]| [(x + c * bx - s * by) as f32, (y + s * bx + c * by) as f32])
                .collect();
            if let Some(&first) = strip.first() {
                strip.push(first);
            }
            strips.push(strip);
        }
        Strips {
            strips,
            colors: self.particle_colors(),
            radii: Radii::UiPoints(1.25),
        }
    }

    fn particle_colors(&self) -> Vec<Rgba> {
        let n = self.particle_count();
        match self.color_by {
            ColorBy::Id => (0..n).map(colour::categorical).collect(),
            ColorBy::Speed => {
                let speed: Vec<f64> = (0..n).map(|k| self.vx[k].hypot(self.vy[k])).collect();
                let top = speed.iter().copied().fold(0.0, f64::max);
                speed
                    .iter()
                    .map(|&v| {
                        if top > 0.0 && v > 0.0 {
                            colour::viridis(1.0 + (v / top).log10() / 3.0)
                        } else {
                            colour::viridis(0.0)
                        }
                    })
                    .collect()
            }
            ColorBy::Pressure => match &self.pressure {
                None => vec![palette::UNKNOWN; n],
                Some(p) => {
                    let reference = if self.applied_mean > 0.0 {
                        2.0 * self.applied_mean
                    } else {
                        p.iter().copied().fold(0.0, f64::max)
                    };
                    p.iter()
                        .map(|&pk| {
                            if reference > 0.0 {
                                colour::viridis(pk / reference)
                            } else {
                                colour::viridis(0.0)
                            }
                        })
                        .collect()
                }
            },
            ColorBy::Coordination => match &self.contact_count {
                None => vec![palette::UNKNOWN; n],
                Some(c) => c.iter().map(|&k| colour::coordination(k)).collect(),
            },
        }
    }
}

fn event_item(e: &proto::Event) -> Item {
    let kind = EventKind::try_from(e.kind).unwrap_or(EventKind::Unspecified);
    let level = match kind {
        EventKind::Failed | EventKind::Error => Level::Error,
        EventKind::NotRelaxed => Level::Warn,
        _ => Level::Info,
    };
    let name = kind
        .as_str_name()
        .trim_start_matches("EVENT_KIND_")
        .to_ascii_lowercase()
        .replace('_', " ");
    let mut text = format!("{name} — stage {}", e.stage);
    if !e.stage_name.is_empty() {
        text.push(' ');
        text.push_str(&e.stage_name);
    }
    if !e.message.is_empty() {
        text.push_str(": ");
        text.push_str(&e.message);
    }
    text.push_str(&format!(" (step {})", e.step));
    Item::Event { text, level }
}

/// `log_time` of `t` in t0, for time-range bounds: negative or NaN is the start, past the
/// representable range is the end.
pub fn bound(t: f64) -> u64 {
    if t.is_nan() || t <= 0.0 {
        0
    } else {
        log_time(t).unwrap_or(u64::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::super::item::entity;
    use super::*;

    /// Two unit squares side by side (centroids at (0.5, 0.5) and (1.5, 0.5)).
    fn two_squares() -> proto::Sample {
        let square = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]];
        proto::Sample {
            nx: 2,
            ny: 1,
            vertex_offset: vec![0, 4, 8],
            vertex_x: square.iter().chain(&square).map(|v| v[0]).collect(),
            vertex_y: square.iter().chain(&square).map(|v| v[1]).collect(),
            mass: vec![1.0, 1.0],
            inertia: vec![1.0 / 6.0; 2],
            x: vec![0.5, 1.5],
            y: vec![0.5, 0.5],
            angle: vec![0.0, 0.0],
            k_n_mpa: 160.0,
            lambda: 8e-4,
            ..Default::default()
        }
    }

    fn collect(conv: &mut Converter, frames: &[(u64, Frame)]) -> Vec<(Stamp, Item)> {
        let mut out = Vec::new();
        for (t, f) in frames {
            conv.push(*t, f, &mut |s, i| out.push((s, i))).unwrap();
        }
        conv.finish(&mut |s, i| out.push((s, i)));
        out
    }

    fn particles(step: u64, angle: f64) -> Frame {
        Frame::Particles(proto::Particles {
            step,
            time: step as f64 * 1e-3,
            x: vec![0.5, 1.5],
            y: vec![0.5, 0.5],
            angle: vec![angle, 0.0],
            vx: vec![0.0, 1e-3],
            vy: vec![0.0, 0.0],
            omega: vec![0.0, 0.0],
        })
    }

    /// One contact between the squares, pushing them apart with f_n = 0.01, sliding.
    fn contacts(step: u64) -> Frame {
        Frame::Contacts(proto::Contacts {
            step,
            time: step as f64 * 1e-3,
            i: vec![0],
            j: vec![1],
            px: vec![1.0],
            py: vec![0.5],
            nx: vec![1.0],
            ny: vec![0.0],
            area: vec![1e-4],
            delta: vec![1e-3],
            xi: vec![0.0],
            r#fn: vec![0.01],
            ft: vec![0.0],
            c1x: vec![1.0],
            c1y: vec![0.0],
            c2x: vec![1.0],
            c2y: vec![1.0],
            sliding: vec![true],
        })
    }

    #[test]
    fn polygons_are_closed_loops_in_the_world_frame() {
        let mut conv = Converter::new(&two_squares(), ColorBy::Id, None).unwrap();
        let quarter = std::f64::consts::FRAC_PI_2;
        let out = collect(&mut conv, &[(1000, particles(1, quarter))]);
        assert_eq!(out.len(), 1);
        let (stamp, Item::Polygons(p)) = &out[0] else {
            panic!("{out:?}")
        };
        assert_eq!(
            *stamp,
            Stamp {
                step: 1,
                log_time: 1000
            }
        );
        assert_eq!(p.strips.len(), 2);
        for s in &p.strips {
            assert_eq!(s.len(), 5);
            assert_eq!(s[0], s[4]);
        }
        // Rotated a quarter turn counter-clockwise: the corner (−½, −½) goes to (½, −½).
        let corner = p.strips[0][0];
        assert!(
            (corner[0] - 1.0).abs() < 1e-6 && corner[1].abs() < 1e-6,
            "{corner:?}"
        );
        assert_eq!(p.strips[1][0], [1.0, 0.0]);
        assert_eq!(
            p.colors,
            vec![colour::categorical(0), colour::categorical(1)]
        );
    }

    #[test]
    fn polygons_wait_for_the_contacts_of_their_step() {
        let mut conv = Converter::new(&two_squares(), ColorBy::Coordination, None).unwrap();
        let out = collect(&mut conv, &[(1000, particles(1, 0.0)), (1000, contacts(1))]);
        let kinds: Vec<&str> = out.iter().map(|(_, i)| i.entity()).collect();
        assert_eq!(
            kinds,
            [
                entity::FORCE_CHAINS,
                entity::CONTACT_POINTS,
                entity::SLIDING,
                entity::POLYGONS
            ]
        );
        let Item::Polygons(p) = &out[3].1 else {
            panic!()
        };
        assert_eq!(p.colors, vec![colour::coordination(1); 2]);
    }

    #[test]
    fn force_chains_join_centroids_and_pressure_is_positive_in_compression() {
        let mut conv = Converter::new(&two_squares(), ColorBy::Pressure, None).unwrap();
        let state = Frame::State(proto::SampleState {
            step: 1,
            sigma1: 0.005,
            sigma3: 0.005,
            ..Default::default()
        });
        let out = collect(
            &mut conv,
            &[
                (1000, particles(1, 0.0)),
                (1000, contacts(1)),
                (1000, state),
            ],
        );
        let Item::ForceChains(fc) = &out[0].1 else {
            panic!()
        };
        assert_eq!(fc.strips, vec![vec![[0.5, 0.5], [1.5, 0.5]]]);
        assert_eq!(fc.radii, Radii::Each(vec![CHAIN_MEAN_RADIUS as f32]));
        assert_eq!(fc.colors, vec![palette::FORCE_CHAIN_SLIDING]);
        let Item::SlidingContacts(s) = &out[2].1 else {
            panic!()
        };
        assert_eq!(s.positions, vec![[1.0, 0.5]]);
        // Each square: f·ℓ = 0.01 · 0.5, area 1: p = 0.0025, half the applied 0.005.
        let p = conv.pressure.as_ref().unwrap();
        assert!(
            (p[0] - 0.0025).abs() < 1e-15 && (p[1] - 0.0025).abs() < 1e-15,
            "{p:?}"
        );
        let polygons = out
            .iter()
            .find_map(|(_, i)| match i {
                Item::Polygons(p) => Some(p),
                _ => None,
            })
            .unwrap();
        assert_eq!(polygons.colors, vec![colour::viridis(0.25); 2]);
    }

    #[test]
    fn membrane_segments_split_by_kind_with_loads_where_they_act() {
        let mut conv = Converter::new(&two_squares(), ColorBy::Id, Some(0.01)).unwrap();
        // A square membrane of side 2: bottom edge A, the others B; loads −Σ·N_out at σ = 0.01.
        let (x, y) = (vec![0.0, 2.0, 2.0, 0.0], vec![0.0, 0.0, 2.0, 2.0]);
        let membrane = Frame::Membrane(proto::Membrane {
            step: 3,
            x,
            y,
            kind: vec![1, 2, 2, 2],
            fx: vec![0.0, -0.02, 0.0, 0.02],
            fy: vec![0.02, 0.0, -0.02, 0.0],
            ..Default::default()
        });
        let out = collect(&mut conv, &[(3000, membrane)]);
        let Item::MembraneA(a) = &out[0].1 else {
            panic!()
        };
        let Item::MembraneB(b) = &out[1].1 else {
            panic!()
        };
        let Item::MembraneLoads(l) = &out[2].1 else {
            panic!()
        };
        assert_eq!(a.strips, vec![vec![[0.0, 0.0], [2.0, 0.0]]]);
        assert_eq!(b.strips.len(), 3);
        assert_eq!(l.origins.len(), 1 + 2 * 3);
        // The A load sits at the bottom midpoint, pointing up, half the segment long.
        assert_eq!(l.origins[0], [1.0, 0.0]);
        assert_eq!(l.vectors[0], [0.0, 1.0]);
        // The right edge's load is split over its two ends.
        assert_eq!(l.origins[1..3], [[2.0, 0.0], [2.0, 2.0]]);
        assert_eq!(l.vectors[1], [-0.5, 0.0]);
    }

    #[test]
    fn damage_is_measured_from_the_tiling() {
        // The two squares share one edge: N0 = 2 · 1 / 2 = 1.
        let mut conv = Converter::new(&two_squares(), ColorBy::Id, None).unwrap();
        let state = |step, n| {
            Frame::State(proto::SampleState {
                step,
                coordination: n,
                ..Default::default()
            })
        };
        let out = collect(&mut conv, &[(1, state(1, 1.0)), (2, state(2, 0.75))]);
        let damage: Vec<(u64, f64)> = out
            .iter()
            .filter_map(|(s, i)| match i {
                Item::Series(Plot::Damage, v) => Some((s.step, v[0])),
                _ => None,
            })
            .collect();
        assert_eq!(damage, vec![(1, 0.0), (2, 0.25)]);
    }

    #[test]
    fn malformed_messages_are_refused() {
        let mut bad = two_squares();
        bad.vertex_offset = vec![0, 4];
        assert!(matches!(
            Converter::new(&bad, ColorBy::Id, None),
            Err(ConvertError::BadSample(_))
        ));
        let mut conv = Converter::new(&two_squares(), ColorBy::Id, None).unwrap();
        let Frame::Contacts(mut c) = contacts(1) else {
            unreachable!()
        };
        c.j = vec![7];
        let err = conv
            .push(1, &Frame::Contacts(c), &mut |_, _| {})
            .unwrap_err();
        assert_eq!(
            err,
            ConvertError::BadParticle {
                step: 1,
                particle: 7,
                n: 2
            }
        );
    }

    #[test]
    fn colour_fields_parse_by_name() {
        for c in ColorBy::ALL {
            assert_eq!(ColorBy::parse(c.name()), Some(c));
        }
        assert_eq!(ColorBy::parse("velocity"), None);
    }
}
