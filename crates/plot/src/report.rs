//! A self-contained HTML page from a report in plain Markdown (headings, paragraphs,
//! images with captions, tables, `code`): inline CSS, images linked relatively (the
//! folder can be zipped and mailed), tables sortable by a click on a column head (a few
//! lines of inline script; no external file).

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

/// The page for `md`; `summary` is shown in a box at the top (one item per entry).
pub fn html(title: &str, summary: &[String], md: &str) -> String {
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
            let _ = writeln!(
                body,
                "<figure><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\"></a><figcaption>{2}</figcaption></figure>",
                esc(src),
                esc(alt),
                inline(alt)
            );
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
        let h = html("Report", &["version 1".into()], md);
        assert!(h.contains("<figure><a href=\"fig2.png\"><img src=\"fig2.png\""));
        assert!(h.contains("<figcaption>Fig. 2: Act (L&amp;W Fig. 2)</figcaption>"));
        assert!(
            h.contains("<table class=\"sortable\">") && h.contains("<th>a</th>") && h.contains("<code>x&lt;y</code>")
        );
        assert!(h.contains("<li>version 1</li>") && h.contains("<h2>Fig. 2 — a &amp; b</h2>"));
        assert!(!h.contains("src=\"http"), "self-contained: no external resources");
    }
}
