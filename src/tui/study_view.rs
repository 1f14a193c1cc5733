//! The study pane (`v`): a small work-precision study of the lab as it is now, run on its own
//! thread with one worker (the simulation keeps the other core), cancellable between runs, and
//! drawn as a log-log chart of error against cost, one line per method, exploded runs marked.
//!
//! Errors and costs are `clothlab::study`'s (same trajectories, same RK4 reference and its own
//! error estimate); only the plan is smaller than `clothlab study`'s, so it ends in seconds.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;

use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Clear, Dataset, Gauge, GraphType, Paragraph, Wrap};
use ratatui::Frame;

use crate::lab::{Integrator, Lab};
use crate::study::precision::{score, Reference, Study};
use crate::study::{
    cloth_size, compared_by_statistics, errors, trajectory, with_threads, Options, Trajectory,
};
use crate::tui::news::{lost, take_news, Taken};

/// The methods the pane compares: the explicit pair and two that stay stable at large steps.
pub const METHODS: [Integrator; 4] = [
    Integrator::Verlet,
    Integrator::SymplecticEuler,
    Integrator::ImplicitEuler,
    Integrator::Xpbd,
];
/// Steps tried, as multiples of the lab's own dt.
pub const DT_FACTORS: [f64; 3] = [4.0, 2.0, 1.0];
/// Simulated seconds and sampled frames: short, so a 32² lab finishes in seconds.
pub const UNTIL_S: f64 = 0.1;
pub const SAMPLES: usize = 4;
/// The reference (RK4) starts at the smallest step over this, and halves at most `REFINE` times
/// until its own error is below the smallest error shown.
const REFERENCE_DIVISOR: f64 = 4.0;
const REFINE: usize = 1;

/// What the study runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub methods: Vec<Integrator>,
    pub dts: Vec<f64>,
    pub opts: Options,
}

/// The pane's plan for `lab`: `METHODS` at `DT_FACTORS` × the lab's dt to `UNTIL_S`.
pub fn plan_for(lab: &Lab) -> Plan {
    Plan {
        methods: METHODS.to_vec(),
        dts: DT_FACTORS.iter().map(|f| f * lab.sim.dt()).collect(),
        opts: Options {
            until: UNTIL_S,
            samples: SAMPLES,
            ..Options::default()
        },
    }
}

/// Runs before the reference (methods × steps), then the reference's coarse and fine runs.
pub fn total_runs(plan: &Plan) -> usize {
    plan.methods.len() * plan.dts.len() + 2
}

/// News from the study thread.
#[derive(Clone, Debug)]
pub enum Progress {
    /// `done` of `total` runs finished; `next` is running now
    Step {
        done: usize,
        total: usize,
        next: String,
    },
    Done(Box<Study>),
    /// it could not run at all
    Failed(String),
}

/// The work-precision study of `lab` under `plan`, stopping (None) as soon as `cancel` is set.
/// The same computation as `study::precision::study` with one repeat per point.
pub fn run_study(
    lab: &Lab,
    plan: &Plan,
    cancel: &AtomicBool,
    progress: &dyn Fn(Progress),
) -> Option<Study> {
    let opts = &plan.opts;
    let size = cloth_size(lab);
    let by_stats = compared_by_statistics(lab);
    let mut total = total_runs(plan);
    let mut done = 0;
    let mut runs: Vec<Trajectory> = vec![];
    for &m in &plan.methods {
        for &dt in &plan.dts {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            progress(Progress::Step {
                done,
                total,
                next: format!("{} at dt {:.2e} s", m.name(), dt),
            });
            runs.push(trajectory(lab, m, dt, opts));
            done += 1;
        }
    }
    let springs = crate::sim::build::build_cloth(lab).springs.len() as f64;
    let smallest = plan.dts.iter().copied().fold(f64::INFINITY, f64::min);
    let mut ref_dt = smallest / REFERENCE_DIVISOR;
    let mut coarse: Option<Trajectory> = None;
    for refs in 0..=REFINE {
        let mut step = |what: &str, dt: f64| {
            progress(Progress::Step {
                done,
                total,
                next: format!("reference ({what}) rk4 at dt {dt:.2e} s"),
            });
            let t = trajectory(lab, Integrator::Rk4, dt, opts);
            done += 1;
            t
        };
        // A refinement's coarse run is the last fine one: only the new half step is run.
        let c = match coarse.take() {
            Some(c) => c,
            None => step("coarse", ref_dt),
        };
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        let fine = step("fine", ref_dt / 2.0);
        let (re, rf) = errors(&c, &fine, by_stats, size, springs);
        let (points, min_error) = score(
            runs.iter().map(|t| (t, t.wall_s / opts.until)),
            &fine,
            by_stats,
            size,
            springs,
        );
        let ok = re.is_finite() && re < min_error;
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        // Contact and tearing are compared by statistics, which a smaller step does not sharpen.
        if ok || refs == REFINE || by_stats {
            return Some(Study {
                points,
                reference: Reference {
                    method: Integrator::Rk4.name(),
                    dt: fine.dt,
                    error: re,
                    error_frames: rf,
                },
                threads: 1,
                until: opts.until,
                samples: opts.samples,
                provot: opts.provot,
                by_statistics: by_stats,
                min_error,
                reference_ok: ok,
            });
        }
        total += 1;
        ref_dt /= 2.0;
        coarse = Some(fine);
    }
    None
}

