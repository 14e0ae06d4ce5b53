//! A run's plots for a person: where in the tray the trials failed, how far off the pose
//! estimates were against the outcome, and the cycle times beside the demonstration's. PNG files
//! beside `report.json` (drawn with plotters into an RGB buffer, text in the embedded DejaVu
//! Sans, encoded with `image`); [`PlotData`] gives the same points to `run.rrd`.

use super::Report;
use crate::trial::{Outcome, TrialResult};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Outcome over the part's offset and yaw in the tray.
pub const OUTCOME_PNG: &str = "outcome_over_tray.png";
/// Pose error against the outcome.
pub const POSE_ERROR_PNG: &str = "pose_error.png";
/// Cycle-time histogram.
pub const CYCLE_TIME_PNG: &str = "cycle_time.png";

/// A passed trial's colour (PNG and rerun).
pub const PASS_RGB: [u8; 3] = [30, 160, 60];
/// A failed trial's colour (PNG and rerun).
pub const FAIL_RGB: [u8; 3] = [220, 30, 30];
const DEMO_RGB: [u8; 3] = [40, 90, 220];
const GATE_RGB: [u8; 3] = [120, 60, 170];

const FONT: &str = "sans-serif";
const SIZE: (u32, u32) = (1100, 500);

type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// One trial as the plots show it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotPoint {
    /// Trial index.
    pub index: usize,
    /// Passed.
    pub passed: bool,
    /// Failed trials: `#k reason`; passed: `#k`.
    pub label: String,
    /// Offset of the part from the tray centre, x and y (mm).
    pub offset_mm: [f64; 2],
    /// The part's yaw in the tray (degrees, −180..180).
    pub yaw_deg: f64,
    /// The estimator's position and rotation error (mm, degrees); None: no estimate.
    pub pose_error: Option<[f64; 2]>,
    /// Simulated cycle time (s).
    pub cycle_time_s: f64,
}

/// A cycle-time histogram: bins of equal width, passed and failed trials counted apart.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// The first bin's lower edge (s).
    pub start_s: f64,
    /// Bin width (s).
    pub width_s: f64,
    /// Passed trials per bin.
    pub passed: Vec<u32>,
    /// Failed trials per bin.
    pub failed: Vec<u32>,
}

impl Histogram {
    /// The centre of bin `i` (s).
    pub fn centre(&self, i: usize) -> f64 {
        self.start_s + (i as f64 + 0.5) * self.width_s
    }
}

/// What the plots show, computed once for the PNGs and `run.rrd`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotData {
    /// Every trial.
    pub points: Vec<PlotPoint>,
    /// Offsets are from the tray centre (false: from the trials' mean position, for a report
    /// that does not name the centre).
    pub from_tray_centre: bool,
    /// The cycle-time histogram.
    pub histogram: Histogram,
    /// The demonstration's duration (s).
    pub demo_duration_s: Option<f64>,
    /// The gate's maximum mean cycle time of the passing trials (s).
    pub max_mean_cycle_time_s: Option<f64>,
}

impl PlotData {
    /// The plots' data of a report.
    pub fn of(report: &Report) -> Self {
        let trials = &report.trials;
        let centre = report.tray_center_xy.unwrap_or_else(|| mean_xy(trials));
        // The oracle's estimate is the true pose: its error is no estimator's.
        let estimated = report.perception != "oracle";
        let points = trials
            .iter()
            .map(|t| point(t, centre, estimated))
            .collect::<Vec<_>>();
        let histogram = histogram(&points);
        PlotData {
            points,
            from_tray_centre: report.tray_center_xy.is_some(),
            histogram,
            demo_duration_s: report.demo_duration_s,
            max_mean_cycle_time_s: report
                .gate
                .as_ref()
                .and_then(|g| g.spec.max_mean_cycle_time_s.map(|s| s.get())),
        }
    }
}

