"""The SDP solver rule of docs/certificates.md §3: Clarabel's answer is final (an optimal solution, or one at
reduced accuracy, is a proposal that the solver-free check accepts or rejects; any other status, its own
error status included, is "not certified at this rate"); SCS runs only where Clarabel cannot run (missing,
or refusing the problem)."""

from __future__ import annotations

import cvxpy as cp
import pytest

from manipctl.design.lmi import _solve


class FakeProblem:
    """Answers ``solve(solver=NAME)`` from a table: a status string or an exception to raise."""

    def __init__(self, answers):
        self.answers, self.asked, self.status = answers, [], None

    def solve(self, solver, verbose, **opts):
        self.asked.append(solver)
        a = self.answers[solver]
        if isinstance(a, Exception):
            raise a
        self.status = a


FAILED = cp.error.SolverError("Solver 'CLARABEL' failed. Try another solver, or solve with verbose=True for more "
                              "information.")


@pytest.mark.parametrize("clarabel, want", [
    ("optimal", ("CLARABEL", "optimal")),
    ("optimal_inaccurate", ("CLARABEL", "optimal_inaccurate")),  # a proposal: the solver-free check decides
    ("infeasible", (None, "CLARABEL: infeasible")),
    (FAILED, (None, "CLARABEL: solver error (it ran and did not converge)")),
])
def test_clarabels_answer_is_final(clarabel, want):
    prob = FakeProblem({"CLARABEL": clarabel, "SCS": "optimal"})
    assert _solve(prob, ("CLARABEL", "SCS")) == want
    assert prob.asked == ["CLARABEL"]  # SCS is not a second opinion


@pytest.mark.parametrize("cannot_run", [cp.error.SolverError("The solver CLARABEL is not installed."),
                                        ValueError("problem not supported")])
def test_scs_runs_where_clarabel_cannot(cannot_run):
    prob = FakeProblem({"CLARABEL": cannot_run, "SCS": "optimal"})
    assert _solve(prob, ("CLARABEL", "SCS")) == ("SCS", "optimal")
    assert prob.asked == ["CLARABEL", "SCS"]
    prob = FakeProblem({"CLARABEL": cannot_run, "SCS": FAILED})  # neither: the last reason is kept
    name, why = _solve(prob, ("CLARABEL",))
    assert name is None and str(cannot_run) in why

