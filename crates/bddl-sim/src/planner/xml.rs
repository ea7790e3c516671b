//! A [`super::Plan`] as a linear BehaviorTree.CPP tree in the dataset's v3 layout.

use bt_core::xml::write::escape;

use crate::primitives::Primitive;

/// `<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>…` with one
/// `<Action ID=… obj=…/>` per step (no `obj` for an empty name).
pub(super) fn linear_tree(steps: &[(Primitive, String)]) -> String {
    let mut out =
        String::from("<root main_tree_to_execute=\"MainTree\">\n  <BehaviorTree ID=\"MainTree\">\n    <Sequence>\n");
    for (primitive, obj) in steps {
        out.push_str("      <Action ID=\"");
        out.push_str(primitive.id());
        out.push('"');
        if !obj.is_empty() {
            out.push_str(" obj=\"");
            out.push_str(&escape(obj));
            out.push('"');
        }
        out.push_str("/>\n");
    }
    out.push_str("    </Sequence>\n  </BehaviorTree>\n</root>\n");
    out
}
