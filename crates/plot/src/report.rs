//! A self-contained HTML page from a report in plain Markdown (headings, paragraphs,
//! images with captions, tables, `code`): inline CSS, figures embedded as data URIs (the
//! page alone shows them; each links to its file beside it), tables sortable by a click
//! on a column head (a few lines of inline script; no external file).

use std::fmt::Write as _;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Inline Markdown: `code` spans; the rest escaped.
fn inline(s: &str) -> String {
    let mut out = String::new();
    for (k, part) in s.split('`').enumerate() {
        if k % 2 == 1 {
            let _ = write!(out, "<code>{}</code>", esc(part));
        } else {
            out += &esc(part);
        }
    }
    out
}

/// `![caption](src)` on a line of its own.
fn image(line: &str) -> Option<(&str, &str)> {
    let rest = line.trim().strip_prefix("![")?;
    let (alt, rest) = rest.split_once("](")?;
    let src = rest.strip_suffix(')')?;
    Some((alt, src))
}

const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.7em;border-bottom:2px solid #0072b2;padding-bottom:.2em}h2{font-size:1.3em;margin-top:2em;color:#0072b2}\
.summary{background:#f4f7fa;border:1px solid #d5dde5;border-radius:6px;padding:.6em 1em}\
figure{margin:1.2em 0;text-align:center}figure img{max-width:100%;border:1px solid #ddd}\
figcaption{font-size:.92em;color:#444;margin-top:.4em;text-align:left}\
table{border-collapse:collapse;margin:1em 0;font-size:.92em}th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#e8eef4;cursor:pointer;user-select:none}th:hover{background:#d6e2ee}tr:nth-child(even) td{background:#fafafa}\
td:first-child,th:first-child{text-align:left}code{background:#f1f1f1;padding:0 3px;border-radius:3px;font-size:.9em}";

const SORT: &str = "document.querySelectorAll('table.sortable th').forEach(function(th,i){th.addEventListener('click',function(){\
var t=th.closest('table'),b=t.tBodies[0],r=Array.from(b.rows),d=th.dataset.dir==='a'?'d':'a';th.dataset.dir=d;\
var n=function(x){var v=parseFloat(x.replace(/[^0-9eE+.\\-−]/g,'').replace('−','-'));return isNaN(v)?x:v};\
r.sort(function(p,q){var a=n(p.cells[i].textContent),c=n(q.cells[i].textContent);var s=a<c?-1:a>c?1:0;return d==='a'?s:-s});\
r.forEach(function(x){b.appendChild(x)})})})";

/// Standard base64 (RFC 4648, with padding).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n =
            (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The page for `md`; `summary` is shown in a box at the top (one item per entry).
/// Images are read from `dir` (the report's folder) and embedded; an image that is not
/// there is listed as missing.
pub fn html(title: &str, summary: &[String], md: &str, dir: &std::path::Path) -> String {
    let mut body = String::new();
    let mut table: Vec<Vec<String>> = Vec::new();
    let flush = |table: &mut Vec<Vec<String>>, body: &mut String| {
        if table.is_empty() {
            return;
        }
        body.push_str("<table class=\"sortable\">\n<thead><tr>");
        for c in &table[0] {
            let _ = write!(body, "<th>{}</th>", inline(c));
        }
        body.push_str("</tr></thead>\n<tbody>\n");
        for row in &table[1..] {
            body.push_str("<tr>");
            for c in row {
                let _ = write!(body, "<td>{}</td>", inline(c));
            }
            body.push_str("</tr>\n");
        }
        body.push_str("</tbody></table>\n");
        table.clear();
    };
    for l in md.lines() {
        if l.starts_with('|') {
            let cells: Vec<String> = l.trim().trim_matches('|').split('|').map(|c| c.trim().to_owned()).collect();
            if !cells.iter().all(|c| !c.is_empty() && c.chars().all(|ch| ch == '-' || ch == ':')) {
                table.push(cells);
            }
            continue;
        }
        flush(&mut table, &mut body);
        if let Some(h) = l.strip_prefix("## ") {
            let _ = writeln!(body, "<h2>{}</h2>", inline(h));
        } else if l.starts_with("# ") {
            // The page title is written once, above the summary.
        } else if let Some((alt, src)) = image(l) {
            let mime = if src.ends_with(".svg") { "image/svg+xml" } else { "image/png" };
            let data = std::fs::read(dir.join(src)).map(|b| format!("data:{mime};base64,{}", base64(&b)));
            match data {
                Ok(uri) => {
                    let _ = writeln!(
                        body,
                        "<figure><a href=\"{0}\"><img src=\"{3}\" alt=\"{1}\"></a><figcaption>{2}</figcaption></figure>",
                        esc(src),
                        esc(alt),
                        inline(alt),
                        uri
                    );
                }
                Err(_) => {
                    let _ = writeln!(body, "<p>(figure {} is missing)</p>", inline(src));
                }
            }
        } else if !l.trim().is_empty() {
            let _ = writeln!(body, "<p>{}</p>", inline(l));
        }
    }
    flush(&mut table, &mut body);
    let items: String = summary.iter().map(|s| format!("<li>{}</li>", inline(s))).collect();
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\">\
         <title>{t}</title>\n<style>{STYLE}</style></head>\n<body>\n<h1>{t}</h1>\n<div class=\"summary\"><ul>{items}</ul></div>\n\
         {body}<script>{SORT}</script>\n</body></html>\n",
        t = esc(title)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_becomes_a_page_with_figures_and_sortable_tables() {
        let md = "# T\n\n## Fig. 2 — a & b\n\n![Fig. 2: Act (L&W Fig. 2)](fig2.png)\n\n| a | b |\n|---|---|\n| 1 | `x<y` |\n\ntext";
        let dir = std::env::temp_dir().join(format!("hillfit-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("fig2.png"), b"\x89PNG-bytes").unwrap();
        let h = html("Report", &["version 1".into()], &format!("{md}\n\n![gone](gone.png)\n"), &dir);
        // The figure is in the page itself (copied alone it still shows), linked to its file.
        let uri = format!("data:image/png;base64,{}", base64(b"\x89PNG-bytes"));
        assert!(h.contains(&format!("<figure><a href=\"fig2.png\"><img src=\"{uri}\"")), "{h}");
        assert!(h.contains("(figure <code>gone.png</code> is missing)") || h.contains("(figure gone.png is missing)"));
        assert!(h.contains("<figcaption>Fig. 2: Act (L&amp;W Fig. 2)</figcaption>"));
        assert!(
            h.contains("<table class=\"sortable\">") && h.contains("<th>a</th>") && h.contains("<code>x&lt;y</code>")
        );
        assert!(h.contains("<li>version 1</li>") && h.contains("<h2>Fig. 2 — a &amp; b</h2>"));
        assert!(!h.contains("src=\"http"), "self-contained: no external resources");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn base64_is_rfc_4648() {
        for (raw, enc) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foobar", "Zm9vYmFy")] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }
}
