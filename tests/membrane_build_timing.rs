//! How long `Membrane::build` takes on the paper's 10 × 10 sample and on 32 × 32, printed (run
//! with `--nocapture`); speed goals belong to benches/, so nothing here is asserted about time.

#[path = "membrane_support.rs"]
mod support;

use std::time::Instant;

use polypack::membrane::{DEFAULT_THETA_TH, Membrane};
use support::*;

#[test]
fn report_build_time() {
    for (nx, ny) in [(10, 10), (32, 32)] {
        for (label, packing) in [
            ("tiling", tiling(nx, ny, 1)),
            ("perturbed", perturbed(nx, ny, 1, 0.01, 0.01)),
        ] {
            let runs = 50;
            let mut times = Vec::with_capacity(runs);
            let mut last = None;
            for _ in 0..runs {
                let t = Instant::now();
                let m = Membrane::build(
                    &packing.vertices,
                    &packing.offsets,
                    &packing.poses,
                    &packing.pairs,
                    DEFAULT_THETA_TH,
                )
                .expect("builds");
                times.push(t.elapsed());
                last = Some(m);
            }
            times.sort();
            let m = last.expect("built at least once");
            println!(
                "Membrane::build {nx}x{ny} {label}: median {:?} (min {:?}) — {} pairs, {} contour \
                 points, {} membrane vertices",
                times[runs / 2],
                times[0],
                packing.pairs.len(),
                m.contour().len(),
                m.len()
            );
        }
    }
}
