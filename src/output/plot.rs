//! Figures with plotters, PNG or SVG by the file's extension: the optimisation front, time
//! responses, speed sweeps and frequency responses. Text uses the embedded DejaVu Sans, so
//! figures render the same on a machine without fonts.

use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::element::ComposedElement;
use plotters::prelude::*;
use std::path::Path;

const WIDTH: u32 = 1400;

/// Something that draws itself onto a drawing area of any backend.
pub trait Figure {
    /// Height (px) at the standard width.
    fn height(&self) -> u32;
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        );
    });
}

/// A figure's file format, from its path's extension.
enum Format {
    Png,
    Svg,
}

impl Format {
    fn of(path: &Path) -> std::result::Result<Self, String> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Self::Png),
            Some("svg") => Ok(Self::Svg),
            _ => Err("the file name must end in .png or .svg".into()),
        }
    }
}

/// Checks, before any work, that `path` names a format [`render`] draws; `flag` names the
/// option in the error.
pub fn check_path(flag: &str, path: &Path) -> Result<()> {
    Format::of(path).map(|_| ()).map_err(|e| Error::File {
        path: path.into(),
        message: format!("{flag}: {e}"),
    })
}

/// Renders `fig` to `path`: `.png` or `.svg`.
pub fn render(fig: &impl Figure, path: &Path) -> Result<()> {
    register_font();
    let err = |e: String| Error::File {
        path: path.into(),
        message: format!("cannot draw the figure: {e}"),
    };
    let format = Format::of(path).map_err(err)?;
    let size = (WIDTH, fig.height());
    // Drawn into a temporary file beside `path`, then renamed over it.
    let out = crate::atomic::AtomicFile::create(path)?;
    let target = out.temporary().to_path_buf();
    let drawn = match format {
        Format::Png => {
            let root = BitMapBackend::new(&target, size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            fig.draw(&root).map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))
        }
        Format::Svg => {
            let root = SVGBackend::new(&target, size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            fig.draw(&root).map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))
        }
    };
    drawn?;
    out.commit()
}

/// Padded range of values (non-finite ones ignored).
fn range_of<'a>(values: impl IntoIterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-9)
    };
    (lo - pad, hi + pad)
}

/// Like [`range_of`] with extra room above the data for a legend box.
fn range_with_headroom<'a>(values: impl IntoIterator<Item = &'a f64>, share: f64) -> (f64, f64) {
    let (lo, hi) = range_of(values);
    (lo, hi + share * (hi - lo))
}

/// The legend box every figure uses.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_size: u32,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", font_size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

/// A solid line's legend key.
fn line_key(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
}

/// Two dashes, the legend key of a dashed line.
type DashedKey<DB> =
    ComposedElement<(i32, i32), DB, PathElement<(i32, i32)>, PathElement<(i32, i32)>>;

