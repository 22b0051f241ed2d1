//! Figures as SVG and PNG: generic x–y charts from which the paper's figures are composed.
//!
//! Text in the PNG is drawn by plotters' pure-Rust `ab_glyph` rasteriser with a font compiled
//! into the binary, a subset of DejaVu Sans (`assets/fonts/`, Bitstream Vera and Arev licenses,
//! 123 kB), so a figure needs neither a system font nor fontconfig and looks the same on every
//! machine. The SVG names the family `sans-serif` and leaves the font to the viewer.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

/// The bundled font; `assets/fonts/README.md` says where it comes from and how it was cut.
static FONT: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/fonts/DejaVuSans-subset.ttf"
));
const FONT_FILE: &str = "assets/fonts/DejaVuSans-subset.ttf";
const FAMILY: &str = "sans-serif";

/// Pixel size of one panel; a grid is `columns` × rows of them.
pub const PANEL_SIZE: (u32, u32) = (800, 600);

const MARGIN: u32 = 18;
const TITLE_GAP: u32 = 6;
const X_LABEL_AREA: u32 = 60;
const Y_LABEL_AREA: u32 = 88;
const MAX_TICKS: usize = 7;
const TITLE_SIZE: f64 = 26.0;
const AXIS_LABEL_SIZE: f64 = 20.0;
const TICK_SIZE: f64 = 16.0;
const LEGEND_SIZE: f64 = 16.0;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode the PNG {path}: {source}")]
    Png {
        path: PathBuf,
        source: png::EncodingError,
    },
    #[error("cannot draw {path}: {message}")]
    Draw { path: PathBuf, message: String },
    #[error(
        "cannot load the bundled font {FONT_FILE} (compiled into the binary): not a valid font"
    )]
    Font,
    #[error("invalid {axis} range ({lo}, {hi}) in chart {title:?} for {path}: need finite lo < hi")]
    InvalidRange {
        path: PathBuf,
        title: String,
        axis: &'static str,
        lo: f64,
        hi: f64,
    },
    #[error("cannot lay out {charts} charts in {columns} columns for {path}")]
    EmptyGrid {
        path: PathBuf,
        charts: usize,
        columns: usize,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    Dashed,
    Points,
    LinePoints,
}

/// One named curve or point set. Non-finite points are skipped; a line breaks at them.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Self {
            name: name.into(),
            points,
            style,
        }
    }
}

/// One panel. Ranges left `None` fit the finite data with a 5 % pad.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// One unit is as long on x as on y (envelopes in stress or strain space): the plotting
    /// area is square and the shorter range is widened about its centre to the longer one.
    pub equal_aspect: bool,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
}

impl Chart {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    pub fn with_series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }
}

/// Writes `<stem>.svg` and `<stem>.png` (e.g. stem = out/fig6_envelope), creating the parent
/// directory if needed; returns both paths.
pub fn write(chart: &Chart, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    write_grid(std::slice::from_ref(chart), 1, stem)
}

/// Writes several charts as one figure, `columns` panels per row, left to right then top to
/// bottom (e.g. the stress-space and strain-space envelopes of Fig. 6 side by side).
pub fn write_grid(
    charts: &[Chart],
    columns: usize,
    stem: &Path,
) -> Result<[PathBuf; 2], PlotError> {
    render(charts, columns, stem).map(|(paths, _)| paths)
}

/// What was drawn in one panel, for tests.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PanelLayout {
    x_range: (f64, f64),
    y_range: (f64, f64),
    plot_pixels: (u32, u32),
}

