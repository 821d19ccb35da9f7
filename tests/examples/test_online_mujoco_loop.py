"""``examples/03_online_mujoco_loop.py``: the compiled step driving MuJoCo's simulation."""

import importlib.util
import pathlib

import numpy as np
import pytest

EXAMPLE = pathlib.Path(__file__).parents[2] / "examples" / "03_online_mujoco_loop.py"


@pytest.mark.slow  # ~40 s: compiles the RP step with torque rows and the look-ahead
def test_the_loop_keeps_the_limits_on_its_reference_and_stops_when_asked(capsys):
    spec = importlib.util.spec_from_file_location("online_mujoco_loop", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    out = example.main(duration=4.0)
    worst = out["worst"]
    # the scaler's reference keeps every limit (1e-9: rounding of the sampled signals)
    for name in ("q̇", "q̈", "q⃛", "τ (model)", "τ̇ (model)"):
        assert worst[name] <= 1.0 + 1e-9, (name, worst[name])
    # the operator asked for 2.5 from t = 1.5 s, more than the limits allow: u lags u_d there;
    # after the stop at t = 3 s the scaler catches up and halts at where u_d stopped. Measured:
    # u goes 1.2e-3 past it (the filter brakes for the S⁻ it sees, which shrinks ahead).
    t, u, u_d = out["t"], out["u"], out["u_d"]
    assert np.max((u_d - u)[(t > 1.5) & (t < 3.0)]) > 0.05
    assert abs(u[-1] - u_d[-1]) < 5e-3 and abs(u[-1] - u[-100]) < 1e-9
    assert "step call: median" in capsys.readouterr().out
