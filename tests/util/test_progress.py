from jaxscale._util.progress import bar


def test_bar_fills_with_the_work_done():
    assert bar(0, 4, width=4) == "[----] 0/4"
    assert bar(2, 4, width=4) == "[##--] 2/4"
    assert bar(4, 4, width=4) == "[####] 4/4"
    assert bar(9, 4, width=4) == "[####] 4/4"  # clipped
    assert bar(1, 0, width=2) == "[##] 1/1"  # an empty total counts as one
