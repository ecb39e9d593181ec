//! Figures of a task run as SVG text, and the HTML page that shows them with the summary.
//!
//! Pure functions of the series the `report` operator recorded (times in s of graph time, SI
//! units; no runtime types). A [`Figure`] is a stack of time panels sharing the x axis, each with
//! its own legend to the right of the plot; [`render_svg`] draws it with plotters' SVG backend,
//! whose naive text layout needs no font files. Non-finite values break a line instead of
//! drawing garbage, and an empty panel says "no data".
//!
//! The run's figures: [`fig8_svg`] (the paper's Fig. 8: x and z of the EE and the tray against
//! time, with the targets), [`c3_solve_times_svg`], [`contact_forces_svg`] and
//! [`estimation_error_svg`]; [`report_html`] puts them on one page.

use std::fmt::Write as _;

use plotters::element::DashedPathElement;
use plotters::prelude::*;
/// The colour type of [`Series`] and [`Rule`].
pub use plotters::style::RGBColor;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A figure that could not be drawn (a plotters error; does not happen with the SVG backend
/// unless the layout is impossible).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot draw figure `{figure}`: {message}")]
pub struct PlotError {
    pub figure: String,
    pub message: String,
}

/// How a series or rule is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    Solid,
    /// 8 px dashes.
    Dashed,
    /// 2 px dots.
    Dotted,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A polyline through the points.
    Line,
    /// A filled dot per point.
    Dots,
    /// A cross per point.
    Crosses,
}

/// One labelled series of `(t_s, value)` points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    pub color: RGBColor,
    pub dash: Dash,
    pub mark: Mark,
    /// Line width, px (lines only).
    pub width_px: u32,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A solid line.
    pub fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self { label: label.into(), color, dash: Dash::Solid, mark: Mark::Line, width_px: 2, points }
    }

    /// The same, stroked with `dash`.
    pub fn dashed(mut self, dash: Dash) -> Self {
        self.dash = dash;
        self
    }
}

/// A vertical (at a time, s) or horizontal (at a value) reference line.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub at: f64,
    pub color: RGBColor,
    pub dash: Dash,
    /// Short text drawn at the line (empty: none).
    pub text: String,
    /// Legend entry; rules with the same legend text share one entry (empty: none).
    pub legend: String,
}

/// One time panel of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Y axis description, with its unit.
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical rules (times, s).
    pub vrules: Vec<Rule>,
    /// Horizontal rules (values).
    pub hrules: Vec<Rule>,
    /// Fixed y range (None: fit the data).
    pub y_range: Option<(f64, f64)>,
    /// Names instead of numbers on the y axis: ticks at these values (empty: numbers).
    pub y_names: Vec<(f64, String)>,
    /// Height, px (0: the figure's `panel_height_px`).
    pub height_px: u32,
}

/// Panels stacked over a shared time axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    /// X axis description, with its unit.
    pub x_label: String,
    pub panels: Vec<Panel>,
    /// Fixed time range, s (None: fit the data).
    pub x_range: Option<(f64, f64)>,
    /// Whole width, px (the legend column is [`LEGEND_WIDTH_PX`] of it).
    pub width_px: u32,
    /// Height of a panel without its own `height_px`, px.
    pub panel_height_px: u32,
}

/// Width of the legend column right of each panel, px.
pub const LEGEND_WIDTH_PX: u32 = 230;
const TITLE_HEIGHT_PX: u32 = 40;
const FONT: &str = "sans-serif";

// Colours (the matplotlib tab10 ones, legible on white).
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const BROWN: RGBColor = RGBColor(140, 86, 75);
pub const GRAY: RGBColor = RGBColor(127, 127, 127);
/// A light blue (targets of the blue series).
pub const LIGHT_BLUE: RGBColor = RGBColor(120, 170, 220);
/// A dark red (targets of the red series).
pub const DARK_RED: RGBColor = RGBColor(150, 20, 20);

/// Range `[lo, hi]` of the finite values, padded by 5 % (a point or nothing gets a unit range).
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 1e-12 * hi.abs().max(lo.abs()).max(1e-300) { 0.05 * span } else { 0.5 * lo.abs().max(1e-3) };
    (lo - pad, hi + pad)
}

/// The runs of consecutive points with finite coordinates.
fn finite_runs(points: &[(f64, f64)]) -> impl Iterator<Item = &[(f64, f64)]> {
    points.split(|(t, v)| !(t.is_finite() && v.is_finite())).filter(|run| !run.is_empty())
}

