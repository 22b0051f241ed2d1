//! The viewer's conversion (`polypack::viz::convert`, no Rerun needed) on the golden recordings
//! and on cut copies: one item per recorded message, closed polygon loops, decimation and time
//! range, and a truncated file converted up to its last complete chunk.

mod viewer_common;

use std::collections::BTreeMap;

use polypack::record::proto::{Contacts, Particles};
use polypack::record::{Recording, topic};
use polypack::viz::{self, ColorBy, Item, Options, Plot, Stamp, entity};

use viewer_common::{chunks, golden};

fn convert(rec: &Recording, options: &Options) -> (viz::Summary, Vec<(Stamp, Item)>) {
    let mut items = Vec::new();
    let mut sink = |s: Stamp, i: Item| items.push((s, i));
    let summary = viz::convert(rec, options, &mut sink, &mut |_| {}).expect("converts");
    (summary, items)
}

fn per_entity(items: &[(Stamp, Item)]) -> BTreeMap<&'static str, usize> {
    let mut rows = BTreeMap::new();
    for (_, item) in items {
        *rows.entry(item.entity()).or_default() += 1;
    }
    rows
}

fn count(rec: &Recording, topic: &str) -> usize {
    rec.frames(&[topic]).filter(|f| f.is_ok()).count()
}

#[test]
fn every_recorded_message_becomes_one_row() {
    for path in golden() {
        let rec = Recording::open(&path).expect("opens");
        let (summary, items) = convert(&rec, &Options::default());
        let rows = per_entity(&items);
        let particles = count(&rec, topic::PARTICLES);
        let contacts = count(&rec, topic::CONTACTS);
        let membrane = count(&rec, topic::MEMBRANE);
        let states = count(&rec, topic::STATE);
        let events = count(&rec, topic::EVENTS);
        assert!(particles > 1 && contacts > 0 && membrane > 0 && states > 0 && events > 0);
        assert_eq!(rows[entity::POLYGONS], particles, "{}", path.display());
        for e in [
            entity::FORCE_CHAINS,
            entity::CONTACT_POINTS,
            entity::SLIDING,
        ] {
            assert_eq!(rows[e], contacts, "{e}");
        }
        for e in [
            entity::MEMBRANE_A,
            entity::MEMBRANE_B,
            entity::MEMBRANE_LOADS,
        ] {
            assert_eq!(rows[e], membrane, "{e}");
        }
        for plot in Plot::ALL {
            assert_eq!(rows[plot.entity()], states, "{}", plot.entity());
        }
        assert_eq!(rows[entity::EVENTS], events);
        assert_eq!(summary.count(topic::PARTICLES), particles as u64);
        assert!(summary.truncation.is_none() && summary.corrupt.is_empty());
        // Items come in time order.
        assert!(items.windows(2).all(|w| w[0].0.log_time <= w[1].0.log_time));
    }
}

#[test]
fn polygons_follow_the_recorded_poses() {
    let path = &golden()[0];
    let rec = Recording::open(path).expect("opens");
    let (_, items) = convert(&rec, &Options::default());
    let recorded: Vec<(u64, Particles)> = rec
        .messages::<Particles>(topic::PARTICLES)
        .map(|m| m.expect("decodes"))
        .collect();
    let drawn: Vec<(&Stamp, &viz::Strips)> = items
        .iter()
        .filter_map(|(s, i)| match i {
            Item::Polygons(p) => Some((s, p)),
            _ => None,
        })
        .collect();
    assert_eq!(drawn.len(), recorded.len());
    for ((stamp, strips), (log_time, p)) in drawn.iter().zip(&recorded) {
        assert_eq!((stamp.step, stamp.log_time), (p.step, *log_time));
        assert_eq!(strips.strips.len(), p.x.len());
        for (k, loop_) in strips.strips.iter().enumerate() {
            assert!(loop_.len() >= 4, "particle {k} has {} points", loop_.len());
            assert_eq!(loop_.first(), loop_.last(), "particle {k} is not closed");
            // The loop surrounds the recorded centroid: its vertex mean is close to it.
            let m = loop_.len() - 1;
            let cx: f64 = loop_[..m].iter().map(|v| v[0] as f64).sum::<f64>() / m as f64;
            let cy: f64 = loop_[..m].iter().map(|v| v[1] as f64).sum::<f64>() / m as f64;
            assert!(
                (cx - p.x[k]).hypot(cy - p.y[k]) < 0.5,
                "particle {k}: loop centre ({cx}, {cy}) far from ({}, {})",
                p.x[k],
                p.y[k]
            );
        }
    }
}

