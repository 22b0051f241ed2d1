//! A faster protobuf encoder for the three messages recorded every step (particles, contacts,
//! membrane), whose bytes are prost's to the last one.
//!
//! These messages are columns: packed repeated fields, one entry per particle, contact or
//! membrane segment. prost writes a packed `double` one value at a time through `BufMut` and
//! computes a packed varint field's length by a pass over its values before the pass that writes
//! them; at every-step recording that was a third of the recorder's time. Here a packed `double`
//! column is one copy of its little-endian bytes, and each message's field list is written once
//! ([`fields`]) and read by both the length count and the encoder.
//!
//! Each message is destructured without `..`, so a field added to `proto/` does not compile
//! until it is added here; the tests compare the bytes with prost's for every message type.

use super::proto;

/// Where a message's fields go: counted ([`Length`]) or written ([`Bytes`]).
trait Sink {
    fn raw(&mut self, bytes: &[u8]);
    fn varint(&mut self, value: u64);
    /// A packed field's values, after its key and length.
    fn doubles(&mut self, values: &[f64]);
    /// A packed varint field's values, `len` bytes, after its key and length.
    fn varints(&mut self, len: usize, values: impl Iterator<Item = u64>);
}

/// The encoded length of what is written.
struct Length(usize);

impl Sink for Length {
    fn raw(&mut self, bytes: &[u8]) {
        self.0 += bytes.len();
    }
    fn varint(&mut self, value: u64) {
        self.0 += varint_len(value);
    }
    fn doubles(&mut self, values: &[f64]) {
        self.0 += 8 * values.len();
    }
    fn varints(&mut self, len: usize, _: impl Iterator<Item = u64>) {
        self.0 += len;
    }
}

/// Appends what is written to a buffer.
struct Bytes<'a>(&'a mut Vec<u8>);

impl Sink for Bytes<'_> {
    fn raw(&mut self, bytes: &[u8]) {
        self.0.extend_from_slice(bytes);
    }
    fn varint(&mut self, mut value: u64) {
        while value >= 0x80 {
            self.0.push((value as u8) | 0x80);
            value >>= 7;
        }
        self.0.push(value as u8);
    }
    fn doubles(&mut self, values: &[f64]) {
        // A packed double is its IEEE bytes, little-endian: on a little-endian machine the
        // column's memory itself, one copy (no zero fill first).
        #[cfg(target_endian = "little")]
        self.0.extend_from_slice(bytemuck::cast_slice(values));
        #[cfg(not(target_endian = "little"))]
        self.0.extend(values.iter().flat_map(|v| v.to_le_bytes()));
    }
    fn varints(&mut self, len: usize, values: impl Iterator<Item = u64>) {
        // `len` is the values' encoded length: each is written into its place in a slice of
        // that size, without a capacity check per byte.
        let start = self.0.len();
        self.0.resize(start + len, 0);
        let mut out = &mut self.0[start..];
        for mut v in values {
            let mut k = 0;
            while v >= 0x80 {
                out[k] = (v as u8) | 0x80;
                v >>= 7;
                k += 1;
            }
            out[k] = v as u8;
            out = &mut out[k + 1..];
        }
        debug_assert!(
            out.is_empty(),
            "varints: {len} bytes announced, fewer written"
        );
    }
}

/// Bytes of `value` as a varint (prost's `encoded_len_varint`).
fn varint_len(value: u64) -> usize {
    ((((value | 1).leading_zeros() ^ 63) * 9 + 73) / 64) as usize
}

const VARINT: u64 = 0;
const FIXED64: u64 = 1;
const LENGTH_DELIMITED: u64 = 2;

fn key(s: &mut impl Sink, tag: u64, wire: u64) {
    s.varint(tag << 3 | wire);
}

/// A proto3 `uint64`: left out when zero.
fn uint64(s: &mut impl Sink, tag: u64, value: u64) {
    if value != 0 {
        key(s, tag, VARINT);
        s.varint(value);
    }
}

/// A proto3 `double`: left out when it equals zero (so −0 is left out too, as prost does).
fn double(s: &mut impl Sink, tag: u64, value: f64) {
    if value != 0.0 {
        key(s, tag, FIXED64);
        s.raw(&value.to_le_bytes());
    }
}

