//! Recorded messages as columns: one [`Table`] per topic, one column per protobuf field, one row
//! per message (structure of arrays). Each message's packed repeated fields are appended to one
//! flat column with CSR offsets, so a topic is copied once into `Vec`s, which numpy then adopts
//! without another copy ([`crate::arrays`]).
//!
//! Field lists are written out per message type ([`columns!`]); `python/tests` checks them
//! against the schema in the file, so a field added to `recording.proto` and not here fails.

use polypack::record::{Frame, FrameKind, proto};

/// The values of one column.
#[derive(Debug)]
pub enum Values {
    F64(Vec<f64>),
    U64(Vec<u64>),
    U32(Vec<u32>),
    /// Enums (prost keeps them as i32).
    I32(Vec<i32>),
    Bool(Vec<bool>),
    Str(Vec<String>),
}

/// A value type a column can hold.
pub trait Elem: Clone {
    fn empty() -> Values;
    fn values(v: &mut Values) -> &mut Vec<Self>;
}

macro_rules! elem {
    ($($t:ty => $variant:ident),*) => {$(
        impl Elem for $t {
            fn empty() -> Values {
                Values::$variant(Vec::new())
            }
            fn values(v: &mut Values) -> &mut Vec<Self> {
                match v {
                    Values::$variant(v) => v,
                    _ => unreachable!("a message pushes its fields in one fixed order"),
                }
            }
        }
    )*};
}
elem!(f64 => F64, u64 => U64, u32 => U32, i32 => I32, bool => Bool, String => Str);

/// One column: its dotted name (`state.sigma1` for a field of a nested message), its values and,
/// for a repeated field, the offsets of each row's values (`rows + 1` entries).
#[derive(Debug)]
pub struct Column {
    pub name: String,
    pub values: Values,
    pub offsets: Option<Vec<u64>>,
}

/// The messages of one topic as columns.
#[derive(Debug, Default)]
pub struct Table {
    pub log_time: Vec<u64>,
    pub columns: Vec<Column>,
    /// The column the next field of the current row goes to.
    next: usize,
    /// Name prefix of the nested message being pushed.
    prefix: String,
}

impl Table {
    /// Appends one message as a row.
    pub fn push<M: Columns>(&mut self, log_time: u64, message: &M) {
        self.log_time.push(log_time);
        self.next = 0;
        message.push(self);
    }

    pub fn rows(&self) -> usize {
        self.log_time.len()
    }

    /// The column of the next field; created, with its name, on the first row.
    fn slot<T: Elem>(&mut self, name: &str, repeated: bool) -> &mut Column {
        let k = self.next;
        self.next += 1;
        if k == self.columns.len() {
            self.columns.push(Column {
                name: format!("{}{}", self.prefix, name.trim_start_matches("r#")),
                values: T::empty(),
                offsets: repeated.then(|| vec![0]),
            });
        }
        &mut self.columns[k]
    }

    pub fn scalar<T: Elem>(&mut self, name: &str, value: &T) {
        T::values(&mut self.slot::<T>(name, false).values).push(value.clone());
    }

    pub fn repeated<T: Elem>(&mut self, name: &str, values: &[T]) {
        let column = self.slot::<T>(name, true);
        let all = T::values(&mut column.values);
        all.extend_from_slice(values);
        let end = all.len() as u64;
        column
            .offsets
            .as_mut()
            .expect("a repeated field's column has offsets")
            .push(end);
    }

    /// A nested message: `has_<name>` says whether it is present, and its fields are columns
    /// `<name>.<field>` (defaults when absent, so that every row has every column).
    pub fn nested<M: Columns + Default>(&mut self, name: &str, message: Option<&M>) {
        self.scalar(&format!("has_{name}"), &message.is_some());
        let outer = self.prefix.len();
        self.prefix.push_str(name);
        self.prefix.push('.');
        match message {
            Some(m) => m.push(self),
            None => M::default().push(self),
        }
        self.prefix.truncate(outer);
    }
}

