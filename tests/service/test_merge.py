"""The arrival check: the IMU must advance; repeated stamps are duplicates; a measurement older
than its sensor's newest one is counted out of order but still goes on to the live feed."""

from surveynav.service.merge import ArrivalCheck, Outcome


def test_imu_must_advance_and_duplicates_are_dropped():
    m = ArrivalCheck("imu")
    assert m.push("imu", 1.00) is Outcome.ACCEPTED
    assert m.push("imu", 1.01) is Outcome.ACCEPTED
    assert m.push("imu", 1.01) is Outcome.DUPLICATE
    assert m.push("imu", 1.005) is Outcome.LATE  # the engine cannot step back
    assert m.push("imu", 1.02) is Outcome.ACCEPTED
    c = m.counters
    assert (c.accepted, c.duplicate, c.late, c.out_of_order) == (3, 1, 1, 0)


def test_measurements_out_of_order_are_counted_and_passed_on():
    m = ArrivalCheck("imu")
    assert m.push("wheel", 2.0) is Outcome.ACCEPTED
    assert m.push("wheel", 1.98) is Outcome.ACCEPTED  # older: the feed puts it in its place
    assert m.push("wheel", 2.0) is Outcome.DUPLICATE  # same stamp as the newest
    assert m.push("wheel", 2.02) is Outcome.ACCEPTED
    assert m.counters.out_of_order == 1 and m.counters.duplicate == 1
    m.refused()  # the feed found the last one behind its window
    assert m.counters.late == 1 and m.counters.accepted == 2
