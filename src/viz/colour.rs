//! Colours of the viewer: a perceptually uniform map for continuous fields, distinct hues for
//! particle ids, and a discrete scale for contact counts. Colours are sRGB with alpha, `[r, g, b, a]`.

/// An sRGB colour with (unmultiplied) alpha.
pub type Rgba = [u8; 4];

/// Viridis (matplotlib's default map) at nine evenly spaced stops; linear between them. Dark
/// purple at 0, yellow at 1, readable on the viewer's dark background and in grey scale.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// Viridis at `t` in [0, 1] (clamped; NaN maps to 0).
pub fn viridis(t: f64) -> Rgba {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    let mix = |i: usize| (a[i] as f64 + f * (b[i] as f64 - a[i] as f64)).round() as u8;
    [mix(0), mix(1), mix(2), 255]
}

/// A hue of its own for particle `id`: the golden-ratio sequence of hues keeps neighbouring ids
/// (which are neighbouring lattice cells) far apart on the colour wheel.
pub fn categorical(id: usize) -> Rgba {
    const GOLDEN: f64 = 0.618_033_988_749_895;
    let hue = (id as f64 * GOLDEN).fract();
    hsv(hue, 0.55, 0.95)
}

/// Contact count of a particle: grey for a rattler (no contact), then dark to bright with the
/// count; six (the paper's N0) and more are the top of the scale.
pub fn coordination(count: u32) -> Rgba {
    const TOP: u32 = 6;
    match count {
        0 => [128, 128, 128, 255],
        n => viridis((n.min(TOP) - 1) as f64 / (TOP - 1) as f64),
    }
}

/// HSV with all three in [0, 1] to sRGB.
fn hsv(h: f64, s: f64, v: f64) -> Rgba {
    let h6 = (h.fract() * 6.0).clamp(0.0, 6.0);
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let byte = |u: f64| ((u + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    [byte(r), byte(g), byte(b), 255]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), [68, 1, 84, 255]);
        assert_eq!(viridis(1.0), [253, 231, 37, 255]);
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(7.0), viridis(1.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        assert_eq!(viridis(0.5), [33, 144, 141, 255]);
    }

    #[test]
    fn neighbouring_ids_get_distinct_hues() {
        for id in 0..100 {
            let (a, b) = (categorical(id), categorical(id + 1));
            let distance: i32 = (0..3).map(|i| (a[i] as i32 - b[i] as i32).abs()).sum();
            assert!(
                distance > 60,
                "ids {id} and {} look alike: {a:?} {b:?}",
                id + 1
            );
        }
    }

    #[test]
    fn rattlers_are_grey_and_the_scale_saturates_at_six() {
        assert_eq!(coordination(0), [128, 128, 128, 255]);
        assert_eq!(coordination(1), viridis(0.0));
        assert_eq!(coordination(6), viridis(1.0));
        assert_eq!(coordination(9), coordination(6));
    }
}