/// Where the pane's study is.
#[derive(Clone, Debug)]
pub enum StudyState {
    Running {
        done: usize,
        total: usize,
        next: String,
    },
    Done(Box<Study>),
    Failed(String),
}

/// The open pane: the study of one lab, running or finished.
pub struct StudyView {
    /// the lab file's name, for the title
    pub label: String,
    /// the plan's steps and methods, for the title
    pub plan: Plan,
    pub state: StudyState,
    cancel: Arc<AtomicBool>,
    rx: Option<Receiver<Progress>>,
}

impl StudyView {
    /// Starts the study of `lab` on its own thread (one rayon worker, so costs compare).
    pub fn start(lab: &Lab, label: &str) -> StudyView {
        let plan = plan_for(lab);
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, rx): (Sender<Progress>, Receiver<Progress>) = mpsc::channel();
        let (lab, p, c) = (lab.clone(), plan.clone(), cancel.clone());
        let spawned = std::thread::Builder::new()
            .name("clothlab-study".into())
            .spawn(move || {
                let send = |m: Progress| {
                    let _ = tx.send(m);
                };
                match with_threads(1, || run_study(&lab, &p, &c, &send)) {
                    Ok(Some(s)) => send(Progress::Done(Box::new(s))),
                    Ok(None) => {} // cancelled: nobody is waiting
                    Err(e) => send(Progress::Failed(e)),
                }
            });
        let state = match spawned {
            Ok(_) => StudyState::Running {
                done: 0,
                total: total_runs(&plan),
                next: "starting".into(),
            },
            Err(e) => StudyState::Failed(format!("cannot start the study thread: {e}")),
        };
        StudyView {
            label: label.to_string(),
            plan,
            state,
            cancel,
            rx: Some(rx),
        }
    }

    /// A pane showing a finished study (snapshot tests, and a study run elsewhere).
    pub fn finished(label: &str, plan: Plan, study: Study) -> StudyView {
        StudyView {
            label: label.to_string(),
            plan,
            state: StudyState::Done(Box::new(study)),
            cancel: Arc::new(AtomicBool::new(false)),
            rx: None,
        }
    }

    /// Takes the thread's news; call once per UI frame.
    pub fn poll(&mut self) {
        let state = &mut self.state;
        let gone = take_news(&mut self.rx, |news| match news {
            Progress::Step { done, total, next } => {
                *state = StudyState::Running { done, total, next };
                Taken::More
            }
            Progress::Done(s) => {
                *state = StudyState::Done(s);
                Taken::Last
            }
            Progress::Failed(why) => {
                *state = StudyState::Failed(why);
                Taken::Last
            }
        });
        if gone && self.is_running() {
            self.state = StudyState::Failed(lost("study"));
        }
    }

    pub fn is_running(&self) -> bool {
        matches!(self.state, StudyState::Running { .. })
    }

    /// Asks the thread to stop after the run in progress.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

impl Drop for StudyView {
    /// Closing the pane cancels its study; the thread ends after its current run, unwaited for.
    fn drop(&mut self) {
        self.cancel();
    }
}

/// Colours of the methods' lines, in `METHODS` order and then around again.
const COLOURS: [Color; 6] = [
    Color::LightCyan,
    Color::LightYellow,
    Color::LightGreen,
    Color::LightMagenta,
    Color::LightBlue,
    Color::White,
];

/// A power of ten as a tick label: 1e-3, 1e0, 1e2.
fn decade(e: f64) -> String {
    format!("1e{}", e.round() as i64)
}