fn mean_xy(trials: &[TrialResult]) -> [f64; 2] {
    let n = trials.len().max(1) as f64;
    let sum = trials.iter().fold([0.0, 0.0], |a, t| {
        [a[0] + t.part_start[0], a[1] + t.part_start[1]]
    });
    [sum[0] / n, sum[1] / n]
}

fn point(t: &TrialResult, centre: [f64; 2], estimated: bool) -> PlotPoint {
    let passed = t.outcome == Outcome::Pass;
    let label = match t.failure {
        Some(f) if !passed => format!("#{} {}", t.index, f.as_str()),
        _ => format!("#{}", t.index),
    };
    let yaw = t.part_start[3].to_degrees();
    PlotPoint {
        index: t.index,
        passed,
        label,
        offset_mm: [
            (t.part_start[0] - centre[0]) * 1e3,
            (t.part_start[1] - centre[1]) * 1e3,
        ],
        yaw_deg: (yaw + 180.0).rem_euclid(360.0) - 180.0,
        pose_error: t
            .pose_error
            .as_ref()
            .filter(|_| estimated)
            .map(|e| [e.translation_m * 1e3, e.rotation_rad.to_degrees()]),
        cycle_time_s: t.cycle_time_s,
    }
}

/// Equal bins over the cycle times (√n of them, 5 to 30), 0.1 s wide at least.
fn histogram(points: &[PlotPoint]) -> Histogram {
    let times = points
        .iter()
        .map(|p| p.cycle_time_s)
        .filter(|t| t.is_finite());
    let (lo, hi) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
        (a.min(t), b.max(t))
    });
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let bins = ((points.len() as f64).sqrt().ceil() as usize).clamp(5, 30);
    let width = ((hi - lo) / bins as f64).max(0.1);
    let start = lo - 0.5 * (width * bins as f64 - (hi - lo));
    let mut h = Histogram {
        start_s: start,
        width_s: width,
        passed: vec![0; bins],
        failed: vec![0; bins],
    };
    for p in points.iter().filter(|p| p.cycle_time_s.is_finite()) {
        let i = (((p.cycle_time_s - start) / width) as usize).min(bins - 1);
        match p.passed {
            true => h.passed[i] += 1,
            false => h.failed[i] += 1,
        }
    }
    h
}

/// The three plots as PNG files: (file name, contents).
pub fn render_pngs(data: &PlotData) -> DrawResult<Vec<(&'static str, Vec<u8>)>> {
    register_font();
    Ok(vec![
        (OUTCOME_PNG, png(|a| draw_outcome(a, data))?),
        (POSE_ERROR_PNG, png(|a| draw_pose_error(a, data))?),
        (CYCLE_TIME_PNG, png(|a| draw_cycle_time(a, data))?),
    ])
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and valid: a failure here is a build defect, not input.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn png(draw: impl FnOnce(&Area) -> DrawResult<()>) -> DrawResult<Vec<u8>> {
    let (w, h) = SIZE;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        area.fill(&WHITE)?;
        draw(&area)?;
        area.present()?;
    }
    let mut out = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut out),
        &rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

/// The plot's area under its title: what it shows and how many trials passed.
fn titled<'a>(area: &Area<'a>, what: &str, d: &PlotData) -> DrawResult<Area<'a>> {
    let passed = d.points.iter().filter(|p| p.passed).count();
    let title = format!("{what}: {passed} of {} trials passed", d.points.len());
    Ok(area.titled(&title, (FONT, 22))?)
}

type Chart<'a> = ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn legend(chart: &mut Chart) -> DrawResult<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()?;
    Ok(())
}

/// A chart over `x` × `y` on `area` with its grid, the tick labels with `digits` decimals
/// (x, y) and the axis titles `desc` (x, y).
fn new_chart<'a>(
    area: &Area<'a>,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    desc: [&str; 2],
    digits: [usize; 2],
) -> DrawResult<Chart<'a>> {
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(x, y)?;
    let fx = |v: &f64| format!("{v:.*}", digits[0]);
    let fy = |v: &f64| format!("{v:.*}", digits[1]);
    chart
        .configure_mesh()
        .x_desc(desc[0])
        .y_desc(desc[1])
        .label_style((FONT, 14))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()?;
    Ok(chart)
}