/// A message type whose fields are columns.
pub trait Columns {
    fn push(&self, table: &mut Table);
}

/// `columns!(Type { kind field, ... })` with kind `scalar`, `repeated` or `message` (an
/// optional nested message) implements [`Columns`] and [`crate::rows::FromRow`] in field order.
/// The struct literal of `from_row` names every field, so a field missing here does not compile.
macro_rules! columns {
    ($ty:ty { $($kind:ident $field:ident),* $(,)? }) => {
        impl Columns for $ty {
            fn push(&self, t: &mut Table) {
                $( columns!(@push $kind t self $field); )*
            }
        }
        impl crate::rows::FromRow for $ty {
            fn from_row(row: &crate::rows::Row<'_, '_>) -> pyo3::PyResult<Self> {
                Ok(Self {
                    $( $field: columns!(@get $kind row $field)?, )*
                })
            }
        }
    };
    (@push scalar $t:ident $s:ident $f:ident) => { $t.scalar(stringify!($f), &$s.$f) };
    (@push repeated $t:ident $s:ident $f:ident) => { $t.repeated(stringify!($f), &$s.$f) };
    (@push message $t:ident $s:ident $f:ident) => { $t.nested(stringify!($f), $s.$f.as_ref()) };
    (@get scalar $r:ident $f:ident) => { $r.scalar(stringify!($f)) };
    (@get repeated $r:ident $f:ident) => { $r.repeated(stringify!($f)) };
    (@get message $r:ident $f:ident) => { $r.nested(stringify!($f)) };
}

columns!(proto::Sample {
    scalar nx, scalar ny, scalar seed, repeated vertex_offset, repeated vertex_x,
    repeated vertex_y, repeated mass, repeated inertia, repeated x, repeated y, repeated angle,
    repeated fixed, scalar k_n_mpa, scalar lambda,
});

columns!(proto::Particles {
    scalar step, scalar time, repeated x, repeated y, repeated angle, repeated vx, repeated vy,
    repeated omega,
});

columns!(proto::Contacts {
    scalar step, scalar time, repeated i, repeated j, repeated px, repeated py, repeated nx,
    repeated ny, repeated area, repeated delta, repeated xi, repeated r#fn, repeated ft,
    repeated c1x, repeated c1y, repeated c2x, repeated c2y, repeated sliding,
});

columns!(proto::Membrane {
    scalar step, scalar time, repeated x, repeated y, repeated particle, repeated body_x,
    repeated body_y, repeated kind, repeated start_particle, repeated end_particle, repeated fx,
    repeated fy,
});

columns!(proto::SampleState {
    scalar step, scalar time, scalar stage, scalar stage_name, scalar sigma1, scalar sigma3,
    scalar love_xx, scalar love_yy, scalar love_xy, scalar love_yx, scalar gxx, scalar gxy,
    scalar gyx, scalar gyy, scalar width, scalar height, scalar area, scalar coordination,
    scalar contacts, scalar void_ratio, scalar unbalanced, scalar kinetic_translation,
    scalar kinetic_rotation, scalar elastic_normal, scalar elastic_tangential,
    scalar dissipated_viscous, scalar dissipated_sliding, scalar external_work, scalar relaxed,
    scalar elastic_normal_work, scalar contacts_sliding, scalar contacts_near_cap,
});

columns!(proto::FailureDiagnostic {
    scalar kinetic_rate, scalar kinetic_rate_std_error, scalar rate_checks, scalar rate_start,
    scalar rate_end, scalar rate_in_ramp, scalar rate_note, scalar kinetic, scalar top_share,
    repeated top_particles, repeated top_kinetic, scalar top_touching, scalar top_detached,
    scalar localization,
});

columns!(proto::Event {
    scalar step, scalar time, scalar kind, scalar stage, scalar stage_name, scalar message,
    message diagnostic,
});