/// Whole decades covering `values` (log10 already taken), at least one decade wide.
fn decade_bounds(values: impl Iterator<Item = f64>) -> [f64; 2] {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return [-1.0, 0.0];
    }
    let (lo, hi) = (lo.floor(), hi.ceil());
    [lo, if hi > lo { hi } else { lo + 1.0 }]
}

/// Tick labels for the y axis, which ratatui spaces evenly from bottom to top: whole decades
/// only, so the number of gaps between labels divides the number of decades (at most `max`).
fn decade_labels(b: [f64; 2], max: usize) -> Vec<Span<'static>> {
    let decades = ((b[1] - b[0]).round() as usize).max(1);
    let gaps = (1..=max.saturating_sub(1).max(1))
        .rev()
        .find(|g| decades.is_multiple_of(*g))
        .unwrap_or(1);
    (0..=gaps)
        .map(|i| Span::raw(decade(b[0] + (decades / gaps * i) as f64)))
        .collect()
}

/// Tick labels for the x axis. ratatui centres the inner x labels at (i + 1.5) / n of the width,
/// not at their values, so only the ends and, for an even number of decades, the middle (which
/// it does centre) are labelled.
fn x_decade_labels(b: [f64; 2]) -> Vec<Span<'static>> {
    let decades = (b[1] - b[0]).round() as i64;
    let mut v = vec![Span::raw(decade(b[0]))];
    if decades >= 2 && decades % 2 == 0 {
        v.push(Span::raw(decade(b[0] + (decades / 2) as f64)));
    }
    v.push(Span::raw(decade(b[1])));
    v
}

/// Draws the pane into `area` (it covers the preview).
pub fn draw(f: &mut Frame, view: &StudyView, area: Rect) {
    f.render_widget(Clear, area);
    let block = Block::bordered().title(format!(
        " work-precision of {} (t = {} s, 1 thread) ",
        view.label, view.plan.opts.until,
    ));
    let inner = block.inner(area);
    f.render_widget(block, area);
    match &view.state {
        StudyState::Running { done, total, next } => {
            let [g, t] = Layout::vertical([Constraint::Length(3), Constraint::Min(1)]).areas(inner);
            let ratio = (*done as f64 / (*total).max(1) as f64).clamp(0.0, 1.0);
            f.render_widget(
                Gauge::default()
                    .block(Block::bordered().title(" studying the lab as it is now "))
                    .gauge_style(Style::new().fg(Color::LightCyan))
                    .ratio(ratio)
                    .label(format!("run {}/{}: {next}", done + 1, total)),
                g,
            );
            f.render_widget(
                Paragraph::new(vec![
                    Line::from(
                        " Each method runs at each step from the same start; the error is the RMS",
                    ),
                    Line::from(
                        " distance from an RK4 reference at a much smaller step, per cloth size.",
                    ),
                    Line::from(
                        " The simulation keeps running; closing this pane cancels the study.",
                    ),
                ])
                .italic(),
                t,
            );
        }
        StudyState::Failed(why) => f.render_widget(
            Paragraph::new(format!(" the study failed: {why}"))
                .red()
                .wrap(Wrap { trim: true }),
            inner,
        ),
        StudyState::Done(s) => draw_chart(f, s, &view.plan, inner),
    }
}

/// The steps the plan tries, for the notes under the chart.
fn plan_steps(plan: &Plan) -> String {
    let dts: Vec<String> = plan.dts.iter().map(|d| format!("{d:.1e}")).collect();
    format!("dt {} s", dts.join(", "))
}

