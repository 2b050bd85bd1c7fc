"""The gait search through the package, on this machine: a tiny one (short
walks, one push probe), its results file, its resume and its bookkeeping."""
import json
import os
import subprocess

import pytest

import quadcore
from quadcore import results as results_file

# Short trials: a 2 s walk measured over its last second, one bisection step
# of the push margin per phase.
EVALUATION = quadcore.evaluation_settings(
    "quick", stand_s=0.5, walk_s=2.0, measured_s=1.0, push_at=0.5, margin_probes=1, probe_s=0.5
)
SEARCH = dict(budget=6, population=3, seed=7, cycle=(0.5, 1.0), duty=(0.4, 0.7), evaluation=EVALUATION)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("search") / "trot.jsonl"
    s = quadcore.search("trot", 0.5, out=out, threads=2, **SEARCH)
    return s, out


def lines_of(path):
    with open(path) as f:
        return f.read().splitlines()


def test_a_tiny_search_gives_every_variant_one_result(local):
    s, out = local
    assert s.finished and s.done == 6
    ids = sorted(r["id"] for r in s.results())
    assert ids == list(range(6))
    ranking = s.ranking()
    objectives = [r["objective"] for r in ranking]
    assert objectives == sorted(objectives)
    # The starting gait is variant 0, in the first generation.
    start = next(r for r in s.results() if r["id"] == 0)
    assert start["gait"]["cycle_s"] == 0.8 and start["generation"] == 0
    # The trot at 0.5 m/s walks: its objective is its cost of transport.
    assert start["walks"] and start["objective"] == start["cost_of_transport"] < 2.0
    for r in s.results():
        assert 0.5 <= r["gait"]["cycle_s"] <= 1.0
        assert r["objective"] >= 0.0
    front = s.pareto_front()
    assert front and all(r["walks"] for r in front)


def test_the_results_file_has_a_header_and_a_line_per_variant(local):
    s, out = local
    lines = lines_of(out)
    header = json.loads(lines[0])
    assert header["format"] == "quadcore-search" and header["version"] == 1
    assert header["robot"] == "default" and header["settings"]["budget"] == 6
    assert header["space"]["cycle"] == [0.5, 1.0] and header["space"]["phase"] is None
    body = [json.loads(line) for line in lines[1:]]
    assert sorted(r["id"] for r in body) == list(range(6))
    assert sorted(body, key=lambda r: r["id"]) == sorted(s.results(), key=lambda r: r["id"])
    # Each line's gait is a gait file that loads.
    for r in body:
        assert quadcore.gait(r["gait"]) == r["gait"]


