//! The SVG of a [`TreeLayout`]: a white page, the edges, then one rounded box per node with its
//! labels in DejaVu Sans Mono (falling back to any monospaced font).

use crate::layout::{FONT_SIZE, TreeLayout};
use crate::xml::write::escape;
use std::fmt::Write;

const EDGE_COLOUR: &str = "#555555";
const BORDER_COLOUR: &str = "#333333";

/// `layout` as a standalone SVG document.
pub fn to_svg(layout: &TreeLayout) -> String {
    let mut out = String::with_capacity(256 + 300 * layout.boxes.len());
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
         font-family=\"DejaVu Sans Mono, monospace\" font-size=\"{FONT_SIZE}\">",
        w = layout.width,
        h = layout.height
    );
    out.push_str("<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    for edge in &layout.edges {
        let points: Vec<String> = edge.points.iter().map(|[x, y]| format!("{x},{y}")).collect();
        let _ = writeln!(
            out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{EDGE_COLOUR}\" stroke-width=\"1.5\"/>",
            points.join(" ")
        );
    }
    for node in &layout.boxes {
        let [r, g, b] = node.kind.fill();
        let _ = writeln!(
            out,
            "<g class=\"{}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" rx=\"6\" fill=\"#{r:02x}{g:02x}{b:02x}\" \
             stroke=\"{BORDER_COLOUR}\"/>",
            node.kind.name(),
            node.x,
            node.y,
            node.width,
            node.height
        );
        for (i, (text, x, y)) in node.lines().into_iter().enumerate() {
            let weight = if i == 0 { " font-weight=\"bold\"" } else { "" };
            let _ = writeln!(
                out,
                "<text x=\"{x}\" y=\"{y}\" text-anchor=\"middle\" dominant-baseline=\"central\"{weight}>{}</text>",
                escape(text)
            );
        }
        out.push_str("</g>\n");
    }
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::layout_document;
    use crate::registry::Registry;
    use crate::tree::parse;

    #[test]
    fn labels_are_escaped_and_every_box_is_drawn() {
        let text = r#"<root><BehaviorTree ID="a&amp;b"><Sequence><GRASP obj="&lt;cup&gt; &quot;x&quot;"/></Sequence></BehaviorTree></root>"#;
        let layout = layout_document(&parse(text, &Registry::pal_v1()).unwrap()).unwrap();
        let svg = to_svg(&layout);
        assert!(svg.contains(">a&amp;b</text>"), "{svg}");
        assert!(svg.contains(">obj=&lt;cup&gt; &quot;x&quot;</text>"), "{svg}");
        assert_eq!(svg.matches("<rect x=").count(), 3);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains("class=\"action\"") && svg.contains("class=\"control\""), "{svg}");
    }
}
