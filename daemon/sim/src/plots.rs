//! The figures of `exoteach sim`: every joint over time (demonstrations, generated trajectory,
//! tracked trajectory) and the hand's path in task space through forward kinematics.

use super::svg::{Chart, Figure, Series, Style};

/// A motion to plot: times (seconds, from its own start) and postures.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Track {
    /// Times, seconds.
    pub t: Vec<f64>,
    /// Postures, one row per time.
    pub q: Vec<Vec<f64>>,
}

/// What the figures show.
#[derive(Debug, Clone, Copy)]
pub struct PlotData<'a> {
    /// Robot and task, for the titles.
    pub title: &'a str,
    /// Joint names.
    pub joints: &'a [String],
    /// The demonstrations, trimmed to their motion, each from its own time 0.
    pub demos: &'a [Track],
    /// The generated trajectory q*(t).
    pub generated: &'a Track,
    /// The tracked trajectory q(t) during playback, on the generated trajectory's time axis.
    pub tracked: &'a Track,
}

const DEMO_COLOR: &str = "#4c72b0";
const GENERATED_COLOR: &str = "#111111";
const TRACKED_COLOR: &str = "#dd5533";

fn joint_series(label: &str, track: &Track, joint: usize, style: &Style) -> Series {
    Series {
        label: label.into(),
        points: track
            .t
            .iter()
            .zip(&track.q)
            .map(|(t, q)| (*t, q[joint].to_degrees()))
            .collect(),
        style: style.clone(),
    }
}

/// One chart per joint, two per row.
pub fn joints_figure(data: &PlotData<'_>) -> Figure {
    let demo_style = Style::solid(DEMO_COLOR, 1.2).translucent(0.45);
    let generated_style = Style::dashed(GENERATED_COLOR, 2.0);
    let tracked_style = Style::solid(TRACKED_COLOR, 1.4);
    let charts = data
        .joints
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let mut series: Vec<Series> = data
                .demos
                .iter()
                .map(|d| joint_series("demonstrations", d, j, &demo_style))
                .collect();
            series.push(joint_series(
                "generated q*",
                data.generated,
                j,
                &generated_style,
            ));
            series.push(joint_series("tracked q", data.tracked, j, &tracked_style));
            Chart {
                title: name.clone(),
                x_label: "time (s)".into(),
                y_label: "angle (deg)".into(),
                series,
                equal_aspect: false,
            }
        })
        .collect();
    Figure {
        title: format!("{}: joints", data.title),
        charts,
        columns: 2,
        cell: (460.0, 270.0),
    }
}

/// The hand's path: for each pair of axes (e.g. x-z, the side view), one chart in metres with
/// equal scales. `tip` maps a posture to the hand's position (forward kinematics).
pub fn hand_figure(
    data: &PlotData<'_>,
    views: &[(&str, usize, usize)],
    tip: &mut dyn FnMut(&[f64]) -> [f64; 3],
) -> Figure {
    const AXES: [&str; 3] = ["x (m)", "y (m)", "z (m)"];
    let mut path = |track: &Track| -> Vec<[f64; 3]> { track.q.iter().map(|q| tip(q)).collect() };
    let demos: Vec<Vec<[f64; 3]>> = data.demos.iter().map(&mut path).collect();
    let generated = path(data.generated);
    let tracked = path(data.tracked);
    let series = |label: &str, points: &[[f64; 3]], a: usize, b: usize, style: &Style| Series {
        label: label.into(),
        points: points.iter().map(|p| (p[a], p[b])).collect(),
        style: style.clone(),
    };
    let charts = views
        .iter()
        .map(|&(title, a, b)| {
            let mut all: Vec<Series> = demos
                .iter()
                .map(|d| {
                    series(
                        "demonstrations",
                        d,
                        a,
                        b,
                        &Style::solid(DEMO_COLOR, 1.2).translucent(0.45),
                    )
                })
                .collect();
            all.push(series(
                "generated",
                &generated,
                a,
                b,
                &Style::dashed(GENERATED_COLOR, 2.0),
            ));
            all.push(series(
                "tracked",
                &tracked,
                a,
                b,
                &Style::solid(TRACKED_COLOR, 1.4),
            ));
            Chart {
                title: title.into(),
                x_label: AXES[a].into(),
                y_label: AXES[b].into(),
                series: all,
                equal_aspect: true,
            }
        })
        .collect();
    Figure {
        title: format!("{}: hand path (forward kinematics)", data.title),
        charts,
        columns: views.len().min(2),
        cell: (460.0, 400.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(offset: f64) -> Track {
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
        let q = t.iter().map(|t| vec![t.sin() + offset, t.cos()]).collect();
        Track { t, q }
    }

    #[test]
    fn the_joint_figure_has_a_chart_per_joint_with_every_line() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let demos = vec![track(0.0), track(0.01), track(-0.01)];
        let (generated, tracked) = (track(0.0), track(0.001));
        let data = PlotData {
            title: "t",
            joints: &joints,
            demos: &demos,
            generated: &generated,
            tracked: &tracked,
        };
        let figure = joints_figure(&data);
        assert_eq!(figure.charts.len(), 2);
        assert_eq!(figure.charts[1].series.len(), 5);
        // Degrees: cos(0) = 1 rad is 57.3 degrees.
        assert!((figure.charts[1].series[3].points[0].1 - 57.29577951308232).abs() < 1e-9);
        let svg = figure.to_svg();
        assert!(roxmltree::Document::parse(&svg).is_ok());
    }

    #[test]
    fn the_hand_figure_maps_postures_through_the_kinematics() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let demos = vec![track(0.0)];
        let (generated, tracked) = (track(0.0), track(0.0));
        let data = PlotData {
            title: "t",
            joints: &joints,
            demos: &demos,
            generated: &generated,
            tracked: &tracked,
        };
        let mut tip = |q: &[f64]| [q[0], 0.0, 2.0 * q[1]];
        let figure = hand_figure(&data, &[("side", 0, 2)], &mut tip);
        let p = figure.charts[0].series[0].points[10];
        assert!((p.0 - 0.1f64.sin()).abs() < 1e-12 && (p.1 - 2.0 * 0.1f64.cos()).abs() < 1e-12);
        assert!(figure.charts[0].equal_aspect);
    }
}
