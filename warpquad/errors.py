"""Error types of warpquad: one line that names the file, key and problem."""


class WarpquadError(Exception):
    """Base class of warpquad's user-facing errors (the CLI prints them and exits 2)."""


class SceneError(WarpquadError, ValueError):
    """A scene, gait or parameter file is malformed.

    The message is one line: ``<file>: <key>: <problem>``.
    """

    def __init__(self, file, key, problem):
        self.file = str(file)
        self.key = key
        self.problem = problem
        super().__init__(f"{self.file}: {key}: {problem}")


class ShapeError(WarpquadError, ValueError):
    """An array handed to the API has the wrong shape or dtype."""
