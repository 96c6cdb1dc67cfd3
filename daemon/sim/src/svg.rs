//! A small SVG plotting module: line charts with axes, "nice" ticks, labels and a legend, laid out
//! in a grid. Enough for `exoteach sim`'s figures, with no dependency.

use std::fmt::Write;

/// How a series is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    /// Stroke colour (any SVG colour).
    pub color: String,
    /// Stroke width, pixels.
    pub width: f64,
    /// Dash pattern (`stroke-dasharray`), if dashed.
    pub dash: Option<String>,
    /// Stroke opacity in [0, 1].
    pub opacity: f64,
}

impl Style {
    /// A solid line.
    pub fn solid(color: &str, width: f64) -> Self {
        Style {
            color: color.into(),
            width,
            dash: None,
            opacity: 1.0,
        }
    }

    /// A dashed line.
    pub fn dashed(color: &str, width: f64) -> Self {
        Style {
            dash: Some("6 4".into()),
            ..Style::solid(color, width)
        }
    }

    /// The same style, translucent.
    pub fn translucent(mut self, opacity: f64) -> Self {
        self.opacity = opacity;
        self
    }
}

/// One line of a chart. Series sharing a label share one legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y); non-finite points break the line.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub style: Style,
}

/// A line chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    /// Title above the plot area.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Same scale on both axes (for paths in space).
    pub equal_aspect: bool,
}

/// Charts in a grid, with a title.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title at the top.
    pub title: String,
    /// The charts, row by row.
    pub charts: Vec<Chart>,
    /// Charts per row.
    pub columns: usize,
    /// Size of one chart cell, pixels.
    pub cell: (f64, f64),
}

/// Most points drawn per series: longer series are thinned (every k-th point, ends kept).
const MAX_POINTS: usize = 1200;
const MARGIN_LEFT: f64 = 62.0;
const MARGIN_RIGHT: f64 = 16.0;
const MARGIN_TOP: f64 = 46.0;
const MARGIN_BOTTOM: f64 = 44.0;
const FIGURE_TITLE: f64 = 34.0;

impl Figure {
    /// The figure as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        let columns = self.columns.max(1);
        let rows = self.charts.len().div_ceil(columns).max(1);
        let (cw, ch) = self.cell;
        // Wide enough for the title (about 9.5 px per character at 16 px bold); the charts are
        // centred.
        let grid = cw * columns as f64;
        let width = grid
            .max(40.0 + 9.5 * self.title.chars().count() as f64)
            .ceil();
        let left = (width - grid) / 2.0;
        let height = FIGURE_TITLE + ch * rows as f64;
        let mut out = String::new();
        let _ = writeln!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="Helvetica, Arial, sans-serif" font-size="12">"#
        );
        let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            out,
            r#"<text x="{}" y="22" text-anchor="middle" font-size="16" font-weight="bold">{}</text>"#,
            width / 2.0,
            escape(&self.title)
        );
        for (i, chart) in self.charts.iter().enumerate() {
            let x = left + (i % columns) as f64 * cw;
            let y = FIGURE_TITLE + (i / columns) as f64 * ch;
            chart.render(&mut out, i, (x, y, cw, ch));
        }
        out.push_str("</svg>\n");
        out
    }
}

