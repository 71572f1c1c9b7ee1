"""Test policy: a skip is a missing system package, named with how to install it; in CI (``CI`` set,
as ``.ci/run`` runs) every skip fails the run instead, so a test that could not run is never
counted as passed: a test's own skip (``pytest_runtest_makereport``) and a module's skip at
collection (``pytest.importorskip`` or ``pytest.skip(allow_module_level=True)`` at import, which no
test report ever carries: ``pytest_make_collect_report``)."""

from __future__ import annotations

import os
from collections.abc import Generator
from typing import Any

import pytest


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[Any]) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if report.skipped and os.environ.get("CI") and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        report.longrepr = f"skipped in CI, where it must run: {report.longrepr}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if report.skipped and os.environ.get("CI"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"{collector.nodeid} skipped at collection in CI, where it must run: {reason}"
