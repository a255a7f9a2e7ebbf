//! Line plots as PNG and SVG (plotters, with the embedded DejaVu Sans font: no system
//! font library is needed), and the standard plots of a run.
//!
//! The font is `assets/DejaVuSans.ttf` (Bitstream Vera license with DejaVu changes in the
//! public domain, which allows redistribution; see `assets/DejaVuSans-LICENSE.txt`).

// NaN-aware comparisons (`!(x > 0.0)` is true for NaN) are deliberate; index loops
// mirror the math.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::log::SimLog;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as `sans-serif` (once).
pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // The embedded font is valid; a failure would only leave labels unrendered.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One line of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// `(x, y)` points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

/// A line plot description.
#[derive(Clone, Debug)]
pub struct LinePlot<'a> {
    /// Title.
    pub title: &'a str,
    /// x-axis label.
    pub x_label: &'a str,
    /// y-axis label.
    pub y_label: &'a str,
    /// Plot log10(y) (non-positive values are clipped to 1e-12 of the largest |y|).
    pub log_y: bool,
    /// Lines.
    pub series: Vec<Series>,
}

/// Error while drawing or writing a plot.
#[derive(Debug)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plot: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

/// Plot size (pixels; the SVG's user units).
const WIDTH: u32 = 1000;
/// Plot size (pixels; the SVG's user units).
const HEIGHT: u32 = 600;

/// Encodes an 8-bit RGB buffer of `WIDTH × HEIGHT` as a PNG file. plotters draws into the
/// buffer; the `png` crate encodes it (plotters' own encoder would pull in the whole
/// `image` crate, about 25 s of a first build on 2 cores, for this one call).
fn write_png(path: &Path, rgb: &[u8]) -> Result<(), String> {
    write_png_sized(path, WIDTH, HEIGHT, true, rgb)
}

/// Encodes an 8-bit image of `width × height` pixels, row-major, as a PNG file: RGB
/// (3 bytes per pixel) when `rgb`, else grey (1 byte per pixel).
///
/// # Errors
/// I/O and encoding errors (also a buffer of the wrong length), as text.
pub fn write_png_sized(
    path: &Path,
    width: u32,
    height: u32,
    rgb: bool,
    data: &[u8],
) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(if rgb {
        png::ColorType::Rgb
    } else {
        png::ColorType::Grayscale
    });
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| e.to_string())?;
    w.write_image_data(data).map_err(|e| e.to_string())?;
    w.finish().map_err(|e| e.to_string())
}

impl LinePlot<'_> {
    /// Writes `<stem>.png` (1000 × 600) and `<stem>.svg`.
    ///
    /// # Errors
    /// Drawing or I/O errors.
    pub fn write(&self, stem: &Path) -> Result<(), PlotError> {
        register_font();
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        {
            let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
            {
                let root =
                    BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
                self.draw(&root)?;
                root.present()
                    .map_err(|e| PlotError(format!("{}: {e}", png.display())))?;
            }
            write_png(&png, &rgb).map_err(|e| PlotError(format!("{}: {e}", png.display())))?;
        }
        {
            let root = SVGBackend::new(&svg, (WIDTH, HEIGHT)).into_drawing_area();
            self.draw(&root)?;
            root.present()
                .map_err(|e| PlotError(format!("{}: {e}", svg.display())))?;
        }
        Ok(())
    }

    fn transformed(&self) -> Vec<(String, Vec<(f64, f64)>)> {
        let ymax = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1.abs()))
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max);
        let floor = if ymax > 0.0 { ymax * 1e-12 } else { 1e-300 };
        self.series
            .iter()
            .map(|s| {
                let pts = s
                    .points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|&(x, y)| {
                        if self.log_y {
                            (x, y.max(floor).log10())
                        } else {
                            (x, y)
                        }
                    })
                    .collect();
                (s.name.clone(), pts)
            })
            .collect()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError(e.to_string());
        root.fill(&WHITE).map_err(e)?;
        let data = self.transformed();
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (_, pts) in &data {
            for &(x, y) in pts {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
        if !(x0 < x1) {
            (x0, x1) = if x0.is_finite() {
                (x0 - 1.0, x0 + 1.0)
            } else {
                (0.0, 1.0)
            };
        }
        if !(y0 < y1) {
            (y0, y1) = if y0.is_finite() {
                (y0 - 1.0, y0 + 1.0)
            } else {
                (0.0, 1.0)
            };
        }
        let pad = 0.05 * (y1 - y0);
        let (y0, y1) = (y0 - pad, y1 + pad);
        let y_label = if self.log_y {
            format!("log10 {}", self.y_label)
        } else {
            self.y_label.to_string()
        };
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(e)?;
        for (k, (name, pts)) in data.into_iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    pts,
                    ShapeStyle::from(&color).stroke_width(2),
                ))
                .map_err(e)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        if self.series.len() > 1 || self.series.iter().any(|s| !s.name.is_empty()) {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 15))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(e)?;
        }
        Ok(())
    }
}