#[test]
fn force_chains_are_as_wide_as_their_normal_force() {
    let path = &golden()[0];
    let rec = Recording::open(path).expect("opens");
    let (_, items) = convert(&rec, &Options::default());
    let (_, last) = rec
        .messages::<Contacts>(topic::CONTACTS)
        .map(|m| m.expect("decodes"))
        .last()
        .expect("contacts");
    let chains = items
        .iter()
        .rev()
        .find_map(|(_, i)| match i {
            Item::ForceChains(s) => Some(s),
            _ => None,
        })
        .expect("force chains");
    let viz::Radii::Each(radii) = &chains.radii else {
        panic!("per-contact radii")
    };
    assert_eq!(radii.len(), last.r#fn.len());
    let mean = last.r#fn.iter().sum::<f64>() / last.r#fn.len() as f64;
    for (r, f) in radii.iter().zip(&last.r#fn) {
        let want = (viz::CHAIN_MEAN_RADIUS * f / mean).min(viz::CHAIN_MAX_RADIUS);
        assert!((*r as f64 - want).abs() < 1e-6, "radius {r} for f_n {f}");
    }
}

#[test]
fn every_colour_field_colours_every_particle() {
    let path = &golden()[0];
    let rec = Recording::open(path).expect("opens");
    for color_by in ColorBy::ALL {
        let options = Options {
            color_by,
            ..Options::default()
        };
        let (_, items) = convert(&rec, &options);
        let mut distinct = std::collections::BTreeSet::new();
        for (_, item) in &items {
            if let Item::Polygons(p) = item {
                assert_eq!(p.colors.len(), p.strips.len(), "{color_by:?}");
                distinct.extend(p.colors.iter().copied());
            }
        }
        assert!(distinct.len() > 1, "{color_by:?}: one colour only");
    }
}

#[test]
fn decimation_and_time_range_pick_messages() {
    let path = &golden()[0];
    let rec = Recording::open(path).expect("opens");
    let particles = count(&rec, topic::PARTICLES);
    let states = count(&rec, topic::STATE);

    let (summary, items) = convert(
        &rec,
        &Options {
            every: 4,
            ..Options::default()
        },
    );
    let rows = per_entity(&items);
    assert_eq!(rows[entity::POLYGONS], particles.div_ceil(4));
    assert_eq!(
        rows[Plot::Stress.entity()],
        states,
        "plots are never decimated"
    );
    assert_eq!(
        summary.decimated[0] as usize,
        particles - particles.div_ceil(4)
    );

    let (t0, t1) = (0.05, 0.15);
    let (_, items) = convert(
        &rec,
        &Options {
            from: Some(t0),
            to: Some(t1),
            ..Options::default()
        },
    );
    let in_range = rec
        .messages::<Particles>(topic::PARTICLES)
        .map(|m| m.expect("decodes").0)
        .filter(|&t| (viz::bound(t0)..=viz::bound(t1)).contains(&t))
        .count();
    assert!(in_range > 0 && in_range < particles);
    assert_eq!(per_entity(&items)[entity::POLYGONS], in_range);
    for (stamp, _) in &items {
        assert!((viz::bound(t0)..=viz::bound(t1)).contains(&stamp.log_time));
    }

    let empty = viz::convert(
        &rec,
        &Options {
            from: Some(1.0),
            to: Some(0.5),
            ..Options::default()
        },
        &mut |_: Stamp, _: Item| {},
        &mut |_| {},
    );
    assert!(empty.is_err());
}

#[test]
fn a_truncated_recording_converts_up_to_its_last_complete_chunk() {
    let path = &golden()[0];
    let bytes = std::fs::read(path).expect("reads");
    let dir = tempfile::tempdir().expect("temp dir");
    let full = Recording::open(path).expect("opens");
    let all = count(&full, topic::PARTICLES);
    let chunks = chunks(&bytes);
    assert!(
        chunks.len() >= 2,
        "the golden recording should have several chunks"
    );

    // Cut in the middle of every chunk after the first, and just before the footer.
    let mut cuts: Vec<usize> = chunks[1..].iter().map(|c| (c.start + c.end) / 2).collect();
    cuts.push(bytes.len() - 10);
    let mut previous = 0;
    for cut in cuts {
        let cut_path = dir.path().join(format!("cut_{cut}.mcap"));
        std::fs::write(&cut_path, &bytes[..cut]).expect("writes");
        let rec = Recording::open(&cut_path).expect("a cut file opens");
        let truncation = *rec.truncation().expect("reported as truncated");
        let readable = count(&rec, topic::PARTICLES);
        let (summary, items) = convert(&rec, &Options::default());
        assert_eq!(summary.truncation, Some(truncation));
        let rows = per_entity(&items);
        assert_eq!(
            rows.get(entity::POLYGONS).copied().unwrap_or(0),
            readable,
            "cut at {cut}"
        );
        assert_eq!(
            rows.get(Plot::Stress.entity()).copied().unwrap_or(0),
            count(&rec, topic::STATE),
            "cut at {cut}"
        );
        assert!(
            readable >= previous && readable <= all,
            "cut at {cut}: {readable} of {all}"
        );
        previous = readable;
    }
    assert_eq!(previous, all, "a cut in the footer loses no message");
    let first_cut = Recording::open(dir.path().join(format!(
        "cut_{}.mcap",
        (chunks[1].start + chunks[1].end) / 2
    )))
    .expect("opens");
    let kept = count(&first_cut, topic::PARTICLES);
    assert!(
        kept > 0 && kept < all,
        "a cut in the second chunk keeps {kept} of {all}"
    );

    // Cut inside the first chunk: nothing to draw, and the error says why.
    let cut_path = dir.path().join("cut_early.mcap");
    std::fs::write(&cut_path, &bytes[..(chunks[0].start + chunks[0].end) / 2]).expect("writes");
    let rec = Recording::open(&cut_path).expect("opens");
    let err = viz::convert(
        &rec,
        &Options::default(),
        &mut |_: Stamp, _: Item| {},
        &mut |_| {},
    )
    .expect_err("nothing to draw");
    assert!(err.to_string().contains("first complete chunk"), "{err}");
}
