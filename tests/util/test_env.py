"""Process set-up: where the command line keeps JAX's persistent compilation cache, and the
XLA options read from XLA_FLAGS."""

import os
import subprocess
import sys

from jaxscale._util.env import compilation_cache_dir, small_loop_threshold


def test_cache_dir_default_follows_xdg_and_home():
    assert compilation_cache_dir({"XDG_CACHE_HOME": "/c"}) == os.path.join("/c", "jaxscale", "xla")
    home = os.path.expanduser("~")
    assert compilation_cache_dir({}) == os.path.join(home, ".cache", "jaxscale", "xla")


def test_cache_dir_override_off_and_jax_own_variable():
    assert compilation_cache_dir({"JAXSCALE_CACHE_DIR": "/x/y"}) == "/x/y"
    for off in ("", "off", "OFF", "0", "none"):
        assert compilation_cache_dir({"JAXSCALE_CACHE_DIR": off}) is None
    # JAX's own variable wins over the default (JAX reads it), ours over JAX's
    assert compilation_cache_dir({"JAX_COMPILATION_CACHE_DIR": "/j"}) is None
    assert compilation_cache_dir({"JAX_COMPILATION_CACHE_DIR": "/j", "JAXSCALE_CACHE_DIR": "/o"}) == "/o"


def test_command_line_setup_writes_compiled_programs_to_the_cache(tmp_path):
    cache = tmp_path / "xla"
    code = ("from jaxscale.cli._main import _setup_jax; _setup_jax(); import jax, jax.numpy as jnp; "
            "print(float(jax.jit(lambda x: jnp.sin(x) + 1.0)(1.0)))")
    env = dict(os.environ, JAXSCALE_CACHE_DIR=str(cache), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert abs(float(out.stdout.split()[-1]) - 1.8414709848078965) < 1e-12
    assert any(p.name.endswith("-cache") for p in cache.iterdir())


def test_small_loop_threshold_read_from_the_backend_options():
    key = "xla_cpu_small_while_loop_byte_threshold"
    assert small_loop_threshold("") is None
    assert small_loop_threshold("--xla_cpu_use_fusion_emitters=false") is None
    assert small_loop_threshold(f"--xla_backend_extra_options={key}=1000000000") == 1000000000
    # one entry of the option's comma-separated list, among other flags
    assert small_loop_threshold(f"--xla_dump_to=/tmp/x --xla_backend_extra_options=a=1,{key}=0,b=2") == 0
    assert small_loop_threshold(f"--xla_backend_extra_options={key}=big") == 2**62
    assert small_loop_threshold(f'--xla_backend_extra_options="{key}=7,b=1"') == 7  # quoted in a shell file
    # a flag of another name that ends with the option's text is not it
    assert small_loop_threshold(f"--my_{key}=5") is None
