"""docs/python.md's worked example runs as written: it builds a USD groom
with usd-core, renders it, renormalizes it in numpy (checking itself
against pelt's compose) and plots the result."""

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_the_worked_example_runs(tmp_path, monkeypatch):
    if not os.environ.get("PELT_REQUIRE_USD"):
        pytest.importorskip("pxr")
        pytest.importorskip("matplotlib")
    text = (ROOT / "docs" / "python.md").read_text()
    section = text[text.index("## A worked example"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    env = {"__name__": "__worked_example__"}
    exec(compile(code, "docs/python.md", "exec"), env)
    assert (tmp_path / "groom.usdc").stat().st_size > 100_000
    assert (tmp_path / "groom.exr").stat().st_size > 10_000
    assert (tmp_path / "renormalized.png").stat().st_size > 10_000
    # The render saw the groom: hair in about a third of the frame, many
    # hairs a pixel, and renormalization brightened it.
    layers = env["layers"]
    covered = (layers.n > 0).mean()
    assert 0.2 < covered < 0.8, covered
    assert layers.n.max() >= 20
    assert (env["renormalize"](layers, 15)[..., 3] >= layers.beauty[..., 3] - 1e-6).all()
