"""Helpers shared by the browser tests (not fixtures): waiting for a kernel with a clear message."""

from __future__ import annotations

import time

import pytest

KERNEL_START_TIMEOUT = 90.0   # s: a notebook's kernel idle after opening (a few s here)


def wait_for_kernel(page, state_js, args, timeout=KERNEL_START_TIMEOUT):
    """Poll ``state_js(args)["kernel"]`` until "idle"; fail after ``timeout`` s saying what it was."""
    deadline = time.monotonic() + timeout
    status = None
    while time.monotonic() < deadline:
        status = page.evaluate(state_js, args)["kernel"]
        if status == "idle":
            return
        if status == "dead":
            break
        page.wait_for_timeout(250)
    pytest.fail(f"the kernel of {args.get('path')} did not become idle within {timeout:.0f} s "
                f"(last status: {status!r}); is the python3 kernelspec of this environment installed?",
                pytrace=False)
