"""extract, the simulator, the metrics and the prompt builder, and hostile inputs."""
import mmbt
import pytest

from test_lint import GOOD, TREE


def test_extract_finds_tree_and_scene_analysis():
    text = (
        "scene_analysis:\n  target: cup\n  destination: table\n  expanded_instruction: put the cup on the table\n"
        "  scene_context: a kitchen\n  expected_sequence: go, grasp, place\nPlan:\n```xml\n" + GOOD + "\n```\n"
    )
    got = mmbt.extract(text)
    assert got["xml"] == GOOD
    assert text[got["start"]:got["end"]] == GOOD
    assert got["scene_analysis"]["destination"] == "table"
    assert mmbt.extract("é " + GOOD)["start"] == 2  # str indices, not UTF-8 bytes
    assert mmbt.extract(GOOD)["scene_analysis"] is None
    with pytest.raises(mmbt.ExtractError) as e:
        mmbt.extract("no tree here")
    assert e.value.code is None


def test_suite_runs_a_planned_tree_and_reports_failures():
    suite = mmbt.Suite.behavior1k()
    assert len(suite) == 15 == len(suite.tasks())
    task = suite.task("00")
    assert task.id == "00_turning_on_radio" and task.activity == "turning_on_radio" and task.goal_conditions >= 1
    assert task.prompt("cot") and task.prompt("zs") and task.prompt("cot") != task.prompt("zs")
    with pytest.raises(mmbt.MmbtError, match="condition must be"):
        task.prompt("few-shot")
    empty = task.run(TREE.format('<Sequence><Action ID="NAVIGATE_TO" obj="radio"/></Sequence>'), trace=True)
    assert empty["task"] == task.id and not empty["success"] and empty["unsatisfied"]
    assert empty["trace"] and empty["trace"][0]["action"] == "NAVIGATE_TO"
    unloadable = task.run("<root/>", rules="strict", mode="btcpp")
    assert unloadable["load_error"] and not unloadable["success"] and unloadable["ticks"] == 0
    with pytest.raises(mmbt.UnknownTaskError, match="closest"):
        suite.task("no_such_task")
    with pytest.raises(mmbt.MmbtError, match="rules must be"):
        task.run(GOOD, rules="lenient")


def test_offline_metrics_by_hand():
    ref = TREE.format('<Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/></Sequence>')
    half = TREE.format('<Sequence><Action ID="NAVIGATE_TO" obj="cup"/></Sequence>')
    got = mmbt.offline_metrics([ref, ref, ref], [ref, half, None], times=[1.0, 3.0, None])
    assert [s["jaccard"] for s in got["scores"]] == [1.0, 0.5, 0.0]
    assert got["all"]["btcpp_valid"] == {"count": 2, "total": 3}
    assert got["all"]["jaccard_valid"]["mean"] == 0.75
    assert got["all"]["jaccard_all"]["mean"] == pytest.approx(0.5)
    assert got["all"]["time"]["mean"] == 2.0
    with pytest.raises(mmbt.MmbtError, match="entries"):
        mmbt.offline_metrics([ref], [])


def test_sim_metrics_by_hand():
    got = mmbt.sim_metrics([("a", 1, False, True), ("a", 3, True, True), ("b", 1, True, False)], k=3)
    assert got["sr"] == {"count": 1, "total": 2}
    assert got["pass_any"] == {"count": 2, "total": 2}
    assert got["bt_valid"] == {"count": 2, "total": 3}
    assert mmbt.pass_at_k(5, 2, 2) == pytest.approx(0.7)
    assert mmbt.pass_at_k(1, 1, 2) is None
    with pytest.raises(mmbt.MmbtError, match="given twice"):
        mmbt.sim_metrics([("a", 1, True, True), ("a", 1, True, True)])


def test_prompt_builder():
    prompt = mmbt.episode_prompt("put the cup away", ["NAVIGATE_TO", "RELEASE"], ["IS_VISIBLE"])
    assert prompt == (
        "Instruction: put the cup away\nAllowed Actions: [NAVIGATE_TO(obj), RELEASE()]\n"
        "Allowed Conditions: [IS_VISIBLE]\n"
    )
    user = mmbt.student_user_text(prompt)
    assert user.startswith(mmbt.STUDENT_SYSTEM_PROMPT + "\n\n") and not user.endswith("\n")
    assert len(mmbt.STUDENT_SYSTEM_PROMPT) == 1129


HOSTILE = [
    "<Sequence>" * 100_000,
    "<root>" + "<a " + "x='1' " * 50_000 + "/>" + "</root>",
    "\x00<root>\x00</root>",
    "<!DOCTYPE r [<!ENTITY a '" + "x" * 1000 + "'><!ENTITY b '&a;&a;&a;&a;&a;&a;&a;&a;'>]><root>&b;</root>",
    "<root>" * 3 + "\ud800",
    "<" * 1_000_000,
]


@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_hostile_inputs_give_results_or_mmbt_errors_never_panics(text):
    """Every entry point returns or raises an ordinary exception: no pyo3 PanicException (a
    BaseException) and no crash, whatever the text."""
    suite_task = mmbt.Suite.behavior1k().task("00")
    for call in (
        lambda: mmbt.lint(text),
        lambda: mmbt.lint(text, extract="always"),
        lambda: mmbt.extract(text),
        lambda: suite_task.run(text, mode="btcpp"),
        lambda: mmbt.offline_metrics([text], [text]),
        lambda: mmbt.episode_prompt(text, [text], [text]),
    ):
        try:
            call()
        except (mmbt.MmbtError, UnicodeEncodeError):
            pass