/// A packed `repeated double`: left out when empty.
fn doubles(s: &mut impl Sink, tag: u64, values: &[f64]) {
    if !values.is_empty() {
        key(s, tag, LENGTH_DELIMITED);
        s.varint(8 * values.len() as u64);
        s.doubles(values);
    }
}

/// A packed repeated varint field (`uint32`, `bool`, an enum's `int32`): left out when empty.
fn varints(s: &mut impl Sink, tag: u64, values: impl Iterator<Item = u64> + Clone) {
    let len: usize = values.clone().map(varint_len).sum();
    if len > 0 {
        key(s, tag, LENGTH_DELIMITED);
        s.varint(len as u64);
        s.varints(len, values);
    }
}

fn uint32s(s: &mut impl Sink, tag: u64, values: &[u32]) {
    varints(s, tag, values.iter().map(|&v| u64::from(v)));
}

/// Enum values are `int32`: a negative one is sign-extended to ten bytes, as prost writes it.
fn enums(s: &mut impl Sink, tag: u64, values: &[i32]) {
    varints(s, tag, values.iter().map(|&v| i64::from(v) as u64));
}

fn bools(s: &mut impl Sink, tag: u64, values: &[bool]) {
    varints(s, tag, values.iter().map(|&v| u64::from(v)));
}

