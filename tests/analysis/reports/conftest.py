"""One set of reports written from the fake analysis result, shared by the report tests."""

import pytest

from rigval.analysis.reports import write_reports

from .fake_result import make_result


@pytest.fixture(scope="session")
def fake_result():
    return make_result(duration_s=300.0)


@pytest.fixture(scope="session")
def written(fake_result, tmp_path_factory):
    """(result, outcome, out_dir) after write_reports with the default criteria + JUnit."""
    out = tmp_path_factory.mktemp("reports")
    outcome = write_reports(fake_result, out, junit_path=out / "junit.xml")
    return fake_result, outcome, out
