//! A picture of a sample as plain SVG: one `<polygon>` per cell with a light fill and a thin dark
//! outline, the generator points as small dots, the rectangle outline, y pointing up.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::math::{Point, Real};

use super::Sample;

/// Writes the SVG picture of `sample` to `path` (created or truncated).
pub fn write_svg(sample: &Sample, path: &Path) -> io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    write_svg_to(sample, &mut out)?;
    out.flush()
}

/// The SVG picture of `sample` as a string.
pub fn svg_string(sample: &Sample) -> String {
    let mut bytes = Vec::new();
    write_svg_to(sample, &mut bytes).expect("writing to a Vec<u8> cannot fail");
    String::from_utf8(bytes).expect("the SVG is written as UTF-8")
}

/// Writes the SVG picture of `sample` to `out`.
pub fn write_svg_to<W: Write>(sample: &Sample, out: &mut W) -> io::Result<()> {
    let (w, h) = (sample.width(), sample.height());
    let margin = 0.02 * w.max(h);
    let extent = (w + 2.0 * margin).max(h + 2.0 * margin);
    let pixels_per_unit = 800.0 / extent;
    // Drawing coordinates: x as is, y flipped so that the world's y axis points up.
    let flip = |p: &Point| (p.x, h - p.y);
    // In cell units: about 1 px at the paper's 10 × 10 size.
    let stroke = 0.015;

    writeln!(out, r#"<?xml version="1.0" encoding="UTF-8"?>"#)?;
    writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{:.0}" height="{:.0}" viewBox="{} {} {} {}">"#,
        (w + 2.0 * margin) * pixels_per_unit,
        (h + 2.0 * margin) * pixels_per_unit,
        num(-margin),
        num(-margin),
        num(w + 2.0 * margin),
        num(h + 2.0 * margin),
    )?;
    writeln!(
        out,
        "<title>polypack sample {} × {}, seed {}</title>",
        sample.spec.nx, sample.spec.ny, sample.spec.seed
    )?;
    writeln!(
        out,
        r##"<g stroke="#333333" stroke-width="{}" stroke-linejoin="round">"##,
        num(stroke)
    )?;
    let mut points = String::new();
    for k in 0..sample.len() {
        points.clear();
        for (n, v) in sample.world_vertices(k).iter().enumerate() {
            let (x, y) = flip(v);
            if n > 0 {
                points.push(' ');
            }
            points.push_str(&num(x));
            points.push(',');
            points.push_str(&num(y));
        }
        writeln!(
            out,
            r#"<polygon points="{points}" fill="{}"/>"#,
            cell_colour(k)
        )?;
    }
    writeln!(out, "</g>")?;
    writeln!(
        out,
        r##"<rect x="0" y="0" width="{}" height="{}" fill="none" stroke="#000000" stroke-width="{}"/>"##,
        num(w),
        num(h),
        num(2.0 * stroke)
    )?;
    writeln!(out, r##"<g fill="#202020">"##)?;
    let radius = num(0.04);
    for g in &sample.generators {
        let (x, y) = flip(g);
        writeln!(
            out,
            r#"<circle cx="{}" cy="{}" r="{radius}"/>"#,
            num(x),
            num(y)
        )?;
    }
    writeln!(out, "</g>")?;
    writeln!(out, "</svg>")
}

/// A coordinate to 1e-5 of a cell, without trailing zeros.
fn num(x: Real) -> String {
    let s = format!("{x:.5}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A light colour for cell `k`: hues spread by the golden angle, so neighbours (k ± 1, k ± nx)
/// rarely look alike.
fn cell_colour(k: usize) -> String {
    let hue = (k as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, l) = (0.55, 0.84);
    let c = (1.0 - (2.0 * l - 1.0_f64).abs()) * s;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", byte(r), byte(g), byte(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::SampleSpec;

    #[test]
    fn numbers_are_short() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(-0.000001), "0");
        assert_eq!(num(1.234567891), "1.23457");
    }

    #[test]
    fn colours_are_light_hex() {
        for k in 0..50 {
            let c = cell_colour(k);
            assert_eq!(c.len(), 7);
            let v = u32::from_str_radix(&c[1..], 16).unwrap();
            let (r, g, b) = (v >> 16, (v >> 8) & 255, v & 255);
            assert!(r.min(g).min(b) > 150, "{c}");
        }
        assert_ne!(cell_colour(0), cell_colour(1));
    }

    #[test]
    fn one_polygon_and_one_dot_per_cell_with_y_up() {
        let s = Sample::generate(&SampleSpec {
            nx: 3,
            ny: 2,
            seed: 4,
        })
        .unwrap();
        let svg = svg_string(&s);
        assert_eq!(svg.matches("<polygon ").count(), 6);
        assert_eq!(svg.matches("<circle ").count(), 6);
        assert!(svg.trim_end().ends_with("</svg>"));
        // The first generator is in the bottom row: drawn in the lower half of the picture.
        let g = s.generators[0];
        assert!(svg.contains(&format!(r#"cx="{}" cy="{}""#, num(g.x), num(2.0 - g.y))));
        assert!(2.0 - g.y > 1.0);
    }
}