fn symmetric_range(values: impl Iterator<Item = f64>, min: f64) -> f64 {
    let m = values
        .filter(|v| v.is_finite())
        .fold(min, |a, v| a.max(v.abs()));
    (m * 1.15).ceil()
}

fn draw_outcome(area: &Area, d: &PlotData) -> DrawResult<()> {
    let area = titled(area, "Outcome over the part's place in the tray", d)?;
    let (left, right) = area.split_horizontally(SIZE.0 / 2);
    let r = symmetric_range(d.points.iter().flat_map(|p| p.offset_mm), 1.0);
    let origin = match d.from_tray_centre {
        true => "the tray centre",
        false => "the trials' mean position",
    };
    let x = format!("x from {origin} (mm)");
    let mut chart = new_chart(&left, -r..r, -r..r, [&x, "y (mm)"], [0, 0])?;
    // The yaw as a tick from each marker.
    let tick = 0.08 * r;
    chart.draw_series(d.points.iter().map(|p| {
        let (x, y, a) = (p.offset_mm[0], p.offset_mm[1], p.yaw_deg.to_radians());
        let c = rgb(if p.passed { PASS_RGB } else { FAIL_RGB });
        PathElement::new(vec![(x, y), (x + tick * a.cos(), y + tick * a.sin())], c)
    }))?;
    series(&mut chart, d.points.iter(), |p| {
        (p.offset_mm[0], p.offset_mm[1])
    })?;
    legend(&mut chart)?;
    let radial = |p: &PlotPoint| p.offset_mm[0].hypot(p.offset_mm[1]);
    let rmax = symmetric_range(d.points.iter().map(radial), 1.0);
    let y = format!("distance from {origin} (mm)");
    let desc = ["yaw (degrees)", y.as_str()];
    let mut chart = new_chart(&right, -180.0..180.0, 0.0..rmax, desc, [0, 0])?;
    series(&mut chart, d.points.iter(), |p| (p.yaw_deg, radial(p)))?;
    Ok(())
}

/// The passed trials as filled circles, the failed as crosses with their label, at `at(point)`.
fn series<'p>(
    chart: &mut Chart,
    points: impl Iterator<Item = &'p PlotPoint> + Clone,
    at: impl Fn(&PlotPoint) -> (f64, f64),
) -> DrawResult<()> {
    let (pass, fail) = (rgb(PASS_RGB), rgb(FAIL_RGB));
    let passed: Vec<(f64, f64)> = points.clone().filter(|p| p.passed).map(&at).collect();
    let n = passed.len();
    if n > 0 {
        chart
            .draw_series(
                passed
                    .into_iter()
                    .map(|xy| EmptyElement::at(xy) + Circle::new((0, 0), 4, pass.filled())),
            )?
            .label(format!("passed ({n})"))
            .legend(move |xy| EmptyElement::at(xy) + Circle::new((0, 0), 4, pass.filled()));
    }
    let failed: Vec<((f64, f64), String)> = points
        .filter(|p| !p.passed)
        .map(|p| (at(p), p.label.clone()))
        .collect();
    let n = failed.len();
    if n == 0 {
        return Ok(());
    }
    let font = (FONT, 14).into_font().color(&fail);
    chart
        .draw_series(failed.into_iter().map(|(xy, label)| {
            EmptyElement::at(xy)
                + Cross::new((0, 0), 6, fail.stroke_width(3))
                + Text::new(label, (8, -14), font.clone())
        }))?
        .label(format!("failed ({n})"))
        .legend(move |xy| EmptyElement::at(xy) + Cross::new((0, 0), 5, fail.stroke_width(3)));
    Ok(())
}