fn err<E: std::fmt::Display>(figure: &str) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError { figure: figure.into(), message: e.to_string() }
}

/// Draws `fig` as an SVG document.
pub fn render_svg(fig: &Figure) -> Result<String, PlotError> {
    let e = err(&fig.title);
    let height = |p: &Panel| if p.height_px > 0 { p.height_px } else { fig.panel_height_px }.max(80);
    let size = (fig.width_px.max(LEGEND_WIDTH_PX + 200), TITLE_HEIGHT_PX + fig.panels.iter().map(height).sum::<u32>());
    // The x range is shared: every series' times and every vertical rule.
    let (t0, t1) = if let Some((a, b)) = fig.x_range.filter(|(a, b)| a.is_finite() && b.is_finite() && a < b) {
        (a, b)
    } else {
        let times = fig.panels.iter().flat_map(|p| {
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)).chain(p.vrules.iter().map(|r| r.at))
        });
        let (lo, hi) = times
            .filter(|t| t.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| (lo.min(t), hi.max(t)));
        if lo > hi {
            (0.0, 1.0)
        } else if hi - lo < 1e-9 {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        }
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(&e)?;
        let (title, body) = root.split_vertically(TITLE_HEIGHT_PX);
        title
            .draw(&Text::new(
                fig.title.as_str(),
                (size.0 as i32 / 2, 10),
                TextStyle::from((FONT, 26).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(&e)?;
        let mut rest = body;
        for panel in &fig.panels {
            let (area, below) = rest.split_vertically(height(panel));
            rest = below;
            let (plot, legend) = area.split_horizontally(size.0 - LEGEND_WIDTH_PX);
            draw_panel(fig, panel, &plot, (t0, t1)).map_err(&e)?;
            draw_legend(panel, &legend).map_err(&e)?;
        }
        root.present().map_err(&e)?;
    }
    Ok(svg)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;
type DrawResult = Result<(), DrawingAreaErrorKind<<SVGBackend<'static> as DrawingBackend>::ErrorType>>;

fn style(color: RGBColor, width: u32) -> ShapeStyle {
    ShapeStyle { color: color.to_rgba(), filled: false, stroke_width: width }
}

fn draw_panel(fig: &Figure, panel: &Panel, area: &Area, (t0, t1): (f64, f64)) -> DrawResult {
    let (y0, y1) = panel.y_range.filter(|(a, b)| a.is_finite() && b.is_finite() && a < b).unwrap_or_else(|| {
        padded_range(
            panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).chain(panel.hrules.iter().map(|r| r.at)),
        )
    });
    let name_of = |v: &f64| {
        let tol = 1e-6 * (y1 - y0);
        panel.y_names.iter().find(|(at, _)| (at - v).abs() <= tol).map_or(String::new(), |(_, n)| n.clone())
    };
    let mut chart = ChartBuilder::on(area)
        .margin_top(8)
        .margin_left(10)
        .margin_right(20)
        .margin_bottom(6)
        .x_label_area_size(46)
        .y_label_area_size(78)
        .build_cartesian_2d(t0..t1, y0..y1)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(fig.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_labels(12)
        .y_labels(8)
        .label_style((FONT, 17))
        .axis_desc_style((FONT, 20))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205));
    if !panel.y_names.is_empty() {
        // Ticks every 0.5 of the names' unit spacing, so that every named value gets one.
        mesh.y_labels(((y1 - y0) / 0.5).round() as usize + 1).y_label_formatter(&name_of).light_line_style(WHITE);
    }
    mesh.draw()?;
    let dash = |chart: &mut ChartContext<_, _>, pts: Vec<(f64, f64)>, d: Dash, s: ShapeStyle| -> DrawResult {
        match d {
            Dash::Solid => chart.draw_series(LineSeries::new(pts, s)).map(|_| ()),
            Dash::Dashed => chart.draw_series(DashedLineSeries::new(pts, 8, 5, s)).map(|_| ()),
            Dash::Dotted => chart.draw_series(DashedLineSeries::new(pts, 2, 4, s)).map(|_| ()),
        }
    };
    for r in panel.vrules.iter().filter(|r| r.at.is_finite()) {
        dash(&mut chart, vec![(r.at, y0), (r.at, y1)], r.dash, style(r.color, 1))?;
        if !r.text.is_empty() {
            // Right of the line, or left of it in the last 15 % of the axis.
            let (h, dx) = if r.at > t1 - 0.15 * (t1 - t0) { (HPos::Right, -4) } else { (HPos::Left, 4) };
            let font = TextStyle::from((FONT, 17).into_font()).color(&r.color).pos(Pos::new(h, VPos::Top));
            chart.draw_series(std::iter::once(
                EmptyElement::at((r.at, y1)) + Text::new(r.text.clone(), (dx, 3), font),
            ))?;
        }
    }
    for r in panel.hrules.iter().filter(|r| r.at.is_finite()) {
        dash(&mut chart, vec![(t0, r.at), (t1, r.at)], r.dash, style(r.color, 1))?;
        if !r.text.is_empty() {
            let font = TextStyle::from((FONT, 17).into_font()).color(&r.color).pos(Pos::new(HPos::Right, VPos::Bottom));
            chart.draw_series(std::iter::once(
                EmptyElement::at((t1, r.at)) + Text::new(r.text.clone(), (-4, -2), font),
            ))?;
        }
    }
    for s in &panel.series {
        let finite = s.points.iter().filter(|(t, v)| t.is_finite() && v.is_finite());
        match s.mark {
            Mark::Line => {
                for run in finite_runs(&s.points) {
                    dash(&mut chart, run.to_vec(), s.dash, style(s.color, s.width_px))?;
                }
            }
            Mark::Dots => {
                chart.draw_series(finite.map(|&p| Circle::new(p, 2, s.color.filled())))?;
            }
            Mark::Crosses => {
                chart.draw_series(finite.map(|&p| Cross::new(p, 5, style(s.color, 2))))?;
            }
        }
    }
    let has_data = panel.series.iter().any(|s| s.points.iter().any(|(t, v)| t.is_finite() && v.is_finite()));
    if !has_data {
        let font = TextStyle::from((FONT, 20).into_font()).color(&GRAY).pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(std::iter::once(Text::new("no data", (0.5 * (t0 + t1), 0.5 * (y0 + y1)), font)))?;
    }
    Ok(())
}