fn render(
    charts: &[Chart],
    columns: usize,
    stem: &Path,
) -> Result<([PathBuf; 2], Vec<PanelLayout>), PlotError> {
    let svg_path = with_suffix(stem, "svg");
    let png_path = with_suffix(stem, "png");
    if charts.is_empty() || columns == 0 {
        return Err(PlotError::EmptyGrid {
            path: svg_path,
            charts: charts.len(),
            columns,
        });
    }
    let ranges = charts
        .iter()
        .map(|chart| plot_ranges(chart, &svg_path))
        .collect::<Result<Vec<_>, _>>()?;
    register_bundled_font()?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }

    let columns = columns.min(charts.len());
    let rows = charts.len().div_ceil(columns);
    let size = (PANEL_SIZE.0 * columns as u32, PANEL_SIZE.1 * rows as u32);

    let mut svg = String::new();
    let layout = {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_grid(&root, charts, &ranges, (rows, columns))
            .and_then(|layout| root.present().map(|()| layout))
            .map_err(|e| PlotError::Draw {
                path: svg_path.clone(),
                message: e.to_string(),
            })?
    };
    std::fs::write(&svg_path, svg).map_err(|source| PlotError::Io {
        path: svg_path.clone(),
        source,
    })?;

    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw_grid(&root, charts, &ranges, (rows, columns))
            .and_then(|_| root.present())
            .map_err(|e| PlotError::Draw {
                path: png_path.clone(),
                message: e.to_string(),
            })?;
    }
    write_png(&png_path, size, &rgb)?;
    Ok(([svg_path, png_path], layout))
}

fn with_suffix(stem: &Path, extension: &str) -> PathBuf {
    // Appended, not `with_extension`: a stem like `fig6_q0.5` keeps its dot.
    let mut name = stem.as_os_str().to_owned();
    name.push(".");
    name.push(extension);
    PathBuf::from(name)
}

fn register_bundled_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    // Bold and italic requests fall back to this one face.
    let ok = *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(PlotError::Font) }
}

fn write_png(path: &Path, (width, height): (u32, u32), rgb: &[u8]) -> Result<(), PlotError> {
    let io_error = |source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    };
    let png_error = |source| PlotError::Png {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io_error)?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(png_error)?;
    writer.write_image_data(rgb).map_err(png_error)?;
    writer.finish().map_err(png_error)
}

/// (x range, y range), each (lo, hi).
type AxisRanges = ((f64, f64), (f64, f64));

/// The x and y ranges a chart is drawn with.
fn plot_ranges(chart: &Chart, path: &Path) -> Result<AxisRanges, PlotError> {
    let finite: Vec<(f64, f64)> = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let axis =
        |given: Option<(f64, f64)>, name: &'static str, coordinate: fn(&(f64, f64)) -> f64| {
            match given {
                Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo < hi => Ok((lo, hi)),
                Some((lo, hi)) => Err(PlotError::InvalidRange {
                    path: path.to_path_buf(),
                    title: chart.title.clone(),
                    axis: name,
                    lo,
                    hi,
                }),
                None => Ok(padded(finite.iter().map(coordinate))),
            }
        };
    let mut x = axis(chart.x_range, "x", |p| p.0)?;
    let mut y = axis(chart.y_range, "y", |p| p.1)?;
    if chart.equal_aspect {
        let span = (x.1 - x.0).max(y.1 - y.0);
        let widen = |(lo, hi): (f64, f64)| {
            let centre = 0.5 * (lo + hi);
            (centre - 0.5 * span, centre + 0.5 * span)
        };
        x = widen(x);
        y = widen(y);
    }
    Ok((x, y))
}

/// [min, max] of `values` widened by 5 % each side; a single value gets ±10 % of itself
/// (±1 for zero), and no value at all gives [0, 1].
fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    // Spans below ~1e-12 of the values are rounding noise: treat them as one value.
    if span <= 1e-12 * lo.abs().max(hi.abs()) {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - pad, hi + pad);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

fn draw_grid<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    charts: &[Chart],
    ranges: &[AxisRanges],
    (rows, columns): (usize, usize),
) -> Result<Vec<PanelLayout>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let panels = root.split_evenly((rows, columns));
    charts
        .iter()
        .zip(ranges)
        .zip(&panels)
        .map(|((chart, range), panel)| draw_chart(panel, chart, *range))
        .collect()
}