/// A dashed line's legend key: two dashes in `style`, as wide as [`line_key`]'s line.
fn dashed_key<DB: DrawingBackend>(style: ShapeStyle) -> impl Fn((i32, i32)) -> DashedKey<DB> {
    move |(x, y)| {
        EmptyElement::at((0, 0))
            + PathElement::new(vec![(x, y), (x + 9, y)], style)
            + PathElement::new(vec![(x + 15, y), (x + 24, y)], style)
    }
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The optimisation front in key 2-D projections, classical and min-a_wh designs marked.
pub struct FrontFigure {
    pub title: String,
    /// Axis names (metric, unit) and, for each front member, the values.
    pub axes: Vec<(String, String)>,
    pub front: Vec<Vec<f64>>,
    pub classical: Vec<f64>,
    pub best: Vec<f64>,
    /// Pairs of axis indices to plot.
    pub pairs: Vec<(usize, usize)>,
    /// (axis index, upper limit) of the constrained axes, in the axis's unit: a panel whose y
    /// axis is one draws the limit as a dashed line, inside its range.
    pub limits: Vec<(usize, f64)>,
}

impl Figure for FrontFigure {
    fn height(&self) -> u32 {
        1000
    }
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let root = root.titled(&self.title, ("sans-serif", 30))?;
        let cols = 2;
        let rows = self.pairs.len().div_ceil(cols);
        let panels = root.split_evenly((rows, cols));
        for (panel, &(xi, yi)) in panels.iter().zip(&self.pairs) {
            let xs: Vec<f64> = self
                .front
                .iter()
                .map(|p| p[xi])
                .chain([self.classical[xi]])
                .collect();
            let limit = self.limits.iter().find(|l| l.0 == yi).map(|l| l.1);
            let ys: Vec<f64> = self
                .front
                .iter()
                .map(|p| p[yi])
                .chain([self.classical[yi]])
                .chain(limit)
                .collect();
            let (x0, x1) = range_of(&xs);
            let (y0, y1) = range_with_headroom(&ys, 0.35);
            let mut chart = ChartBuilder::on(panel)
                .margin(18)
                .x_label_area_size(50)
                .y_label_area_size(80)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc(format!("{} ({})", self.axes[xi].0, self.axes[xi].1))
                .y_desc(format!("{} ({})", self.axes[yi].0, self.axes[yi].1))
                .label_style(("sans-serif", 18))
                .axis_desc_style(("sans-serif", 20))
                .draw()?;
            chart
                .draw_series(
                    self.front
                        .iter()
                        .map(|p| Circle::new((p[xi], p[yi]), 4, PALETTE[0].mix(0.7).filled())),
                )?
                .label("Pareto front")
                .legend(|(x, y)| Circle::new((x, y), 5, PALETTE[0].filled()));
            chart
                .draw_series([TriangleMarker::new(
                    (self.classical[xi], self.classical[yi]),
                    10,
                    PALETTE[1].filled(),
                )])?
                .label("classical design")
                .legend(|(x, y)| TriangleMarker::new((x, y), 8, PALETTE[1].filled()));
            chart
                .draw_series([Cross::new(
                    (self.best[xi], self.best[yi]),
                    10,
                    PALETTE[2].stroke_width(4),
                )])?
                .label("min a_wh design")
                .legend(|(x, y)| Cross::new((x, y), 7, PALETTE[2].stroke_width(3)));
            if let Some(limit) = limit {
                let style = RGBColor(90, 90, 90).stroke_width(2);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(x0, limit), (x1, limit)],
                        8,
                        5,
                        style,
                    ))?
                    .label(format!("limit {limit} {}", self.axes[yi].1))
                    .legend(dashed_key(style));
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 18)?;
        }
        Ok(())
    }
}

/// Time responses: one panel per signal, one line per design.
pub struct TimeFigure {
    pub title: String,
    pub t: Vec<f64>,
    /// (panel caption, axis label, unit) per panel.
    pub signals: Vec<(String, String, String)>,
    /// (design label, series per signal).
    pub designs: Vec<(String, Vec<Vec<f64>>)>,
}

impl Figure for TimeFigure {
    fn height(&self) -> u32 {
        290 * self.signals.len() as u32 + 60
    }
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let root = root.titled(&self.title, ("sans-serif", 28))?;
        let panels = root.split_evenly((self.signals.len(), 1));
        let (t0, t1) = (
            self.t.first().copied().unwrap_or(0.0),
            self.t.last().copied().unwrap_or(1.0),
        );
        for (k, panel) in panels.iter().enumerate() {
            let headroom = if k == 0 { 0.45 } else { 0.0 };
            let (y0, y1) =
                range_with_headroom(self.designs.iter().flat_map(|d| d.1[k].iter()), headroom);
            let mut chart = ChartBuilder::on(panel)
                .margin(12)
                .caption(&self.signals[k].0, ("sans-serif", 20))
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d(t0..t1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc(format!("{} ({})", self.signals[k].1, self.signals[k].2))
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 19))
                .draw()?;
            for (i, (label, series)) in self.designs.iter().enumerate() {
                let color = PALETTE[i % PALETTE.len()];
                chart
                    .draw_series(LineSeries::new(
                        self.t.iter().zip(&series[k]).map(|(&t, &y)| (t, y)),
                        color.stroke_width(2),
                    ))?
                    .label(label.as_str())
                    .legend(line_key(color));
            }
            if k == 0 {
                draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 17)?;
            }
        }
        Ok(())
    }
}

/// Metric against speed with ±1 standard deviation bars, one line per design.
pub struct SweepFigure {
    pub title: String,
    /// (metric name, unit) per panel.
    pub metrics: Vec<(String, String)>,
    pub designs: Vec<SweepSeries>,
}