/// The legend column: a stroke sample and the label of each series, then one entry per rule kind.
fn draw_legend(panel: &Panel, area: &Area) -> DrawResult {
    let mut entries: Vec<(&str, RGBColor, Dash, Mark, u32)> = Vec::new();
    for s in panel.series.iter().filter(|s| !s.label.is_empty()) {
        entries.push((&s.label, s.color, s.dash, s.mark, s.width_px.clamp(1, 6)));
    }
    for r in panel.vrules.iter().chain(&panel.hrules).filter(|r| !r.legend.is_empty()) {
        if !entries.iter().any(|e| e.0 == r.legend) {
            entries.push((&r.legend, r.color, r.dash, Mark::Line, 2));
        }
    }
    let font = TextStyle::from((FONT, 18).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (label, color, d, mark, width)) in entries.into_iter().enumerate() {
        let y = 22 + 24 * i as i32;
        let (x0, x1) = (8, 42);
        let s = style(color, width);
        match (mark, d) {
            (Mark::Dots, _) => area.draw(&Circle::new(((x0 + x1) / 2, y), 3, color.filled()))?,
            (Mark::Crosses, _) => area.draw(&Cross::new(((x0 + x1) / 2, y), 5, s))?,
            (Mark::Line, Dash::Solid) => area.draw(&PathElement::new(vec![(x0, y), (x1, y)], s))?,
            (Mark::Line, Dash::Dashed) => area.draw(&DashedPathElement::new(vec![(x0, y), (x1, y)], 8, 5, s))?,
            (Mark::Line, Dash::Dotted) => area.draw(&DashedPathElement::new(vec![(x0, y), (x1, y)], 2, 4, s))?,
        }
        area.draw(&Text::new(label.to_string(), (x1 + 8, y), font.clone()))?;
    }
    Ok(())
}

/// One target of the run as the report saw it: from `t_s` on, the sequencer asked for these.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetStep {
    /// Graph time the target was given, s.
    pub t_s: f64,
    /// Task phase (0-based target index).
    pub phase: u32,
    /// EE position target, m, world.
    pub p_ee: [f64; 3],
    /// Tray position target, m, world.
    pub p_tray: [f64; 3],
}

