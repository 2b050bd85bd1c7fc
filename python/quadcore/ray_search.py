"""The gait search over a Ray cluster: the same optimizer (the Rust
``Search``: ``next_batch`` hands out a generation's variants, ``report`` takes
each result back) drives remote Ray tasks that each evaluate one variant
(``evaluate_variant``), and writes the same JSON-lines results file as
``quadcore.search`` and ``quadctl search`` (one line per variant, resumable).

Every evaluation is deterministic, so the ranking equals a single machine's
run with the same seed. A task whose worker or node dies is retried by Ray
(``max_retries``) and, past that, resubmitted by the driver; a result that
arrives twice is taken once (``Search.report`` says whether it was new), so
every variant has exactly one line.

    import ray
    from quadcore import ray_search

    ray.init(address="auto")   # or "HEAD:6379"; without an address, a local Ray
    s = ray_search.search("trot", 0.5, budget=64, out="trot.jsonl")
    print(s.ranking()[0])
"""

import json

import ray
from ray.exceptions import RayError, RayTaskError

from ._quadcore import Robot, Search, evaluate_variant
from .results import ResultsFile


@ray.remote
def _evaluate(robot, variant, settings):
    # The JSON line, not the dict: the results file gets the core's own
    # serialization, the same bytes a single-machine run writes.
    return evaluate_variant(variant, settings, robot, line=True)


class VariantFailed(RuntimeError):
    """A variant's task kept failing for reasons outside the evaluation."""


def search(
    gait,
    vx=0.0,
    vy=0.0,
    wz=0.0,
    *,
    speeds=None,
    robot=None,
    budget=64,
    population=8,
    seed=1,
    cycle=None,
    duty=None,
    phase=None,
    evaluation=None,
    out=None,
    robot_name=None,
    address=None,
    max_retries=3,
    resubmits=3,
    on_result=None,
):
    """Runs a gait search (the arguments of ``quadcore.search``) with each
    variant evaluated by a Ray task (one CPU each), and returns the finished
    ``Search``. Connects with ``ray.init(address=address)`` unless Ray is
    initialized already (None starts a local Ray). ``out``: the results file,
    resumed when it holds the same search. ``max_retries``: Ray's retries of
    a task whose worker died; ``resubmits``: the driver's own tries after
    that (a node lost with the task's object). An exception raised by the
    evaluation itself is not retried (it would raise again)."""
    if not ray.is_initialized():
        ray.init(address=address)
    robot = robot if robot is not None else Robot.default()
    s = Search(
        gait,
        vx,
        vy,
        wz,
        speeds=speeds,
        budget=budget,
        population=population,
        seed=seed,
        cycle=cycle,
        duty=duty,
        phase=phase,
        evaluation=evaluation,
    )
    settings = s.settings
    results = ResultsFile(out, s, robot, robot_name) if out is not None else None
    if results is not None:
        results.open()
    robot_ref = ray.put(robot)
    task = _evaluate.options(max_retries=max_retries)

    def submit(variant):
        return task.remote(robot_ref, variant, settings)

    try:
        while True:
            batch = s.next_batch()
            if not batch:
                break
            pending = {submit(v): v for v in batch}
            tries = {v.id: 0 for v in batch}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    variant = pending.pop(ref)
                    try:
                        line = ray.get(ref)
                    except RayTaskError:
                        raise
                    except RayError as e:
                        tries[variant.id] += 1
                        if tries[variant.id] > resubmits:
                            raise VariantFailed(f"variant {variant.id}: {e}") from e
                        pending[submit(variant)] = variant
                        continue
                    if s.report(line):
                        if results is not None:
                            results.append(line)
                        if on_result is not None:
                            on_result(json.loads(line))
    finally:
        if results is not None:
            results.close()
    return s
