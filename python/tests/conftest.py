import os

import pytest

import mazerl


def gpu_backends():
    """["cpu"], plus "gpu" when an adapter is there; MAZERL_REQUIRE_GPU=1 makes a missing one a failure."""
    try:
        mazerl.VectorEnv(None, num_envs=1, backend="gpu")
    except RuntimeError as e:
        if os.environ.get("MAZERL_REQUIRE_GPU") == "1":
            raise AssertionError(f"MAZERL_REQUIRE_GPU=1 but no GPU adapter: {e}") from e
        print(f"GPU tests skipped: {e}")
        return ["cpu"]
    return ["cpu", "gpu"]


BACKENDS = gpu_backends()


@pytest.fixture(params=BACKENDS)
def backend(request):
    return request.param
