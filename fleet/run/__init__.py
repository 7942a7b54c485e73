"""The supervisor side of a run: the supervisor, its child processes, the fleet router, the
config service, the recorder and the progress display. Never imported by a robot or the tracker."""