def test_a_search_resumes_its_file_without_simulating_again(local, tmp_path):
    s, out = local
    lines = lines_of(out)
    # Three results kept, the fourth cut short by a "crash".
    partial = tmp_path / "partial.jsonl"
    partial.write_text("\n".join(lines[:4]) + "\n" + lines[4][: len(lines[4]) // 2])
    simulated = []
    resumed = quadcore.search("trot", 0.5, out=partial, threads=2, on_result=simulated.append, **SEARCH)
    kept = {json.loads(line)["id"] for line in lines[1:4]}
    assert sorted(r["id"] for r in simulated) == sorted(set(range(6)) - kept)
    assert resumed.ranking() == s.ranking()
    again = lines_of(partial)
    assert again[0] == lines[0] and sorted(again[1:]) == sorted(lines[1:])
    # A finished file resumes to nothing to do.
    simulated.clear()
    quadcore.search("trot", 0.5, out=partial, threads=1, on_result=simulated.append, **SEARCH)
    assert simulated == [] and lines_of(partial) == again


def test_another_search_refuses_the_file(local):
    s, out = local
    with pytest.raises(ValueError, match="another search"):
        quadcore.search("trot", 0.5, out=out, **dict(SEARCH, seed=8))
    # A larger budget goes on with the same search.
    more = quadcore.Search("trot", 0.5, **dict(SEARCH, budget=7))
    f = results_file.ResultsFile(out, more, quadcore.Robot.default())
    assert results_file.same_search(f.header, json.loads(lines_of(out)[0]))


def test_the_pieces_a_driver_uses(local):
    s, _ = local
    fresh = quadcore.Search("trot", 0.5, **SEARCH)
    batch = fresh.next_batch()
    assert [v.id for v in batch] == [0, 1, 2] and all(v.generation == 0 for v in batch)
    # Asking again hands out the same variants.
    assert [v.z for v in fresh.next_batch()] == [v.z for v in batch]
    import pickle

    copy = pickle.loads(pickle.dumps(batch[1]))
    assert (copy.id, copy.generation, copy.z, copy.gait) == (batch[1].id, batch[1].generation, batch[1].z, batch[1].gait)
    line = quadcore.evaluate_variant(copy, fresh.settings, line=True)
    # A worker's evaluation is the single-machine run's, number for number.
    known = {r["id"]: r for r in s.results()}
    assert json.loads(line) == known[1]
    assert fresh.evaluate(batch[1]) == known[1]
    assert fresh.report(line) is True
    assert fresh.report(line) is False  # a retried task's second result
    assert [v.id for v in fresh.next_batch()] == [0, 2]
    with pytest.raises(ValueError, match="not in the generation under way"):
        fresh.report(dict(known[1], id=5))
    with pytest.raises(ValueError, match="not for the variant"):
        fresh.report(dict(known[0], generation=1))
    with pytest.raises(ValueError, match="not a variant's result"):
        fresh.report("{}")


def test_a_search_over_speeds_scores_each_variant_at_each():
    s = quadcore.Search("trot", 0.5, speeds=[0.3, 0.5], **SEARCH)
    assert s.settings["speeds"] == [0.3, 0.5]
    r = s.evaluate(s.next_batch()[0])
    assert [c["command"] for c in r["per_command"]] == [[0.3, 0.0, 0.0], [0.5, 0.0, 0.0]]
    # Walking at both, its cost of transport is their mean.
    assert r["walks"] and all(c["walks"] for c in r["per_command"])
    cots = [c["cost_of_transport"] for c in r["per_command"]]
    assert r["cost_of_transport"] == pytest.approx(sum(cots) / 2)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(budget=0), "budget"),
        (dict(population=1), "at least 2"),
        (dict(cycle=(0.8, 0.4)), "cycle bounds"),
        (dict(duty=(0.01, 0.5)), "duty bounds"),
        (dict(phase=float("nan")), "phase"),
        (dict(evaluation={"walk_s": -1.0}), "invalid evaluation settings"),
        (dict(evaluation={"walks": 1.0}), "no evaluation setting 'walks'"),
        (dict(evaluation="slow"), "default"),
        (dict(speeds=[0.5, 2.0]), r"speeds: vx must be in \[-1.5, 1.5\]"),
    ],
)
def test_bad_searches_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        quadcore.Search("trot", 0.5, **kwargs)


QUADCTL = os.environ.get("QUADCTL", "")


@pytest.mark.skipif(not os.access(QUADCTL, os.X_OK), reason="no quadctl built (QUADCTL, as make test-python passes)")
def test_quadctl_and_the_package_resume_each_others_files(tmp_path):
    out = tmp_path / "shared.jsonl"
    # The package's SEARCH as quadctl's flags say it (--quick, --walk 2:
    # the last second measured, the push at 0.5 s, a 1 s stand).
    flags = ["--gait", "trot", "--vx", "0.5", "--population", "3", "--seed", "7", "--cycle", "0.5,1.0",
             "--duty", "0.4,0.7", "--quick", "--walk", "2", "--threads", "2", "--out", str(out)]
    subprocess.run([QUADCTL, "search", "--budget", "3"] + flags, check=True, capture_output=True)
    evaluation = quadcore.evaluation_settings("quick", walk_s=2.0, measured_s=1.0, push_at=0.5)
    simulated = []
    s = quadcore.search("trot", 0.5, budget=4, population=3, seed=7, cycle=(0.5, 1.0), duty=(0.4, 0.7),
                        evaluation=evaluation, out=out, threads=2, on_result=lambda r: simulated.append(r["id"]))
    assert simulated == [3] and s.done == 4
    done = subprocess.run([QUADCTL, "search", "--budget", "5"] + flags, check=True, capture_output=True, text=True)
    assert "4 variants done" in done.stderr
    ids = [json.loads(line)["id"] for line in lines_of(out)[1:]]
    assert sorted(ids) == [0, 1, 2, 3, 4]
