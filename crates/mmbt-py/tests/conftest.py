"""Shared fixtures: the teacher corpus (data/reference, or $MMBT_REFERENCE_DATA) and the
bt-lint binary (BT_LINT, else on PATH) that the Python verdicts are compared with."""
import json
import os
import shutil
import subprocess

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
WORKSPACE = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
REFERENCE = os.environ.get("MMBT_REFERENCE_DATA") or os.path.join(WORKSPACE, "data", "reference")
TEACHER = os.path.join(REFERENCE, "teacher_corpus.jsonl")


@pytest.fixture(scope="session")
def teacher_records():
    if not os.path.exists(TEACHER):
        pytest.skip(f"SKIPPED: {TEACHER} is absent")
    with open(TEACHER, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


@pytest.fixture(scope="session")
def bt_lint():
    """Runs `bt-lint --json` over JSON Lines records and returns its reports by id."""
    binary = os.environ.get("BT_LINT") or shutil.which("bt-lint")
    if not binary or not os.path.exists(binary):
        pytest.skip("SKIPPED: no bt-lint binary (set BT_LINT or put bt-lint on PATH)")

    def run(records, *flags):
        lines = "".join(json.dumps(r) + "\n" for r in records)
        done = subprocess.run([binary, "--json", "--jsonl", *flags], input=lines.encode(), capture_output=True)
        assert done.returncode in (0, 1), done.stderr.decode()
        return {r["id"]: r for r in map(json.loads, done.stdout.decode().splitlines())}

    return run
