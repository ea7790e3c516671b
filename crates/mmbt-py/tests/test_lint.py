"""mmbt.lint gives bt-lint's verdicts and diagnostics, on the teacher corpus and by hand."""
import mmbt
import pytest

TREE = '<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">{}</BehaviorTree></root>'
GOOD = TREE.format('<Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/></Sequence>')

HAND_WRITTEN = {
    "good": GOOD,
    "unknown-action": TREE.format('<Sequence><Action ID="GRAB" obj="cup"/></Sequence>'),
    "missing-param": TREE.format('<Sequence><Action ID="GRASP"/></Sequence>'),
    "not-closed": '<root><BehaviorTree ID="MainTree"><Sequence>',
    "not-xml": "hello",
    "empty": "",
    "no-main-tree": '<root BTCPP_format="4"><BehaviorTree ID="A"/><BehaviorTree ID="B"/></root>',
    "fallback": TREE.format(
        '<Fallback><Condition ID="IS_VISIBLE" obj="cup"/><Action ID="NAVIGATE_TO" obj="cup"/></Fallback>'
    ),
}


def test_hand_written_cases_match_bt_lint(bt_lint):
    records = [{"id": k, "xml": v} for k, v in HAND_WRITTEN.items()]
    expected = bt_lint(records)
    for k, xml in HAND_WRITTEN.items():
        assert mmbt.lint(xml, extract="never", id=k) == expected[k], k


def test_allowed_lists_match_bt_lint(bt_lint):
    xml = HAND_WRITTEN["fallback"]
    expected = bt_lint([{"id": "x", "xml": xml}], "--allowed", "GRASP", "--allowed-conditions", "IS_OPEN")["x"]
    got = mmbt.lint(xml, allowed=["GRASP"], conditions=["IS_OPEN"], extract="never", id="x")
    assert got == expected
    assert not got["conformant"]


def test_teacher_corpus_matches_bt_lint(teacher_records, bt_lint):
    records = [{"id": f"teacher-{i}", "xml": r["conformance_xml"]} for i, r in enumerate(teacher_records)]
    expected = bt_lint(records)
    linter = mmbt.Linter()
    mismatches = [r["id"] for r in records if linter.lint(r["xml"], extract="never", id=r["id"]) != expected[r["id"]]]
    assert not mismatches, mismatches[:10]
    assert len(expected) == len(records)


def test_verdicts_by_hand():
    assert mmbt.lint(GOOD)["btcpp_valid"] and mmbt.lint(GOOD)["conformant"]
    bad = mmbt.lint(HAND_WRITTEN["unknown-action"])
    assert bad["xml_valid"] and not bad["btcpp_valid"]
    assert all(d["code"][0] in "EWIX" for d in bad["diagnostics"]) and bad["diagnostics"]


def test_model_text_is_extracted_in_auto_mode():
    text = "scene_analysis:\n  target: cup\nPlan:\n```xml\n" + GOOD + "\n```\n"
    assert mmbt.lint(text)["btcpp_valid"]
    assert not mmbt.lint(text, extract="never")["xml_valid"]


def test_bytes_with_bad_utf8_are_a_diagnostic_not_an_exception():
    report = mmbt.lint(b"\xff" + GOOD.encode())
    assert "X002" in [d["code"] for d in report["diagnostics"]]


def test_bad_arguments_raise_mmbt_errors():
    with pytest.raises(mmbt.MmbtError, match="not a primitive"):
        mmbt.lint(GOOD, allowed=["FLY"])
    with pytest.raises(mmbt.MmbtError, match="extract must be"):
        mmbt.lint(GOOD, extract="sometimes")
    with pytest.raises(TypeError):
        mmbt.lint(42)
