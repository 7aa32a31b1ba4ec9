"""
The hypothesis settings of the fuzz tests (issue 9; docs/errors.md, "Fuzzing").

Derandomized (a fixed seed: every run tries the same examples, so CI is reproducible), no
example database in the tree, no deadline (a loaded machine is slow, not wrong). Each test
sets its own budget; ``SEA_FUZZ_EXAMPLES=N`` replaces every budget with N for a longer run.
"""
import os

from hypothesis import HealthCheck, settings

__all__ = ['fuzz_settings']


def fuzz_settings(examples):
    """
    Return the settings of a fuzz test with ``examples`` examples (or ``SEA_FUZZ_EXAMPLES``).

    Parameters
    ----------
    examples : int
        The CI budget of this test, chosen so every fuzz file runs in a few seconds.

    """
    value = os.environ.get('SEA_FUZZ_EXAMPLES', '').strip()
    return settings(max_examples=int(value) if value else examples, derandomize=True,
                    database=None, deadline=None, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])
