"""Issue 13 item 8: a `[runtime] key` never reaches an output file or a log line."""

from __future__ import annotations

import json
from pathlib import Path

from platoonlab.config import load_config
from platoonlab.redact import REDACTED, redact, redact_text, remember

SECRET = "lab-platoon-secret-0123456789"


def test_simulate_summary_holds_no_key(tmp_path: Path, paper_text: str) -> None:
    import platoonlab

    path = tmp_path / "p.toml"
    path.write_text(paper_text + f'\n[runtime]\nkey = "{SECRET}"\n', encoding="utf-8")
    config = load_config(path)
    summary = json.dumps(platoonlab.simulate(config).summary())
    assert SECRET not in summary
    assert json.loads(summary)["config"]["runtime"]["key"] == REDACTED


def test_redact_replaces_or_drops_secret_fields_at_any_depth() -> None:
    doc = {"runtime": {"key": SECRET, "key_env": "PLATOONLAB_KEY"}, "runs": [{"token": "t" * 9}]}
    assert redact(doc) == {
        "runtime": {"key": REDACTED, "key_env": "PLATOONLAB_KEY"},
        "runs": [{"token": REDACTED}],
    }
    assert redact(doc, drop=True) == {"runtime": {"key_env": "PLATOONLAB_KEY"}, "runs": [{}]}
    assert doc["runtime"]["key"] == SECRET  # a copy


def test_redact_text_removes_remembered_secrets_and_assignments() -> None:
    remember(SECRET)
    assert SECRET not in redact_text(f"runtime.key: bad value {SECRET!r}")
    assert redact_text('key = "abc"') == f'key = "{REDACTED}"'