/// One of the column messages.
pub(crate) enum Columns<'a> {
    Particles(&'a proto::Particles),
    Contacts(&'a proto::Contacts),
    Membrane(&'a proto::Membrane),
}

impl Columns<'_> {
    /// The length of the encoding (prost's `encoded_len`).
    pub fn encoded_len(&self) -> usize {
        let mut length = Length(0);
        self.fields(&mut length);
        length.0
    }

    /// Appends the encoding to `buf` (the bytes of prost's `encode`).
    pub fn encode(&self, buf: &mut Vec<u8>) {
        self.fields(&mut Bytes(buf));
    }

    /// Every field, in tag order, with the tags of proto/polypack/v1/recording.proto.
    fn fields(&self, s: &mut impl Sink) {
        match *self {
            Columns::Particles(m) => {
                let proto::Particles {
                    step,
                    time,
                    x,
                    y,
                    angle,
                    vx,
                    vy,
                    omega,
                } = m;
                uint64(s, 1, *step);
                double(s, 2, *time);
                for (tag, column) in (3..).zip([x, y, angle, vx, vy, omega]) {
                    doubles(s, tag, column);
                }
            }
            Columns::Contacts(m) => {
                let proto::Contacts {
                    step,
                    time,
                    i,
                    j,
                    px,
                    py,
                    nx,
                    ny,
                    area,
                    delta,
                    xi,
                    r#fn,
                    ft,
                    c1x,
                    c1y,
                    c2x,
                    c2y,
                    sliding,
                } = m;
                uint64(s, 1, *step);
                double(s, 2, *time);
                uint32s(s, 3, i);
                uint32s(s, 4, j);
                let reals = [
                    px, py, nx, ny, area, delta, xi, r#fn, ft, c1x, c1y, c2x, c2y,
                ];
                for (tag, column) in (5..).zip(reals) {
                    doubles(s, tag, column);
                }
                bools(s, 18, sliding);
            }
            Columns::Membrane(m) => {
                let proto::Membrane {
                    step,
                    time,
                    x,
                    y,
                    particle,
                    body_x,
                    body_y,
                    kind,
                    start_particle,
                    end_particle,
                    fx,
                    fy,
                } = m;
                uint64(s, 1, *step);
                double(s, 2, *time);
                doubles(s, 3, x);
                doubles(s, 4, y);
                uint32s(s, 5, particle);
                doubles(s, 6, body_x);
                doubles(s, 7, body_y);
                enums(s, 8, kind);
                uint32s(s, 9, start_particle);
                uint32s(s, 10, end_particle);
                doubles(s, 11, fx);
                doubles(s, 12, fy);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Values that exercise the encoding: zeros (−0 too), tiny, huge, NaN, infinities.
    fn real(rng: &mut ChaCha8Rng) -> f64 {
        match rng.random_range(0..8) {
            0 => 0.0,
            1 => -0.0,
            2 => f64::NAN,
            3 => f64::NEG_INFINITY,
            4 => 5e-324,
            5 => rng.random_range(-1e300..1e300),
            _ => rng.random_range(-1.0..1.0),
        }
    }

    /// Every varint length from 1 to 5 bytes.
    fn index(rng: &mut ChaCha8Rng) -> u32 {
        let bits = rng.random_range(0..=32);
        if bits == 0 {
            0
        } else {
            rng.random::<u32>() >> (32 - bits)
        }
    }

    fn reals(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
        (0..n).map(|_| real(rng)).collect()
    }

    fn indices(rng: &mut ChaCha8Rng, n: usize) -> Vec<u32> {
        (0..n).map(|_| index(rng)).collect()
    }

    /// Lengths 0 (the field is left out), 1 and up to 300; each column its own.
    fn len(rng: &mut ChaCha8Rng) -> usize {
        match rng.random_range(0..4) {
            0 => 0,
            1 => 1,
            _ => rng.random_range(2..300),
        }
    }

    fn any_reals(rng: &mut ChaCha8Rng) -> Vec<f64> {
        let n = len(rng);
        reals(rng, n)
    }

    fn any_indices(rng: &mut ChaCha8Rng) -> Vec<u32> {
        let n = len(rng);
        indices(rng, n)
    }

    fn scalars(rng: &mut ChaCha8Rng) -> (u64, f64) {
        let step = match rng.random_range(0..3) {
            0 => 0,
            1 => u64::MAX,
            _ => rng.random_range(1..1 << 40),
        };
        (step, real(rng))
    }

    fn same_as_prost<M: Message>(message: &M, columns: Columns<'_>) {
        let expected = message.encode_to_vec();
        assert_eq!(columns.encoded_len(), expected.len());
        let mut got = vec![0xAB];
        columns.encode(&mut got);
        assert_eq!(got[0], 0xAB, "appends after what the buffer holds");
        assert!(got[1..] == expected[..], "the bytes differ from prost's");
    }

    #[test]
    fn particles_contacts_and_membrane_encode_to_prosts_bytes() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for _ in 0..300 {
            let (step, time) = scalars(&mut rng);
            let particles = proto::Particles {
                step,
                time,
                x: any_reals(&mut rng),
                y: any_reals(&mut rng),
                angle: any_reals(&mut rng),
                vx: any_reals(&mut rng),
                vy: any_reals(&mut rng),
                omega: any_reals(&mut rng),
            };
            same_as_prost(&particles, Columns::Particles(&particles));

            let (step, time) = scalars(&mut rng);
            let n = len(&mut rng);
            let contacts = proto::Contacts {
                step,
                time,
                i: indices(&mut rng, n),
                j: any_indices(&mut rng),
                px: reals(&mut rng, n),
                py: any_reals(&mut rng),
                nx: reals(&mut rng, n),
                ny: reals(&mut rng, n),
                area: any_reals(&mut rng),
                delta: reals(&mut rng, n),
                xi: reals(&mut rng, n),
                r#fn: any_reals(&mut rng),
                ft: reals(&mut rng, n),
                c1x: reals(&mut rng, n),
                c1y: reals(&mut rng, n),
                c2x: any_reals(&mut rng),
                c2y: reals(&mut rng, n),
                sliding: (0..len(&mut rng)).map(|_| rng.random()).collect(),
            };
            same_as_prost(&contacts, Columns::Contacts(&contacts));

            let (step, time) = scalars(&mut rng);
            let n = len(&mut rng);
            let membrane = proto::Membrane {
                step,
                time,
                x: reals(&mut rng, n),
                y: reals(&mut rng, n),
                particle: indices(&mut rng, n),
                body_x: any_reals(&mut rng),
                body_y: reals(&mut rng, n),
                // Negative values too: an unknown enum value is still written.
                kind: (0..len(&mut rng))
                    .map(|_| rng.random_range(-3..4))
                    .collect(),
                start_particle: indices(&mut rng, n),
                end_particle: any_indices(&mut rng),
                fx: reals(&mut rng, n),
                fy: reals(&mut rng, n),
            };
            same_as_prost(&membrane, Columns::Membrane(&membrane));
        }
    }

    #[test]
    fn an_empty_message_encodes_to_nothing() {
        let m = proto::Contacts::default();
        assert_eq!(Columns::Contacts(&m).encoded_len(), 0);
        let mut buf = Vec::new();
        Columns::Contacts(&m).encode(&mut buf);
        assert!(buf.is_empty());
    }
}
