#!/usr/bin/env python3
"""Generate crates/bt-validate/tests/fixtures/cases.jsonl.

The case texts and notes live here. `loads` and `family` come from running the
BT.CPP oracle (python/btcpp_oracle.py, BehaviorTree.CPP 4.8.2 through
behaviortreepy) on every case; `xml_valid` is strict XML 1.0 well-formedness
as judged by a fresh xml.parsers.expat parser (no namespace processing) on the
UTF-8 bytes of the xml.

    python3 python/make_cases.py [--oracle-python PY] [--out PATH] [--report]

PY defaults to $BT_ORACLE_PYTHON, then .venv-oracle/bin/python in the repository. Output order
is the order of the cases below; ids are <rule>-<n>, numbered per rule.
Cases marked tick=True are also ticked (oracle --tick) and the observed tick
outcome is appended to their note.
"""

import argparse
import json
import os
import subprocess
import sys
import xml.parsers.expat

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEFAULT_OUT = os.path.join(ROOT, "crates", "bt-validate", "tests", "fixtures", "cases.jsonl")
ORACLE = os.path.join(HERE, "btcpp_oracle.py")

CASES = []  # (rule, xml, note, tick)


def case(rule, xml, note, tick=False):
    CASES.append((rule, xml, note, tick))


def T(body, root_attrs='BTCPP_format="4"', tree_id="MainTree"):
    """One tree under a v4 root."""
    ra = (" " + root_attrs) if root_attrs else ""
    ti = (' ID="%s"' % tree_id) if tree_id is not None else ""
    return "<root%s>\n  <BehaviorTree%s>\n    %s\n  </BehaviorTree>\n</root>" % (ra, ti, body)


def R(inner, root_attrs='BTCPP_format="4"'):
    """Arbitrary root content."""
    ra = (" " + root_attrs) if root_attrs else ""
    return "<root%s>\n%s\n</root>" % (ra, inner)


def BT(tid, body):
    return '  <BehaviorTree ID="%s">\n    %s\n  </BehaviorTree>' % (tid, body)


SEQ = '<Sequence>\n      <NAVIGATE_TO obj="cup"/>\n      <GRASP obj="cup"/>\n    </Sequence>'
OK = '<AlwaysSuccess/>'
MAIN = 'BTCPP_format="4" main_tree_to_execute="MainTree"'


def depth_model(d):
    """Total element depth d (root = 1) made of elements that all have end
    tags: root > TreeNodesModel > m^(d-2). The model is not validated."""
    k = d - 2
    return ('<root BTCPP_format="4"><TreeNodesModel>' + "<m>" * k + "</m>" * k +
            '</TreeNodesModel><BehaviorTree ID="M"><AlwaysSuccess/></BehaviorTree></root>')


def depth_inverters(d, self_closing=True):
    """Total element depth d: root > BehaviorTree > Inverter^(d-3) > leaf."""
    k = d - 3
    leaf = "<AlwaysSuccess/>" if self_closing else "<AlwaysSuccess></AlwaysSuccess>"
    return ('<root BTCPP_format="4"><BehaviorTree ID="M">' + "<Inverter>" * k + leaf +
            "</Inverter>" * k + "</BehaviorTree></root>")


# ===========================================================================
# Stage 1: XML parse (tinyxml2) and its leniencies
# ===========================================================================
case("xml", T(SEQ), "baseline: well-formed v4 tree with two compact primitives")
case("xml", '<?xml version="1.0" encoding="UTF-8"?>\n' + T(SEQ), "XML declaration at the very start")
case("xml", T(SEQ) + '\n<extra/>', "second top-level element after </root>: tinyxml2 accepts, only the first is used")
case("xml", T(SEQ) + '\n' + T('<GOTO obj="x"/>'), "second top-level <root> with an unknown node: ignored, only the first root is used")
case("xml", 'Here is the plan:\n' + T(SEQ), "text before the first element: tinyxml2 accepts")
case("xml", T(SEQ) + '\nThat is the plan.<!-- end -->', "trailing text followed by a comment: accepted")
case("xml", T(SEQ) + '\nThat is the plan.', "trailing text with no markup after it: XML_ERROR_PARSING_TEXT")
case("xml", T(SEQ) + '\n```', "trailing markdown fence after </root>: rejected as trailing text")
case("xml", '```xml\n' + T(SEQ) + '\n```\n', "leading and trailing markdown fences: leading text ok, trailing fence rejected")
case("xml", '```xml\n' + T(SEQ), "leading markdown fence only: text before the first element is accepted")
case("xml", T('<GRASP obj="cup" name="&foo;"/>'), "undefined entity in an attribute value: kept as is")
case("xml", T('<Sequence>&foo;<GRASP obj="cup"/></Sequence>'), "undefined entity in element text: kept as is, text is not a child")
case("xml", T('<GRASP obj="cup" name="a<b"/>'), "raw < inside an attribute value: tinyxml2 accepts")
case("xml", T('<GRASP obj="salt & pepper"/>'), "raw & inside an attribute value: tinyxml2 accepts")
case("xml", T('<!-- step -- one -->\n    ' + SEQ), "-- inside a comment: tinyxml2 accepts")
case("xml", '<!-- plan -->\n<?xml version="1.0"?>\n' + T(SEQ), "XML declaration after a comment: OBSERVED XML_ERROR_PARSING_DECLARATION (tinyxml2 11 accepts a declaration only at document level with nothing but declarations/whitespace before it)")
case("xml", '\n<?xml version="1.0"?>\n' + T(SEQ), "XML declaration after leading whitespace only: accepted (not at offset 0, still well located)")
case("xml", '<!DOCTYPE root>\n' + T(SEQ), "DOCTYPE without internal subset: ignored")
case("xml", '<!DOCTYPE root [\n<!ENTITY thing "cup">\n]>\n' + T('<GRASP obj="&thing;"/>'),
     "DOCTYPE with an internal entity subset (&thing; used in obj): loads; expat accepts it too")
case("xml", '\ufeff' + T(SEQ), "UTF-8 BOM before <root>: accepted")
case("xml", T(SEQ) + '\n<!-- unterminated', "unterminated comment after </root>: XML_ERROR_PARSING_COMMENT")
case("xml", T('<Sequence>\n      <!-- unterminated\n      <GRASP obj="cup"/>\n    </Sequence>'),
     "unterminated comment inside the tree")
case("xml", T('<Sequence>\n      <GRASP obj="cup"/>\n    </Sequenc>'), "mismatched end tag: XML_ERROR_MISMATCHED_ELEMENT")
case("xml", T('<Sequence>\n      <GRASP obj="cup"/>\n    </sequence>'), "end tag differing only in case: mismatched element")
case("xml", T('<Sequence>\n      <GRASP obj="cup"/>\n    </Sequence>').replace("</root>", ""), "missing </root> end tag: XML_ERROR_PARSING (not MISMATCHED_ELEMENT)")
case("xml", T('<GRASP obj=cup/>'), "unquoted attribute value: XML_ERROR_PARSING_ATTRIBUTE")
case("xml", T('<GRASP obj="cup" async/>'), "attribute without a value: XML_ERROR_PARSING_ATTRIBUTE")
case("xml", T('<GRASP obj="cup" obj="mug"/>'), "duplicate attribute: XML_ERROR_PARSING_ATTRIBUTE")
case("xml", T('<GRASP name="a" name="b" obj="cup"/>'), "duplicate non-port attribute: parse error")
case("xml", T("<GRASP obj='cup' name='single quotes'/>"), "single-quoted attribute values")
case("xml", T('<GRASP obj = "cup"/>'), "whitespace around '=' in an attribute")
case("xml", T('<GRASP obj="cup"name="x"/>'), "no whitespace between two attributes: tinyxml2 accepts (expat rejects)")
case("xml", "", "empty text: XML_ERROR_EMPTY_DOCUMENT")
case("xml", "  \n\t \n", "whitespace-only text: XML_ERROR_EMPTY_DOCUMENT (not 'missing root element')")
case("xml", depth_inverters(499), "element depth 499 (root > BehaviorTree > 496 Inverters > self-closing leaf): loads")
case("xml", depth_inverters(500), "element depth 500 with a self-closing leaf: XML_ELEMENT_DEPTH_EXCEEDED")
case("xml", depth_inverters(501), "element depth 501: XML_ELEMENT_DEPTH_EXCEEDED")
case("xml", depth_inverters(499, self_closing=False),
     "element depth 499 whose innermost leaf has an end tag (<AlwaysSuccess></AlwaysSuccess>): depth exceeded")
case("xml", depth_model(498), "depth 498 inside TreeNodesModel, all elements with end tags: loads")
case("xml", depth_model(499), "depth 499 inside TreeNodesModel, all elements with end tags: depth exceeded")
case("xml", depth_model(500), "depth 500 inside TreeNodesModel: depth exceeded")
case("xml", "<!-- only a comment -->\n<!-- and another -->\n", "comments only: Invalid XML: missing root element")
case("xml", '<?xml version="1.0"?>\n', "XML declaration only: missing root element")
case("xml", "just some text", "text only, no markup: parse error")
case("xml", T('<Sequence>\n      <GRASP obj="cup"/>\n    </Sequence>\n    <'), "stray '<' before </BehaviorTree>: XML_ERROR_PARSING")
case("xml", '<root BTCPP_format="4">\n  <BehaviorTree ID="MainTree">\n    <GRASP obj="cup"/>\n  </BehaviorTree>\n</root >',
     "whitespace before '>' in the end tag")
case("xml", T('<GRASP obj="cup"/>').replace("\n", "\r\n"), "CRLF line endings")
case("xml", T('<GRASP obj="cup" _1="x"/>'), "attribute name _1 (name chars after '_'): ignored attribute")
case("xml", T('<GRASP obj="cup" 1x="x"/>'), "attribute name starting with a digit: XML_ERROR_PARSING_ELEMENT (not PARSING_ATTRIBUTE)")