fn draw_chart<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    chart: &Chart,
    (x_range, y_range): AxisRanges,
) -> Result<PanelLayout, DrawingAreaErrorKind<DB::ErrorType>> {
    let area = if chart.title.is_empty() {
        panel.clone()
    } else {
        panel
            .margin(TITLE_GAP, 0, 0, 0)
            .titled(&chart.title, (FAMILY, TITLE_SIZE))?
    };
    let (width, height) = area.dim_in_pixel();
    let plot_width = width.saturating_sub(2 * MARGIN + Y_LABEL_AREA);
    let plot_height = height.saturating_sub(2 * MARGIN + X_LABEL_AREA);
    let (mut left, mut right, mut top, mut bottom) = (MARGIN, MARGIN, MARGIN, MARGIN);
    if chart.equal_aspect {
        // Square plotting area, centred in the panel.
        if plot_width > plot_height {
            let extra = plot_width - plot_height;
            left += extra / 2;
            right += extra - extra / 2;
        } else {
            let extra = plot_height - plot_width;
            top += extra / 2;
            bottom += extra - extra / 2;
        }
    }
    let mut context = ChartBuilder::on(&area)
        .margin_left(left)
        .margin_right(right)
        .margin_top(top)
        .margin_bottom(bottom)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;

    let x_format = TickFormat::new(x_range, MAX_TICKS);
    let y_format = TickFormat::new(y_range, MAX_TICKS);
    let x_labeller = |v: &f64| x_format.label(*v);
    let y_labeller = |v: &f64| y_format.label(*v);
    context
        .configure_mesh()
        .x_labels(MAX_TICKS)
        .y_labels(MAX_TICKS)
        .x_label_formatter(&x_labeller)
        .y_label_formatter(&y_labeller)
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .label_style((FAMILY, TICK_SIZE))
        .axis_desc_style((FAMILY, AXIS_LABEL_SIZE))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;

    let bounds = Bounds {
        x: x_range,
        y: y_range,
    };
    for (index, series) in chart.series.iter().enumerate() {
        draw_series(&mut context, series, series_color(index), &bounds)?;
    }
    if chart.series.iter().any(|s| !s.name.is_empty()) {
        context
            .configure_series_labels()
            .position(legend_corner(chart, &bounds))
            .label_font((FAMILY, LEGEND_SIZE))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(120, 120, 120))
            .draw()?;
    }
    let plot_pixels = context.plotting_area().dim_in_pixel();
    Ok(PanelLayout {
        x_range,
        y_range,
        plot_pixels,
    })
}

type Context<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn draw_series<'a, DB: DrawingBackend + 'a>(
    context: &mut Context<'a, DB>,
    series: &Series,
    color: RGBColor,
    bounds: &Bounds,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let line = ShapeStyle {
        color: color.to_rgba(),
        filled: false,
        stroke_width: 2,
    };
    let marker = color.filled();
    let segments = bounds.clip_polyline(&series.points);
    let points: Vec<(f64, f64)> = series
        .points
        .iter()
        .copied()
        .filter(|p| bounds.contains(*p))
        .collect();
    let anno = match series.style {
        Style::Line => {
            context.draw_series(segments.iter().map(|s| PathElement::new(s.clone(), line)))?
        }
        Style::Dashed => context.draw_series(
            segments
                .iter()
                .map(|s| DashedPathElement::new(s.clone(), 9, 6, line)),
        )?,
        Style::Points => context.draw_series(points.iter().map(|p| Circle::new(*p, 3, marker)))?,
        Style::LinePoints => {
            context.draw_series(segments.iter().map(|s| PathElement::new(s.clone(), line)))?;
            context.draw_series(points.iter().map(|p| Circle::new(*p, 3, marker)))?
        }
    };
    if series.name.is_empty() {
        return Ok(());
    }
    let anno = anno.label(series.name.as_str());
    match series.style {
        Style::Line => anno.legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], line)),
        Style::Dashed => {
            anno.legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, line))
        }
        Style::Points => anno.legend(move |(x, y)| Circle::new((x + 12, y), 3, marker)),
        Style::LinePoints => anno.legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + PathElement::new([(0, 0), (24, 0)], line)
                + Circle::new((12, 0), 3, marker)
        }),
    };
    Ok(())
}

