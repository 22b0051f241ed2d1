//! The drawable items a conversion emits, in the sample plane (lattice cells) or on a plot,
//! with the entity paths and colours they are shown with. Pure data, no Rerun.

use super::colour::Rgba;

/// When an item holds: the recorded step and the simulated time (`log_time`, ns of t0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    pub step: u64,
    pub log_time: u64,
}

/// How wide lines are.
#[derive(Debug, Clone, PartialEq)]
pub enum Radii {
    /// The same for all, in screen points (stays thin when zoomed in).
    UiPoints(f32),
    /// One per item, in lattice cells.
    Each(Vec<f32>),
}

/// Line strips in the sample plane (lattice cells).
#[derive(Debug, Clone, PartialEq)]
pub struct Strips {
    pub strips: Vec<Vec<[f32; 2]>>,
    /// One per strip, or a single colour for all.
    pub colors: Vec<Rgba>,
    pub radii: Radii,
}

/// Points in the sample plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Points {
    pub positions: Vec<[f32; 2]>,
    pub color: Rgba,
    /// Screen points.
    pub radius: f32,
}

/// Arrows in the sample plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrows {
    pub origins: Vec<[f32; 2]>,
    pub vectors: Vec<[f32; 2]>,
    pub colors: Vec<Rgba>,
}

/// The time-series plots, each one entity with one or more series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Plot {
    Stress,
    Strain,
    Energy,
    Coordination,
    Damage,
}

impl Plot {
    pub const ALL: [Plot; 5] = [
        Plot::Stress,
        Plot::Strain,
        Plot::Energy,
        Plot::Coordination,
        Plot::Damage,
    ];

    /// Entity path.
    pub fn entity(self) -> &'static str {
        match self {
            Plot::Stress => "plots/stress",
            Plot::Strain => "plots/strain",
            Plot::Energy => "plots/energy",
            Plot::Coordination => "plots/coordination",
            Plot::Damage => "plots/damage",
        }
    }

    /// Title of the plot's view.
    pub fn title(self) -> &'static str {
        match self {
            Plot::Stress => "stress (MPa, compression positive)",
            Plot::Strain => "strain (extension positive)",
            Plot::Energy => "energy (k_n ℓ0²)",
            Plot::Coordination => "coordination N",
            Plot::Damage => "damage d = (N0 − N)/N0",
        }
    }

    /// Names and colours of the series, in the order of [`Item::Series`] values.
    pub fn series(self) -> &'static [(&'static str, Rgba)] {
        const RED: Rgba = [230, 75, 60, 255];
        const BLUE: Rgba = [70, 140, 230, 255];
        const ORANGE: Rgba = [250, 170, 70, 255];
        const CYAN: Rgba = [90, 210, 220, 255];
        const GREY: Rgba = [200, 200, 200, 255];
        const GREEN: Rgba = [110, 200, 90, 255];
        const PURPLE: Rgba = [180, 120, 220, 255];
        match self {
            Plot::Stress => &[
                ("σ1 applied", RED),
                ("σ3 applied", BLUE),
                ("σ1 Love", ORANGE),
                ("σ3 Love", CYAN),
            ],
            Plot::Strain => &[("ε1", RED), ("ε3", BLUE), ("ε_v = ε1 + ε3", GREY)],
            Plot::Energy => &[
                ("kinetic", ORANGE),
                ("elastic", BLUE),
                ("dissipated, viscous", RED),
                ("dissipated, sliding", PURPLE),
                ("external work", GREEN),
            ],
            Plot::Coordination => &[("N", GREEN)],
            Plot::Damage => &[("d", RED)],
        }
    }
}

/// An event line's severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Error,
}

/// One drawable thing at one time; [`Item::entity`] names where it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// Every particle's outline, one closed strip each, in particle order.
    Polygons(Strips),
    /// One segment per contact between the two centroids, radius ∝ f_n.
    ForceChains(Strips),
    /// Every contact's point of application.
    ContactPoints(Points),
    /// The sliding contacts' points (ζ|ξ| at the Coulomb cap μδ).
    SlidingContacts(Points),
    /// A-type membrane segments (on one polygon's edge).
    MembraneA(Strips),
    /// B-type membrane segments (between two polygons).
    MembraneB(Strips),
    /// The membrane loads −Σ·N_out: at the midpoint of A segments, half at each end of B.
    MembraneLoads(Arrows),
    /// One value per series of the plot ([`Plot::series`]).
    Series(Plot, Vec<f64>),
    Event {
        text: String,
        level: Level,
    },
}

impl Item {
    /// Entity path of the item.
    pub fn entity(&self) -> &'static str {
        match self {
            Item::Polygons(_) => entity::POLYGONS,
            Item::ForceChains(_) => entity::FORCE_CHAINS,
            Item::ContactPoints(_) => entity::CONTACT_POINTS,
            Item::SlidingContacts(_) => entity::SLIDING,
            Item::MembraneA(_) => entity::MEMBRANE_A,
            Item::MembraneB(_) => entity::MEMBRANE_B,
            Item::MembraneLoads(_) => entity::MEMBRANE_LOADS,
            Item::Series(plot, _) => plot.entity(),
            Item::Event { .. } => entity::EVENTS,
        }
    }
}

/// Entity paths of the converted recording. Everything drawn in the sample plane is under
/// [`WORLD`]; plots under `plots/`.
pub mod entity {
    pub const WORLD: &str = "world";
    pub const POLYGONS: &str = "world/polygons";
    pub const FORCE_CHAINS: &str = "world/force_chains";
    pub const CONTACT_POINTS: &str = "world/contacts/points";
    pub const SLIDING: &str = "world/contacts/sliding";
    pub const MEMBRANE_A: &str = "world/membrane/a";
    pub const MEMBRANE_B: &str = "world/membrane/b";
    pub const MEMBRANE_LOADS: &str = "world/membrane/loads";
    pub const EVENTS: &str = "events";
}

/// Colours of the sample plane's layers.
pub mod palette {
    use super::Rgba;
    pub const FORCE_CHAIN: Rgba = [235, 80, 60, 200];
    pub const FORCE_CHAIN_SLIDING: Rgba = [255, 190, 60, 200];
    pub const CONTACT_POINT: Rgba = [230, 230, 230, 255];
    pub const SLIDING: Rgba = [255, 200, 0, 255];
    pub const MEMBRANE_A: Rgba = [80, 170, 255, 255];
    pub const MEMBRANE_B: Rgba = [255, 90, 200, 255];
    pub const LOAD_A: Rgba = [140, 200, 255, 255];
    pub const LOAD_B: Rgba = [255, 150, 220, 255];
    /// Particles whose colour field is not known (pressure or coordination before any contacts).
    pub const UNKNOWN: Rgba = [150, 150, 150, 255];
}