/// One design's line in a [`SweepFigure`].
pub struct SweepSeries {
    pub label: String,
    /// Speeds (km/h).
    pub speeds: Vec<f64>,
    /// Per panel metric: (means, standard deviations) at each speed.
    pub metrics: Vec<(Vec<f64>, Vec<f64>)>,
}

impl SweepFigure {
    /// Up to this many designs each get a line, error bars and a legend entry; more are drawn
    /// as their spread (a legend of 2 000 labels covers the panel and says nothing).
    pub const LABELLED_DESIGNS: usize = 8;
    /// Up to this many designs the spread view also draws each design's line, faintly.
    const FAINT_LINES: usize = 2_000;

    /// Panel `k` of a sweep of many designs: at each speed the median over the designs of
    /// their seed means, the band between the 10th and 90th percentiles, and (up to
    /// [`Self::FAINT_LINES`] designs) each design's line in light grey.
    fn draw_spread<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut ChartContext<
            'a,
            DB,
            Cartesian2d<
                plotters::coord::types::RangedCoordf64,
                plotters::coord::types::RangedCoordf64,
            >,
        >,
        k: usize,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let n = self.designs.len();
        if n <= Self::FAINT_LINES {
            for d in &self.designs {
                chart.draw_series(LineSeries::new(
                    d.speeds.iter().zip(&d.metrics[k].0).map(|(&x, &y)| (x, y)),
                    RGBColor(120, 120, 120).mix(0.25).stroke_width(1),
                ))?;
            }
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label(format!("each of the {n} designs"))
                .legend(|(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 24, y)],
                        RGBColor(120, 120, 120).stroke_width(2),
                    )
                });
        }
        // Every design of a sweep runs the same speeds; take them from the first.
        let speeds = &self.designs[0].speeds;
        let mut per_speed: Vec<[f64; 3]> = Vec::with_capacity(speeds.len());
        for s in 0..speeds.len() {
            let mut v: Vec<f64> = self
                .designs
                .iter()
                .filter_map(|d| d.metrics[k].0.get(s).copied())
                .filter(|v| v.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            let at = |q: f64| {
                v.get((v.len().saturating_sub(1) as f64 * q).round() as usize)
                    .copied()
            };
            match (at(0.1), at(0.5), at(0.9)) {
                (Some(lo), Some(mid), Some(hi)) => per_speed.push([lo, mid, hi]),
                _ => per_speed.push([f64::NAN; 3]),
            }
        }
        let band = speeds
            .iter()
            .zip(&per_speed)
            .map(|(&x, q)| (x, q[0]))
            .chain(speeds.iter().zip(&per_speed).rev().map(|(&x, q)| (x, q[2])));
        chart
            .draw_series(std::iter::once(Polygon::new(
                band.collect::<Vec<_>>(),
                PALETTE[0].mix(0.25).filled(),
            )))?
            .label("10–90 % of the designs")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 24, y + 6)], PALETTE[0].mix(0.25).filled())
            });
        chart
            .draw_series(
                LineSeries::new(
                    speeds.iter().zip(&per_speed).map(|(&x, q)| (x, q[1])),
                    PALETTE[0].stroke_width(3),
                )
                .point_size(4),
            )?
            .label(format!("median of the {n} designs"))
            .legend(line_key(PALETTE[0]));
        Ok(())
    }
}

