//! A top-down picture of a tree: one box per node, coloured by kind, parents centred over their
//! children, edges from each parent to its children.
//!
//! The layout is plain geometry in pixels and serialises to JSON, so that every renderer (the SVG
//! writer in [`crate::svg`], a PNG rasteriser, a browser) draws the same picture. Text is measured
//! for a monospaced font ([`CHAR_WIDTH`] per character, DejaVu Sans Mono's advance), so renderers
//! should draw labels in DejaVu Sans Mono at [`FONT_SIZE`].
//!
//! The picture starts with a box for the `<BehaviorTree>` itself. A `<SubTree>` is drawn as its
//! own box with the tree it names expanded under it, unless that tree is missing or already being
//! expanded above it (a cycle), in which case the box stands alone.
//!
//! Placement is the classic recursive one: each node gets a horizontal band as wide as the wider of
//! its box and its children's bands side by side, so the bands of two nodes on one level never
//! meet and no two boxes overlap.

use crate::Text;
use crate::kind::NodeKind;
use crate::tree::{BehaviorTree, Document, Node};
use serde::Serialize;

/// Font size of the labels, in pixels.
pub const FONT_SIZE: f64 = 14.0;
/// Advance of one character at [`FONT_SIZE`] in DejaVu Sans Mono (1233/2048 em).
pub const CHAR_WIDTH: f64 = FONT_SIZE * 1233.0 / 2048.0;
/// Height of every box: two lines of text and a margin.
pub const BOX_HEIGHT: f64 = 44.0;
/// Labels longer than this many characters are cut, with `…`.
pub const MAX_LABEL_CHARS: usize = 40;
/// Most boxes one picture may have (a tree's subtrees, expanded, can grow exponentially).
pub const MAX_BOXES: usize = 5000;

const LINE_HEIGHT: f64 = 17.0;
const PADDING: f64 = 10.0;
const MIN_BOX_WIDTH: f64 = 60.0;
const H_GAP: f64 = 16.0;
const V_GAP: f64 = 36.0;
const MARGIN: f64 = 16.0;

/// What a box stands for; decides its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoxKind {
    /// The `<BehaviorTree>` the picture starts from.
    Tree,
    /// A control node (`Sequence`, `Fallback`).
    Control,
    /// A decorator (`RetryUntilSuccessful`, `Inverter`).
    Decorator,
    /// An action (`GRASP`, `AlwaysSuccess`).
    Action,
    /// A condition (`IS_OPEN`).
    Condition,
    /// A `<SubTree>` reference.
    SubTree,
    /// A node type the registry does not know.
    Unknown,
}

impl BoxKind {
    /// The fill colour, as red, green and blue.
    pub fn fill(self) -> [u8; 3] {
        match self {
            BoxKind::Tree => [0xe0, 0xe0, 0xe0],
            BoxKind::Control => [0x90, 0xca, 0xf9],
            BoxKind::Decorator => [0xce, 0x93, 0xd8],
            BoxKind::Action => [0xa5, 0xd6, 0xa7],
            BoxKind::Condition => [0xff, 0xe0, 0x82],
            BoxKind::SubTree => [0xff, 0xab, 0x91],
            BoxKind::Unknown => [0xef, 0x9a, 0x9a],
        }
    }

    /// The lower-case name (`sub_tree` as in the JSON).
    pub fn name(self) -> &'static str {
        match self {
            BoxKind::Tree => "tree",
            BoxKind::Control => "control",
            BoxKind::Decorator => "decorator",
            BoxKind::Action => "action",
            BoxKind::Condition => "condition",
            BoxKind::SubTree => "sub_tree",
            BoxKind::Unknown => "unknown",
        }
    }

    fn of(kind: Option<NodeKind>) -> Self {
        match kind {
            Some(NodeKind::Control) => BoxKind::Control,
            Some(NodeKind::Decorator) => BoxKind::Decorator,
            Some(NodeKind::Action) => BoxKind::Action,
            Some(NodeKind::Condition) => BoxKind::Condition,
            Some(NodeKind::SubTree) => BoxKind::SubTree,
            None => BoxKind::Unknown,
        }
    }
}

/// One node's box; `x`, `y` is its top-left corner.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeBox {
    /// Left edge.
    pub x: f64,
    /// Top edge.
    pub y: f64,
    /// Width.
    pub width: f64,
    /// Height.
    pub height: f64,
    /// What the node is.
    pub kind: BoxKind,
    /// The first line: the node type (`GRASP`, `SubTree`), or the tree's ID.
    pub title: String,
    /// The second line: the key port (`obj=cup`, a SubTree's `ID=Fetch`), when the node has one.
    pub detail: Option<String>,
}