/// Row indices to plot: all rows, or an even subsample of about 3000.
fn rows(log: &SimLog) -> impl Iterator<Item = usize> + '_ {
    let n = log.len();
    let stride = n.div_ceil(3000).max(1);
    (0..n).filter(move |i| i % stride == 0 || *i + 1 == n)
}

/// Writes the standard plots of a run into `dir`, each as PNG and SVG:
/// `image_error` (Δy_i vs t, as the paper's Fig. 6), `parameter_error` (‖θ̂ − θ‖),
/// `lyapunov` (V and its terms, log scale) and `joints` (q_i).
///
/// # Errors
/// Drawing or I/O errors.
pub fn write_run_plots(dir: &Path, log: &SimLog, title: &str) -> Result<(), PlotError> {
    let idx: Vec<usize> = rows(log).collect();
    let series = |name: String, f: &dyn Fn(usize) -> f64| Series {
        name,
        points: idx.iter().map(|&i| (log.t(i), f(i))).collect(),
    };
    let dy: Vec<Series> = (0..log.m)
        .map(|k| series(format!("Δy{k}"), &|i| log.dy(i)[k]))
        .collect();
    LinePlot {
        title: &format!("{title}: image error"),
        x_label: "t (s)",
        y_label: "Δy = y − y_d",
        log_y: false,
        series: dy,
    }
    .write(&dir.join("image_error"))?;
    LinePlot {
        title: &format!("{title}: parameter error"),
        x_label: "t (s)",
        y_label: "‖θ̂ − θ‖",
        log_y: false,
        series: vec![series("‖θ̂ − θ‖".into(), &|i| log.theta_err(i))],
    }
    .write(&dir.join("parameter_error"))?;
    let names = ["V", "½ q̇ᵀHq̇", "½ ΔyᵀZBΔy", "½ ΔθᵀΓΔθ"];
    let v: Vec<Series> = (0..4)
        .map(|k| series(names[k].into(), &|i| log.v(i)[k]))
        .collect();
    LinePlot {
        title: &format!("{title}: Lyapunov function (eq. 24)"),
        x_label: "t (s)",
        y_label: "V",
        log_y: true,
        series: v,
    }
    .write(&dir.join("lyapunov"))?;
    let q: Vec<Series> = (0..log.n)
        .map(|k| series(log.joint_names[k].clone(), &|i| log.q(i)[k]))
        .collect();
    LinePlot {
        title: &format!("{title}: joint angles"),
        x_label: "t (s)",
        y_label: "q (rad)",
        log_y: false,
        series: q,
    }
    .write(&dir.join("joints"))?;
    Ok(())
}

/// Writes `pipelines.png`/`.svg` into `dir`: the image error `max_i |Δy_i|` of the same
/// scenario measured on camera images (`image`) and by the model (`analytic`), against
/// time, log scale, with each run's settling band as a dashed level.
///
/// # Errors
/// Drawing or I/O errors.
pub fn write_pipeline_comparison(
    dir: &Path,
    title: &str,
    image: (&SimLog, f64),
    analytic: (&SimLog, f64),
) -> Result<(), PlotError> {
    let trace = |name: &str, log: &SimLog| Series {
        name: name.into(),
        points: rows(log).map(|i| (log.t(i), log.max_abs_dy(i))).collect(),
    };
    let band = |name: String, log: &SimLog, b: f64| Series {
        name,
        points: vec![(0.0, b), (log.t(log.len().saturating_sub(1)), b)],
    };
    LinePlot {
        title: &format!("{title}: image error, measured on camera images vs by the model"),
        x_label: "t (s)",
        y_label: "max |Δy|",
        log_y: true,
        series: vec![
            trace("image pipeline", image.0),
            trace("analytic pipeline", analytic.0),
            band(
                format!("image settling band {:.1e}", image.1),
                image.0,
                image.1,
            ),
            band(
                format!("analytic settling band {:.1e}", analytic.1),
                analytic.0,
                analytic.1,
            ),
        ],
    }
    .write(&dir.join("pipelines"))
}

/// Writes a run's outputs into `dir` (created if needed): `log.csv`, `summary.json` and
/// the plots of [`write_run_plots`].
///
/// # Errors
/// I/O, JSON or drawing errors, as text naming the file.
pub fn write_run_outputs(
    dir: &Path,
    summary: &crate::log::Summary,
    log: &SimLog,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let csv = dir.join("log.csv");
    log.write_csv_file(&csv)
        .map_err(|e| format!("{}: {e}", csv.display()))?;
    let js = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
    std::fs::write(&js, text + "\n").map_err(|e| format!("{}: {e}", js.display()))?;
    write_run_plots(dir, log, &summary.scenario).map_err(|e| e.to_string())
}
