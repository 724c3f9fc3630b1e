//! The one HTML page builder of the reports (`reproduce`, `calibrate`):
//! self-contained pages with relative image paths, text escaped in one
//! place.

use std::fmt::Write as _;

/// Escape text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A report page, built top to bottom.
#[derive(Debug, Clone)]
pub struct Page {
    html: String,
}

impl Page {
    /// A page with `title` (also its first heading).
    pub fn new(title: &str) -> Self {
        let mut html = String::new();
        let _ = write!(
            html,
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <title>{t}</title>\n<style>\n\
             body {{ font-family: sans-serif; max-width: 1100px; margin: 2em auto; }}\n\
             table {{ border-collapse: collapse; margin: 1em 0; }}\n\
             td, th {{ border: 1px solid #aaa; padding: 2px 8px; text-align: left; }}\n\
             figure {{ margin: 2em 0; }} img {{ max-width: 100%; }} .bad {{ color: #a00; }}\n\
             </style>\n</head>\n<body>\n<h1>{t}</h1>\n",
            t = esc(title)
        );
        Self { html }
    }

    /// A second-level heading.
    pub fn heading(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.html, "<h2>{}</h2>", esc(text));
        self
    }

    /// A paragraph of plain text.
    pub fn text(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.html, "<p>{}</p>", esc(text));
        self
    }

    /// A paragraph of markup the caller built (escape its text with [`esc`]).
    pub fn markup(&mut self, html: &str) -> &mut Self {
        let _ = writeln!(self.html, "<p>{html}</p>");
        self
    }

    /// A table of plain text cells; `header` may be empty.
    pub fn table<S: AsRef<str>>(&mut self, header: &[&str], rows: &[Vec<S>]) -> &mut Self {
        self.html.push_str("<table>\n");
        if !header.is_empty() {
            self.html.push_str("<tr>");
            for h in header {
                let _ = write!(self.html, "<th>{}</th>", esc(h));
            }
            self.html.push_str("</tr>\n");
        }
        for r in rows {
            self.html.push_str("<tr>");
            for c in r {
                let _ = write!(self.html, "<td>{}</td>", esc(c.as_ref()));
            }
            self.html.push_str("</tr>\n");
        }
        self.html.push_str("</table>\n");
        self
    }

    /// A bulleted list of markup items.
    pub fn list(&mut self, items: &[String]) -> &mut Self {
        self.html.push_str("<ul>\n");
        for i in items {
            let _ = writeln!(self.html, "<li>{i}</li>");
        }
        self.html.push_str("</ul>\n");
        self
    }

    /// A figure: the image at `src` (relative to the page) and a caption
    /// (markup).
    pub fn figure(&mut self, src: &str, alt: &str, caption: &str) -> &mut Self {
        let _ = write!(
            self.html,
            "<figure>\n<img src=\"{}\" alt=\"{}\">\n<figcaption>{caption}</figcaption>\n\
             </figure>\n",
            esc(src),
            esc(alt)
        );
        self
    }

    /// The finished page.
    pub fn finish(mut self) -> String {
        self.html.push_str("</body>\n</html>\n");
        self.html
    }
}

/// A JSON value flattened to `(dotted.key, value)` rows, nulls left out:
/// a config or options table for a report.
pub fn flatten(v: &serde_json::Value) -> Vec<(String, String)> {
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, v) in m {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            serde_json::Value::Null => {}
            other => out.push((prefix.to_string(), other.to_string())),
        }
    }
    let mut out = Vec::new();
    walk("", v, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pages_escape_text_and_close() {
        let mut p = Page::new("a < b");
        p.heading("x & y")
            .table(&["k"], &[vec!["<v>"]])
            .figure("f.png", "F", "<b>caption</b>");
        let h = p.finish();
        assert!(h.contains("<title>a &lt; b</title>") && h.contains("<td>&lt;v&gt;</td>"));
        assert!(h.contains("<b>caption</b>") && h.ends_with("</html>\n"));
        let rows = flatten(&serde_json::json!({"a": {"b": 1, "c": null}, "d": "x"}));
        assert_eq!(
            rows,
            vec![("a.b".into(), "1".into()), ("d".into(), "\"x\"".into())]
        );
    }
}