fn draw_pose_error(area: &Area, d: &PlotData) -> DrawResult<()> {
    let with: Vec<&PlotPoint> = d.points.iter().filter(|p| p.pose_error.is_some()).collect();
    let area = titled(area, "Pose error against the outcome", d)?;
    if with.is_empty() {
        area.draw(&Text::new(
            "no pose estimates in this run (oracle perception: the grasp used the true pose)",
            (60, (SIZE.1 / 2) as i32),
            (FONT, 20),
        ))?;
        return Ok(());
    }
    let e = |p: &PlotPoint| p.pose_error.unwrap_or([f64::NAN; 2]);
    let xmax = symmetric_range(with.iter().map(|p| e(p)[0]), 1.0);
    let ymax = symmetric_range(with.iter().map(|p| e(p)[1]), 1.0);
    let desc = [
        "position error of the estimate (mm)",
        "rotation error, modulo the part's symmetry (degrees)",
    ];
    let mut chart = new_chart(&area, 0.0..xmax, 0.0..ymax, desc, [1, 0])?;
    series(&mut chart, with.into_iter(), |p| (e(p)[0], e(p)[1]))?;
    legend(&mut chart)?;
    Ok(())
}

fn draw_cycle_time(area: &Area, d: &PlotData) -> DrawResult<()> {
    let h = &d.histogram;
    let area = titled(area, "Cycle time", d)?;
    let bins = h.passed.len();
    let top = (0..bins)
        .map(|i| h.passed[i] + h.failed[i])
        .max()
        .unwrap_or(0);
    let mut lo = h.start_s;
    let mut hi = h.start_s + h.width_s * bins as f64;
    for line in [d.demo_duration_s, d.max_mean_cycle_time_s]
        .into_iter()
        .flatten()
    {
        lo = lo.min(line - h.width_s);
        hi = hi.max(line + h.width_s);
    }
    let ymax = (top as f64 * 1.2).ceil().max(1.0);
    let desc = ["simulated cycle time (s)", "trials"];
    let mut chart = new_chart(&area, lo..hi, 0.0..ymax, desc, [1, 0])?;
    let edge = |i: usize| h.start_s + i as f64 * h.width_s;
    for (counts, below, c, label) in [
        (&h.passed, None, PASS_RGB, "passed"),
        (&h.failed, Some(&h.passed), FAIL_RGB, "failed"),
    ] {
        if counts.iter().all(|&n| n == 0) {
            continue;
        }
        let c = rgb(c);
        chart
            .draw_series((0..bins).filter(|&i| counts[i] > 0).map(|i| {
                let base = below.map_or(0, |b| b[i]) as f64;
                Rectangle::new(
                    [(edge(i), base), (edge(i + 1), base + counts[i] as f64)],
                    c.mix(0.8).filled(),
                )
            }))?
            .label(format!("{label} ({})", counts.iter().sum::<u32>()))
            .legend(move |(x, y)| Rectangle::new([(x - 5, y - 5), (x + 5, y + 5)], c.filled()));
    }
    let lines = [
        (d.demo_duration_s, DEMO_RGB, "the demonstration"),
        (
            d.max_mean_cycle_time_s,
            GATE_RGB,
            "the gate's maximum mean (passed trials)",
        ),
    ];
    for (at, c, label) in lines {
        let Some(x) = at else { continue };
        let c = rgb(c);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x, 0.0), (x, ymax)],
                c.stroke_width(2),
            )))?
            .label(format!("{label}: {x:.2} s"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x - 8, y), (x + 8, y)], c.stroke_width(2))
            });
    }
    legend(&mut chart)?;
    Ok(())
}

/// A bar's height and the ends of its whisker (an interval), in the chart's units.
pub type Bar = (f64, [f64; 2]);