/// The i-th series colour: Tableau 10, then golden-angle hues.
fn series_color(index: usize) -> RGBColor {
    const TABLEAU: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    if let Some(&(r, g, b)) = TABLEAU.get(index) {
        return RGBColor(r, g, b);
    }
    let hue = (index as f64 * 0.618_033_988_749_895).fract();
    let (r, g, b) = HSLColor(hue, 0.65, 0.45).rgb();
    RGBColor(r, g, b)
}

/// The legend goes in the corner quarter that holds the fewest data points.
fn legend_corner(chart: &Chart, bounds: &Bounds) -> SeriesLabelPosition {
    let mut counts = [0usize; 4];
    let mid_x = 0.5 * (bounds.x.0 + bounds.x.1);
    let mid_y = 0.5 * (bounds.y.0 + bounds.y.1);
    for &(x, y) in chart.series.iter().flat_map(|s| &s.points) {
        if bounds.contains((x, y)) {
            counts[usize::from(x < mid_x) + 2 * usize::from(y < mid_y)] += 1;
        }
    }
    // Index: 0 upper right, 1 upper left, 2 lower right, 3 lower left; ties keep upper right.
    let best = (0..4).min_by_key(|i| counts[*i]).unwrap_or(0);
    match best {
        0 => SeriesLabelPosition::UpperRight,
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        _ => SeriesLabelPosition::LowerLeft,
    }
}

/// The plotted rectangle in data coordinates. plotters clamps out-of-range coordinates onto
/// the border, so everything is clipped here first.
struct Bounds {
    x: (f64, f64),
    y: (f64, f64),
}

impl Bounds {
    fn contains(&self, (x, y): (f64, f64)) -> bool {
        (self.x.0..=self.x.1).contains(&x) && (self.y.0..=self.y.1).contains(&y)
    }

    /// The visible pieces of a polyline: broken at non-finite points and clipped to the
    /// rectangle (Liang–Barsky, segment by segment).
    fn clip_polyline(&self, points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
        let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut current: Vec<(f64, f64)> = Vec::new();
        let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let mut flush = |current: &mut Vec<(f64, f64)>| {
            if !current.is_empty() {
                pieces.push(std::mem::take(current));
            }
        };
        let mut previous: Option<(f64, f64)> = None;
        for &p in points {
            if !finite(&p) {
                flush(&mut current);
                previous = None;
                continue;
            }
            match previous {
                None => {
                    if self.contains(p) {
                        current.push(p);
                    }
                }
                Some(a) => match self.clip_segment(a, p) {
                    Some((start, end)) => {
                        if current.last() != Some(&start) {
                            flush(&mut current);
                            current.push(start);
                        }
                        current.push(end);
                        if end != p {
                            flush(&mut current);
                        }
                    }
                    None => flush(&mut current),
                },
            }
            previous = Some(p);
        }
        flush(&mut current);
        pieces
    }

