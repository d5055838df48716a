"""Fixtures shared by the pipeline's tests."""

import pytest


@pytest.fixture(scope="session")
def study_from_nothing(tmp_path_factory):
    """The whole simulated study at 2 trials from an empty results folder, run once per session
    (in this process, cross-check included): (its exit status, the folder, its arguments). The
    study's own test reads and resumes it; the cluster test compares its rows with a Dask run."""
    from cli.study import main

    out = tmp_path_factory.mktemp("study") / "r"
    args = ["--trials", "2", "--out", str(out), "--figures", str(out / "figures"),
            "--report", str(out / "STUDY.md"), "--no-progress"]
    return main(args), out, args