impl NodeBox {
    /// Each line of text with the point its centre is drawn at: the title, then the detail.
    pub fn lines(&self) -> Vec<(&str, f64, f64)> {
        let cx = self.x + self.width / 2.0;
        let cy = self.y + self.height / 2.0;
        match &self.detail {
            Some(detail) => {
                vec![(self.title.as_str(), cx, cy - LINE_HEIGHT / 2.0), (detail.as_str(), cx, cy + LINE_HEIGHT / 2.0)]
            }
            None => vec![(self.title.as_str(), cx, cy)],
        }
    }

    /// Whether the two boxes share any point.
    pub fn overlaps(&self, other: &NodeBox) -> bool {
        self.x < other.x + other.width
            && other.x < self.x + self.width
            && self.y < other.y + other.height
            && other.y < self.y + self.height
    }
}

/// A line from a parent's bottom centre to a child's top centre, as an elbow of four points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Edge {
    /// Index of the parent in [`TreeLayout::boxes`].
    pub parent: usize,
    /// Index of the child.
    pub child: usize,
    /// The polyline, `[x, y]` pairs.
    pub points: [[f64; 2]; 4],
}

/// The whole picture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreeLayout {
    /// Width of the picture.
    pub width: f64,
    /// Height of the picture.
    pub height: f64,
    /// The boxes, parents before children (depth first, in document order).
    pub boxes: Vec<NodeBox>,
    /// One edge per parent and child, by parent, then in child order.
    pub edges: Vec<Edge>,
}

/// Why a tree cannot be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// The document has no `<BehaviorTree>`.
    #[error("the document has no <BehaviorTree> to draw")]
    NoTree,
    /// The picture would need more than [`MAX_BOXES`] boxes.
    #[error("the tree has more than {MAX_BOXES} nodes (subtrees expanded), too many to draw")]
    TooLarge,
}

/// Lays out the tree BT.CPP would execute, or the first `<BehaviorTree>` when the document does
/// not name one.
pub fn layout_document(document: &Document) -> Result<TreeLayout, LayoutError> {
    let tree = document.main_tree().or_else(|| document.trees().next()).ok_or(LayoutError::NoTree)?;
    layout_tree(document, &tree)
}

/// Lays out `tree`, expanding its subtrees from `document`.
pub fn layout_tree(document: &Document, tree: &BehaviorTree) -> Result<TreeLayout, LayoutError> {
    let items = collect(document, tree)?;
    Ok(place(&items))
}

/// A box before placement.
struct Item {
    kind: BoxKind,
    title: String,
    detail: Option<String>,
    parent: Option<usize>,
    depth: usize,
    children: Vec<usize>,
    /// The tree this item's children come from, for a `<SubTree>` that was expanded.
    expands: Option<Text>,
}

/// The boxes of `tree`, depth first in document order (every child after its parent).
fn collect(document: &Document, tree: &BehaviorTree) -> Result<Vec<Item>, LayoutError> {
    let title = tree.id.map_or_else(|| "BehaviorTree".to_owned(), label);
    let mut items = vec![Item {
        kind: BoxKind::Tree,
        title,
        detail: None,
        parent: None,
        depth: 0,
        children: Vec::new(),
        expands: tree.id.map(Into::into),
    }];
    let mut stack: Vec<(usize, Node)> = tree.nodes().map(|n| (0, n)).collect();
    stack.reverse();
    while let Some((parent, node)) = stack.pop() {
        if items.len() == MAX_BOXES {
            return Err(LayoutError::TooLarge);
        }
        let index = items.len();
        let kind = BoxKind::of(node.kind());
        let expanded = match kind {
            BoxKind::SubTree => document.tree(node.id()).filter(|_| !expanding(&items, parent, node.id())),
            _ => None,
        };
        // A SubTree's type is `SubTree` and its key port the ID of the tree it runs.
        let (title, detail) = match kind {
            BoxKind::SubTree => ("SubTree".to_owned(), Some(label(&format!("ID={}", node.id())))),
            _ => (label(node.id()), key_port(&node)),
        };
        items.push(Item {
            kind,
            title,
            detail,
            parent: Some(parent),
            depth: items[parent].depth + 1,
            children: Vec::new(),
            expands: expanded.map(|_| node.id().into()),
        });
        items[parent].children.push(index);
        let children: Vec<Node> = match expanded {
            Some(subtree) => subtree.nodes().collect(),
            None => node.nodes().collect(),
        };
        stack.extend(children.into_iter().rev().map(|child| (index, child)));
    }
    Ok(items)
}