impl Chart {
    fn render(&self, out: &mut String, id: usize, (x0, y0, w, h): (f64, f64, f64, f64)) {
        let (px, py) = (x0 + MARGIN_LEFT, y0 + MARGIN_TOP);
        let (pw, ph) = (
            w - MARGIN_LEFT - MARGIN_RIGHT,
            h - MARGIN_TOP - MARGIN_BOTTOM,
        );
        let (mut xr, mut yr) = self.ranges();
        if self.equal_aspect {
            // Widen the range that is too narrow for one unit to take the same pixels on both axes.
            let (sx, sy) = ((xr.1 - xr.0) / pw, (yr.1 - yr.0) / ph);
            if sx > sy {
                let grow = (sx * ph - (yr.1 - yr.0)) / 2.0;
                yr = (yr.0 - grow, yr.1 + grow);
            } else {
                let grow = (sy * pw - (xr.1 - xr.0)) / 2.0;
                xr = (xr.0 - grow, xr.1 + grow);
            }
        }
        let map_x = |x: f64| px + (x - xr.0) / (xr.1 - xr.0) * pw;
        let map_y = |y: f64| py + ph - (y - yr.0) / (yr.1 - yr.0) * ph;

        let _ = writeln!(
            out,
            r#"<text x="{}" y="{}" text-anchor="middle" font-size="13" font-weight="bold">{}</text>"#,
            px + pw / 2.0,
            y0 + 18.0,
            escape(&self.title)
        );
        let _ = writeln!(
            out,
            r##"<clipPath id="clip{id}"><rect x="{px:.1}" y="{py:.1}" width="{pw:.1}" height="{ph:.1}"/></clipPath>"##
        );
        // Grid and ticks.
        for (value, label) in ticks(xr) {
            let x = map_x(value);
            let _ = writeln!(
                out,
                r##"<line x1="{x:.1}" y1="{py:.1}" x2="{x:.1}" y2="{:.1}" stroke="#e4e4e4"/><text x="{x:.1}" y="{:.1}" text-anchor="middle" fill="#444">{label}</text>"##,
                py + ph,
                py + ph + 15.0
            );
        }
        for (value, label) in ticks(yr) {
            let y = map_y(value);
            let _ = writeln!(
                out,
                r##"<line x1="{px:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e4e4e4"/><text x="{:.1}" y="{:.1}" text-anchor="end" fill="#444">{label}</text>"##,
                px + pw,
                px - 5.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            out,
            r##"<rect x="{px:.1}" y="{py:.1}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="#555"/>"##
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            px + pw / 2.0,
            py + ph + 34.0,
            escape(&self.x_label)
        );
        let (lx, ly) = (x0 + 14.0, py + ph / 2.0);
        let _ = writeln!(
            out,
            r#"<text x="{lx:.1}" y="{ly:.1}" text-anchor="middle" transform="rotate(-90 {lx:.1} {ly:.1})">{}</text>"#,
            escape(&self.y_label)
        );
        // The lines, clipped to the plot area.
        let _ = writeln!(out, r#"<g clip-path="url(#clip{id})" fill="none">"#);
        for series in &self.series {
            for run in runs(&series.points) {
                let mut d = String::new();
                for &(x, y) in thin(run).iter() {
                    let _ = write!(d, "{:.1},{:.1} ", map_x(x), map_y(y));
                }
                let _ = writeln!(
                    out,
                    r#"<polyline points="{}" {}/>"#,
                    d.trim_end(),
                    stroke(&series.style)
                );
            }
        }
        out.push_str("</g>\n");
        // Legend: one entry per distinct label, in a row between the title and the plot area.
        let mut labels: Vec<(&str, &Style)> = Vec::new();
        for series in &self.series {
            if !series.label.is_empty() && !labels.iter().any(|(l, _)| *l == series.label) {
                labels.push((&series.label, &series.style));
            }
        }
        let widths: Vec<f64> = labels
            .iter()
            .map(|(l, _)| 30.0 + 6.5 * l.chars().count() as f64 + 14.0)
            .collect();
        let mut x = px + (pw - widths.iter().sum::<f64>()).max(0.0) / 2.0;
        let y = y0 + 36.0;
        for ((label, style), width) in labels.iter().zip(&widths) {
            let opaque = Style {
                opacity: 1.0,
                ..(*style).clone()
            };
            let _ = writeln!(
                out,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" {}/><text x="{:.1}" y="{:.1}">{}</text>"#,
                x,
                y - 4.0,
                x + 22.0,
                y - 4.0,
                stroke(&opaque),
                x + 27.0,
                y,
                escape(label)
            );
            x += width;
        }
    }

    /// The data's ranges, padded by 5 %, never empty.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
        let mut yr = xr;
        for &(x, y) in self.series.iter().flat_map(|s| &s.points) {
            if x.is_finite() && y.is_finite() {
                xr = (xr.0.min(x), xr.1.max(x));
                yr = (yr.0.min(y), yr.1.max(y));
            }
        }
        let pad = |(lo, hi): (f64, f64), fraction: f64| {
            if !lo.is_finite() {
                (0.0, 1.0)
            } else if hi - lo < 1e-12 {
                (lo - 0.5, hi + 0.5)
            } else {
                let p = (hi - lo) * fraction;
                (lo - p, hi + p)
            }
        };
        (pad(xr, 0.0), pad(yr, 0.05))
    }
}

fn stroke(style: &Style) -> String {
    let mut s = format!(
        r#"stroke="{}" stroke-width="{}" stroke-linejoin="round""#,
        escape(&style.color),
        style.width
    );
    if style.opacity < 1.0 {
        let _ = write!(s, r#" stroke-opacity="{}""#, style.opacity);
    }
    if let Some(dash) = &style.dash {
        let _ = write!(s, r#" stroke-dasharray="{}""#, escape(dash));
    }
    s
}

/// The maximal runs of finite points.
fn runs(points: &[(f64, f64)]) -> Vec<&[(f64, f64)]> {
    points
        .split(|(x, y)| !x.is_finite() || !y.is_finite())
        .filter(|run| !run.is_empty())
        .collect()
}

/// At most MAX_POINTS points of a run, evenly strided, first and last kept.
fn thin(run: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if run.len() <= MAX_POINTS {
        return run.to_vec();
    }
    let stride = run.len().div_ceil(MAX_POINTS - 1);
    let mut out: Vec<(f64, f64)> = run.iter().step_by(stride).copied().collect();
    if let Some(last) = run.last()
        && out.last() != Some(last)
    {
        out.push(*last);
    }
    out
}

/// About six ticks at 1, 2 or 5 times a power of ten, inside `range`, with their labels.
pub fn ticks((lo, hi): (f64, f64)) -> Vec<(f64, String)> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return Vec::new();
    }
    // The step of 1, 2, 5 or 10 times a power of ten that gives closest to six intervals.
    let magnitude = 10f64.powf((span / 6.0).log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .min_by(|a, b| {
            ((span / a) - 6.0)
                .abs()
                .total_cmp(&((span / b) - 6.0).abs())
        })
        .unwrap_or(magnitude);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let value = k as f64 * step;
            // "-0" reads badly.
            let value = if value.abs() < step * 1e-9 {
                0.0
            } else {
                value
            };
            (value, format!("{value:.decimals$}"))
        })
        .collect()
}

