//! What can be recorded: the ten message types, the topics that carry them, and [`Frame`], the
//! owned message handed to the recorder's threads.

use prost::Message;

use super::packed::Columns;
use super::proto;

/// The topics of a polypack recording, each with the one message type it carries
/// ([`topic::ALL`]). A scene that does not record a topic simply never logs it.
pub mod topic {
    use super::FrameKind;

    /// [`proto::Sample`](crate::record::proto::Sample), once at t = 0: polygon shapes.
    pub const SAMPLE: &str = "/sample";
    /// [`proto::Particles`](crate::record::proto::Particles): the state of every particle.
    pub const PARTICLES: &str = "/particles";
    /// [`proto::Contacts`](crate::record::proto::Contacts): every closed contact.
    pub const CONTACTS: &str = "/contacts";
    /// [`proto::Membrane`](crate::record::proto::Membrane): membrane vertices and loads.
    pub const MEMBRANE: &str = "/membrane";
    /// [`proto::SampleState`](crate::record::proto::SampleState): sample-level measurements.
    pub const STATE: &str = "/state";
    /// [`proto::Event`](crate::record::proto::Event): stage starts and ends, outcomes.
    pub const EVENTS: &str = "/events";
    /// [`proto::Checkpoint`](crate::record::proto::Checkpoint): enough to resume bit-identically.
    pub const CHECKPOINT: &str = "/checkpoint";
    /// [`proto::ProbeState`](crate::record::proto::ProbeState): relaxed states of a load–unload
    /// probe (Sec. III B), in direction order.
    pub const PROBE: &str = "/probe";
    /// [`proto::FailureTrial`](crate::record::proto::FailureTrial): trials of the failure-surface
    /// bisection (Sec. IV A).
    pub const FAILURE: &str = "/failure";
    /// [`proto::Gap`](crate::record::proto::Gap): frames the recorder dropped because the disk
    /// was behind (only for topics the scene lets it drop, `recording.drop_when_behind`).
    pub const GAPS: &str = "/gaps";

    /// Every topic with its message type, in the order `polypack info` lists them.
    pub const ALL: [(&str, FrameKind); 10] = [
        (SAMPLE, FrameKind::Sample),
        (PARTICLES, FrameKind::Particles),
        (CONTACTS, FrameKind::Contacts),
        (MEMBRANE, FrameKind::Membrane),
        (STATE, FrameKind::State),
        (EVENTS, FrameKind::Event),
        (CHECKPOINT, FrameKind::Checkpoint),
        (PROBE, FrameKind::Probe),
        (FAILURE, FrameKind::Trial),
        (GAPS, FrameKind::Gap),
    ];

    /// The message type a standard topic carries; `None` for any other topic name.
    pub fn kind(topic: &str) -> Option<FrameKind> {
        ALL.iter().find(|(t, _)| *t == topic).map(|&(_, k)| k)
    }
}

/// The type of a [`Frame`], and so the schema of the channel it goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameKind {
    Sample,
    Particles,
    Contacts,
    Membrane,
    State,
    Event,
    Checkpoint,
    Probe,
    Trial,
    Gap,
}

impl FrameKind {
    pub const ALL: [FrameKind; 10] = [
        FrameKind::Sample,
        FrameKind::Particles,
        FrameKind::Contacts,
        FrameKind::Membrane,
        FrameKind::State,
        FrameKind::Event,
        FrameKind::Checkpoint,
        FrameKind::Probe,
        FrameKind::Trial,
        FrameKind::Gap,
    ];

    /// The fully qualified protobuf message name: the MCAP schema name.
    pub fn schema_name(self) -> &'static str {
        match self {
            FrameKind::Sample => "polypack.v1.Sample",
            FrameKind::Particles => "polypack.v1.Particles",
            FrameKind::Contacts => "polypack.v1.Contacts",
            FrameKind::Membrane => "polypack.v1.Membrane",
            FrameKind::State => "polypack.v1.SampleState",
            FrameKind::Event => "polypack.v1.Event",
            FrameKind::Checkpoint => "polypack.v1.Checkpoint",
            FrameKind::Probe => "polypack.v1.ProbeState",
            FrameKind::Trial => "polypack.v1.FailureTrial",
            FrameKind::Gap => "polypack.v1.Gap",
        }
    }

    pub fn from_schema_name(name: &str) -> Option<FrameKind> {
        FrameKind::ALL.into_iter().find(|k| k.schema_name() == name)
    }
}

/// One message, owned, on its way to the recorder thread (which encodes it there, off the
/// engine's thread). Every proto type converts into it with `.into()`.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    Sample(proto::Sample),
    Particles(proto::Particles),
    Contacts(proto::Contacts),
    Membrane(proto::Membrane),
    State(proto::SampleState),
    Event(proto::Event),
    Checkpoint(Box<proto::Checkpoint>),
    Probe(Box<proto::ProbeState>),
    Trial(Box<proto::FailureTrial>),
    Gap(proto::Gap),
}

impl Frame {
    pub fn kind(&self) -> FrameKind {
        match self {
            Frame::Sample(_) => FrameKind::Sample,
            Frame::Particles(_) => FrameKind::Particles,
            Frame::Contacts(_) => FrameKind::Contacts,
            Frame::Membrane(_) => FrameKind::Membrane,
            Frame::State(_) => FrameKind::State,
            Frame::Event(_) => FrameKind::Event,
            Frame::Checkpoint(_) => FrameKind::Checkpoint,
            Frame::Probe(_) => FrameKind::Probe,
            Frame::Trial(_) => FrameKind::Trial,
            Frame::Gap(_) => FrameKind::Gap,
        }
    }

