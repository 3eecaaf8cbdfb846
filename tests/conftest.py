"""Shared pytest configuration: one hypothesis profile for the whole suite.

``HYPOTHESIS_PROFILE=thorough pytest`` runs many more examples locally; the default
``urctl`` profile keeps the suite inside its time budget on the 2-core CI machine; the
``mutation`` profile is the deterministic one ``make mutate`` uses.
"""

import os
import signal

from hypothesis import HealthCheck, settings

# Ctrl-C tests send SIGINT to the command (in a subprocess or in this process). A shell runs
# a background job (`make test &`, nohup) with SIGINT ignored, and an ignored signal stays
# ignored across exec, so Python in the subprocesses would never raise KeyboardInterrupt.
# Python's own handler here is reset to the default by exec, which Python then replaces with
# its KeyboardInterrupt handler in each subprocess, as in a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# deadline=None: the first call of a numba kernel compiles it or loads it from the disk
# cache, and on a busy shared machine per-example timings mean nothing.
# derandomize=True: the same examples on every run, so CI's verdict never depends on the
# draw (HYPOTHESIS_PROFILE=thorough explores with random examples).
settings.register_profile(
    "urctl",
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
    database=None,
)
settings.register_profile(
    "thorough", parent=settings.get_profile("urctl"), max_examples=2000, derandomize=False
)
# Mutation runs (tests/mutation/run.py): the same examples every run and no example
# database, so a mutant's outcome does not depend on what earlier mutants taught hypothesis.
settings.register_profile(
    "mutation", parent=settings.get_profile("urctl"), derandomize=True, database=None
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "urctl"))