fn draw_chart(f: &mut Frame, s: &Study, plan: &Plan, area: Rect) {
    let [chart_area, notes] =
        Layout::vertical([Constraint::Min(6), Constraint::Length(4)]).areas(area);
    let methods: Vec<&str> = s.points.iter().fold(vec![], |mut v, p| {
        if !v.contains(&p.method) {
            v.push(p.method);
        }
        v
    });
    let lg = |x: f64| if x > 0.0 { x.log10() } else { f64::NAN };
    let xb = decade_bounds(s.points.iter().map(|p| lg(p.cost)));
    let yb = decade_bounds(s.points.iter().filter(|p| !p.exploded).map(|p| lg(p.error)));
    // One series per method, in step order (largest step = cheapest first); exploded runs sit on
    // the top edge, where an infinite error would be.
    let series: Vec<Vec<(f64, f64)>> = methods
        .iter()
        .map(|m| {
            s.points
                .iter()
                .filter(|p| p.method == *m && !p.exploded && p.error > 0.0)
                .map(|p| (lg(p.cost), lg(p.error)))
                .collect()
        })
        .collect();
    let exploded: Vec<(f64, f64)> = s
        .points
        .iter()
        .filter(|p| p.exploded)
        .map(|p| (lg(p.cost).clamp(xb[0], xb[1]), yb[1]))
        .collect();
    let mut datasets: Vec<Dataset> = methods
        .iter()
        .zip(&series)
        .enumerate()
        .map(|(i, (m, pts))| {
            Dataset::default()
                .name(m.to_string())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(COLOURS[i % COLOURS.len()]))
                .data(pts)
        })
        .collect();
    if !exploded.is_empty() {
        datasets.push(
            Dataset::default()
                .name("exploded (top edge)")
                .marker(Marker::Block)
                .graph_type(GraphType::Scatter)
                .style(Style::new().fg(Color::LightRed))
                .data(&exploded),
        );
    }
    let chart = Chart::new(datasets)
        .x_axis(
            Axis::default()
                .title("cost: wall s per simulated s (log)")
                .bounds(xb)
                .labels(x_decade_labels(xb))
                .style(Style::new().fg(Color::Gray)),
        )
        .y_axis(
            Axis::default()
                .title("error (log)")
                .bounds(yb)
                .labels(decade_labels(yb, 6))
                .style(Style::new().fg(Color::Gray)),
        )
        .legend_position(Some(ratatui::widgets::LegendPosition::TopRight))
        .hidden_legend_constraints((Constraint::Percentage(60), Constraint::Percentage(60)));
    f.render_widget(chart, chart_area);

    let mut lines = vec![Line::from(format!(
        " reference rk4 at dt {:.1e} s, own error {:.1e} ({} the smallest shown, {:.1e}); by {}",
        s.reference.dt,
        s.reference.error,
        if s.reference_ok { "below" } else { "NOT below" },
        s.min_error,
        if s.by_statistics {
            "statistics"
        } else {
            "trajectories"
        }
    ))];
    let blown: Vec<String> = s
        .points
        .iter()
        .filter(|p| p.exploded)
        .map(|p| format!("{} at dt {:.1e}", p.method, p.dt))
        .collect();
    lines.push(if blown.is_empty() {
        Line::from(" no run exploded").green()
    } else {
        Line::from(format!(" exploded: {}", blown.join(", "))).light_red()
    });
    lines.push(Line::from(format!(
        " {} · Enter reruns on the lab as it is now · v or Esc closes",
        plan_steps(plan)
    )));
    f.render_widget(Paragraph::new(lines).wrap(Wrap { trim: true }), notes);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decades_cover_the_values_and_label_powers_of_ten() {
        let b = decade_bounds([-3.2, -1.5, f64::NAN].into_iter());
        assert_eq!(b, [-4.0, -1.0]);
        let labels: Vec<String> = decade_labels(b, 6)
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert_eq!(labels, ["1e-4", "1e-3", "1e-2", "1e-1"]);
        // Seven decades do not split into at most five even gaps: only the ends, never a
        // label at a position that is not its value.
        let labels: Vec<String> = decade_labels([-8.0, -1.0], 6)
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert_eq!(labels, ["1e-8", "1e-1"]);
        let labels: Vec<String> = decade_labels([-8.0, 0.0], 6)
            .iter()
            .map(|s| s.content.to_string())
            .collect();
        assert_eq!(labels, ["1e-8", "1e-6", "1e-4", "1e-2", "1e0"]);
        let x = |b| -> Vec<String> {
            x_decade_labels(b)
                .iter()
                .map(|s| s.content.to_string())
                .collect()
        };
        assert_eq!(x([-2.0, 2.0]), ["1e-2", "1e0", "1e2"]);
        assert_eq!(x([-2.0, 1.0]), ["1e-2", "1e1"]);
        // A single value still spans one decade; nothing finite gives a default.
        assert_eq!(decade_bounds([2.0].into_iter()), [2.0, 3.0]);
        assert_eq!(decade_bounds([f64::INFINITY].into_iter()), [-1.0, 0.0]);
    }

    #[test]
    fn the_plan_scales_with_the_labs_step() {
        let lab = Lab::default();
        let p = plan_for(&lab);
        assert_eq!(p.dts[2], lab.sim.dt());
        assert_eq!(p.dts[0], 4.0 * lab.sim.dt());
        assert_eq!(total_runs(&p), METHODS.len() * DT_FACTORS.len() + 2);
    }
}