/// One C3 solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct C3Solve {
    /// Wall-clock solve time, ms.
    pub wall_ms: f64,
    /// The solve produced a plan.
    pub ok: bool,
    /// Distance of the EE position in C3's initial state from the measured one, mm.
    pub x0_offset_mm: f64,
    /// The latency compensation's prediction hit its clamp.
    pub x0_clamped: bool,
}

/// Contact forces on the tray (simulator ground truth), N: normal is along the tray's z axis
/// (pushing the tray up is positive), tangential is the magnitude of the rest.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForces {
    pub ee_tray_normal_n: f64,
    pub ee_tray_tangential_n: f64,
    pub supports_normal_n: f64,
    pub supports_tangential_n: f64,
}

/// The tray state estimate's error against ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimationError {
    /// `|p_est - p_true|`, mm.
    pub position_mm: f64,
    /// `|v_est - v_true|`, m/s.
    pub velocity_mps: f64,
}

/// What the run's figures show, as recorded (times in s of graph time; each series in time order).
#[derive(Debug, Clone, Copy, Default)]
pub struct RunSeries<'a> {
    /// EE position (state estimate: joint encoders and kinematics), m, world.
    pub p_ee: &'a [(f64, [f64; 3])],
    /// Tray position estimate, m, world.
    pub p_tray_est: &'a [(f64, [f64; 3])],
    /// True tray position (simulator), m, world.
    pub p_tray_true: &'a [(f64, [f64; 3])],
    /// Targets in the order given.
    pub targets: &'a [TargetStep],
    /// When target `k` was first reached, s (None: not reached).
    pub reached_s: &'a [Option<f64>],
    /// C3 solves, at the time of the state each solved from.
    pub c3: &'a [(f64, C3Solve)],
    pub forces: &'a [(f64, ContactForces)],
    pub estimation: &'a [(f64, EstimationError)],
    /// End of the run, s (target steps extend to here).
    pub end_s: f64,
}

/// Green vertical lines at the times the targets were reached, labelled at the top.
fn reached_rules(s: &RunSeries, text: bool) -> Vec<Rule> {
    (s.reached_s.iter().enumerate())
        .filter_map(|(k, r)| r.map(|t| (k, t)))
        .map(|(k, t)| Rule {
            at: t,
            color: GREEN,
            dash: Dash::Solid,
            text: if text { format!("{} reached", k + 1) } else { String::new() },
            legend: "target reached".into(),
        })
        .collect()
}

/// Gray dotted vertical lines where a new target was given (after the first).
fn change_rules(s: &RunSeries) -> Vec<Rule> {
    (s.targets.iter().skip(1))
        .map(|t| Rule { at: t.t_s, color: GRAY, dash: Dash::Dotted, text: String::new(), legend: "new target".into() })
        .collect()
}

/// The targets' component `a` of `value` as a step function ending at `s.end_s`.
fn target_steps(s: &RunSeries, value: impl Fn(&TargetStep) -> f64) -> Vec<(f64, f64)> {
    let mut pts = Vec::with_capacity(2 * s.targets.len() + 1);
    for (i, t) in s.targets.iter().enumerate() {
        let end = s.targets.get(i + 1).map_or(s.end_s.max(t.t_s), |n| n.t_s);
        pts.push((t.t_s, value(t)));
        pts.push((end, value(t)));
    }
    pts
}

fn component(rows: &[(f64, [f64; 3])], a: usize) -> Vec<(f64, f64)> {
    rows.iter().map(|(t, p)| (*t, p[a])).collect()
}

/// The run's time axis: from 0 to the end, if known.
fn run_range(s: &RunSeries) -> Option<(f64, f64)> {
    (s.end_s.is_finite() && s.end_s > 0.0).then_some((0.0, s.end_s))
}

/// Contact modes as bars (the paper marks them on Fig. 8): EE - tray on row 1, supports - tray
/// on row 0, drawn where the normal force exceeds 0.5 N.
fn contact_mode_panel(s: &RunSeries) -> Panel {
    let bar = |row: f64, f: fn(&ContactForces) -> f64| {
        s.forces.iter().map(|(t, c)| (*t, if f(c) > CONTACT_N { row } else { f64::NAN })).collect::<Vec<_>>()
    };
    Panel {
        // The legend and the tick names say it all; a y description would crowd the names.
        y_label: String::new(),
        series: vec![
            Series { width_px: 8, ..Series::line("EE - tray", BLUE, bar(1.0, |c| c.ee_tray_normal_n)) },
            Series { width_px: 8, ..Series::line("supports - tray", BROWN, bar(0.0, |c| c.supports_normal_n)) },
        ],
        vrules: change_rules(s).into_iter().chain(reached_rules(s, false)).collect(),
        y_range: Some((-0.5, 1.5)),
        y_names: vec![(0.0, "supports".into()), (1.0, "EE".into())],
        height_px: 150,
        ..Default::default()
    }
}