columns!(proto::MembraneLoadingState {
    repeated built_x, repeated built_y, repeated built_cos, repeated built_sin, repeated pair_i,
    repeated pair_j, scalar steps_since_build, scalar window, repeated sum_x, repeated sum_y,
    repeated sum_angle, repeated reference_x, repeated reference_y,
});

columns!(proto::Checkpoint {
    scalar step, scalar time, message particles, scalar integrator, repeated lin_x,
    repeated lin_y, repeated ang, repeated contact_i, repeated contact_j, repeated contact_xi,
    repeated contact_vt, message membrane, scalar membrane_steps_since_build, scalar stage,
    scalar stage_step, scalar stage_start_sigma1, scalar stage_start_sigma3, scalar sigma1,
    scalar sigma3, message ledger, scalar ledger_initial, scalar initialized,
    message membrane_state,
});

columns!(proto::ProbeState {
    scalar phase, scalar direction, scalar directions, scalar theta, scalar magnitude,
    scalar outcome, message state, message particles, message contacts, message membrane,
    scalar d_eps1, scalar d_eps3,
});

columns!(proto::FailureTrial {
    scalar p, scalar q, scalar pressure_index, scalar trial, scalar stable, scalar outcome,
    scalar q_lo, scalar q_hi, message state, scalar steps, message diagnostic,
});

columns!(proto::Gap {
    scalar topic, scalar frames, scalar bytes, scalar first_step, scalar last_step,
    scalar first_time, scalar last_time,
});

/// Appends a decoded frame to its topic's table.
pub fn push_frame(table: &mut Table, log_time: u64, frame: &Frame) {
    match frame {
        Frame::Sample(m) => table.push(log_time, m),
        Frame::Particles(m) => table.push(log_time, m),
        Frame::Contacts(m) => table.push(log_time, m),
        Frame::Membrane(m) => table.push(log_time, m),
        Frame::State(m) => table.push(log_time, m),
        Frame::Event(m) => table.push(log_time, m),
        Frame::Checkpoint(m) => table.push(log_time, m.as_ref()),
        Frame::Probe(m) => table.push(log_time, m.as_ref()),
        Frame::Trial(m) => table.push(log_time, m.as_ref()),
        Frame::Gap(m) => table.push(log_time, m),
    }
}

impl Table {
    /// An empty table of `kind` that already has every column (no rows), so that a topic the
    /// file lacks still has its fields.
    pub fn of_kind(kind: FrameKind) -> Table {
        let mut table = Table::default();
        push_frame(&mut table, 0, &default_frame(kind));
        table.log_time.clear();
        for column in &mut table.columns {
            column.values.clear();
            if let Some(o) = &mut column.offsets {
                o.truncate(1);
            }
        }
        table
    }
}

impl Values {
    fn clear(&mut self) {
        match self {
            Values::F64(v) => v.clear(),
            Values::U64(v) => v.clear(),
            Values::U32(v) => v.clear(),
            Values::I32(v) => v.clear(),
            Values::Bool(v) => v.clear(),
            Values::Str(v) => v.clear(),
        }
    }
}

fn default_frame(kind: FrameKind) -> Frame {
    match kind {
        FrameKind::Sample => Frame::Sample(Default::default()),
        FrameKind::Particles => Frame::Particles(Default::default()),
        FrameKind::Contacts => Frame::Contacts(Default::default()),
        FrameKind::Membrane => Frame::Membrane(Default::default()),
        FrameKind::State => Frame::State(Default::default()),
        FrameKind::Event => Frame::Event(Default::default()),
        FrameKind::Checkpoint => Frame::Checkpoint(Default::default()),
        FrameKind::Probe => Frame::Probe(Default::default()),
        FrameKind::Trial => Frame::Trial(Default::default()),
        FrameKind::Gap => Frame::Gap(Default::default()),
    }
}