    fn clip_segment(&self, a: (f64, f64), b: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (p, q) in [
            (-dx, a.0 - self.x.0),
            (dx, self.x.1 - a.0),
            (-dy, a.1 - self.y.0),
            (dy, self.y.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let t = q / p;
                if p < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if t0 > t1 {
            return None;
        }
        let at = |t: f64| {
            if t == 0.0 {
                a
            } else if t == 1.0 {
                b
            } else {
                (a.0 + t * dx, a.1 + t * dy)
            }
        };
        Some((at(t0), at(t1)))
    }
}

/// Tick labels with as many digits as the tick spacing needs; scientific notation for axes
/// whose values are all tiny or huge (strains ~1e-6, moduli ~1e5).
struct TickFormat {
    scientific: bool,
    /// Decimals (fixed) or mantissa decimals (scientific).
    digits: usize,
    /// Below this a label reads 0, so rounding noise never prints as 1e-22.
    zero: f64,
}

impl TickFormat {
    fn new((lo, hi): (f64, f64), max_ticks: usize) -> Self {
        // The ticks the mesh will label: plotters' own choice for this range.
        let ticks = RangedCoordf64::from(lo..hi).key_points(max_ticks);
        let step = ticks
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let step = if step.is_finite() && step > 0.0 {
            step
        } else {
            (hi - lo).abs().max(f64::MIN_POSITIVE)
        };
        let magnitude = lo.abs().max(hi.abs());
        let step_exponent = step.log10().floor();
        let scientific = !(1e-3..1e5).contains(&magnitude);
        let digits = if scientific {
            (magnitude.log10().floor() - step_exponent).max(0.0)
        } else {
            (-step_exponent).max(0.0)
        };
        Self {
            scientific,
            digits: digits.min(12.0) as usize,
            zero: 1e-6 * step,
        }
    }

    fn label(&self, v: f64) -> String {
        if v.abs() < self.zero {
            "0".to_string()
        } else if self.scientific {
            format!("{:.*e}", self.digits, v)
        } else {
            format!("{:.*}", self.digits, v)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn envelope(radius: f64, n: usize) -> Vec<(f64, f64)> {
        (0..=n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64;
                (radius * 2.0 * t.cos(), radius * t.sin())
            })
            .collect()
    }

    fn sample_chart() -> Chart {
        Chart::new("Strain envelope", "dε_v", "dε_γ")
            .with_series(Series::new(
                "load & unload <1>",
                envelope(2e-6, 60),
                Style::Line,
            ))
            .with_series(Series::new("plastic", envelope(1e-6, 40), Style::Dashed))
            .with_series(Series::new(
                "probes",
                vec![(1e-6, 0.5e-6), (f64::NAN, 1.0), (-1e-6, -0.5e-6)],
                Style::Points,
            ))
            .with_series(Series::new(
                "fit",
                vec![(-3e-6, -1e-6), (0.0, f64::INFINITY), (3e-6, 1e-6)],
                Style::LinePoints,
            ))
    }

    /// (width, height) from a PNG's IHDR, after checking the signature.
    fn png_header_size(bytes: &[u8]) -> (u32, u32) {
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    }

    /// Decoded RGB pixels that are neither white nor near-grey: drawn series.
    fn coloured_pixels(path: &Path) -> usize {
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf[..info.buffer_size()]
            .chunks(3)
            .filter(|p| {
                let (max, min) = (p.iter().max().unwrap(), p.iter().min().unwrap());
                max - min > 40
            })
            .count()
    }

    /// Every start tag is closed in order: enough of an XML parse to catch a broken file.
    fn assert_well_formed_svg(text: &str) {
        let mut open: Vec<String> = Vec::new();
        let mut rest = text;
        while let Some(start) = rest.find('<') {
            let end = rest[start..].find('>').expect("unclosed tag") + start;
            let tag = &rest[start + 1..end];
            rest = &rest[end + 1..];
            if tag.starts_with('?') || tag.starts_with('!') {
                continue;
            }
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(
                    open.pop().as_deref(),
                    Some(name.trim()),
                    "mismatched </{name}>"
                );
            } else if !tag.ends_with('/') {
                let name = tag.split_whitespace().next().expect("empty tag");
                open.push(name.to_string());
            }
        }
        assert!(open.is_empty(), "unclosed {open:?}");
        assert!(text.contains("<svg"), "no <svg> element");
    }

    #[test]
    fn write_produces_svg_with_series_names_and_a_drawn_png() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("nested/fig6_envelope");
        let [svg, png] = write(&sample_chart(), &stem).unwrap();
        assert_eq!(svg, dir.path().join("nested/fig6_envelope.svg"));
        assert_eq!(png, dir.path().join("nested/fig6_envelope.png"));

        let text = std::fs::read_to_string(&svg).unwrap();
        assert_well_formed_svg(&text);
        for name in [
            "load &amp; unload &lt;1&gt;",
            "plastic",
            "probes",
            "fit",
            "Strain envelope",
        ] {
            assert!(text.contains(name), "SVG lacks {name:?}");
        }
        // Strain-sized axes get scientific tick labels.
        assert!(text.contains("e-6"), "no scientific tick labels");

        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(png_header_size(&bytes), PANEL_SIZE);
        assert!(coloured_pixels(&png) > 500, "the series were not drawn");
    }

    #[test]
    fn png_text_is_rendered_with_the_bundled_font() {
        // Only black text on white: any dark pixel is a glyph (the mesh is light grey).
        let dir = tempfile::tempdir().unwrap();
        let chart = Chart {
            title: "Title only".into(),
            ..Chart::default()
        };
        let [_, png] = write(&chart, &dir.path().join("text")).unwrap();
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut buf).unwrap();
        // The title band, above the plotting area.
        let title_band = &buf[..PANEL_SIZE.0 as usize * 3 * 40];
        let dark = title_band
            .chunks(3)
            .filter(|p| p.iter().all(|c| *c < 100))
            .count();
        assert!(dark > 50, "no title glyphs in the PNG ({dark} dark pixels)");
    }