# ===========================================================================
# Stage 2/3: root element existence, BTCPP_format
# ===========================================================================
case("format", T(SEQ, root_attrs=""), "BTCPP_format absent: loads, warning on stdout")
case("format", T(SEQ, root_attrs='BTCPP_format="3"'), "BTCPP_format=\"3\": value never checked")
case("format", T(SEQ, root_attrs='BTCPP_format="banana"'), "BTCPP_format=\"banana\": value never checked")
case("format", T(SEQ, root_attrs='BTCPP_format=""'), "BTCPP_format empty: value never checked")
case("format", T(SEQ, root_attrs='btcpp_format="4"'), "lower-case btcpp_format: treated as absent (warning)")
case("format", T(SEQ, root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree" foo="bar"'),
     "unknown attribute on <root>: ignored")

# ===========================================================================
# Stage 4: include
# ===========================================================================
case("include", R('  <include path="does_not_exist_12345.xml"/>\n' + BT("MainTree", SEQ)),
     "<include> of a missing file: XML_ERROR_FILE_NOT_FOUND")
case("include", R('  <include/>\n' + BT("MainTree", SEQ)), "<include> without path")
case("include", R('  <include ros_pkg="my_pkg" path="trees/a.xml"/>\n' + BT("MainTree", SEQ)),
     "<include ros_pkg=...> in a build without ROS")
case("include", T('<Sequence>\n      <include path="does_not_exist_12345.xml"/>\n      <GRASP obj="cup"/>\n    </Sequence>'),
     "<include> nested inside a tree is not processed as an include: it is an unknown node")

# ===========================================================================
# Stage 5.1: root name
# ===========================================================================
case("root-name", T(SEQ).replace("<root", "<Root").replace("</root>", "</Root>"), "root element <Root>: case-sensitive name check")
case("root-name", '<BehaviorTree ID="MainTree">\n  ' + SEQ + '\n</BehaviorTree>', "bare <BehaviorTree> as the document element")
case("root-name", '<tree BTCPP_format="4">\n' + BT("MainTree", SEQ) + '\n</tree>', "root called <tree>")
case("root-name", '<ROOT>\n' + BT("MainTree", SEQ) + '\n</ROOT>', "root called <ROOT> without BTCPP_format: warning is printed, then root-name error")
case("root-name", '<Sequence><GRASP obj="cup"/></Sequence>', "a bare <Sequence> as the document element")

# ===========================================================================
# Stage 5.2/5.3 and 6: TreeNodesModel
# ===========================================================================
case("model", R('  <TreeNodesModel/>\n  <TreeNodesModel/>\n' + BT("MainTree", SEQ)), "two <TreeNodesModel> elements: ' Only a single node <TreeNodesModel> is supported' (no spec family: other)")
case("model", R('  <TreeNodesModel>\n    <Action ID="GRASP"><input_port name="obj"/></Action>\n  </TreeNodesModel>\n' + BT("MainTree", SEQ)),
     "model declaring GRASP's obj port: loads (model Action entries are ignored)")
case("model", R('  <TreeNodesModel>\n    <Action/>\n    <Foo bar="1"/>\n  </TreeNodesModel>\n' + BT("MainTree", SEQ)),
     "model contents are not validated: <Action/> without ID and unknown <Foo/> inside the model")
case("model", R('  <TreeNodesModel/>\n  <Action/>\n' + BT("MainTree", SEQ)),
     "direct child <Action/> of root without ID while a TreeNodesModel exists: 'Error at line N: -> Error at line %d: -> The attribute [ID] is mandatory' (oracle maps it to missing-id)")
case("model", R('  <TreeNodesModel/>\n  <Action ID="GRASP"/>\n' + BT("MainTree", SEQ)),
     "direct child <Action ID=...> of root with a TreeNodesModel: allowed, ignored")
case("model", R('  <Action/>\n' + BT("MainTree", SEQ)),
     "direct child <Action/> of root without ID and no TreeNodesModel: not checked")
case("model", R('  <TreeNodesModel>\n    <Action ID="MY_ACTION"/>\n  </TreeNodesModel>\n' + BT("MainTree", '<MY_ACTION/>')),
     "model entry does not register a node: <MY_ACTION/> is still unknown")
case("model", R('  <TreeNodesModel/>\n' + BT("MainTree", SEQ), root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "empty TreeNodesModel plus a tree with ID and main_tree_to_execute")

# ===========================================================================
# Stage 5.4: explicit tags need a non-empty ID
# ===========================================================================
case("explicit-id", T('<Sequence>\n      <Action obj="cup"/>\n    </Sequence>'), "<Action> without ID")
case("explicit-id", T('<Sequence>\n      <Action ID="" obj="cup"/>\n    </Sequence>'), "<Action ID=\"\"> (empty ID)")
case("explicit-id", T('<Sequence>\n      <Condition obj="door"/>\n    </Sequence>'), "<Condition> without ID")
case("explicit-id", T('<Decorator>\n      <GRASP obj="cup"/>\n    </Decorator>'), "<Decorator> without ID")
case("explicit-id", T('<Control>\n      <GRASP obj="cup"/>\n    </Control>'), "<Control> without ID")
case("explicit-id", T('<SubTree/>'), "<SubTree> without ID")
case("explicit-id", R(BT("MainTree", '<SubTree ID=""/>') + '\n' + BT("Sub", OK), root_attrs=MAIN), "<SubTree ID=\"\">")
case("explicit-id", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<Action obj="x"/>')),
     "<Action> without ID in an unused tree: Stage 5 walks unused trees")

# ===========================================================================
# Stage 5.4: BehaviorTree ID rules, exactly one child
# ===========================================================================
case("bt-id", T(SEQ, tree_id=None), "single <BehaviorTree> without ID, root has one child: loads as BehaviorTree_0")
case("bt-id", R('  <TreeNodesModel/>\n  <BehaviorTree>\n    ' + SEQ + '\n  </BehaviorTree>'),
     "<BehaviorTree> without ID with a <TreeNodesModel/> sibling: ID needed")
case("bt-id", R('  <Foo/>\n  <BehaviorTree>\n    ' + SEQ + '\n  </BehaviorTree>'),
     "<BehaviorTree> without ID with an unknown sibling element: ID needed")
case("bt-id", R('  <!-- a comment sibling -->\n  <BehaviorTree>\n    ' + SEQ + '\n  </BehaviorTree>'),
     "<BehaviorTree> without ID with only a comment sibling: comments do not count")
case("bt-id", R('  <BehaviorTree>\n    ' + SEQ + '\n  </BehaviorTree>\n  <BehaviorTree>\n    <GRASP obj="x"/>\n  </BehaviorTree>'),
     "two <BehaviorTree> without ID")
case("bt-id", R('  <BehaviorTree ID="">\n    ' + SEQ + '\n  </BehaviorTree>'), "single <BehaviorTree ID=\"\"> (empty ID)")
case("bt-id", T(SEQ, tree_id="GRASP"), "BehaviorTree ID equal to a primitive name (GRASP)")
case("bt-id", T(SEQ, tree_id="Sequence"), "BehaviorTree ID equal to a builtin name (Sequence)")
case("bt-id", T(SEQ, tree_id="SubTree"), "BehaviorTree ID equal to SubTree")
case("bt-id", T(SEQ, tree_id="IS_OPEN"), "BehaviorTree ID equal to a library condition (IS_OPEN)")
case("bt-id", T(SEQ, tree_id="sequence"), "BehaviorTree ID 'sequence' (case differs from a registered name): allowed")
case("bt-id", T(SEQ, tree_id="Main Tree"), "BehaviorTree ID with a space: allowed in 4.8.2")
case("bt-child", T(""), "BehaviorTree with no child")
case("bt-child", T('<GRASP obj="cup"/>\n    <RELEASE/>'), "BehaviorTree with two children")
case("bt-child", T('<!-- nothing here -->'), "BehaviorTree whose only content is a comment: 0 children")
case("bt-child", T('just text'), "BehaviorTree whose only content is text: 0 children")
case("bt-child", T('<!-- c -->\n    <GRASP obj="cup"/>\n    <!-- d -->'), "one child between comments: loads")
case("bt-child", R(BT("MainTree", SEQ) + '\n  <BehaviorTree ID="Unused">\n  </BehaviorTree>'),
     "unused tree with no child: Stage 5 walks unused trees")

# ===========================================================================
# Stage 5.4: SubTree element
# ===========================================================================
case("subtree", R(BT("MainTree", '<SubTree ID="Sub">\n      <GRASP obj="cup"/>\n    </SubTree>') + '\n' + BT("Sub", OK), root_attrs=MAIN),
     "<SubTree> with a child element")
case("subtree", R(BT("MainTree", '<SubTree ID="Sub"><!-- c --></SubTree>') + '\n' + BT("Sub", OK), root_attrs=MAIN),
     "<SubTree> containing only a comment: comments are not children, loads")
case("subtree", R(BT("MainTree", '<SubTree ID="GRASP"/>')), "SubTree ID equal to a primitive name")
case("subtree", R(BT("MainTree", '<SubTree ID="Sequence"/>')), "SubTree ID equal to a builtin name")
case("subtree", R(BT("MainTree", '<Sequence>\n      <SubTree ID="Sub"/>\n      <RELEASE/>\n    </Sequence>') + '\n' + BT("Sub", SEQ),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "valid SubTree reference")
case("subtree", R(BT("MainTree", '<SubTree ID="Missing"/>')), "SubTree to a tree that does not exist: Stage 8")
case("subtree", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<SubTree ID="Missing"/>'),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "SubTree to a missing tree inside an unused tree: never instantiated, loads")

# ===========================================================================
# Stage 5.4: unknown nodes
# ===========================================================================
for name, note in [
    ('<GOTO obj="kitchen"/>', "unknown action GOTO"),
    ('<PICK_UP obj="cup"/>', "unknown action PICK_UP"),
    ('<sequence><GRASP obj="cup"/></sequence>', "lower-case <sequence>: names are case-sensitive"),
    ('<PLACE-ON-TOP obj="table"/>', "PLACE-ON-TOP (hyphens) is not PLACE_ON_TOP"),
    ('<grasp obj="cup"/>', "lower-case primitive <grasp>"),
    ('<SequenceStar><GRASP obj="cup"/></SequenceStar>', "v3-only SequenceStar"),
    ('<RetryUntilSuccesful num_attempts="3"><GRASP obj="cup"/></RetryUntilSuccesful>', "v3 misspelling RetryUntilSuccesful"),
    ('<BlackboardCheckInt value_A="{a}" value_B="1" return_on_mismatch="FAILURE"><GRASP obj="cup"/></BlackboardCheckInt>', "v3-only BlackboardCheckInt"),
    ('<SubTreePlus ID="Sub"/>', "v3-only SubTreePlus"),
    ('<TryCatch><GRASP obj="cup"/><RELEASE/></TryCatch>', "4.10-only TryCatch"),
    ('<ManualSelector><GRASP obj="cup"/></ManualSelector>', "4.10-only ManualSelector"),
    ('<Action ID="GOTO" obj="kitchen"/>', "explicit <Action ID=\"GOTO\">: unknown ID"),
    ('<Condition ID="IS_NEAR" obj="x"/>', "explicit condition with an unknown ID"),
    ('<Sequence><NAVIGATE_À obj="x"/></Sequence>', "non-ASCII tag name NAVIGATE_\u00c0"),
]:
    case("unknown", T(name), note)
case("unknown", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<GOTO obj="x"/>'),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "unknown node GOTO in an unused tree: Stage 5 walks every tree")
case("unknown", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<SequenceStar><GRASP obj="x"/></SequenceStar>'),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "v3 SequenceStar in an unused tree")
case("unknown", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<TryCatch><GRASP obj="x"/><RELEASE/></TryCatch>'),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "4.10 TryCatch in an unused tree")
case("unknown", T('<Sequence>\n      <BehaviorTree ID="Inner">\n        <GRASP obj="cup"/>\n      </BehaviorTree>\n    </Sequence>'),
     "<BehaviorTree> nested inside a tree: passes Stage 5, fails at instantiation")
case("unknown", T('<Sequence>\n      <BehaviorTree>\n        <GRASP obj="cup"/>\n      </BehaviorTree>\n    </Sequence>'),
     "nested <BehaviorTree> without ID (root has one child)")
case("unknown", T('<Sequence>\n      <root><GRASP obj="cup"/></root>\n    </Sequence>'), "nested <root> inside a tree")
case("unknown", T('<Sequence>\n      <TreeNodesModel/>\n    </Sequence>'), "<TreeNodesModel> inside a tree")

# ===========================================================================
# Stage 5.4: child counts by registered category
# ===========================================================================
case("child-count", T('<Inverter/>'), "decorator Inverter with no child")
case("child-count", T('<Inverter>\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Inverter>'), "Inverter with two children")
case("child-count", T('<Inverter>\n      <GRASP obj="a"/>\n    </Inverter>'), "Inverter with one child: loads")
case("child-count", T('<Decorator ID="Inverter">\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Decorator>'),
     "explicit Decorator Inverter with two children")
case("child-count", T('<Decorator ID="ForceSuccess"/>'), "explicit Decorator ForceSuccess with no child")
case("child-count", T('<RetryUntilSuccessful num_attempts="3">\n      <GRASP obj="a"/>\n      <RELEASE/>\n    </RetryUntilSuccessful>'),
     "RetryUntilSuccessful with two children")
case("child-count", T('<Repeat num_cycles="2"/>'), "Repeat with no child")
case("child-count", T('<Sequence/>'), "compact control Sequence with no child")
case("child-count", T('<Sequence></Sequence>'), "Sequence with start and end tag but no child")
case("child-count", T('<Fallback>\n      <!-- nothing -->\n    </Fallback>'), "Fallback with only a comment")
case("child-count", T('<Control ID="Sequence"/>'), "explicit Control Sequence with no child")
case("child-count", T('<Parallel success_count="1"/>'), "Parallel with no child")
case("child-count", T('<IfThenElse/>'), "IfThenElse with no child (load needs >= 1)")
case("child-count", T('<GRASP obj="cup">\n      <RELEASE/>\n    </GRASP>'), "compact action GRASP with a child")
case("child-count", T('<Action ID="GRASP" obj="cup">\n      <RELEASE/>\n    </Action>'), "explicit Action GRASP with a child")
case("child-count", T('<AlwaysSuccess>\n      <AlwaysFailure/>\n    </AlwaysSuccess>'), "builtin action AlwaysSuccess with a child")
case("child-count", T('<ScriptCondition code="true">\n      <AlwaysFailure/>\n    </ScriptCondition>'), "builtin condition ScriptCondition with a child")
case("child-count", T('<GRASP obj="cup">text only</GRASP>'), "action with text content only: text is not a child, loads")
case("child-count", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<Inverter/>'),
                      root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "child-count error in an unused tree")

# ===========================================================================
# Stage 5.4: ReactiveSequence children
# ===========================================================================
case("reactive", T('<ReactiveSequence>\n      <IS_OPEN obj="door"/>\n      <GRASP obj="cup"/>\n    </ReactiveSequence>'),
     "ReactiveSequence with compact children")
case("reactive", T('<ReactiveSequence>\n      <Condition ID="IS_OPEN" obj="door"/>\n      <Action ID="GRASP" obj="cup"/>\n    </ReactiveSequence>'),
     "ReactiveSequence with explicit-form children: Unknown node type: Condition")
case("reactive", T('<ReactiveSequence>\n      <IS_OPEN obj="door"/>\n      <Action ID="GRASP" obj="cup"/>\n    </ReactiveSequence>'),
     "ReactiveSequence with a compact then an explicit <Action> child")
case("reactive", R(BT("MainTree", '<ReactiveSequence>\n      <IS_OPEN obj="door"/>\n      <SubTree ID="Sub"/>\n    </ReactiveSequence>') + '\n' + BT("Sub", SEQ),
                   root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "ReactiveSequence with a SubTree child: loads")
case("reactive", T('<ReactiveFallback>\n      <Condition ID="IS_OPEN" obj="door"/>\n      <Action ID="OPEN" obj="door"/>\n    </ReactiveFallback>'),
     "ReactiveFallback with explicit children: only ReactiveSequence checks tag names")
case("reactive", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<ReactiveSequence>\n      <Action ID="GRASP" obj="cup"/>\n    </ReactiveSequence>'),
                   root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "ReactiveSequence with an explicit child in an unused tree")
case("reactive", T('<ReactiveSequence>\n      <Inverter>\n        <Action ID="IS_OPEN" obj="door"/>\n      </Inverter>\n    </ReactiveSequence>'),
     "ReactiveSequence grandchild in explicit form: only direct children are checked")

# ===========================================================================
# Stage 8: main tree selection
# ===========================================================================
case("main-tree", R(BT("MainTree", SEQ) + '\n' + BT("Other", '<RELEASE/>'), root_attrs='BTCPP_format="4" main_tree_to_execute="Other"'),
     "main_tree_to_execute names the second tree")
case("main-tree", R(BT("MainTree", SEQ), root_attrs='BTCPP_format="4" main_tree_to_execute=""'),
     "main_tree_to_execute=\"\" with a single tree: the empty name is looked up")
case("main-tree", R(BT("MainTree", SEQ), root_attrs='BTCPP_format="4" main_tree_to_execute="Main"'),
     "main_tree_to_execute points at a missing tree")
case("main-tree", R(BT("MainTree", SEQ), root_attrs='BTCPP_format="4" main_tree_to_execute="maintree"'),
     "main_tree_to_execute differs in case from the tree ID")
case("main-tree", R(BT("Only", SEQ)), "single tree, no main_tree_to_execute: the only tree is used")
case("main-tree", R(BT("A", SEQ) + '\n' + BT("B", '<RELEASE/>')), "two trees and no main_tree_to_execute")
case("main-tree", R('  <Sequence>\n    <GRASP obj="cup"/>\n  </Sequence>'), "no <BehaviorTree> at all: a Sequence directly under root")
case("main-tree", '<root BTCPP_format="4"/>', "<root/> with nothing in it")
case("main-tree", '<root/>', "<root/> without BTCPP_format")
case("main-tree", R('  <TreeNodesModel/>'), "root with only a TreeNodesModel")
case("main-tree", R(BT("A", SEQ) + '\n' + BT("B", '<RELEASE/>'), root_attrs='BTCPP_format="4" main_tree_to_execute="B"'),
     "two trees, main is B")

# ===========================================================================
# Stage 8: compact node with ID, explicit category mismatch
# ===========================================================================
case("compact-id", T('<GRASP ID="GRASP" obj="cup"/>'), "ID attribute on a compact primitive")
case("compact-id", T('<Sequence ID="s1">\n      <GRASP obj="cup"/>\n    </Sequence>'), "ID attribute on a compact Sequence")
case("compact-id", T('<AlwaysSuccess ID=""/>'), "empty ID attribute on a compact builtin")
case("compact-id", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<GRASP ID="x" obj="cup"/>'),
                     root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "ID on a compact node in an unused tree: Stage 8 only, loads")
case("category", T('<Condition ID="NAVIGATE_TO" obj="table"/>'), "explicit Condition tag with an action ID: category not compared")
case("category", T('<Action ID="Sequence">\n      <GRASP obj="cup"/>\n    </Action>'), "explicit Action tag for Sequence with a child")
case("category", T('<Decorator ID="Inverter">\n      <GRASP obj="cup"/>\n    </Decorator>'), "explicit Decorator Inverter: matching category")
case("category", T('<Control ID="GRASP" obj="cup"/>'), "explicit Control tag with a primitive ID and no children")
case("category", T('<Action ID="Inverter">\n      <GRASP obj="cup"/>\n    </Action>'), "explicit Action tag for the Inverter decorator")
case("category", T('<Decorator ID="Sequence">\n      <GRASP obj="cup"/>\n      <RELEASE/>\n    </Decorator>'),
     "explicit Decorator tag for Sequence with two children: registered category decides")
case("category", T('<Action ID="Sequence"/>'), "explicit Action tag for Sequence with no children: control needs >= 1")
case("category", T('<Condition ID="Inverter"/>'), "explicit Condition tag for Inverter with no child: decorator needs 1")
case("category", T('<Action ID="IS_OPEN" obj="door"/>'), "explicit Action tag with a library condition ID")

# ===========================================================================
# Stage 8: attribute classes
# ===========================================================================
case("attr", T('<GRASP obj="cup" name="grab the cup"/>'), "name attribute: reserved")
case("attr", T('<GRASP obj="cup" _description="grab it" _uid="7" __shared_blackboard="true"/>'),
     "_description, _uid, __shared_blackboard: ignored")
case("attr", T('<GRASP obj="cup" _autoremap="true"/>'), "_autoremap on a non-SubTree node: reserved, not a port, not converted")
case("attr", T('<GRASP obj="cup" _autoremap="maybe"/>'), "_autoremap=\"maybe\" on a non-SubTree node: not converted")
case("attr", T('<GRASP obj="cup" :tag="x"/>'), "attribute starting with ':' (non-letter): ignored")
case("attr", T('<GRASP obj="cup" \u00e9tiquette="x"/>'), "attribute starting with a non-ASCII letter: not an ASCII letter, ignored")
case("attr", T('<NAVIGATE_TO destination="kitchen"/>'), "destination= on NAVIGATE_TO: undeclared port")
case("attr", T('<PLACE_ON_TOP obj="cup" target="table"/>'), "target= on PLACE_ON_TOP: undeclared port")
case("attr", T('<GRASP Obj="cup"/>'), "Obj= (capital O): port names are case-sensitive")
case("attr", T('<RELEASE obj="cup"/>'), "obj= on RELEASE, which declares no port")
case("attr", T('<Action ID="RELEASE" obj="cup"/>'), "obj= on explicit RELEASE")
case("attr", T('<Sequence obj="cup">\n      <GRASP obj="cup"/>\n    </Sequence>'), "obj= on Sequence")
case("attr", T('<AlwaysSuccess foo="1"/>'), "undeclared attribute on a builtin action")
case("attr", T('<GRASP obj="cup" foo.bar="x"/>'), "attribute with a dot: a port candidate in 4.8.2")
case("attr", T('<GRASP obj="cup" x-y="1"/>'), "attribute with a hyphen: port candidate")
case("attr", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<GRASP obj="cup" target="table"/>'),
               root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "undeclared attribute in an unused tree: attribute checks run only on instantiated trees")
case("attr", T('<Action ID="GRASP" obj="cup" target="x"/>'), "explicit Action with an undeclared attribute")
case("attr", T('<Condition ID="IS_REACHABLE" obj="x" object="x"/>'), "explicit Condition with an undeclared attribute")

# ===========================================================================
# Stage 8: typed port conversion at load
# ===========================================================================
def retry(v):
    return T('<RetryUntilSuccessful num_attempts="%s">\n      <GRASP obj="cup"/>\n    </RetryUntilSuccessful>' % v)


for v, note in [
    ("3", "int 3"), ("3abc", "int: trailing garbage ignored (3abc -> 3)"), ("2.7", "int: 2.7 -> 2"),
    ("0x10", "int: 0x10 -> 0"), ("", "int: empty string fails"), (" 3", "int: leading space fails"),
    ("3 ", "int: trailing space ignored"), ("+3", "int: leading + fails"), ("abc", "int: letters fail"),
    ("-1", "int: -1 (forever)"), ("99999999999", "int: out of 32-bit range"), ("2147483647", "int: INT_MAX"),
    ("2147483648", "int: INT_MAX + 1"), ("-2147483648", "int: INT_MIN"), ("-", "int: lone minus"),
    ("0003", "int: leading zeros"),
]:
    case("port-int", retry(v), "RetryUntilSuccessful num_attempts=\"%s\": %s" % (v, note))
case("port-int", T('<Repeat num_cycles="abc">\n      <GRASP obj="cup"/>\n    </Repeat>'), "Repeat num_cycles=\"abc\"")
case("port-int", T('<Repeat num_cycles="2">\n      <GRASP obj="cup"/>\n    </Repeat>'), "Repeat num_cycles=\"2\"")
case("port-int", T('<Repeat num_cycles="2 times">\n      <GRASP obj="cup"/>\n    </Repeat>'), "Repeat num_cycles=\"2 times\": trailing text ignored")
case("port-int", T('<Parallel success_count="x" failure_count="1">\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Parallel>'),
     "Parallel success_count=\"x\"")
case("port-int", T('<Parallel success_count="2" failure_count="1.5">\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Parallel>'),
     "Parallel failure_count=\"1.5\" -> 1")
case("port-int", T('<Parallel success_count="-1" failure_count="1">\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Parallel>'),
     "Parallel success_count=\"-1\"")
case("port-int", T('<ParallelAll max_failures="bad">\n      <GRASP obj="a"/>\n    </ParallelAll>'), "ParallelAll max_failures=\"bad\"")
case("port-int", T('<ParallelAll max_failures="1">\n      <GRASP obj="a"/>\n    </ParallelAll>'), "ParallelAll max_failures=\"1\"")


def timeout(v):
    return T('<Timeout msec="%s">\n      <GRASP obj="cup"/>\n    </Timeout>' % v)


for v, note in [("5000", "ok"), ("-5", "negative fails for unsigned"), ("abc", "letters"), ("4294967295", "UINT_MAX"),
                ("4294967296", "UINT_MAX + 1"), ("1e3", "1e3 -> 1"), ("", "empty")]:
    case("port-unsigned", timeout(v), "Timeout msec=\"%s\": %s" % (v, note))
case("port-unsigned", T('<Delay delay_msec="100">\n      <GRASP obj="cup"/>\n    </Delay>'), "Delay delay_msec=\"100\"")
case("port-unsigned", T('<Delay delay_msec="-1">\n      <GRASP obj="cup"/>\n    </Delay>'), "Delay delay_msec=\"-1\"")
case("port-unsigned", T('<Sleep msec="abc"/>'), "Sleep msec=\"abc\"")
case("port-unsigned", T('<Sleep msec="10"/>'), "Sleep msec=\"10\"")


def runonce(v):
    return T('<RunOnce then_skip="%s">\n      <GRASP obj="cup"/>\n    </RunOnce>' % v)


for v in ["yes", "true", "TRUE", "True", "1", "0", "false", "FALSE", "tRue", "", "true "]:
    case("port-bool", runonce(v), "RunOnce then_skip=\"%s\"" % v)

case("port-ref", retry("{n}"), "num_attempts=\"{n}\": blackboard reference, not converted")
case("port-ref", retry("{}"), "num_attempts=\"{}\": too short to be a reference, converted as int")
case("port-ref", retry("{ab"), "num_attempts=\"{ab\": not a reference")
case("port-ref", retry("{ n }"), "num_attempts=\"{ n }\": reference (no trimming of the inside)")
case("port-ref", retry(" {n}"), "num_attempts=\" {n}\": leading space, not a reference")
case("port-ref", retry("{n}x"), "num_attempts=\"{n}x\": not a reference")
case("port-ref", timeout("{t}"), "Timeout msec=\"{t}\": reference")
case("port-ref", runonce("{flag}"), "RunOnce then_skip=\"{flag}\": reference")

# blackboard type clashes
case("bb-type", T('<Sequence>\n      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n'
                  '      <Timeout msec="{k}">\n        <GRASP obj="b"/>\n      </Timeout>\n    </Sequence>'),
     "same key used as int (num_attempts) then unsigned (msec): clash; BT.CPP also prints a blackboard dump 'k (int)' on stdout")
case("bb-type", T('<Sequence>\n      <Timeout msec="{k}">\n        <GRASP obj="b"/>\n      </Timeout>\n'
                  '      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n    </Sequence>'),
     "same key used as unsigned then int")
case("bb-type", T('<Sequence>\n      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n'
                  '      <Repeat num_cycles="{k}">\n        <GRASP obj="b"/>\n      </Repeat>\n    </Sequence>'),
     "same key used as int twice: no clash")
case("bb-type", T('<Sequence>\n      <Switch2 variable="{k}" case_1="a" case_2="b">\n        <GRASP obj="a"/>\n        <GRASP obj="b"/>\n        <RELEASE/>\n      </Switch2>\n'
                  '      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n    </Sequence>'),
     "key first used as std::string (Switch2 variable), later as int: string-earlier exemption")
case("bb-type", T('<Sequence>\n      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n'
                  '      <Switch2 variable="{k}" case_1="a" case_2="b">\n        <GRASP obj="a"/>\n        <GRASP obj="b"/>\n        <RELEASE/>\n      </Switch2>\n    </Sequence>'),
     "key first used as int, later as std::string: clash (the exemption is only for string EARLIER)")
case("bb-type", T('<Sequence>\n      <SetBlackboard value="5" output_key="{k}"/>\n'
                  '      <Timeout msec="{k}">\n        <GRASP obj="b"/>\n      </Timeout>\n'
                  '      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n    </Sequence>'),
     "untyped SetBlackboard output first, then unsigned, then int on the same key: OBSERVED loads (an entry created untyped never gets a type)")
case("bb-type", T('<Sequence>\n      <RunOnce then_skip="{k}">\n        <GRASP obj="a"/>\n      </RunOnce>\n'
                  '      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n    </Sequence>'),
     "same key used as bool then int")
case("bb-type", R(BT("MainTree", '<Sequence>\n      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n'
                     '      <SubTree ID="Sub" k="{k}"/>\n    </Sequence>') + '\n' +
                  BT("Sub", '<Timeout msec="{k}">\n      <GRASP obj="b"/>\n    </Timeout>'),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "int in the parent, unsigned in a SubTree through a remapped key")
case("bb-type", R(BT("MainTree", '<Sequence>\n      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n'
                     '      <SubTree ID="Sub"/>\n    </Sequence>') + '\n' +
                  BT("Sub", '<Timeout msec="{k}">\n      <GRASP obj="b"/>\n    </Timeout>'),
                  root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "int in the parent, unsigned in a non-remapped SubTree: separate blackboards")

# Precondition
case("precondition", T('<Precondition if="x == 1" else="FAILURE">\n      <GRASP obj="cup"/>\n    </Precondition>'),
     "Precondition with a valid if and else=FAILURE", tick=True)
case("precondition", T('<Precondition if="true" else="failure">\n      <GRASP obj="cup"/>\n    </Precondition>'),
     "Precondition else=\"failure\": enum port, not converted at load", tick=True)
case("precondition", T('<Precondition else="FAILURE">\n      <GRASP obj="cup"/>\n    </Precondition>'), "Precondition without if")
case("precondition", T('<Precondition if="x ==" else="FAILURE">\n      <GRASP obj="cup"/>\n    </Precondition>'), "Precondition with an invalid if script: message is the bare parser diagnostic 'error: while parsing Grammar::Expression ...' without 'Error in the script' (oracle maps it to script)")
case("precondition", T('<Precondition if="">\n      <GRASP obj="cup"/>\n    </Precondition>'), "Precondition if=\"\" (empty script): OBSERVED loads (empty code is accepted, whitespace-only is not)")

# ===========================================================================
# Stage 8: scripts
# ===========================================================================
for code, note in [
    ("x := 1", "assignment"),
    ("x = ", "incomplete assignment; Script parse errors read 'error: while parsing Grammar::...' with no 'Error in the script' prefix"),
    ("x :=", "incomplete := assignment"),
    ("a + ", "dangling operator"),
    ("'unterminated", "unterminated string"),
    ("x := 1; y := x + 2", "two statements"),
    ("x := 3 &gt; 2", "comparison (&gt; entity)"),
    ("x := 1 &lt; 2 &amp;&amp; 2 &lt;= 3", "&& and <="),
    ("x := true || false", "||"),
    ("x := (1 &gt; 0) ? 'yes' : 'no'", "ternary"),
    ("msg := 'hello world'", "string literal"),
    ("st := SUCCESS", "NodeStatus enum name"),
    ("st := UNKNOWN_ENUM_NAME", "undefined identifier on the right side: parsed, fails only at tick"),
    ("x := 1 +* 2", "two operators in a row"),
    ("x == 1", "bare comparison as a statement: loads"),
    ("1 := x", "assignment to a literal: OBSERVED loads (parsed, not checked)"),
    ("x := 0x1F", "hex literal"),
    ("x := 1.5e3", "float literal with exponent"),
    ("x := -1", "unary minus"),
    ("x := !true", "logical not"),
    ("x := 'a' .. 'b'", "string concatenation .."),
    ("x := (1 + 2", "unbalanced parenthesis"),
    ("x += 1", "compound assignment: loads"),
    ("", "empty code: OBSERVED loads"),
    ("   ", "whitespace-only code: 'Empty Script' (oracle family script)"),
    ("x := 1;", "trailing semicolon: OBSERVED error 'unexpected trailing separator'"),
    ("x := \u00e9t\u00e9", "non-ASCII identifier"),
]:
    case("script", T('<Script code="%s"/>' % code), "Script code=\"%s\": %s" % (code, note))
case("script", T('<Script/>'), "Script without code")
case("script", T("<Script code='msg := \"double\"'/>"), "Script with a double-quoted string inside a single-quoted attribute")
case("script", T('<ScriptCondition code="x &gt; 1"/>'), "ScriptCondition valid")
case("script", T('<ScriptCondition code="x &gt;"/>'), "ScriptCondition invalid")
case("script", T('<ScriptCondition/>'), "ScriptCondition without code")
case("script", R(BT("MainTree", SEQ) + '\n' + BT("Unused", '<Script code="x :="/>'),
                 root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "invalid Script in an unused tree: scripts are parsed only when instantiated")

for hook in ["_skipIf", "_successIf", "_failureIf", "_while"]:
    case("hook", T('<GRASP obj="cup" %s="x == 1"/>' % hook), "%s with a valid condition" % hook)
    case("hook", T('<GRASP obj="cup" %s="x =="/>' % hook), "%s with an invalid script" % hook)
for hook in ["_onSuccess", "_onFailure", "_onHalted", "_post"]:
    case("hook", T('<GRASP obj="cup" %s="done := true"/>' % hook), "%s with a valid assignment" % hook)
    case("hook", T('<GRASP obj="cup" %s="done :="/>' % hook), "%s with an invalid script" % hook)
case("hook", T('<Sequence _skipIf="x +">\n      <GRASP obj="cup"/>\n    </Sequence>'), "invalid _skipIf on a control node")
case("hook", R(BT("MainTree", '<SubTree ID="Sub" _skipIf="x +"/>') + '\n' + BT("Sub", SEQ),
               root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "invalid _skipIf on a SubTree element")
case("hook", T('<GRASP obj="cup" _skipif="x == 1"/>'), "_skipif (wrong case): starts with '_', ignored")
case("hook", T('<GRASP obj="cup" _skipIf=""/>'), "empty _skipIf script: OBSERVED 'Error in the script \"\"\\nEmpty Script' (empty Script code loads, an empty hook does not)")
case("hook", T('<GRASP obj="cup" _onSuccess="x := 1" _post="y := x + 1" _while="true"/>'), "several valid hooks")

case("entry", T('<WasEntryUpdated/>'), "WasEntryUpdated without entry: 'Missing port \'entry\' in WasEntryUpdated' (no spec family: other)")
case("entry", T('<WasEntryUpdated entry="{k}"/>'), "WasEntryUpdated entry=\"{k}\"")
case("entry", T('<SkipUnlessUpdated>\n      <GRASP obj="cup"/>\n    </SkipUnlessUpdated>'), "SkipUnlessUpdated without entry: 'Missing port \'entry\' in SkipUnlessUpdated' (family other)")
case("entry", T('<SkipUnlessUpdated entry="{k}">\n      <GRASP obj="cup"/>\n    </SkipUnlessUpdated>'), "SkipUnlessUpdated entry=\"{k}\"")
case("entry", T('<WaitValueUpdate>\n      <GRASP obj="cup"/>\n    </WaitValueUpdate>'), "WaitValueUpdate without entry: load error, family other")
case("entry", T('<WasEntryUpdated entry="k"/>'), "WasEntryUpdated entry=\"k\" (not a {reference})")

# ===========================================================================
# Stage 8: SubTree remapping and TreeNodesModel SubTree ports
# ===========================================================================
def sub(attrs, sub_body=SEQ, model=""):
    return R(model + BT("MainTree", '<SubTree ID="Sub"%s/>' % attrs) + '\n' + BT("Sub", sub_body),
             root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"')


case("subtree-remap", sub(' target="{obj_key}"'), "free remapping attribute to a parent key")
case("subtree-remap", sub(' target="{=}"'), "{=} remapping")
case("subtree-remap", sub(' target="cup"'), "literal value on a SubTree port")
case("subtree-remap", sub(' obj="cup"'), "obj= on SubTree: a remapping, no shim needed")
case("subtree-remap", sub(' _autoremap="true"'), "_autoremap=\"true\"")
case("subtree-remap", sub(' _autoremap="maybe"'), "_autoremap=\"maybe\": invalid bool")
case("subtree-remap", sub(' _autoremap="1"'), "_autoremap=\"1\"")
case("subtree-remap", sub(' _autoremap=""'), "_autoremap=\"\"")
case("subtree-remap", sub(' __shared_blackboard="true"'), "v3 __shared_blackboard: ignored")
case("subtree-remap", sub(' name="call sub" _description="d"'), "name and _description on SubTree")

# The three remapping rules, observed through blackboard types: the parent types key t as unsigned
# (Sleep msec), the SubTree's RetryUntilSuccessful reads {t} as int. A clash means the SubTree's t is
# the parent's t; loading means it is a literal or another key.
def remap_probe(attrs):
    return R(BT("MainTree", '<Sequence>\n      <Sleep msec="{t}"/>\n      <SubTree ID="Sub"%s/>\n    </Sequence>' % attrs)
             + '\n' + BT("Sub", '<RetryUntilSuccessful num_attempts="{t}">\n      <GRASP obj="cup"/>\n    </RetryUntilSuccessful>'),
             root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"')


def own_port(value):
    """Sleep types key msec as unsigned; RetryUntilSuccessful's num_attempts (int) is written `value`."""
    return T('<Sequence>\n      <Sleep msec="{num_attempts}"/>\n      <RetryUntilSuccessful num_attempts="%s">\n'
             '        <GRASP obj="cup"/>\n      </RetryUntilSuccessful>\n    </Sequence>' % value)


def two_keys(first, second):
    """Sleep (unsigned) writes `first`, RetryUntilSuccessful (int) `second`: a clash means one key."""
    return T('<Sequence>\n      <Sleep msec="%s"/>\n      <RetryUntilSuccessful num_attempts="%s">\n'
             '        <GRASP obj="cup"/>\n      </RetryUntilSuccessful>\n    </Sequence>' % (first, second))


case("remap-self", remap_probe(' t="{=}"'), "SubTree t=\"{=}\" remaps t to the parent's t: clash")
case("remap-self", remap_probe(' t="="'), "SubTree t=\"=\" is the literal \"=\" (only {=} names the port itself): loads")
case("remap-self", remap_probe(' t=" {=} "'), "SubTree t=\" {=} \" remaps to the parent's key \"=\": loads")
case("remap-self", own_port("{=}"), "node port num_attempts=\"{=}\" reads key num_attempts: clash")
case("remap-self", own_port("="), "node port num_attempts=\"=\": not a {reference} for the conversion, \"=\" is not an int")
case("autoremap-bool", remap_probe(' _autoremap="True"'), "_autoremap=\"True\" is on: the parent's t is shared, clash")
case("autoremap-bool", remap_probe(' _autoremap="TRUE"'), "_autoremap=\"TRUE\" is on: clash")
case("autoremap-bool", remap_probe(' _autoremap="1"'), "_autoremap=\"1\" is on: clash")
case("autoremap-bool", remap_probe(' _autoremap="False"'), "_autoremap=\"False\" is off: separate blackboards, loads")
case("autoremap-bool", remap_probe(' _autoremap="0"'), "_autoremap=\"0\" is off: loads")
case("autoremap-bool", remap_probe(' _autoremap=" true"'), "_autoremap=\" true\": no trimming, invalid bool")
case("autoremap-bool", remap_probe(' _autoremap="tRue"'), "_autoremap=\"tRue\": invalid bool")
case("autoremap-bool", remap_probe(' _autoremap="{=}"'), "_autoremap=\"{=}\": read as {_autoremap}, invalid bool")
case("ref-spaces", remap_probe(' t=" {t} "'), "SubTree t=\" {t} \": outer spaces dropped, the parent's t: clash")
case("ref-spaces", remap_probe(' t="{ t }"'), "SubTree t=\"{ t }\": the parent's key \" t \", another entry: loads")
case("ref-spaces", two_keys("{k}", "{ k }"), "{k} and { k }: keys \"k\" and \" k \" differ, loads")
case("ref-spaces", two_keys("{ k }", "{ k }"), "\"{ k }\" twice: the same key \" k \", clash")
case("ref-spaces", two_keys("{k}", " {k} "), "\" {k} \" on an int port: the conversion check does not trim, \" {k} \" is not an int")

M_P = '  <TreeNodesModel>\n    <SubTree ID="Sub">\n      <input_port name="target"/>\n    </SubTree>\n  </TreeNodesModel>\n'
M_D = '  <TreeNodesModel>\n    <SubTree ID="Sub">\n      <input_port name="target" default="cup"/>\n    </SubTree>\n  </TreeNodesModel>\n'
M_O = '  <TreeNodesModel>\n    <SubTree ID="Sub">\n      <output_port name="result"/>\n    </SubTree>\n  </TreeNodesModel>\n'
M_N = '  <TreeNodesModel>\n    <SubTree ID="Sub">\n      <input_port default="cup"/>\n    </SubTree>\n  </TreeNodesModel>\n'
M_X = '  <TreeNodesModel>\n    <SubTree>\n      <input_port name="target"/>\n    </SubTree>\n  </TreeNodesModel>\n'
case("subtree-model", sub('', model=M_P), "model SubTree port without default, not remapped")
case("subtree-model", sub(' target="{t}"', model=M_P), "model SubTree port without default, remapped")
case("subtree-model", sub(' target="cup"', model=M_P), "model SubTree port without default, given a literal")
case("subtree-model", sub('', model=M_D), "model SubTree port with a default, not remapped")
case("subtree-model", sub(' _autoremap="true"', model=M_P), "mandatory model port with _autoremap=\"true\"")
case("subtree-model", sub('', model=M_O), "mandatory output_port not remapped")
case("subtree-model", sub('', model=M_N), "model SubTree port without a name: 'Missing attribute [name] in port (SubTree model)' (oracle maps it to subtree-model)")
case("subtree-model", sub('', model=M_X), "model <SubTree> entry without ID: 'basic_string::_S_construct null not valid' (family other)")
case("subtree-model", sub(' other="x"', model=M_D), "extra remapping not in the model: not checked")

# cycles
case("subtree-cycle", R(BT("MainTree", '<SubTree ID="MainTree"/>')), "SubTree referencing its own tree: 4.8.2 recurses and crashes")
case("subtree-cycle", R(BT("MainTree", '<SubTree ID="A"/>') + '\n' + BT("A", '<SubTree ID="B"/>') + '\n' + BT("B", '<SubTree ID="A"/>'),
                        root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "indirect cycle A -> B -> A below the main tree: crash")
case("subtree-cycle", R(BT("MainTree", '<Sequence>\n      <GRASP obj="cup"/>\n      <SubTree ID="MainTree"/>\n    </Sequence>'),
                        root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "self-reference after a sibling: crash")
case("subtree-cycle", R(BT("MainTree", SEQ) + '\n' + BT("A", '<SubTree ID="B"/>') + '\n' + BT("B", '<SubTree ID="A"/>'),
                        root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "cycle between two unused trees: never instantiated, loads")
case("subtree-cycle", R(BT("MainTree", '<Sequence>\n      <SubTree ID="A"/>\n      <SubTree ID="A"/>\n    </Sequence>') + '\n' + BT("A", SEQ),
                        root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "the same SubTree used twice (no cycle, same instance name)")

# duplicate tree IDs
case("dup-tree", R(BT("MainTree", SEQ) + '\n' + BT("MainTree", '<RELEASE/>')), "two trees with the same ID: later replaces earlier")
case("dup-tree", R(BT("MainTree", '<GOTO obj="x"/>') + '\n' + BT("MainTree", '<RELEASE/>'),
                   root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "duplicate ID; the earlier (replaced) tree has an unknown node: still checked in Stage 5")
case("dup-tree", R(BT("MainTree", '<GRASP obj="cup" target="x"/>') + '\n' + BT("MainTree", '<RELEASE/>'),
                   root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "duplicate ID; the earlier tree has an undeclared attribute: replaced, never instantiated")
case("dup-tree", R(BT("MainTree", '<RELEASE/>') + '\n' + BT("MainTree", '<GRASP obj="cup" target="x"/>'),
                   root_attrs='BTCPP_format="4" main_tree_to_execute="MainTree"'),
     "duplicate ID; the later (used) tree has an undeclared attribute")

# ===========================================================================
# Stage 9: tick-only failures (they load)
# ===========================================================================
case("tick-only", T('<RetryUntilSuccessful>\n      <GRASP obj="cup"/>\n    </RetryUntilSuccessful>'), "RetryUntilSuccessful without num_attempts", tick=True)
case("tick-only", T('<IfThenElse>\n      <IS_OPEN obj="door"/>\n    </IfThenElse>'), "IfThenElse with one child", tick=True)
case("tick-only", T('<WhileDoElse>\n      <IS_OPEN obj="door"/>\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n      <GRASP obj="c"/>\n    </WhileDoElse>'),
     "WhileDoElse with four children", tick=True)
case("tick-only", T('<Switch2 variable="a" case_1="a" case_2="b">\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Switch2>'),
     "Switch2 with two children (needs 3)", tick=True)
case("tick-only", T('<Parallel success_count="3" failure_count="1">\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </Parallel>'),
     "Parallel success_count larger than the number of children", tick=True)
case("tick-only", T('<GRASP/>'), "GRASP without obj: loads (obj is only read by the real node)", tick=True)
case("tick-only", T('<Timeout>\n      <GRASP obj="cup"/>\n    </Timeout>'), "Timeout without msec", tick=True)
case("tick-only", T('<SetBlackboard value="1"/>'), "SetBlackboard without output_key", tick=True)
case("tick-only", T('<Repeat>\n      <GRASP obj="cup"/>\n    </Repeat>'), "Repeat without num_cycles", tick=True)
case("tick-only", T('<Script code="y := x + 1"/>'), "Script reading an undefined variable", tick=True)

# ===========================================================================
# comments, CDATA, entities
# ===========================================================================
case("comment", '<!-- header -->\n' + T(SEQ) + '\n<!-- footer -->', "comments before and after root")
case("comment", T('<Inverter>\n      <!-- only a comment -->\n    </Inverter>'), "decorator whose only content is a comment: 0 children")
case("comment", T('<Inverter>\n      <!-- c1 -->\n      <GRASP obj="cup"/>\n      <!-- c2 -->\n    </Inverter>'), "decorator with a child among comments")
case("comment", T('<GRASP <!-- c --> obj="cup"/>'), "comment inside a start tag: parse error")
case("comment", '<root BTCPP_format="4"><!-- c --><BehaviorTree ID="MainTree"><!----><GRASP obj="cup"/><!-- --></BehaviorTree></root>',
     "empty comments <!----> on one line")
case("comment", T('<!-- <GOTO obj="x"/> -->\n    <GRASP obj="cup"/>'), "a commented-out unknown node is ignored")
case("comment", T('<GRASP obj="cup"/><!--- triple dash --->'), "comment starting with <!--- and ending with --->: tinyxml2 accepts (expat rejects the --- before >)")
case("cdata", T('<Sequence>\n      <![CDATA[ <GOTO obj="x"/> ]]>\n      <GRASP obj="cup"/>\n    </Sequence>'),
     "CDATA inside a Sequence: not a child")
case("cdata", T('<![CDATA[ <GRASP obj="cup"/> ]]>'), "CDATA as the only content of BehaviorTree: 0 children")
case("cdata", T('<Inverter><![CDATA[x]]><GRASP obj="cup"/></Inverter>'), "CDATA plus one child in a decorator")
case("cdata", T(SEQ) + '\n<![CDATA[ trailing ]]>', "CDATA after </root>")
case("entity", retry("&#51;"), "num_attempts=\"&#51;\" decodes to 3")
case("entity", retry("&#x41;"), "num_attempts=\"&#x41;\" decodes to A")
case("entity", T('<GRASP obj="cup" name="&lt;grab&gt; &amp; &quot;go&quot; &apos;now&apos;"/>'), "predefined entities in a value")
case("entity", T('<Action ID="GR&#65;SP" obj="cup"/>'), "explicit ID written with a character reference (GR&#65;SP)")
case("entity", T('<GRASP obj="cup&#10;mug"/>'), "character reference for a newline in a value")
case("entity", T('<GRASP obj="&#0;"/>'), "character reference &#0; in a value: tinyxml2 accepts (expat rejects)")

# ===========================================================================
# dataset styles, library conditions
# ===========================================================================
V3 = ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
      '      <!-- Navigate to cup -->\n      <Action ID="NAVIGATE_TO" obj="cup"/>\n'
      '      <Action ID="GRASP" obj="cup"/>\n      <Action ID="NAVIGATE_TO" obj="table"/>\n'
      '      <Action ID="PLACE_ON_TOP" obj="table"/>\n      <Action ID="RELEASE"/>\n    </Sequence>\n  </BehaviorTree>\n</root>')
case("dataset", V3, "dataset v3 style: main_tree_to_execute, explicit <Action ID=.. obj=..>, no BTCPP_format")
case("dataset", V3.replace('<Action ID="GRASP" obj="cup"/>', '<Action ID="PICK_UP" obj="cup"/>'), "v3 style with an unknown action PICK_UP")
case("dataset", V3.replace('<Action ID="RELEASE"/>', '<Action ID="RELEASE" obj="cup"/>'), "v3 style with obj on RELEASE")
case("dataset", V3.replace('obj="table"/>\n      <Action ID="PLACE_ON_TOP" obj="table"/>',
                           'obj="table"/>\n      <Action ID="PLACE_ON_TOP" obj="cup" target="table"/>'),
     "v3 style with an extra target= attribute")
case("dataset", V3.replace("main_tree_to_execute", "main_tree"), "v3 style with a misspelt main_tree attribute (single tree: still loads)")
case("dataset", ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Fallback>\n'
                 '      <Condition ID="IS_OPEN" obj="fridge"/>\n      <Action ID="OPEN" obj="fridge"/>\n    </Fallback>\n  </BehaviorTree>\n</root>'),
     "v3 style Fallback with an explicit Condition")
case("dataset", ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
                 '      <SubTree ID="Fetch" __shared_blackboard="true"/>\n      <Action ID="RELEASE"/>\n    </Sequence>\n  </BehaviorTree>\n'
                 '  <BehaviorTree ID="Fetch">\n    <Action ID="GRASP" obj="cup"/>\n  </BehaviorTree>\n</root>'),
     "v3 style SubTree with __shared_blackboard")
V4 = ('<root BTCPP_format="4">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n      <NAVIGATE_TO obj="fridge"/>\n'
      '      <OPEN obj="fridge"/>\n      <GRASP obj="milk"/>\n      <CLOSE obj="fridge"/>\n      <POUR obj="glass"/>\n'
      '    </Sequence>\n  </BehaviorTree>\n</root>')
case("dataset", V4, "dataset v4 style: BTCPP_format=\"4\", compact primitives")
case("dataset", V4.replace('<POUR obj="glass"/>', '<POUR obj="glass" into="glass"/>'), "v4 style with an undeclared into=")
case("dataset", V4.replace("<Sequence>", "<Sequence name=\"main\">"), "v4 style with a name on Sequence")
case("dataset", ('<root BTCPP_format="4">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
                 + "".join('      <%s obj="o"/>\n' % p for p in ["GRASP", "PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEXT_TO", "OPEN", "CLOSE",
                                                              "NAVIGATE_TO", "TOGGLE_ON", "TOGGLE_OFF", "SOAK_UNDER", "SOAK_INSIDE",
                                                              "WIPE", "CUT", "PLACE_NEAR_HEATING_ELEMENT", "PUSH", "POUR", "FOLD",
                                                              "UNFOLD", "SCREW", "HANG", "FLIP"])
                 + '      <RELEASE/>\n    </Sequence>\n  </BehaviorTree>\n</root>'),
     "all 22 primitives in compact form")
case("condition", T('<Sequence>\n      <Condition ID="IS_REACHABLE" obj="x"/>\n      <GRASP obj="x"/>\n    </Sequence>'), "explicit library condition IS_REACHABLE")
case("condition", T('<Fallback>\n      <IS_OPEN obj="door"/>\n      <OPEN obj="door"/>\n    </Fallback>'), "compact library condition IS_OPEN")
case("condition", T('<IS_OPEN object="door"/>'), "library condition with object= instead of obj=")
case("condition", T('<IS_OPEN obj="door">\n      <OPEN obj="door"/>\n    </IS_OPEN>'), "library condition with a child")
case("condition", T('<Inverter>\n      <IS_HOLDING obj="cup"/>\n    </Inverter>'), "Inverter over IS_HOLDING")
case("condition", T('<IS_OPEN/>'), "library condition without obj: loads")
case("condition", T('<Action ID="IS_FOLDED" obj="towel"/>'), "condition ID under an explicit Action tag")

# ===========================================================================
# NUL bytes, non-ASCII
# ===========================================================================
case("nul", T(SEQ) + '\x00garbage', "NUL byte after </root>, then text: tinyxml2 stops at the NUL, loads (expat rejects)")
case("nul", T(SEQ) + '\n\x00', "NUL byte right after </root>: loads")
case("nul", T('<Sequence>\n      <GRASP obj="cup"/>\x00\n      <RELEASE/>\n    </Sequence>'),
     "NUL byte in the middle of the tree: the document is cut there, XML_ERROR_PARSING")
case("nul", T('<GRASP obj="c\x00up"/>'), "NUL byte inside an attribute value: XML_ERROR_PARSING_ATTRIBUTE")
case("utf8", T('<GRASP obj="tasse_\u00e0_caf\u00e9"/>'), "UTF-8 value")
case("utf8", T('<GRASP obj="cup" name="\u65e5\u672c\u8a9e \U0001f916"/>'), "CJK and emoji in a name")
case("utf8", T(SEQ, tree_id="\u00c9t\u00e9"), "UTF-8 BehaviorTree ID")
case("utf8", R(BT("Main", '<SubTree ID="\u00c9t\u00e9"/>') + '\n' + BT("\u00c9t\u00e9", SEQ),
               root_attrs='BTCPP_format="4" main_tree_to_execute="Main"'), "SubTree to a UTF-8 tree ID")
case("utf8", T('<GRASP obj="cup" \u65e5="x"/>'), "attribute name starting with a CJK character: ignored")


# ===========================================================================
# more cases (XML declaration placement, typos, undeclared ports, counts)
# ===========================================================================
case("xml", 'Plan:\n<?xml version="1.0"?>\n' + T(SEQ), "XML declaration after leading text: the text node precedes it, PARSING_DECLARATION")
case("xml", '<?xml version="1.0"?>\n<?xml version="1.0"?>\n' + T(SEQ), "two XML declarations at the start: the second is preceded only by a declaration, accepted")
case("xml", T(SEQ) + '\n<?xml version="1.0"?>', "XML declaration after </root>")
case("xml", T('<?xml version="1.0"?>\n    ' + SEQ), "XML declaration inside an element")
case("xml", '<?xml-stylesheet href="a.xsl"?>\n' + T(SEQ), "processing instruction <?xml-stylesheet ...?> first: loads")
case("xml", T('<GRASP obj="cup">'), "unclosed element <GRASP> (no end tag)")
case("xml", T(SEQ) + '\n</root>', "extra end tag after </root>: OBSERVED tinyxml2 accepts it, loads")
case("xml", T('<GRASP obj="cup"/ >'), "space between '/' and '>' in an empty-element tag")
case("xml", T('< GRASP obj="cup"/>'), "space after '<': tinyxml2 skips whitespace before the element name, so this is element GRASP and loads (expat rejects)")
case("xml", T('<1GRASP obj="cup"/>'), "element name starting with a digit: XML_ERROR_PARSING")
case("xml", T('<GRASP obj="cup\'/>'), "mismatched quote characters around a value")
case("xml", T('<GRASP obj="cup"></GRASP >'), "end tag with trailing whitespace")
case("xml", T('<GRASP obj="line1\nline2"/>'), "newline inside an attribute value")
case("xml", T('<GRASP\tobj="cup"\n      name="x"/>'), "tab and newline between attributes")
case("xml", T('<a:GRASP obj="cup"/>'), "namespace-prefixed tag a:GRASP: unknown node")

for name in ["Selector", "ReactiveSelector", "RetryUntilSuccess", "ForceSucess", "AlwaysSucces", "NAVIGATE",
             "MOVE_TO", "PICK", "PLACE", "Grasp", "Navigate_To", "IS_OPENED", "PLACEONTOP", "SET_BLACKBOARD"]:
    body = '<%s obj="x"/>' % name if name.isupper() or "_" in name or name in ("Grasp", "PICK", "PLACE") else \
        '<%s>\n      <GRASP obj="cup"/>\n    </%s>' % (name, name)
    case("unknown", T(body), "unknown name %s (typo / other framework)" % name)
case("unknown", T('<Sequence>\n      <Condition ID="GOTO" obj="x"/>\n    </Sequence>'), "explicit Condition with an unknown action name")
case("unknown", R(BT("MainTree", '<Sequence>\n      <SubTree ID="Sub"/>\n    </Sequence>') + '\n' + BT("Sub", '<PICK_UP obj="x"/>'), root_attrs=MAIN),
     "unknown node inside a used SubTree")

for attrs, note in [('object="cup"', "object="), ('item="cup"', "item="), ('obj1="cup"', "obj1="), ('objects="cup"', "objects="),
                    ('obj="cup" location="table"', "obj plus location="), ('obj="cup" value="1"', "obj plus value="),
                    ('obj="cup" param="x"', "obj plus param="), ('OBJ="cup"', "OBJ=")]:
    case("attr", T('<GRASP %s/>' % attrs), "GRASP with %s: undeclared port" % note)
case("attr", T('<AlwaysSuccess obj="cup"/>'), "obj= on AlwaysSuccess")
case("attr", T('<Inverter obj="cup">\n      <GRASP obj="cup"/>\n    </Inverter>'), "obj= on Inverter")
case("attr", T('<RetryUntilSuccessful num_attempt="3">\n      <GRASP obj="cup"/>\n    </RetryUntilSuccessful>'), "num_attempt= (typo of num_attempts)")
case("attr", T('<Timeout msecs="100">\n      <GRASP obj="cup"/>\n    </Timeout>'), "msecs= (typo of msec) on Timeout")
case("attr", T('<Sleep timeout="100"/>'), "timeout= on Sleep")
case("attr", T('<Action ID="NAVIGATE_TO" target="table"/>'), "explicit NAVIGATE_TO with target= instead of obj=")
case("attr", T('<Control ID="Sequence" obj="x">\n      <GRASP obj="cup"/>\n    </Control>'),
     "explicit Control Sequence with obj=: the shim does not apply to non-obj nodes")
case("attr", T('<Decorator ID="GRASP" obj="cup"/>'), "explicit Decorator tag with GRASP: shim applies, loads")
case("attr", T('<GRASP obj="cup" _onSuccess="x := 1" Name="n"/>'), "Name= (capital N) is not the reserved name")

for dec in ["ForceFailure", "KeepRunningUntilFailure", "RunOnce", "Timeout", "Delay"]:
    case("child-count", T('<%s>\n      <GRASP obj="a"/>\n      <GRASP obj="b"/>\n    </%s>' % (dec, dec)), "%s with two children" % dec)
case("child-count", T('<Precondition if="true"/>'), "Precondition with no child")
for ctl in ["ReactiveFallback", "SequenceWithMemory", "Switch2", "WhileDoElse", "ParallelAll", "AsyncSequence"]:
    case("child-count", T('<%s/>' % ctl), "%s with no child" % ctl)
case("child-count", T('<LoopInt queue="1;2;3" value="{v}"/>'), "LoopInt with no child")
case("child-count", T('<Sleep msec="10">\n      <GRASP obj="a"/>\n    </Sleep>'), "Sleep with a child")
case("child-count", T('<Script code="x := 1">\n      <GRASP obj="a"/>\n    </Script>'), "Script with a child")
case("child-count", T('<SetBlackboard value="1" output_key="k">\n      <GRASP obj="a"/>\n    </SetBlackboard>'), "SetBlackboard with a child")

case("port-bool", runonce("2"), "RunOnce then_skip=\"2\"")
case("port-bool", runonce("no"), "RunOnce then_skip=\"no\"")
case("port-int", retry("three"), "num_attempts=\"three\"")
case("port-int", T('<Parallel success_count="" failure_count="1">\n      <GRASP obj="a"/>\n    </Parallel>'), "Parallel success_count=\"\"")
case("port-int", T('<ParallelAll max_failures="1.5">\n      <GRASP obj="a"/>\n    </ParallelAll>'), "ParallelAll max_failures=\"1.5\" -> 1")
case("port-unsigned", timeout("1.5s"), "Timeout msec=\"1.5s\" -> 1")
case("port-unsigned", T('<Delay delay_msec="x">\n      <GRASP obj="cup"/>\n    </Delay>'), "Delay delay_msec=\"x\"")
case("port-unsigned", timeout("-0"), "Timeout msec=\"-0\"")

case("bb-type", T('<Sequence>\n      <Timeout msec="{k}">\n        <GRASP obj="b"/>\n      </Timeout>\n'
                  '      <SetBlackboard value="5" output_key="{k}"/>\n'
                  '      <RetryUntilSuccessful num_attempts="{k}">\n        <GRASP obj="a"/>\n      </RetryUntilSuccessful>\n    </Sequence>'),
     "unsigned first, then untyped SetBlackboard, then int on the same key: clash unsigned/int")
case("bb-type", T('<Sequence>\n      <Switch2 variable="{k}" case_1="a" case_2="b">\n        <GRASP obj="a"/>\n        <GRASP obj="b"/>\n        <RELEASE/>\n      </Switch2>\n'
                  '      <RunOnce then_skip="{k}">\n        <GRASP obj="a"/>\n      </RunOnce>\n'
                  '      <Timeout msec="{k}">\n        <GRASP obj="b"/>\n      </Timeout>\n    </Sequence>'),
     "string first, then bool, then unsigned on the same key: string-earlier exemption covers every later type")

case("precondition", T('<Precondition if="true" else="FAILURE">\n      <GRASP obj="cup"/>\n    </Precondition>'),
     "Precondition if=\"true\"", tick=True)
case("precondition", T('<Precondition if="true" else="RUNNING">\n      <GRASP obj="cup"/>\n    </Precondition>'),
     "Precondition else=\"RUNNING\"", tick=True)

for code, note in [("x := 'a' +", "dangling + after a string"), ("x :=== 1", "triple ="), ("x := 1 ? 2", "ternary without ':'"),
                   ("@", "lone @: OBSERVED loads"), ("x := y z", "two operands without an operator"), ("x := ;", "empty right side")]:
    case("script", T('<Script code="%s"/>' % code), "Script code=\"%s\": %s" % (code, note))
case("script", T('<Sequence>\n      <ScriptCondition code="x == "/>\n      <GRASP obj="a"/>\n    </Sequence>'), "ScriptCondition with a dangling ==")
case("script", T('<Precondition if="x :=">\n      <GRASP obj="cup"/>\n    </Precondition>'), "Precondition if with an incomplete assignment")

case("main-tree", R('  <BehaviorTree>\n    ' + SEQ + '\n  </BehaviorTree>', root_attrs=MAIN),
     "main_tree_to_execute=\"MainTree\" but the only tree has no ID (registered as BehaviorTree_0)")
case("main-tree", R(BT("A", SEQ) + '\n' + BT("B", '<RELEASE/>') + '\n' + BT("C", '<GOTO/>'), root_attrs='BTCPP_format="4" main_tree_to_execute="A"'),
     "unknown node in one of three trees while main is A")


# ===========================================================================
# realistic generation mistakes in the dataset's styles
# ===========================================================================
for old, new, note in [
    ('<Action ID="GRASP" obj="cup"/>', '<Action ID="GRASP" object="cup"/>', "v3 style: object= instead of obj="),
    ('<Action ID="NAVIGATE_TO" obj="cup"/>', '<Action ID="NAVIGATE_TO" destination="cup"/>', "v3 style: destination= on NAVIGATE_TO"),
    ('<Action ID="GRASP" obj="cup"/>', '<Action ID="PICK" obj="cup"/>', "v3 style: PICK"),
    ('<Action ID="GRASP" obj="cup"/>', '<Action name="GRASP" obj="cup"/>', "v3 style: name= used instead of ID="),
    ('<Action ID="GRASP" obj="cup"/>', '<Action id="GRASP" obj="cup"/>', "v3 style: lower-case id="),
    ('<Action ID="GRASP" obj="cup"/>', '<Action ID="GRASP" obj="cup">', "v3 style: an <Action> left open"),
    ('<Action ID="GRASP" obj="cup"/>', '<Action ID="GRASP" obj="cup" />\n      <Action ID="GRASP" obj="cup"/>', "v3 style: repeated action (valid)"),
    ('    </Sequence>\n', '', "v3 style: missing </Sequence>"),
    ('<Sequence>', '<Sequence name="main" _description="plan">', "v3 style: name and _description on Sequence (valid)"),
    ('<Sequence>', '<SequenceStar>', "v3 style: <SequenceStar> opened, </Sequence> closed"),
    ('<BehaviorTree ID="MainTree">', '<BehaviorTree ID="Main">', "v3 style: main_tree_to_execute does not match the tree ID"),
    ('<Action ID="RELEASE"/>', '<Action ID="RELEASE" obj=""/>', "v3 style: empty obj on RELEASE"),
    ('<Action ID="GRASP" obj="cup"/>', '<Action ID="GRASP" obj="cup" obj2="mug"/>', "v3 style: obj2="),
    ('<Action ID="GRASP" obj="cup"/>', '<Condition ID="IS_GRASPABLE" obj="cup"/>\n      <Action ID="GRASP" obj="cup"/>', "v3 style: library condition before GRASP (valid)"),
    ('<Action ID="GRASP" obj="cup"/>', '<Action ID="Grasp" obj="cup"/>', "v3 style: Grasp in mixed case"),
]:
    assert old in V3, old
    case("gen", V3.replace(old, new, 1), note)
case("gen", '```xml\n' + V3 + '\n```', "v3 tree wrapped in a markdown fence: trailing fence rejected")
case("gen", V3 + '\n\nThis plan navigates to the cup first.', "v3 tree followed by an explanation")
case("gen", V3 + '\n' + V3, "the same v3 tree emitted twice: the second root is ignored")
case("gen", V3.replace('<Action ID="RELEASE"/>\n    </Sequence>\n  </BehaviorTree>\n</root>', '<Action ID="RELEASE"/>'),
     "v3 tree truncated mid-way (generation cut off)")
for old, new, note in [
    ('<GRASP obj="milk"/>', '<GRASP obj="milk" from="fridge"/>', "v4 style: from= on GRASP"),
    ('<OPEN obj="fridge"/>', '<OPEN_DOOR obj="fridge"/>', "v4 style: OPEN_DOOR"),
    ('<GRASP obj="milk"/>', '<Action ID="GRASP" obj="milk"/>', "v4 style mixed with an explicit action (valid)"),
    ('<Sequence>', '<ReactiveSequence>', "v4 style: <ReactiveSequence> opened, </Sequence> closed"),
    ('<POUR obj="glass"/>', '<POUR obj="glass"></POUR>', "v4 style: empty element written with an end tag (valid)"),
    ('<BehaviorTree ID="MainTree">', '<BehaviorTree ID="GRASP">', "v4 style: tree ID GRASP"),
    ('<CLOSE obj="fridge"/>', '<Inverter><IS_OPEN obj="fridge"/><CLOSE obj="fridge"/></Inverter>', "v4 style: Inverter with two children"),
]:
    assert old in V4, old
    case("gen", V4.replace(old, new, 1), note)


# ===========================================================================
# driver
# ===========================================================================

def xml_valid(text):
    p = xml.parsers.expat.ParserCreate()
    try:
        p.Parse(text.encode("utf-8", "surrogatepass"), True)
        return True
    except xml.parsers.expat.ExpatError:
        return False


def find_oracle_python(arg):
    for cand in (arg, os.environ.get("BT_ORACLE_PYTHON"), os.path.join(ROOT, ".venv-oracle", "bin", "python")):
        if cand and os.path.exists(cand):
            return cand
    sys.exit("no oracle python: pass --oracle-python or set BT_ORACLE_PYTHON")


def run_oracle(py, items, tick=False):
    args = [py, ORACLE, "--family"] + (["--tick"] if tick else [])
    inp = "".join(json.dumps({"id": cid, "xml": x}) + "\n" for cid, x in items)
    out = subprocess.run(args, input=inp.encode(), stdout=subprocess.PIPE, check=True, cwd=ROOT).stdout
    res = [json.loads(line) for line in out.decode().splitlines() if line.strip()]
    if [r["id"] for r in res] != [cid for cid, _ in items]:
        sys.exit("oracle output does not match its input")
    return {r["id"]: r for r in res}


def build_ids():
    counters = {}
    out = []
    for rule, x, note, tick in CASES:
        counters[rule] = counters.get(rule, 0) + 1
        out.append(("%s-%d" % (rule, counters[rule]), x, note, tick))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--oracle-python")
    ap.add_argument("--out", default=DEFAULT_OUT)
    ap.add_argument("--report", action="store_true", help="print every case's oracle message to stderr")
    a = ap.parse_args()
    py = find_oracle_python(a.oracle_python)
    cases = build_ids()
    res = run_oracle(py, [(cid, x) for cid, x, _, _ in cases])
    ticked = run_oracle(py, [(cid, x) for cid, x, _, t in cases if t], tick=True)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w", encoding="utf-8") as f:
        for cid, x, note, _t in cases:
            r = res[cid]
            if r["loads"] is None:
                sys.exit("oracle gave no verdict for %s: %s" % (cid, r["error"]))
            if cid in ticked:
                tk = ticked[cid]
                err = " ".join((tk.get("tick_error") or "").split())  # keep the note on one line
                note += " [tick: %s%s]" % (tk.get("tick"), (": " + err) if err else "")
            rec = {"id": cid, "xml": x, "loads": r["loads"], "family": r["family"],
                   "xml_valid": xml_valid(x), "note": note}
            f.write(json.dumps(rec, ensure_ascii=False) + "\n")
            if a.report:
                print("%-18s loads=%-5s valid=%-5s fam=%-16s %s | %s" % (
                    cid, r["loads"], rec["xml_valid"], r["family"], note,
                    (r["error"] or "") + (" [W]" if r.get("warnings") else "")), file=sys.stderr)
    n = len(cases)
    nl = sum(1 for cid, *_ in cases if res[cid]["loads"])
    print("wrote %d cases (%d load, %d fail) to %s" % (n, nl, n - nl, a.out))


if __name__ == "__main__":
    main()
