"""Shared by the report tests: one set of reports written from the fake analysis result, and
one local Dask cluster for the batch tests that do not test the cluster's own start."""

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


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of the batch's own local cluster (one one-thread worker), started once for
    every run_batch(scheduler=...) of the suite instead of once per batch."""
    from rigval.analysis.batch import local_cluster

    with local_cluster(1) as cluster:
        yield cluster.scheduler_address
