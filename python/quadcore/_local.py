"""A whole gait search on this machine's threads (``quadcore.search``)."""

from ._quadcore import Robot, Search
from .results import ResultsFile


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
    threads=None,
    robot_name=None,
    on_result=None,
):
    """Runs a gait search (see ``Search``) on this machine, ``threads``
    variants at a time (the CPUs when None), and returns the finished
    ``Search`` (its ``ranking()``, ``pareto_front()``, ``results()``).

    ``speeds``: forward speeds to score every variant at (with ``vy``,
    ``wz``) instead of ``vx``. ``out``: a JSON-lines results file, one line per variant as each
    finishes (the format of ``quadctl search --out``); a file that holds the
    same search is resumed, its variants not simulated again. ``robot_name``
    names the robot in the file's header (``default`` or the URDF's name
    when None). ``on_result(result_dict)`` is called with each new result.
    Ctrl-C stops taking new variants; what finished is kept in ``out``.
    """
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
    results = ResultsFile(out, s, robot, robot_name) if out is not None else None

    def reported(line):
        if results is not None:
            results.append(line)
        if on_result is not None:
            import json

            on_result(json.loads(line))

    if results is not None:
        results.open()
    try:
        s.run(robot, threads, reported)
    finally:
        if results is not None:
            results.close()
    return s
