"""Bad input gets a ValueError naming the field and the index."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Scene, Shield


def _scene(**overrides: object) -> Scene:
    kwargs: dict[str, object] = {
        "speed_mps": [10.0, 12.0, 8.0],
        "controlled": [True, True, False],
        "pairs": [[0, 1], [1, -1]],
        "gap_m": [20.0, 50.0],
    }
    kwargs.update(overrides)
    return Scene(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"speed_mps": [10.0, np.nan, 8.0]}, r"speed_mps\[1\]"),
        ({"speed_mps": [10.0, 12.0, -1.0]}, r"speed_mps\[2\]"),
        ({"gap_m": [20.0, -0.5]}, r"gap_m\[1\]"),
        ({"gap_m": [np.inf, 3.0]}, r"gap_m\[0\]"),
        ({"gap_m": [20.0]}, r"gap_m must have shape \(2,\)"),
        ({"pairs": [[0, 3], [1, -1]]}, r"pairs\[0, 1\] = 3"),
        ({"pairs": [[0, 1], [5, -1]]}, r"pairs\[1, 0\] = 5"),
        ({"pairs": [[0, 1], [1, 1]]}, r"pairs\[1\] = \(1, 1\) follows itself"),
        ({"pairs": [[0, 1, 2]]}, r"pairs must have shape \(M, 2\)"),
        ({"controlled": [True, False]}, r"controlled must have shape \(3,\)"),
        ({"speed_mps": [[1.0, 2.0]]}, r"speed_mps must be 1-D"),
        ({"vehicle_ids": ["a", "b"]}, r"vehicle_ids has 2 names for 3 vehicles"),
    ],
)
def test_scene_errors_name_field_and_index(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _scene(**overrides)


def test_vehicle_id_appears_in_message() -> None:
    with pytest.raises(ValueError, match=r"speed_mps\[1\] = nan \('av_7'\)"):
        _scene(speed_mps=[1.0, np.nan, 2.0], vehicle_ids=["h_0", "av_7", "h_2"])


@pytest.mark.parametrize(
    ("accel", "risk", "message"),
    [
        ([0.0, np.nan, 0.0], [0.1, 0.1, 0.1], r"accel_mps2\[1\]"),
        ([0.0, 0.0, 0.0], [0.1, 1.5, 0.1], r"risk\[1\] = 1.5"),
        ([0.0, 0.0, 0.0], [-0.1, 0.5, 0.1], r"risk\[0\] = -0.1"),
        ([0.0, 0.0], [0.1, 0.1, 0.1], r"accel_mps2 must have shape \(3,\)"),
        ([0.0, 0.0, 0.0], [np.nan, 0.1, 0.1], r"risk\[0\]"),
    ],
)
def test_filter_errors(accel: list[float], risk: list[float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Shield().filter(_scene(), accel_mps2=np.array(accel), risk=np.array(risk))


def test_uncontrolled_entries_are_ignored() -> None:
    out = Shield().filter(
        _scene(), accel_mps2=np.array([0.0, 0.0, np.nan]), risk=np.array([0.0, 0.0, 7.0])
    )
    assert np.all(np.isfinite(out.accel_mps2)) and out.accel_mps2[2] == 0.0


def test_unknown_backend_lists_the_available_ones() -> None:
    with pytest.raises(ValueError, match="osqp"):
        Shield(backend="no-such-solver")
