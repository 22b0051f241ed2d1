//! What `polypack run` prints after a failure-surface search (Sec. IV A): the brackets and the
//! Eq. (13) fit.

use std::fmt::Write as _;
use std::time::Duration;

use polypack::analysis::failure::{FailureLocalization, FailureSurface, surface};
use polypack::protocol::failure::Bisection;
use polypack::scene::FailureSearch;

/// The brackets and the Eq. (13) fit as text.
pub fn summary(
    bisections: &[Bisection],
    search: &FailureSearch,
    k_n: f64,
    wall: Duration,
) -> String {
    let trials: Vec<_> = bisections.iter().flat_map(|b| b.trials.clone()).collect();
    let mut t = surface_table(&surface(&trials, k_n), search, wall);
    let _ = writeln!(
        t,
        "failure diagnostic: {}",
        FailureLocalization::of(&trials).sentence()
    );
    t
}

/// The table of brackets and the fit.
pub fn surface_table(s: &FailureSurface, search: &FailureSearch, wall: Duration) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "failure surface (Sec. IV A): bisection on q to {} p, {:.1} s",
        search.tolerance,
        wall.as_secs_f64()
    );
    let _ = writeln!(
        t,
        "{:>10} {:>12} {:>12} {:>10} {:>8} {:>7}",
        "p [MPa]", "q stable", "q failed", "q_c [MPa]", "q_c/p", "trials"
    );
    let show = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.4}"));
    for c in &s.points {
        let _ = writeln!(
            t,
            "{:>10.4} {:>12} {:>12} {:>10} {:>8} {:>7}",
            c.p,
            show(c.q_stable),
            show(c.q_failed),
            show(c.q_c()),
            show(c.q_c().map(|q| q / c.p)),
            c.trials
        );
    }
    match (s.mu_star, s.beta) {
        (Some((m, dm)), Some((b, db))) => {
            let _ = writeln!(
                t,
                "Eq. (13): q_c/p0 = μ* (p/p0)^β with μ* = {m:.4} ± {dm:.4}, β = {b:.4} ± {db:.4} (p0 = 1 MPa)"
            );
        }
        _ => {
            let _ = writeln!(
                t,
                "Eq. (13) not fitted: {}",
                s.fit_problem.as_deref().unwrap_or("no closed bracket")
            );
        }
    }
    t
}
