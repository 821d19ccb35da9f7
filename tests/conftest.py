import os

from jaxscale._util.env import set_default_xla_flags  # noqa: E402

# The tests compile many large programs and run each of them briefly. With LLVM's
# optimisation level at 0 (XLA's HLO passes, fusion included, are unchanged) the RP scaler
# compiled 35 % faster and ran 55 % slower (55 -> 36 s; 2000 steps 1.8 -> 2.8 s), which
# shortens the suite. Benchmarks, examples and the command line keep the defaults. A user's
# XLA_FLAGS replaces this (e.g. XLA_FLAGS=--xla_cpu_use_fusion_emitters=false tests the
# shipped setting).
set_default_xla_flags("--xla_backend_optimization_level=0")
# The command line turns on JAX's persistent compilation cache; the tests call it in this
# process and must not write to the user's cache (tests/util/test_env.py tests the choice).
os.environ.setdefault("JAXSCALE_CACHE_DIR", "off")

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run slow tests")


def pytest_collection_modifyitems(config, items):
    gpu = any(d.platform == "gpu" for d in jax.devices())
    for item in items:
        if "slow" in item.keywords and not config.getoption("--runslow"):
            item.add_marker(pytest.mark.skip(reason="slow: pass --runslow"))
        if "gpu" in item.keywords and not gpu:
            item.add_marker(pytest.mark.skip(reason="needs a GPU"))