/// A contact is drawn as active above this normal force, N.
pub const CONTACT_N: f64 = 0.5;

/// The paper's Fig. 8: x (top) and z (middle) of the EE and the tray against time, the targets as
/// dashed steps, the tray estimate dashed, target changes and reached times as vertical lines;
/// the contact modes (ground truth) at the bottom.
pub fn fig8_figure(s: &RunSeries) -> Figure {
    let panel = |a: usize, name: &str| Panel {
        y_label: format!("{name} position [m]"),
        series: vec![
            Series::line("tray target", DARK_RED, target_steps(s, |t| t.p_tray[a])).dashed(Dash::Dashed),
            Series::line("EE target", LIGHT_BLUE, target_steps(s, |t| t.p_ee[a])).dashed(Dash::Dashed),
            Series::line("EE", BLUE, component(s.p_ee, a)),
            Series::line("tray (ground truth)", RED, component(s.p_tray_true, a)),
            Series::line("tray (estimate)", ORANGE, component(s.p_tray_est, a)).dashed(Dash::Dashed),
        ],
        vrules: change_rules(s).into_iter().chain(reached_rules(s, a == 0)).collect(),
        ..Default::default()
    };
    let mut panels = vec![panel(0, "x"), panel(2, "z")];
    if !s.forces.is_empty() {
        panels.push(contact_mode_panel(s));
    }
    Figure {
        title: "EE and tray positions (paper Fig. 8)".into(),
        x_label: "sim time [s]".into(),
        panels,
        x_range: run_range(s),
        width_px: 1200,
        panel_height_px: 360,
    }
}

/// Wall-clock C3 solve time of every plan against the sim time of its state, with p50 / p99.
pub fn c3_figure(s: &RunSeries) -> Figure {
    let mut ms: Vec<f64> = s.c3.iter().map(|c| c.1.wall_ms).filter(|v| v.is_finite()).collect();
    ms.sort_by(f64::total_cmp);
    let pick = |ok: bool| s.c3.iter().filter(|c| c.1.ok == ok).map(|c| (c.0, c.1.wall_ms)).collect();
    let hrule = |q: f64, name: &str, dash| {
        let v = crate::summary::percentile(&ms, q);
        Rule { at: v, color: PURPLE, dash, text: String::new(), legend: format!("{name} {v:.2} ms") }
    };
    let hrules = if ms.is_empty() {
        Vec::new()
    } else {
        vec![hrule(0.5, "p50", Dash::Dashed), hrule(0.99, "p99", Dash::Dotted)]
    };
    // How far C3's initial EE (the latency compensation's prediction) was from the measured one.
    let offset = |clamped: bool| {
        s.c3.iter().filter(|c| c.1.ok && c.1.x0_clamped == clamped).map(|c| (c.0, c.1.x0_offset_mm)).collect()
    };
    Figure {
        title: format!("C3 per plan ({} plans): solve time, and its initial EE against the measured EE", s.c3.len()),
        x_label: "sim time of the state solved from [s]".into(),
        panels: vec![
            Panel {
                y_label: "wall solve time [ms]".into(),
                series: vec![
                    Series { mark: Mark::Dots, ..Series::line("plan", BLUE, pick(true)) },
                    Series { mark: Mark::Crosses, ..Series::line("failed solve", RED, pick(false)) },
                ],
                vrules: reached_rules(s, true),
                hrules,
                // From 0, so that the times read as a fraction of the budget.
                y_range: ms.last().filter(|m| **m > 0.0).map(|m| (0.0, 1.08 * m)),
                ..Default::default()
            },
            Panel {
                y_label: "initial EE - measured EE [mm]".into(),
                series: vec![
                    Series { mark: Mark::Dots, ..Series::line("predicted", GREEN, offset(false)) },
                    Series { mark: Mark::Crosses, ..Series::line("at the prediction clamp", ORANGE, offset(true)) },
                ],
                vrules: reached_rules(s, false),
                ..Default::default()
            },
        ],
        x_range: run_range(s),
        width_px: 1200,
        panel_height_px: 320,
    }
}

