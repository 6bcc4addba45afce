"""The shaker segments' Dask task refuses to run on a worker with other code than the client's."""

from __future__ import annotations

import pytest

from comparison import shaker
from reducer import asd
from reducer.design import DEFAULT_DESIGN, load_design
from reducer.errors import SolverError
from studies.shaker import code_versions, run_segment_task


@pytest.mark.parametrize("which", ["solver", "comparison.shaker"])
def test_a_worker_with_other_code_refuses_before_it_runs(which):
    design = load_design(DEFAULT_DESIGN)
    seg = shaker.segments("lumped", asd.Drive(asd.workmanship()), 0.01)[0]
    expected = {**code_versions("lumped", design), which: "0" * 64}
    with pytest.raises(SolverError, match="other"):
        run_segment_task(design, design.case("paper"), seg, expected)
