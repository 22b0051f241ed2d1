//! What `polypack run` prints after a probe (Sec. III B): the envelope's analysis.

use std::time::Duration;

use polypack::analysis::{probe::envelope, report};
use polypack::record::proto;
use polypack::scene::Scene;

/// The analysis of the probe's states as text.
pub fn summary(
    states: &[proto::ProbeState],
    scene: &Scene,
    wall: Duration,
) -> anyhow::Result<String> {
    let (env, _) = envelope(states)?;
    let analysis = env.analyse();
    let probe = scene.probe.unwrap_or_default();
    Ok(format!(
        "probe: {} directions{}, |dσ| = {:e} p, ramp {} t0 (whole run {:.1} s, probes on {} threads)\n{}",
        probe.directions,
        if probe.noise { " + noise probe" } else { "" },
        probe.magnitude,
        probe.ramp_time,
        wall.as_secs_f64(),
        rayon::current_num_threads(),
        report::envelope_summary(&analysis, scene.material.k_n_mpa)
    ))
}