impl Figure for SweepFigure {
    fn height(&self) -> u32 {
        380 * self.metrics.len() as u32 + 60
    }
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let root = root.titled(&self.title, ("sans-serif", 28))?;
        let panels = root.split_evenly((self.metrics.len(), 1));
        let (x0, x1) = range_of(self.designs.iter().flat_map(|d| d.speeds.iter()));
        // The spread view draws no error bars, so its range is the means'.
        let bars = if self.designs.len() > SweepFigure::LABELLED_DESIGNS {
            0.0
        } else {
            1.0
        };
        for (k, panel) in panels.iter().enumerate() {
            let lows: Vec<f64> = self
                .designs
                .iter()
                .flat_map(|d| {
                    d.metrics[k]
                        .0
                        .iter()
                        .zip(&d.metrics[k].1)
                        .map(|(m, s)| m - bars * s)
                })
                .collect();
            let highs: Vec<f64> = self
                .designs
                .iter()
                .flat_map(|d| {
                    d.metrics[k]
                        .0
                        .iter()
                        .zip(&d.metrics[k].1)
                        .map(|(m, s)| m + bars * s)
                })
                .collect();
            let (y0, y1) = range_of(lows.iter().chain(&highs));
            let mut chart = ChartBuilder::on(panel)
                .margin(14)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("speed (km/h)")
                .y_desc(format!("{} ({})", self.metrics[k].0, self.metrics[k].1))
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 19))
                .draw()?;
            if self.designs.len() > SweepFigure::LABELLED_DESIGNS {
                self.draw_spread(&mut chart, k)?;
                draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 17)?;
                continue;
            }
            for (
                i,
                SweepSeries {
                    label,
                    speeds,
                    metrics,
                },
            ) in self.designs.iter().enumerate()
            {
                let color = PALETTE[i % PALETTE.len()];
                let (mean, std) = &metrics[k];
                chart
                    .draw_series(
                        LineSeries::new(
                            speeds.iter().zip(mean).map(|(&x, &y)| (x, y)),
                            color.stroke_width(2),
                        )
                        .point_size(4),
                    )?
                    .label(label.as_str())
                    .legend(line_key(color));
                chart.draw_series(speeds.iter().zip(mean.iter().zip(std)).map(
                    |(&x, (&m, &s))| {
                        ErrorBar::new_vertical(x, m - s, m, m + s, color.stroke_width(2), 8)
                    },
                ))?;
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 17)?;
        }
        Ok(())
    }
}

/// Gain against frequency (log–log), one panel per group of outputs.
pub struct ResponseFigure {
    pub title: String,
    pub f: Vec<f64>,
    /// (panel y label, lines).
    pub panels: Vec<(String, Vec<ResponseLine>)>,
}

/// One line of a [`ResponseFigure`].
pub struct ResponseLine {
    pub label: String,
    pub gains: Vec<f64>,
    pub dashed: bool,
    /// Index into the palette: one colour per output.
    pub colour: usize,
}

impl Figure for ResponseFigure {
    fn height(&self) -> u32 {
        480 * self.panels.len() as u32 + 60
    }
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let root = root.titled(&self.title, ("sans-serif", 28))?;
        let areas = root.split_evenly((self.panels.len(), 1));
        let (f0, f1) = (self.f[0], *self.f.last().unwrap_or(&1.0));
        for (area, (ylabel, lines)) in areas.iter().zip(&self.panels) {
            let positive: Vec<f64> = lines
                .iter()
                .flat_map(|l| l.gains.iter().copied())
                .filter(|v| *v > 0.0 && v.is_finite())
                .collect();
            let y0 = positive
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                .max(1e-12)
                * 0.7;
            let y1 = positive.iter().copied().fold(0.0, f64::max).max(y0 * 10.0) * 1.4;
            let mut chart = ChartBuilder::on(area)
                .margin(14)
                .x_label_area_size(45)
                .y_label_area_size(90)
                .build_cartesian_2d((f0..f1).log_scale(), (y0..y1).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("frequency (Hz)")
                .y_desc(ylabel.as_str())
                .x_labels(12)
                .x_label_formatter(&|v| {
                    if *v >= 1.0 {
                        format!("{v:.0}")
                    } else {
                        format!("{v:.1}")
                    }
                })
                .y_label_formatter(&|v| {
                    format!("{v:.3}")
                        .trim_end_matches('0')
                        .trim_end_matches('.')
                        .to_string()
                })
                .light_line_style(RGBColor(238, 238, 238))
                .label_style(("sans-serif", 17))
                .axis_desc_style(("sans-serif", 19))
                .draw()?;
            for ResponseLine {
                label,
                gains,
                dashed,
                colour,
            } in lines.iter()
            {
                let color = PALETTE[colour % PALETTE.len()];
                let pts: Vec<(f64, f64)> = self
                    .f
                    .iter()
                    .zip(gains)
                    .filter(|(_, g)| **g > 0.0)
                    .map(|(&f, &g)| (f, g))
                    .collect();
                let series = if *dashed {
                    chart.draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))?
                } else {
                    chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                };
                // A dashed line's legend is dashed too.
                let series = series.label(label.as_str());
                if *dashed {
                    series.legend(dashed_key(color.stroke_width(3)));
                } else {
                    series.legend(line_key(color));
                }
            }
            draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, 17)?;
        }
        Ok(())
    }
}