/// Whether tree `id` is already expanded at `at` or above it.
fn expanding(items: &[Item], mut at: usize, id: &str) -> bool {
    loop {
        if items[at].expands.as_deref() == Some(id) {
            return true;
        }
        match items[at].parent {
            Some(parent) => at = parent,
            None => return false,
        }
    }
}

/// The label of the node's key port: `obj`, else its first attribute other than `name`.
fn key_port(node: &Node) -> Option<String> {
    let attribute = node.attributes().named("obj").or_else(|| node.attributes().find(|a| a.name != "name"))?;
    Some(label(&format!("{}={}", attribute.name, attribute.value)))
}

/// `text` as one printable line of at most [`MAX_LABEL_CHARS`] characters.
fn label(text: &str) -> String {
    let printable = text.chars().map(|c| match c {
        c if c.is_control() => ' ',
        '\u{fffe}' | '\u{ffff}' => '\u{fffd}',
        c => c,
    });
    let mut out: String = printable.clone().take(MAX_LABEL_CHARS).collect();
    if printable.count() > MAX_LABEL_CHARS {
        out.pop();
        out.push('…');
    }
    out
}

fn box_width(item: &Item) -> f64 {
    let chars = item.title.chars().count().max(item.detail.as_deref().map_or(0, |d| d.chars().count()));
    (chars as f64 * CHAR_WIDTH + 2.0 * PADDING).ceil().max(MIN_BOX_WIDTH)
}

/// Places the items: bands bottom-up, then positions top-down.
fn place(items: &[Item]) -> TreeLayout {
    let widths: Vec<f64> = items.iter().map(box_width).collect();
    // Children come after their parents, so a reverse pass sees every child's band first.
    let mut band = widths.clone();
    for i in (0..items.len()).rev() {
        band[i] = band[i].max(children_span(&items[i], &band));
    }
    let mut left = vec![MARGIN; items.len()];
    let mut boxes = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let mut child_left = left[i] + (band[i] - children_span(item, &band)) / 2.0;
        for &child in &item.children {
            left[child] = child_left;
            child_left += band[child] + H_GAP;
        }
        boxes.push(NodeBox {
            x: (left[i] + (band[i] - widths[i]) / 2.0).round(),
            y: MARGIN + item.depth as f64 * (BOX_HEIGHT + V_GAP),
            width: widths[i],
            height: BOX_HEIGHT,
            kind: item.kind,
            title: item.title.clone(),
            detail: item.detail.clone(),
        });
    }
    let edges = items
        .iter()
        .enumerate()
        .flat_map(|(parent, item)| item.children.iter().map(move |&child| (parent, child)))
        .map(|(parent, child)| {
            let (p, c) = (&boxes[parent], &boxes[child]);
            let (from_x, from_y) = (p.x + p.width / 2.0, p.y + p.height);
            let (to_x, to_y) = (c.x + c.width / 2.0, c.y);
            let mid_y = (from_y + to_y) / 2.0;
            Edge { parent, child, points: [[from_x, from_y], [from_x, mid_y], [to_x, mid_y], [to_x, to_y]] }
        })
        .collect();
    let depth = items.iter().map(|item| item.depth).max().unwrap_or(0) as f64;
    TreeLayout {
        width: (band.first().copied().unwrap_or(0.0) + 2.0 * MARGIN).ceil(),
        height: 2.0 * MARGIN + (depth + 1.0) * BOX_HEIGHT + depth * V_GAP,
        boxes,
        edges,
    }
}

