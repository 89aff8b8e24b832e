//! Reading back what an SVG of `coastnav::plot` says: its text elements in
//! document order, and its elements by tag and attribute.
#![allow(dead_code)]

/// The content of every `<text>` element, in order, trimmed, entities decoded.
pub fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..];
            Some(body[..body.find("</text>")?].trim().to_string())
        })
        .map(|t| {
            t.replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&quot;", "\"")
                .replace("&apos;", "'")
                .replace("&amp;", "&")
        })
        .collect()
}

/// The text right after the text `label`: a Stanford region's count, drawn
/// under its name. Panics when `label` is not there.
pub fn after<'a>(texts: &'a [String], label: &str) -> &'a str {
    let k = texts
        .iter()
        .position(|t| t == label)
        .unwrap_or_else(|| panic!("no text {label:?} in {texts:?}"));
    &texts[k + 1]
}

/// The elements `<tag ...>` whose attributes contain `attr` (e.g. `stroke="#303030"`).
pub fn count(svg: &str, tag: &str, attr: &str) -> usize {
    svg.split(&format!("<{tag} "))
        .skip(1)
        .filter(|e| e[..e.find('>').unwrap_or(e.len())].contains(attr))
        .count()
}
