"""Fuzzing the BVH and joints readers at length: the hardening fuzz tests
(``tests/hardening/test_fuzz.py``) under their large Hypothesis profile, thousands of examples
a test instead of CI's few hundred. ``python benches/bench_fuzz.py`` or
``benches/run.py fuzz``; ``CHARANIM_FUZZ_PROFILE`` picks another profile (``ci``, ``large``).

It reports, per test, the examples run and their rate; a failure (an error that is not
charanim's, or a result the reader should have refused) fails the run with Hypothesis's
minimal example. The rate is the baseline for the readers' cost on garbage: writing each
example to a file is part of it, as it is for a user.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
TESTS = HERE.parent / "tests"


def main() -> None:
    os.environ["CHARANIM_FUZZ"] = os.environ.get("CHARANIM_FUZZ_PROFILE", "large")
    warnings.simplefilter("error")  # as pytest runs them (filterwarnings = error)
    sys.path[:0] = [str(TESTS / "hardening"), str(TESTS / "character"), str(TESTS)]
    import test_fuzz
    from hypothesis import settings

    n = settings.get_profile(f"charanim-fuzz-{os.environ['CHARANIM_FUZZ']}").max_examples
    tests = sorted(name for name in dir(test_fuzz) if name.startswith("test_"))
    print(f"profile {os.environ['CHARANIM_FUZZ']}: up to {n} examples a test")
    print(f"{'test':<44} {'seconds':>8} {'examples/s':>11}")
    failed = 0
    for name in tests:
        t = time.perf_counter()
        try:
            getattr(test_fuzz, name)()
        except Exception as exc:  # a finding: report it and go on with the other tests
            failed += 1
            print(f"{name:<44} FAILED: {type(exc).__name__}: {exc}")
            continue
        seconds = time.perf_counter() - t
        print(f"{name:<44} {seconds:>8.1f} {n / seconds:>11.0f}")
    if failed:
        raise SystemExit(f"{failed} fuzz test(s) failed")


if __name__ == "__main__":
    main()