/// Escapes text for XML content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure() -> Figure {
        let sine: Vec<(f64, f64)> = (0..5000)
            .map(|i| {
                let t = i as f64 * 1e-3;
                (t, t.sin())
            })
            .collect();
        let mut broken = sine.clone();
        broken[2500] = (2.5, f64::NAN);
        Figure {
            title: "joints <&> \"test\"".into(),
            charts: vec![
                Chart {
                    title: "a".into(),
                    x_label: "time (s)".into(),
                    y_label: "angle (rad)".into(),
                    series: vec![
                        Series {
                            label: "demo".into(),
                            points: sine.clone(),
                            style: Style::solid("#1f77b4", 1.0).translucent(0.5),
                        },
                        Series {
                            label: "demo".into(),
                            points: broken,
                            style: Style::solid("#1f77b4", 1.0),
                        },
                        Series {
                            label: "generated".into(),
                            points: vec![(0.0, 0.0), (1.0, 1.0)],
                            style: Style::dashed("black", 2.0),
                        },
                    ],
                    equal_aspect: false,
                },
                Chart {
                    title: "empty".into(),
                    equal_aspect: true,
                    ..Chart::default()
                },
                Chart {
                    title: "path".into(),
                    series: vec![Series {
                        label: "hand".into(),
                        points: vec![(0.0, 0.0), (0.1, 0.3), (0.2, 0.1)],
                        style: Style::solid("red", 1.5),
                    }],
                    equal_aspect: true,
                    ..Chart::default()
                },
            ],
            columns: 2,
            cell: (420.0, 260.0),
        }
    }

    #[test]
    fn the_svg_is_well_formed_with_finite_coordinates_inside_the_figure() {
        let svg = figure().to_svg();
        let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        let width: f64 = root.attribute("width").unwrap().parse().unwrap();
        let height: f64 = root.attribute("height").unwrap().parse().unwrap();
        assert_eq!((width, height), (840.0, 34.0 + 2.0 * 260.0));
        // A title wider than the charts widens the figure.
        let mut narrow = figure();
        narrow.columns = 1;
        narrow.cell = (200.0, 100.0);
        let doc_text = narrow.to_svg();
        let doc = roxmltree::Document::parse(&doc_text).unwrap();
        let w: f64 = doc
            .root_element()
            .attribute("width")
            .unwrap()
            .parse()
            .unwrap();
        assert!(w >= 40.0 + 9.5 * narrow.title.chars().count() as f64, "{w}");
        let polylines: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .collect();
        // The sine, the broken sine in two runs, the generated line, the hand path.
        assert_eq!(polylines.len(), 5);
        for line in &polylines {
            let points = line.attribute("points").unwrap();
            let count = points.split(' ').count();
            assert!(count <= MAX_POINTS + 1);
            for pair in points.split(' ') {
                let (x, y) = pair.split_once(',').unwrap();
                let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
                assert!(x.is_finite() && y.is_finite());
                assert!(
                    (0.0..=width).contains(&x) && (0.0..=height).contains(&y),
                    "{x},{y}"
                );
            }
        }
        // One legend entry per distinct label: demo, generated, hand.
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.is_element())
            .filter_map(|n| n.text())
            .collect();
        assert_eq!(texts.iter().filter(|t| **t == "demo").count(), 1);
        assert!(texts.contains(&"generated") && texts.contains(&"hand"));
        assert!(texts.contains(&"joints <&> \"test\""));
    }

    #[test]
    fn equal_aspect_gives_both_axes_the_same_scale() {
        let chart = &figure().charts[2];
        let mut out = String::new();
        chart.render(&mut out, 0, (0.0, 0.0, 400.0, 300.0));
        let wrapped = format!("<g>{out}</g>");
        let doc = roxmltree::Document::parse(&wrapped).unwrap();
        let line = doc
            .descendants()
            .find(|n| n.has_tag_name("polyline"))
            .unwrap();
        let p: Vec<(f64, f64)> = line
            .attribute("points")
            .unwrap()
            .split(' ')
            .map(|s| {
                let (x, y) = s.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        // Data (0,0) -> (0.1,0.3): 0.1 in x and 0.3 in y take pixels in the ratio 1 : 3.
        let (dx, dy) = (p[1].0 - p[0].0, p[0].1 - p[1].1);
        assert!((dy / dx - 3.0).abs() < 0.05, "{dx} {dy}");
    }

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        let t = ticks((-0.03, 1.27));
        for ((value, _), expected) in t.iter().zip([0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2]) {
            assert!((value - expected).abs() < 1e-12);
        }
        let labels: Vec<&str> = t.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(
            labels,
            vec!["0.0", "0.2", "0.4", "0.6", "0.8", "1.0", "1.2"]
        );
        assert_eq!(
            ticks((0.0, 50.0))
                .iter()
                .map(|(_, l)| l.as_str())
                .collect::<Vec<_>>(),
            vec!["0", "10", "20", "30", "40", "50"]
        );
        assert!(ticks((1.0, 1.0)).is_empty());
        assert!(ticks((f64::NAN, 1.0)).is_empty());
    }
}