    #[test]
    fn grid_lays_panels_out_in_rows_and_columns() {
        let dir = tempfile::tempdir().unwrap();
        let mut stress = sample_chart();
        stress.title = "Stress space".into();
        stress.equal_aspect = true;
        let charts = vec![stress, sample_chart(), Chart::new("Empty", "x", "y")];
        let ([svg, png], layout) = render(&charts, 2, &dir.path().join("grid.v2")).unwrap();
        assert!(svg.ends_with("grid.v2.svg"));
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(
            png_header_size(&bytes),
            (2 * PANEL_SIZE.0, 2 * PANEL_SIZE.1)
        );
        assert_eq!(layout.len(), 3);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert_well_formed_svg(&text);
        assert!(text.contains("Stress space") && text.contains("Empty"));
    }

    #[test]
    fn equal_aspect_gives_equal_spans_and_a_square_plotting_area() {
        let dir = tempfile::tempdir().unwrap();
        let mut chart = sample_chart();
        chart.equal_aspect = true;
        let (_, layout) = render(&[chart.clone()], 1, &dir.path().join("square")).unwrap();
        let PanelLayout {
            x_range,
            y_range,
            plot_pixels,
        } = layout[0];
        let (x_span, y_span) = (x_range.1 - x_range.0, y_range.1 - y_range.0);
        assert!(
            (x_span - y_span).abs() <= 1e-12 * x_span,
            "{x_range:?} vs {y_range:?}"
        );
        // The data are twice as wide as tall: x keeps its padded span, y is widened to it.
        assert!((x_span - 1.1 * 8e-6).abs() < 1e-15, "{x_span}");
        assert!(
            plot_pixels.0.abs_diff(plot_pixels.1) <= 1,
            "{plot_pixels:?}"
        );

        chart.equal_aspect = false;
        let (_, layout) = render(&[chart], 1, &dir.path().join("free")).unwrap();
        let (x, y) = (layout[0].x_range, layout[0].y_range);
        assert!((x.1 - x.0) > 1.5 * (y.1 - y.0));
    }

    #[test]
    fn empty_single_point_and_all_nan_charts_draw() {
        let dir = tempfile::tempdir().unwrap();
        let charts = [
            Chart::new("no series", "x", "y"),
            Chart::new("empty series", "x", "y").with_series(Series::new(
                "none",
                vec![],
                Style::Line,
            )),
            Chart::new("one point", "x", "y").with_series(Series::new(
                "p",
                vec![(3e-7, 0.0)],
                Style::LinePoints,
            )),
            Chart::new("all NaN", "x", "y").with_series(Series::new(
                "nan",
                vec![(f64::NAN, 1.0), (2.0, f64::NAN)],
                Style::Dashed,
            )),
        ];
        for (i, chart) in charts.iter().enumerate() {
            let stem = dir.path().join(format!("c{i}"));
            let [svg, png] = write(chart, &stem).unwrap();
            assert!(std::fs::read_to_string(svg).unwrap().contains(&chart.title));
            assert_eq!(png_header_size(&std::fs::read(png).unwrap()), PANEL_SIZE);
        }
        assert_eq!(
            plot_ranges(&charts[0], Path::new("x")).unwrap(),
            ((0.0, 1.0), (0.0, 1.0))
        );
        let ((x0, x1), (y0, y1)) = plot_ranges(&charts[2], Path::new("x")).unwrap();
        assert!(x0 < 3e-7 && 3e-7 < x1 && x1 - x0 < 1e-7);
        assert!(y0 < 0.0 && 0.0 < y1);
    }