/// The width of an item's children side by side.
fn children_span(item: &Item, band: &[f64]) -> f64 {
    let sum: f64 = item.children.iter().map(|&c| band[c]).sum();
    sum + H_GAP * item.children.len().saturating_sub(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::Registry;
    use crate::tree::parse;

    fn layout_of(text: &str) -> TreeLayout {
        layout_document(&parse(text, &Registry::pal_v1()).unwrap()).unwrap()
    }

    fn assert_no_overlap(layout: &TreeLayout) {
        for (i, a) in layout.boxes.iter().enumerate() {
            assert!(a.x >= 0.0 && a.y >= 0.0, "{a:?}");
            assert!(a.x + a.width <= layout.width && a.y + a.height <= layout.height, "{a:?} outside");
            for b in &layout.boxes[i + 1..] {
                assert!(!a.overlaps(b), "{a:?} overlaps {b:?}");
            }
        }
    }

    #[test]
    fn boxes_follow_the_tree_and_do_not_overlap() {
        let layout = layout_of(
            r#"<root><BehaviorTree ID="Main"><Sequence>
                 <RetryUntilSuccessful num_attempts="3"><GRASP obj="cup" name="g"/></RetryUntilSuccessful>
                 <IS_OPEN obj="drawer"/><Mystery/><RELEASE/>
               </Sequence></BehaviorTree></root>"#,
        );
        let summary: Vec<_> = layout.boxes.iter().map(|b| (b.kind, b.title.as_str(), b.detail.as_deref())).collect();
        assert_eq!(
            summary,
            [
                (BoxKind::Tree, "Main", None),
                (BoxKind::Control, "Sequence", None),
                (BoxKind::Decorator, "RetryUntilSuccessful", Some("num_attempts=3")),
                (BoxKind::Action, "GRASP", Some("obj=cup")),
                (BoxKind::Condition, "IS_OPEN", Some("obj=drawer")),
                (BoxKind::Unknown, "Mystery", None),
                (BoxKind::Action, "RELEASE", None),
            ]
        );
        let edges: Vec<_> = layout.edges.iter().map(|e| (e.parent, e.child)).collect();
        assert_eq!(edges, [(0, 1), (1, 2), (1, 4), (1, 5), (1, 6), (2, 3)]);
        assert_no_overlap(&layout);
        // The parent is centred over its children, which stand left to right on the next level.
        let b = &layout.boxes;
        let centre = |i: usize| b[i].x + b[i].width / 2.0;
        assert!((centre(1) - (b[2].x + b[6].x + b[6].width) / 2.0).abs() <= 1.0);
        assert!(b[2].x < b[4].x && b[4].x < b[5].x && b[5].x < b[6].x);
        assert_eq!(b[3].y, b[2].y + BOX_HEIGHT + V_GAP);
        assert_eq!(layout.edges[0].points[0], [centre(0), b[0].y + BOX_HEIGHT]);
    }

    #[test]
    fn subtrees_are_expanded_once_and_cycles_stop() {
        let layout = layout_of(
            r#"<root main_tree_to_execute="A">
                 <BehaviorTree ID="A"><Sequence><SubTree ID="B"/><SubTree ID="Gone"/></Sequence></BehaviorTree>
                 <BehaviorTree ID="B"><Fallback><GRASP obj="x"/><SubTree ID="A"/></Fallback></BehaviorTree>
               </root>"#,
        );
        let titles: Vec<_> = layout
            .boxes
            .iter()
            .map(|b| (b.kind, if b.kind == BoxKind::SubTree { b.detail.as_deref().unwrap() } else { &b.title }))
            .collect();
        assert_eq!(
            titles,
            [
                (BoxKind::Tree, "A"),
                (BoxKind::Control, "Sequence"),
                (BoxKind::SubTree, "ID=B"),
                (BoxKind::Control, "Fallback"),
                (BoxKind::Action, "GRASP"),
                (BoxKind::SubTree, "ID=A"),
                (BoxKind::SubTree, "ID=Gone"),
            ]
        );
        assert!(layout.boxes.iter().filter(|b| b.kind == BoxKind::SubTree).all(|b| b.title == "SubTree"));
        assert_no_overlap(&layout);
    }

    #[test]
    fn labels_are_printable_and_bounded() {
        assert_eq!(label("a\tb\u{1}"), "a b ");
        let long = "x".repeat(100);
        assert_eq!(label(&long).chars().count(), MAX_LABEL_CHARS);
        assert!(label(&long).ends_with('…'));
        assert_eq!(label(&"y".repeat(MAX_LABEL_CHARS)), "y".repeat(MAX_LABEL_CHARS));
    }

    #[test]
    fn an_exponential_expansion_is_refused() {
        // Each tree calls the next twice: 2^20 boxes once expanded.
        let mut text = String::from("<root main_tree_to_execute=\"T0\">");
        for i in 0..20 {
            let call = format!("<SubTree ID=\"T{}\"/>", i + 1);
            text.push_str(&format!("<BehaviorTree ID=\"T{i}\"><Sequence>{call}{call}</Sequence></BehaviorTree>"));
        }
        text.push_str("<BehaviorTree ID=\"T20\"><AlwaysSuccess/></BehaviorTree></root>");
        let doc = parse(&text, &Registry::pal_v1()).unwrap();
        assert_eq!(layout_document(&doc), Err(LayoutError::TooLarge));
        assert_eq!(layout_document(&parse("<root/>", &Registry::pal_v1()).unwrap()), Err(LayoutError::NoTree));
    }
}