/// Bars per group, one series per colour (a missing value draws no bar), each with a whisker
/// over its interval, as a PNG: the gap check's accuracy per camera elevation for each dataset.
pub fn grouped_bars_png(
    title: &str,
    groups: &[String],
    series: &[(String, Vec<Option<Bar>>)],
    y_desc: &str,
) -> DrawResult<Vec<u8>> {
    register_font();
    const COLOURS: [[u8; 3]; 5] = [
        [40, 90, 220],
        [230, 120, 30],
        [30, 160, 60],
        [200, 40, 120],
        [110, 110, 110],
    ];
    png(|area| {
        let area = area.titled(title, (FONT, 22))?;
        let n = groups.len() as f64;
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..n, 0.0..105.0)?;
        let label = |v: &f64| groups.get(v.floor() as usize).cloned().unwrap_or_default();
        chart
            .configure_mesh()
            .x_labels(groups.len() * 2 + 1)
            .x_label_formatter(&|v| {
                if (v.fract() - 0.5).abs() < 0.01 {
                    label(v)
                } else {
                    String::new()
                }
            })
            .y_desc(y_desc)
            .label_style((FONT, 14))
            .disable_x_mesh()
            .draw()?;
        let width = 0.8 / series.len().max(1) as f64;
        for (k, (name, values)) in series.iter().enumerate() {
            let c = rgb(COLOURS[k % COLOURS.len()]);
            let x0 = |g: usize| g as f64 + 0.1 + k as f64 * width;
            chart
                .draw_series((values.iter().enumerate()).filter_map(|(g, v)| {
                    v.map(|(v, _)| {
                        Rectangle::new(
                            [(x0(g), 0.0), (x0(g) + width * 0.9, v)],
                            c.mix(0.85).filled(),
                        )
                    })
                }))?
                .label(name.clone())
                .legend(move |(x, y)| Rectangle::new([(x - 5, y - 5), (x + 5, y + 5)], c.filled()));
            let whiskers = (values.iter().enumerate()).filter_map(|(g, v)| {
                let (_, [lo, hi]) = (*v)?;
                let (mid, cap) = (x0(g) + width * 0.45, width * 0.2);
                Some([
                    vec![(mid, lo), (mid, hi)],
                    vec![(mid - cap, lo), (mid + cap, lo)],
                    vec![(mid - cap, hi), (mid + cap, hi)],
                ])
            });
            chart.draw_series(
                whiskers
                    .flatten()
                    .map(|line| PathElement::new(line, BLACK.stroke_width(1))),
            )?;
        }
        legend(&mut chart)
    })
}