    #[test]
    fn explicit_ranges_are_kept_and_bad_ones_rejected() {
        let mut chart = sample_chart();
        chart.x_range = Some((-1e-6, 1e-6));
        chart.y_range = Some((0.0, 5e-7));
        assert_eq!(
            plot_ranges(&chart, Path::new("f")).unwrap(),
            ((-1e-6, 1e-6), (0.0, 5e-7))
        );
        let dir = tempfile::tempdir().unwrap();
        write(&chart, &dir.path().join("zoom")).unwrap();

        chart.y_range = Some((1.0, 1.0));
        let error = write(&chart, &dir.path().join("bad")).unwrap_err();
        assert!(matches!(error, PlotError::InvalidRange { axis: "y", .. }));
        assert!(error.to_string().contains("bad.svg"), "{error}");
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("not_a_dir");
        std::fs::write(&blocker, b"").unwrap();
        let error = write(&sample_chart(), &blocker.join("fig")).unwrap_err();
        assert!(matches!(error, PlotError::Io { .. }));
        assert!(error.to_string().contains("not_a_dir"), "{error}");

        let error = write_grid(&[], 2, &dir.path().join("none")).unwrap_err();
        assert!(matches!(error, PlotError::EmptyGrid { charts: 0, .. }));
    }

    #[test]
    fn series_colours_are_distinct() {
        let colours: Vec<(u8, u8, u8)> = (0..24)
            .map(|i| {
                let c = series_color(i);
                (c.0, c.1, c.2)
            })
            .collect();
        for (i, a) in colours.iter().enumerate() {
            for b in &colours[..i] {
                assert_ne!(a, b);
            }
        }
    }

    #[test]
    fn tick_labels_suit_the_axis_scale() {
        let strain = TickFormat::new((-2.2e-6, 2.2e-6), MAX_TICKS);
        assert_eq!(strain.label(1e-6), "1e-6");
        assert_eq!(strain.label(-2e-6), "-2e-6");
        assert_eq!(strain.label(1e-22), "0");
        let fine = TickFormat::new((1.0e-6, 1.3e-6), MAX_TICKS);
        assert_eq!(fine.label(1.05e-6), "1.05e-6");
        let angle = TickFormat::new((0.0, 0.9), MAX_TICKS);
        assert_eq!(angle.label(0.2), "0.2");
        let stress = TickFormat::new((0.0, 250.0), MAX_TICKS);
        assert_eq!(stress.label(100.0), "100");
        let modulus = TickFormat::new((0.0, 3e5), MAX_TICKS);
        assert_eq!(modulus.label(1e5), "1.0e5");
    }

    #[test]
    fn lines_are_clipped_to_the_plotted_rectangle() {
        let bounds = Bounds {
            x: (0.0, 1.0),
            y: (0.0, 1.0),
        };
        let pieces = bounds.clip_polyline(&[
            (-1.0, 0.5),
            (0.5, 0.5),
            (0.5, 2.0),
            (f64::NAN, 0.0),
            (0.2, 0.2),
            (0.8, 0.8),
        ]);
        assert_eq!(
            pieces,
            vec![
                vec![(0.0, 0.5), (0.5, 0.5), (0.5, 1.0)],
                vec![(0.2, 0.2), (0.8, 0.8)]
            ]
        );
    }
}
