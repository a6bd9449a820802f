"""The fast constructors of the records made at sensor rate give the records' own objects."""

import dataclasses

import pytest

from surveynav import types
from surveynav.types import ImuSample, InnovationStats, NavMode, Solution, WheelTicks

CASES = [
    (types.new_imu_sample, ImuSample, (12.5, (1e-3, 2e-3, 3e-3), (0.1, 0.2, 9.8), 7)),
    (types.new_wheel_ticks, WheelTicks, (12.5, -1234)),
    (types.new_solution, Solution,
     (1.0, 0.5, 0.4, 10.0, (1.0, 2.0, 3.0), 0.1, 0.2, 0.3, (1.0, 1.1, 1.2), (2.0, 2.1, 2.2),
      (3.0, 3.1, 3.2), NavMode.DGPS_INS, 1e-3, 2e-3, 3e-3, (4.0, 4.1, 4.2), (5.0, 5.1, 5.2),
      (6.0, 6.1, 6.2), 0.7, (7.0, 7.1, 7.2), (8.0, 8.1, 8.2), InnovationStats(3, 1, 4, 1))),
]


@pytest.mark.parametrize("build, cls, args", CASES, ids=lambda c: getattr(c, "__name__", ""))
def test_a_fast_constructor_equals_the_constructor(build, cls, args):
    assert build is not cls  # the fast path is in use
    fast, slow = build(*args), cls(*args)
    assert type(fast) is cls and fast == slow and hash(fast) == hash(slow)
    assert [getattr(fast, f.name) for f in dataclasses.fields(cls)] == list(args)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.t = 2.0


def test_a_record_the_builder_no_longer_fits_gets_its_constructor():
    @dataclasses.dataclass(frozen=True, slots=True)
    class Other:
        t: float
        count: int
        extra: int = 0

    assert types._checked(types._wheel_ticks, Other) is Other