/// The same plots in a rerun recording, static: `plots/outcome_over_tray` and
/// `plots/outcome_over_yaw` (2D points, y up as in the PNG: logged negated, rerun's 2D y is
/// down), `plots/pose_error` (position mm against rotation degrees) and `plots/cycle_time`
/// (bar charts of the passed and the failed trials).
pub fn log_to_rrd(
    rec: &rerun::RecordingStream,
    d: &PlotData,
) -> Result<(), rerun::RecordingStreamError> {
    let colour = |p: &PlotPoint| {
        let c = if p.passed { PASS_RGB } else { FAIL_RGB };
        rerun::Color::from_rgb(c[0], c[1], c[2])
    };
    let scatter = |points: Vec<&PlotPoint>, at: &dyn Fn(&PlotPoint) -> [f64; 2]| {
        rerun::Points2D::new(points.iter().map(|p| {
            let [x, y] = at(p);
            [x as f32, -y as f32]
        }))
        .with_colors(points.iter().map(|p| colour(p)))
        .with_labels(points.iter().map(|p| p.label.clone()))
        .with_radii([rerun::Radius::new_ui_points(5.0)])
    };
    let all: Vec<&PlotPoint> = d.points.iter().collect();
    rec.log_static(
        "plots/outcome_over_tray",
        &scatter(all.clone(), &|p| p.offset_mm),
    )?;
    rec.log_static(
        "plots/outcome_over_yaw",
        &scatter(all, &|p| [p.yaw_deg, p.offset_mm[0].hypot(p.offset_mm[1])]),
    )?;
    let estimated: Vec<&PlotPoint> = d.points.iter().filter(|p| p.pose_error.is_some()).collect();
    if !estimated.is_empty() {
        rec.log_static(
            "plots/pose_error",
            &scatter(estimated, &|p| p.pose_error.unwrap_or_default()),
        )?;
    }
    let h = &d.histogram;
    let centres: Vec<f64> = (0..h.passed.len()).map(|i| h.centre(i)).collect();
    for (name, counts, c) in [
        ("passed", &h.passed, PASS_RGB),
        ("failed", &h.failed, FAIL_RGB),
    ] {
        let values: Vec<f64> = counts.iter().map(|&n| f64::from(n)).collect();
        rec.log_static(
            format!("plots/cycle_time/{name}"),
            &rerun::BarChart::new(values)
                .with_abscissa(centres.clone())
                .with_widths(centres.iter().map(|_| h.width_s as f32))
                .with_color(rerun::Color::from_rgb(c[0], c[1], c[2])),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(fail: &[usize], estimates: bool) -> PlotData {
        let points: Vec<PlotPoint> = (0..30)
            .map(|i| {
                let a = i as f64 * 0.7;
                PlotPoint {
                    index: i,
                    passed: !fail.contains(&i),
                    label: format!("#{i}"),
                    offset_mm: [30.0 * a.cos(), 30.0 * a.sin()],
                    yaw_deg: (i as f64 * 37.0) % 360.0 - 180.0,
                    pose_error: estimates.then_some([0.5 + 0.1 * i as f64, 1.0 + i as f64]),
                    cycle_time_s: 13.5
                        + 0.01 * i as f64
                        + if fail.contains(&i) { 3.0 } else { 0.0 },
                }
            })
            .collect();
        PlotData {
            histogram: histogram(&points),
            points,
            from_tray_centre: true,
            demo_duration_s: Some(13.3),
            max_mean_cycle_time_s: Some(20.0),
        }
    }

    /// Pixels within 40 (per channel) of `c`.
    fn pixels_near(png: &[u8], c: [u8; 3]) -> usize {
        let img = image::load_from_memory(png).expect("a PNG").to_rgb8();
        assert_eq!(img.dimensions(), SIZE);
        img.pixels()
            .filter(|p| (0..3).all(|k| p.0[k].abs_diff(c[k]) <= 40))
            .count()
    }

    #[test]
    fn a_failed_trial_is_drawn_red_in_every_plot_and_a_clean_run_has_no_red() {
        let clean = render_pngs(&data(&[], true)).expect("plots");
        let failed = render_pngs(&data(&[4, 17], true)).expect("plots");
        assert_eq!(clean.len(), 3);
        for ((name, a), (_, b)) in clean.iter().zip(&failed) {
            assert!(pixels_near(a, PASS_RGB) > 100, "{name}: the passed trials");
            assert_eq!(pixels_near(a, FAIL_RGB), 0, "{name}: no failure, no red");
            assert!(
                pixels_near(b, FAIL_RGB) > 50,
                "{name}: two failures, in red"
            );
        }
    }

    #[test]
    fn without_estimates_the_pose_plot_says_so_and_the_others_draw() {
        let pngs = render_pngs(&data(&[3], false)).expect("plots");
        let pose = &pngs
            .iter()
            .find(|(n, _)| *n == POSE_ERROR_PNG)
            .expect("pose plot")
            .1;
        assert_eq!(pixels_near(pose, PASS_RGB), 0);
        assert!(pixels_near(pose, [0, 0, 0]) > 500, "the explanation's text");
    }

    #[test]
    fn every_cycle_time_falls_in_the_bin_that_covers_it() {
        let d = data(&[1, 2, 29], true);
        let h = &d.histogram;
        let total: u32 = h.passed.iter().chain(&h.failed).sum();
        assert_eq!(total as usize, d.points.len());
        assert_eq!(h.failed.iter().sum::<u32>(), 3);
        for p in &d.points {
            let i = ((p.cycle_time_s - h.start_s) / h.width_s) as usize;
            let i = i.min(h.passed.len() - 1);
            let lo = h.start_s + i as f64 * h.width_s;
            assert!(p.cycle_time_s >= lo - 1e-9 && p.cycle_time_s <= lo + h.width_s + 1e-9);
            assert!(if p.passed { h.passed[i] } else { h.failed[i] } > 0);
        }
    }
}
