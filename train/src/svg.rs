//! A small SVG line-chart writer for success curves: a document, panels with a success axis
//! (0–100 %) against iterations, polylines with markers, ±std bands, legends. `report`'s
//! `success.svg` and the study's `curves.svg` are both drawn with it. Pure text.

use std::fmt::Write as _;

/// Escapes text for SVG.
pub fn escape(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// An SVG document being written.
#[derive(Debug, Clone)]
pub struct Svg {
    out: String,
}

impl Svg {
    /// A `w` × `h` document on a white background, sans-serif 12 px.
    pub fn new(w: f64, h: f64) -> Self {
        let mut out = String::new();
        let _ = write!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = write!(out, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
        Svg { out }
    }

    /// Centred text at (`x`, `y`) in `size` px.
    pub fn title(&mut self, x: f64, y: f64, size: u32, text: &str) {
        let _ = write!(
            self.out,
            r#"<text x="{x}" y="{y}" font-size="{size}" text-anchor="middle">{}</text>"#,
            escape(text)
        );
    }

    /// Plain text at (`x`, `y`), with extra attributes.
    pub fn text(&mut self, x: f64, y: f64, attrs: &str, text: &str) {
        let _ = write!(self.out, r#"<text x="{x}" y="{y}"{attrs}>{}</text>"#, escape(text));
    }

    /// A legend entry: a short line in `colour`, then `label`.
    pub fn legend(&mut self, x: f64, y: f64, colour: &str, label: &str) {
        let _ = write!(
            self.out,
            r#"<line x1="{x}" y1="{y}" x2="{}" y2="{y}" stroke="{colour}" stroke-width="2"/>"#,
            x + 20.0
        );
        self.text(x + 26.0, y + 4.0, "", label);
    }

    /// The finished document.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// A plot area: iterations 0..`max_x` across, success 0–1 up.
#[derive(Debug, Clone, Copy)]
pub struct Panel {
    /// Left edge, px.
    pub x0: f64,
    /// Top edge, px.
    pub top: f64,
    /// Width, px.
    pub w: f64,
    /// Height, px.
    pub h: f64,
    /// The iteration at the right edge.
    pub max_x: f64,
}

impl Panel {
    /// Horizontal position of iteration `it`.
    pub fn x(&self, it: f64) -> f64 {
        self.x0 + self.w * it / self.max_x.max(1e-9)
    }

    /// Vertical position of success fraction `rate` (clamped to 0–1).
    pub fn y(&self, rate: f64) -> f64 {
        self.top + self.h * (1.0 - rate.clamp(0.0, 1.0))
    }

    /// Grid lines at 0/25/50/75/100 % (labelled), tick marks at `x_ticks` (labelled), the frame,
    /// and "iteration" under it (`x_label_dy` below the frame).
    pub fn axes(&self, svg: &mut Svg, x_ticks: &[f64], grid: &str, x_label_dy: f64) {
        for pct in [0u32, 25, 50, 75, 100] {
            let yy = self.y(f64::from(pct) / 100.0);
            let _ = write!(
                svg.out,
                r#"<line x1="{}" y1="{yy}" x2="{}" y2="{yy}" stroke="{grid}"/>"#,
                self.x0,
                self.x0 + self.w
            );
            svg.text(self.x0 - 6.0, yy + 4.0, r#" text-anchor="end""#, &format!("{pct}%"));
        }
        let bottom = self.top + self.h;
        for &it in x_ticks {
            let xx = self.x(it);
            let _ =
                write!(svg.out, r##"<line x1="{xx}" y1="{bottom}" x2="{xx}" y2="{}" stroke="#999"/>"##, bottom + 5.0);
            svg.text(xx, bottom + 18.0, r#" text-anchor="middle""#, &format!("{it}"));
        }
        let _ = write!(
            svg.out,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
            self.x0, self.top, self.w, self.h
        );
        svg.text(self.x0 + self.w / 2.0, bottom + x_label_dy, r#" text-anchor="middle""#, "iteration");
    }

    fn points(&self, pts: &[(f64, f64)]) -> String {
        pts.iter().map(|(i, r)| format!("{:.2},{:.2}", self.x(*i), self.y(*r))).collect::<Vec<_>>().join(" ")
    }

    /// A line through (iteration, success) points with a filled marker at each; `attrs` go on
    /// the polyline (e.g. `class="mean"`).
    pub fn line(&self, svg: &mut Svg, pts: &[(f64, f64)], colour: &str, attrs: &str) {
        if pts.is_empty() {
            return;
        }
        let _ = write!(
            svg.out,
            r#"<polyline{attrs} fill="none" stroke="{colour}" stroke-width="2" points="{}"/>"#,
            self.points(pts)
        );
        for (i, r) in pts {
            let _ =
                write!(svg.out, r#"<circle cx="{:.2}" cy="{:.2}" r="2.5" fill="{colour}"/>"#, self.x(*i), self.y(*r));
        }
    }

    /// Hollow markers (e.g. published reference figures).
    pub fn hollow_markers(&self, svg: &mut Svg, pts: &[(f64, f64)], colour: &str, class: &str) {
        for (i, r) in pts {
            let _ = write!(
                svg.out,
                r#"<circle class="{class}" cx="{:.2}" cy="{:.2}" r="4" fill="none" stroke="{colour}" stroke-width="1.5"/>"#,
                self.x(*i),
                self.y(*r)
            );
        }
    }

    /// A translucent band between `lower` and `upper` at the same iterations.
    pub fn band(&self, svg: &mut Svg, upper: &[(f64, f64)], lower: &[(f64, f64)], colour: &str) {
        let mut back: Vec<(f64, f64)> = lower.to_vec();
        back.reverse();
        let _ = write!(
            svg.out,
            r#"<polygon fill="{colour}" fill-opacity="0.15" stroke="none" points="{} {}"/>"#,
            self.points(upper),
            self.points(&back)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_land_where_the_axes_say() {
        let p = Panel { x0: 50.0, top: 10.0, w: 200.0, h: 100.0, max_x: 4.0 };
        assert_eq!((p.x(0.0), p.x(4.0), p.x(2.0)), (50.0, 250.0, 150.0));
        assert_eq!((p.y(1.0), p.y(0.0), p.y(0.25), p.y(2.0)), (10.0, 110.0, 85.0, 10.0));
        let mut s = Svg::new(300.0, 150.0);
        p.axes(&mut s, &[0.0, 2.0, 4.0], "#ddd", 30.0);
        p.line(&mut s, &[(1.0, 0.5), (2.0, 1.0)], "#123456", r#" class="mean""#);
        p.band(&mut s, &[(1.0, 0.6), (2.0, 1.0)], &[(1.0, 0.4), (2.0, 0.9)], "#123456");
        s.legend(10.0, 140.0, "#123456", "a & b");
        let out = s.finish();
        assert!(
            out.contains(
                r##"<polyline class="mean" fill="none" stroke="#123456" stroke-width="2" points="100.00,60.00 150.00,10.00"/>"##
            ),
            "{out}"
        );
        assert!(out.contains(r#"points="100.00,50.00 150.00,10.00 150.00,20.00 100.00,70.00""#), "{out}");
        assert!(out.contains(">a &amp; b</text>") && out.ends_with("</svg>\n"));
        assert_eq!(out.matches("<circle").count(), 2);
    }
}