    /// The engine step the frame belongs to, for the types that carry one.
    pub fn step(&self) -> Option<u64> {
        match self {
            Frame::Particles(m) => Some(m.step),
            Frame::Contacts(m) => Some(m.step),
            Frame::Membrane(m) => Some(m.step),
            Frame::State(m) => Some(m.step),
            Frame::Event(m) => Some(m.step),
            Frame::Checkpoint(m) => Some(m.step),
            Frame::Sample(_) | Frame::Probe(_) | Frame::Trial(_) | Frame::Gap(_) => None,
        }
    }

    /// Length of the protobuf encoding (cheap: packed arrays of doubles cost O(1) each).
    pub fn encoded_len(&self) -> usize {
        match self {
            Frame::Sample(m) => m.encoded_len(),
            Frame::Particles(m) => Columns::Particles(m).encoded_len(),
            Frame::Contacts(m) => Columns::Contacts(m).encoded_len(),
            Frame::Membrane(m) => Columns::Membrane(m).encoded_len(),
            Frame::State(m) => m.encoded_len(),
            Frame::Event(m) => m.encoded_len(),
            Frame::Checkpoint(m) => m.encoded_len(),
            Frame::Probe(m) => m.encoded_len(),
            Frame::Trial(m) => m.encoded_len(),
            Frame::Gap(m) => m.encoded_len(),
        }
    }

    /// Appends the protobuf encoding to `buf`.
    pub fn encode(&self, buf: &mut Vec<u8>) {
        // `encode_raw`, not `encode`: prost's `encode` first computes the encoded length to check
        // the buffer's room, which a Vec always has; the length of a packed varint field is a
        // loop over its values, so that would count them twice.
        match self {
            Frame::Sample(m) => m.encode_raw(buf),
            // The messages recorded every step, by the faster encoder of the same bytes.
            Frame::Particles(m) => Columns::Particles(m).encode(buf),
            Frame::Contacts(m) => Columns::Contacts(m).encode(buf),
            Frame::Membrane(m) => Columns::Membrane(m).encode(buf),
            Frame::State(m) => m.encode_raw(buf),
            Frame::Event(m) => m.encode_raw(buf),
            Frame::Checkpoint(m) => m.encode_raw(buf),
            Frame::Probe(m) => m.encode_raw(buf),
            Frame::Trial(m) => m.encode_raw(buf),
            Frame::Gap(m) => m.encode_raw(buf),
        }
    }

    pub fn decode(kind: FrameKind, bytes: &[u8]) -> Result<Frame, prost::DecodeError> {
        Ok(match kind {
            FrameKind::Sample => Frame::Sample(proto::Sample::decode(bytes)?),
            FrameKind::Particles => Frame::Particles(proto::Particles::decode(bytes)?),
            FrameKind::Contacts => Frame::Contacts(proto::Contacts::decode(bytes)?),
            FrameKind::Membrane => Frame::Membrane(proto::Membrane::decode(bytes)?),
            FrameKind::State => Frame::State(proto::SampleState::decode(bytes)?),
            FrameKind::Event => Frame::Event(proto::Event::decode(bytes)?),
            FrameKind::Checkpoint => Frame::Checkpoint(Box::new(proto::Checkpoint::decode(bytes)?)),
            FrameKind::Probe => Frame::Probe(Box::new(proto::ProbeState::decode(bytes)?)),
            FrameKind::Trial => Frame::Trial(Box::new(proto::FailureTrial::decode(bytes)?)),
            FrameKind::Gap => Frame::Gap(proto::Gap::decode(bytes)?),
        })
    }
}

macro_rules! frame_from {
    ($($ty:ident => $variant:ident),* $(,)?) => {$(
        impl From<proto::$ty> for Frame {
            fn from(m: proto::$ty) -> Frame {
                Frame::$variant(m)
            }
        }
    )*};
}

frame_from!(
    Sample => Sample,
    Particles => Particles,
    Contacts => Contacts,
    Membrane => Membrane,
    SampleState => State,
    Event => Event,
    Gap => Gap,
);

impl From<proto::Checkpoint> for Frame {
    fn from(m: proto::Checkpoint) -> Frame {
        Frame::Checkpoint(Box::new(m))
    }
}

impl From<Box<proto::Checkpoint>> for Frame {
    fn from(m: Box<proto::Checkpoint>) -> Frame {
        Frame::Checkpoint(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Name;

    #[test]
    fn schema_names_are_the_generated_full_names() {
        assert_eq!(FrameKind::Sample.schema_name(), proto::Sample::full_name());
        assert_eq!(
            FrameKind::Particles.schema_name(),
            proto::Particles::full_name()
        );
        assert_eq!(
            FrameKind::Contacts.schema_name(),
            proto::Contacts::full_name()
        );
        assert_eq!(
            FrameKind::Membrane.schema_name(),
            proto::Membrane::full_name()
        );
        assert_eq!(
            FrameKind::State.schema_name(),
            proto::SampleState::full_name()
        );
        assert_eq!(FrameKind::Event.schema_name(), proto::Event::full_name());
        assert_eq!(
            FrameKind::Checkpoint.schema_name(),
            proto::Checkpoint::full_name()
        );
        assert_eq!(
            FrameKind::Probe.schema_name(),
            proto::ProbeState::full_name()
        );
        assert_eq!(
            FrameKind::Trial.schema_name(),
            proto::FailureTrial::full_name()
        );
        assert_eq!(FrameKind::Gap.schema_name(), proto::Gap::full_name());
        for kind in FrameKind::ALL {
            assert_eq!(FrameKind::from_schema_name(kind.schema_name()), Some(kind));
        }
    }
}
