"""A search's JSON-lines results file, as ``quadctl search --out`` writes it.

The first line is a header naming the search (format ``quadcore-search``,
version 1, the robot as named and its mass, the search space, the settings);
every other line is one variant's result, the core's serialization, appended
and flushed as each result comes. A file that holds the same search (its
budget may differ) is resumed: its results are fed back to the ``Search``
(``Search.resume``) and their variants are not simulated again. The single
machine path (``quadcore.search``) and the Ray driver (``quadcore.ray_search``)
write the same lines, so either resumes the other's file, and so does
``quadctl search``.
"""

import json
import os
import sys

FORMAT = "quadcore-search"
VERSION = 1


class ResultsFileError(ValueError):
    """The file is not a results file, or holds another search."""


def robot_name(robot):
    """How a results file names a robot by default: ``default`` (as
    ``quadctl`` names it), else the URDF's robot name."""
    return "default" if robot.is_default else robot.name


def read(path):
    """The header, the results (dicts) and the length in bytes of what is
    whole of a results file; None when it is missing or empty. A last line
    cut short by a crash is left out (that variant runs again); any other
    bad line raises."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        return None
    lines = data.split(b"\n")
    if not data.strip():
        return None
    try:
        header = json.loads(lines[0])
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ResultsFileError(f"'{path}' is not a search's results file (its first line: {e})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT or header.get("version") != VERSION:
        raise ResultsFileError(f"'{path}' is not a {FORMAT} version {VERSION} results file")
    results = []
    whole = len(lines[0]) + 1
    last = max(k for k, line in enumerate(lines) if line.strip())
    for k in range(1, len(lines)):
        line = lines[k]
        if line.strip():
            try:
                results.append(json.loads(line))
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                if k == last:
                    print(f"quadcore: the last line of '{path}' is cut short; that variant runs again", file=sys.stderr)
                    break
                raise ResultsFileError(f"'{path}' line {k + 1}: {e}") from None
        whole += len(line) + 1
    return header, results, min(whole, len(data))


def same_search(a, b):
    """Whether two headers name the same search (the budget may differ: the
    proposals do not depend on it)."""
    a = json.loads(json.dumps(a))
    b = json.loads(json.dumps(b))
    a["settings"]["budget"] = b["settings"]["budget"]
    return a == b


class ResultsFile:
    """Appends results to ``path`` for ``search`` (a ``quadcore.Search``) on
    ``robot``, resuming what the file already holds (``open``)."""

    def __init__(self, path, search, robot, name=None):
        self.path = os.fspath(path)
        self.search = search
        self.header = search.header(robot, name or robot_name(robot))
        self._file = None

    def open(self):
        """Reads the file, checks it holds this search, feeds its results to
        the search and opens it for appending (writing the header when new).
        Returns how many results it resumed."""
        found = read(self.path)
        resumed = 0
        if found is not None:
            theirs, results, whole = found
            if not same_search(theirs, self.header):
                raise ResultsFileError(
                    f"'{self.path}' holds another search (robot, gait, command, bounds, seed or settings differ): "
                    "give another file, or remove it to start over"
                )
            self.search.resume(results)
            # A line a crash cut short goes, so that the next one starts a line.
            with open(self.path, "rb+") as f:
                f.truncate(whole)
                if whole > 0:
                    f.seek(whole - 1)
                    if f.read(1) != b"\n":
                        f.write(b"\n")
            resumed = len(results)
        self._file = open(self.path, "a", encoding="utf-8")
        if found is None:
            self._write(json.dumps(self.header, separators=(",", ":")))
        return resumed

    def _write(self, line):
        # Whole and flushed each time: a crash loses at most the line being written.
        self._file.write(line + "\n")
        self._file.flush()

    def append(self, line):
        """Appends one result's JSON line."""
        self._write(line)

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
        return False