/// Normal (top) and friction (bottom) force on the tray from the EE and from the supports.
pub fn contact_forces_figure(s: &RunSeries) -> Figure {
    let f = |g: fn(&ContactForces) -> f64| s.forces.iter().map(|(t, c)| (*t, g(c))).collect::<Vec<_>>();
    let panel = |y_label: &str, ee: fn(&ContactForces) -> f64, sup: fn(&ContactForces) -> f64| Panel {
        y_label: y_label.into(),
        series: vec![Series::line("EE - tray", BLUE, f(ee)), Series::line("supports - tray", BROWN, f(sup))],
        vrules: change_rules(s).into_iter().chain(reached_rules(s, false)).collect(),
        ..Default::default()
    };
    Figure {
        title: "Contact forces on the tray (simulator ground truth)".into(),
        x_label: "sim time [s]".into(),
        panels: vec![
            panel("normal force [N]", |c| c.ee_tray_normal_n, |c| c.supports_normal_n),
            panel("friction force [N]", |c| c.ee_tray_tangential_n, |c| c.supports_tangential_n),
        ],
        x_range: run_range(s),
        width_px: 1200,
        panel_height_px: 340,
    }
}

/// The tray state estimate's position (top) and linear velocity (bottom) error against truth.
pub fn estimation_error_figure(s: &RunSeries) -> Figure {
    let f = |g: fn(&EstimationError) -> f64| s.estimation.iter().map(|(t, e)| (*t, g(e))).collect::<Vec<_>>();
    let panel = |y_label: &str, label: &str, color, g| Panel {
        y_label: y_label.into(),
        series: vec![Series::line(label, color, f(g))],
        vrules: change_rules(s).into_iter().chain(reached_rules(s, false)).collect(),
        ..Default::default()
    };
    Figure {
        title: "Tray state estimation error (estimate vs ground truth)".into(),
        x_label: "sim time [s]".into(),
        panels: vec![
            panel("position error [mm]", "|p_est - p_true|", RED, |e| e.position_mm),
            panel("velocity error [m/s]", "|v_est - v_true|", ORANGE, |e| e.velocity_mps),
        ],
        x_range: run_range(s),
        width_px: 1200,
        panel_height_px: 320,
    }
}

/// [`fig8_figure`] as SVG.
pub fn fig8_svg(s: &RunSeries) -> Result<String, PlotError> {
    render_svg(&fig8_figure(s))
}

/// [`c3_figure`] as SVG.
pub fn c3_solve_times_svg(s: &RunSeries) -> Result<String, PlotError> {
    render_svg(&c3_figure(s))
}

/// [`contact_forces_figure`] as SVG.
pub fn contact_forces_svg(s: &RunSeries) -> Result<String, PlotError> {
    render_svg(&contact_forces_figure(s))
}

/// [`estimation_error_figure`] as SVG.
pub fn estimation_error_svg(s: &RunSeries) -> Result<String, PlotError> {
    render_svg(&estimation_error_figure(s))
}

fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// A self-contained HTML page: `sections` of (key, value) rows as tables, then each figure's SVG
/// inline under its caption.
pub fn report_html(title: &str, sections: &[(String, Vec<(String, String)>)], figures: &[(String, String)]) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; color: #222; }}\n\
         table {{ border-collapse: collapse; margin-bottom: 1.5em; }}\n\
         td, th {{ border: 1px solid #ccc; padding: 0.25em 0.7em; text-align: left; }}\n\
         th {{ background: #f2f2f2; }}\n\
         figure {{ margin: 1em 0 2em 0; }} figcaption {{ font-weight: bold; margin-bottom: 0.4em; }}\n\
         </style>\n</head>\n<body>\n<h1>{t}</h1>\n",
        t = escape_html(title)
    );
    for (heading, rows) in sections {
        let _ = writeln!(h, "<h2>{}</h2>\n<table>", escape_html(heading));
        for (k, v) in rows {
            let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", escape_html(k), escape_html(v));
        }
        h.push_str("</table>\n");
    }
    for (caption, svg) in figures {
        // The SVG document minus its XML declaration, if any, is valid inline HTML.
        let body = svg.find("<svg").map_or(svg.as_str(), |i| &svg[i..]);
        let _ = writeln!(h, "<figure>\n<figcaption>{}</figcaption>\n{body}\n</figure>", escape_html(caption));
    }
    h.push_str("</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    type Positions = Vec<(f64, [f64; 3])>;

    /// A run-like record: two targets, the tray slid from x = 0.7 to 0.45.
    fn run() -> (Positions, Positions, Vec<TargetStep>, Vec<(f64, C3Solve)>) {
        let ts: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
        let ee = ts.iter().map(|&t| (t, [0.55 - 0.05 * t, 0.0, 0.45 + 0.01 * t])).collect();
        let tray = ts.iter().map(|&t| (t, [0.7 - 0.12 * t, 0.0, 0.485])).collect();
        let targets = vec![
            TargetStep { t_s: 0.0, phase: 0, p_ee: [0.45, 0.0, 0.47], p_tray: [0.45, 0.0, 0.485] },
            TargetStep { t_s: 1.5, phase: 1, p_ee: [0.45, 0.0, 0.585], p_tray: [0.45, 0.0, 0.6] },
        ];
        let c3 = (0..50)
            .map(|i| {
                (
                    i as f64 * 0.04,
                    C3Solve {
                        wall_ms: 5.0 + (i % 7) as f64,
                        ok: i != 13,
                        x0_offset_mm: if i == 7 { 56.0 } else { 1.0 },
                        x0_clamped: i == 7,
                    },
                )
            })
            .collect();
        (ee, tray, targets, c3)
    }

    fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    /// Polylines stroked with `c`.
    fn polylines(svg: &str, c: RGBColor) -> usize {
        let stroke = format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        svg.lines().filter(|l| l.starts_with("<polyline") && l.contains(&stroke)).count()
    }

    #[test]
    fn fig8_has_both_panels_every_series_and_the_markers() {
        let (ee, tray, targets, _) = run();
        let reached = [Some(1.0), None];
        let s = RunSeries {
            p_ee: &ee,
            p_tray_est: &tray,
            p_tray_true: &tray,
            targets: &targets,
            reached_s: &reached,
            end_s: 2.0,
            ..Default::default()
        };
        let svg = fig8_svg(&s).unwrap();
        assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{}", &svg[..100]);
        assert!(svg.trim_end().ends_with("</svg>"));
        for text in [
            "EE and tray positions (paper Fig. 8)",
            "x position [m]",
            "z position [m]",
            "sim time [s]",
            "EE target",
            "tray target",
            "tray (ground truth)",
            "tray (estimate)",
            "new target",
            "target reached",
            "1 reached",
        ] {
            assert!(svg.contains(text), "no `{text}` in the figure");
        }
        assert_eq!(count(&svg, "1 reached"), 1, "one reached label (x panel only)");
        // Solid lines are one polyline per finite run: per panel the series and its legend sample.
        for (c, name) in [(BLUE, "EE"), (RED, "tray (ground truth)"), (GREEN, "reached line")] {
            assert_eq!(polylines(&svg, c), 2 * 2, "{name}: two panels, line + legend sample");
        }
        // Dashed lines are many short polylines.
        for (c, name) in [(ORANGE, "tray (estimate)"), (DARK_RED, "tray target"), (LIGHT_BLUE, "EE target")] {
            assert!(polylines(&svg, c) > 10, "{name} is dashed");
        }
    }

    #[test]
    fn nan_breaks_a_line_and_empty_data_says_so() {
        let mut pts: Vec<(f64, f64)> = (0..30).map(|i| (i as f64, (i as f64).sin())).collect();
        pts[10].1 = f64::NAN;
        pts[20].0 = f64::INFINITY;
        let runs: Vec<usize> = finite_runs(&pts).map(|r| r.len()).collect();
        assert_eq!(runs, [10, 9, 9]);
        let fig = Figure {
            title: "t".into(),
            x_label: "time [s]".into(),
            panels: vec![
                Panel { y_label: "a [m]".into(), series: vec![Series::line("a", BLUE, pts)], ..Default::default() },
                Panel {
                    y_label: "b [m]".into(),
                    series: vec![Series::line("b", RED, vec![(f64::NAN, f64::NAN)])],
                    ..Default::default()
                },
            ],
            x_range: None,
            width_px: 800,
            panel_height_px: 200,
        };
        let svg = render_svg(&fig).unwrap();
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "non-finite numbers leaked into the SVG");
        assert_eq!(polylines(&svg, BLUE), 3 + 1, "three runs of `a` and its legend sample");
        assert_eq!(count(&svg, "no data"), 1, "only panel b is empty");

        // Every figure of an empty run draws.
        let s = RunSeries::default();
        for svg in [fig8_svg(&s), c3_solve_times_svg(&s), contact_forces_svg(&s), estimation_error_svg(&s)] {
            let svg = svg.unwrap();
            assert!(svg.contains("no data") && svg.contains("</svg>"));
        }
    }

    #[test]
    fn c3_figure_marks_failures_and_percentiles() {
        let (_, _, _, c3) = run();
        let s = RunSeries { c3: &c3, ..Default::default() };
        let fig = c3_figure(&s);
        let p = &fig.panels[0];
        assert_eq!(p.series[0].points.len(), 49);
        assert_eq!(p.series[1].points, [(13.0 * 0.04, 5.0 + 6.0)]);
        // 50 solves of 5 + (i % 7) ms: sorted, index round(49 * 0.5) = 25 is 8 ms, index 49 is 11 ms.
        assert_eq!(p.hrules.iter().map(|r| r.at).collect::<Vec<_>>(), [8.0, 11.0]);
        let svg = render_svg(&fig).unwrap();
        assert!(svg.contains("p50 8.00 ms") && svg.contains("p99 11.00 ms") && svg.contains("wall solve time [ms]"));
        assert_eq!(
            count(&svg, "<circle"),
            (49 + 1) + (48 + 1),
            "a dot per plan and a legend dot, per panel (the clamped plan is a cross)"
        );
        let offsets = &fig.panels[1];
        assert_eq!(offsets.series[0].points.len() + offsets.series[1].points.len(), 49, "solved plans only");
        assert_eq!(offsets.series[1].points, [(7.0 * 0.04, 56.0)], "the plan at the clamp");
        assert!(svg.contains("initial EE - measured EE [mm]") && svg.contains("at the prediction clamp"));
    }

    #[test]
    fn target_steps_hold_each_value_until_the_next_target() {
        let (_, _, targets, _) = run();
        let s = RunSeries { targets: &targets, end_s: 3.0, ..Default::default() };
        assert_eq!(target_steps(&s, |t| t.p_tray[2]), [(0.0, 0.485), (1.5, 0.485), (1.5, 0.6), (3.0, 0.6)]);
    }

    #[test]
    fn contact_and_estimation_figures_label_their_units() {
        let forces: Vec<(f64, ContactForces)> = (0..100)
            .map(|i| {
                let t = i as f64 * 0.01;
                (
                    t,
                    ContactForces {
                        ee_tray_normal_n: 10.0 * t,
                        supports_normal_n: 10.0 * (1.0 - t),
                        ..Default::default()
                    },
                )
            })
            .collect();
        let est: Vec<(f64, EstimationError)> =
            (0..100).map(|i| (i as f64 * 0.01, EstimationError { position_mm: 2.0, velocity_mps: 0.01 })).collect();
        let s = RunSeries { forces: &forces, estimation: &est, ..Default::default() };
        let svg = contact_forces_svg(&s).unwrap();
        for text in ["normal force [N]", "friction force [N]", "EE - tray", "supports - tray"] {
            assert!(svg.contains(text), "{text}");
        }
        let svg = estimation_error_svg(&s).unwrap();
        for text in ["position error [mm]", "velocity error [m/s]", "|p_est - p_true|"] {
            assert!(svg.contains(text), "{text}");
        }
        assert!(!svg.contains("no data"));
    }

    #[test]
    fn html_escapes_text_and_inlines_the_figures() {
        let sections = vec![("Run".to_string(), vec![("outcome".to_string(), "<Success> & more".to_string())])];
        let figs = vec![("Fig".to_string(), "<?xml version=\"1.0\"?>\n<svg width=\"1\"></svg>".to_string())];
        let h = report_html("run <a>", &sections, &figs);
        assert!(h.contains("<title>run &lt;a&gt;</title>"));
        assert!(h.contains("<td>&lt;Success&gt; &amp; more</td>"));
        assert!(h.contains("<figcaption>Fig</figcaption>\n<svg width=\"1\"></svg>"));
        assert!(!h.contains("<?xml"));
    }
}
