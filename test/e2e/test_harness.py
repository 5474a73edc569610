#!/usr/bin/python3
"""The e2e harness's rule for host stalls (bench_e2e.with_stall_retries), with made-up runs:
only a run that failed while a program's loop stalled is run again, at most ATTEMPTS in all."""
import contextlib
import io
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_e2e  # noqa: E402


def runs(*results):
    """attempt() that returns the given (passed, controller late ms, virtual bench late ms[, the
    controller's worst sample delay, physical ms]) in turn."""
    calls = []

    def attempt():
        ok, c_ms, v_ms, delay_ms = (results[len(calls)] + (0.0,))[:4]
        calls.append(ok)
        return ok, {"loop_max_late_ms": c_ms, "sample_max_delay_ms": delay_ms}, {"loop_max_late_ms": v_ms}

    return attempt, calls


class StallRetries(unittest.TestCase):
    def setUp(self):
        self.limit_ms = bench_e2e.STALL_LIMIT_S / bench_e2e.SCALE * 1e3  # the limit in wall ms
        self.out = io.StringIO()

    def retry(self, attempt, controller_counts=True):
        with contextlib.redirect_stdout(self.out):
            return bench_e2e.with_stall_retries("case", attempt, controller_counts)

    def test_a_passing_run_is_run_once(self):
        attempt, calls = runs((True, 500.0, 0.0))
        self.assertTrue(self.retry(attempt))
        self.assertEqual(len(calls), 1)

    def test_a_failure_without_a_stall_fails_at_once(self):
        attempt, calls = runs((False, 0.5 * self.limit_ms, 0.5 * self.limit_ms))
        self.assertFalse(self.retry(attempt))
        self.assertEqual(len(calls), 1)

    def test_a_failure_during_a_controller_stall_is_invalid_and_run_again(self):
        attempt, calls = runs((False, 100.0, 1.0), (True, 1.0, 1.0))
        self.assertTrue(self.retry(attempt))
        self.assertEqual(len(calls), 2)
        self.assertIn("attempt 1 invalid: pbn-controller woke 100.0 ms late", self.out.getvalue())

    def test_a_stall_of_the_virtual_bench_counts_too(self):
        attempt, calls = runs((False, 1.0, 2 * self.limit_ms), (True, 1.0, 1.0))
        self.assertTrue(self.retry(attempt))
        self.assertIn("pbn-virtual-bench", self.out.getvalue())

    def test_samples_held_up_on_their_way_to_the_controllers_loop_count_as_a_stall(self):
        limit_physical_ms = bench_e2e.STALL_LIMIT_S * 1e3
        attempt, calls = runs((False, 1.0, 1.0, 0.5 * limit_physical_ms))
        self.assertFalse(self.retry(attempt))  # a delay within the limit: the failure is real
        self.assertEqual(len(calls), 1)
        attempt, calls = runs((False, 1.0, 1.0, 3 * limit_physical_ms), (True, 1.0, 1.0))
        self.assertTrue(self.retry(attempt))
        self.assertEqual(len(calls), 2)
        self.assertIn("an interrogator sample reached pbn-controller's loop", self.out.getvalue())
        attempt, calls = runs((False, 150.0, 1.0, 3 * limit_physical_ms))
        self.assertFalse(self.retry(attempt, controller_counts=False))  # the frozen controller's samples wait too

    def test_a_case_that_freezes_the_controller_retries_only_on_a_virtual_bench_stall(self):
        attempt, calls = runs((False, 150.0, 1.0), (True, 150.0, 1.0))
        self.assertFalse(self.retry(attempt, controller_counts=False))
        self.assertEqual(len(calls), 1)  # the controller's stall is that case's test
        attempt, calls = runs((False, 150.0, 2 * self.limit_ms), (True, 150.0, 1.0))
        self.assertTrue(self.retry(attempt, controller_counts=False))
        self.assertEqual(len(calls), 2)

    def test_a_failure_that_repeats_fails_after_every_attempt_is_used(self):
        attempt, calls = runs(*[(False, 100.0, 1.0)] * bench_e2e.ATTEMPTS)
        self.assertFalse(self.retry(attempt))
        self.assertEqual(len(calls), bench_e2e.ATTEMPTS)

    def test_a_stalled_run_then_a_real_failure_fails(self):
        attempt, calls = runs((False, 100.0, 1.0), (False, 1.0, 1.0), (True, 1.0, 1.0))
        self.assertFalse(self.retry(attempt))
        self.assertEqual(len(calls), 2)


if __name__ == "__main__":
    unittest.main()
