//! Where the wall time of the steps goes, phase by phase.

use std::time::Duration;

/// Wall time spent in each part of the step since the engine was made (for benchmarks and the
/// run summary; reading the clock six times a step costs well under 1 % of a step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepTimings {
    pub world_vertices: Duration,
    pub neighbour_search: Duration,
    pub contacts: Duration,
    pub accumulation: Duration,
    pub external_loads: Duration,
    pub integration: Duration,
}

impl StepTimings {
    /// The sum of the parts.
    pub fn total(&self) -> Duration {
        self.world_vertices
            + self.neighbour_search
            + self.contacts
            + self.accumulation
            + self.external_loads
            + self.integration
    }

    /// The running total of `phase`.
    pub(crate) fn of(&mut self, phase: Phase) -> &mut Duration {
        match phase {
            Phase::WorldVertices => &mut self.world_vertices,
            Phase::NeighbourSearch => &mut self.neighbour_search,
            Phase::Contacts => &mut self.contacts,
            Phase::Accumulation => &mut self.accumulation,
            Phase::ExternalLoads => &mut self.external_loads,
            Phase::Integration => &mut self.integration,
        }
    }
}

/// A part of the step that [`StepTimings`] reports. The step's parallel passes do several
/// things at once, so a phase is named for its main part and says what runs beside it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Phase {
    /// The prediction, the world vertices and the neighbour list's displacement test (one
    /// pass).
    WorldVertices,
    /// Rebuilding the neighbour list and its per-pair slots, when it must be.
    NeighbourSearch,
    /// The overlaps and contact forces, with the membrane's loads (or another
    /// [`Loading`](super::Loading)'s) computed beside them on the stepping thread.
    Contacts,
    /// The overlap-area check.
    Accumulation,
    /// The external loads' and the boundary damping's powers, and the order the loads are added
    /// in.
    ExternalLoads,
    /// The per-particle force sums, accelerations and correction (one pass) with the contacts'
    /// energies summed beside them, then the kinetic energy and the state check.
    Integration,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_phase_has_its_own_total() {
        let phases = [
            Phase::WorldVertices,
            Phase::NeighbourSearch,
            Phase::Contacts,
            Phase::Accumulation,
            Phase::ExternalLoads,
            Phase::Integration,
        ];
        let mut t = StepTimings::default();
        for (k, &phase) in phases.iter().enumerate() {
            *t.of(phase) += Duration::from_nanos(1 << k);
        }
        assert_eq!(t.total(), Duration::from_nanos(63));
        assert_eq!(t.contacts, Duration::from_nanos(4));
        assert_eq!(t.integration, Duration::from_nanos(32));
    }
}
