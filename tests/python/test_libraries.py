"""The module is the core alone: importing it and reading a file loads
neither Embree, TBB nor OpenImageIO (as `sprune info` does not)."""

import sprune


def loaded_libraries():
    with open("/proc/self/maps") as maps:
        return {line.split()[-1] for line in maps if ".so" in line}


def test_no_renderer_libraries(opened):
    assert len(opened) > 0
    heavy = [path for path in loaded_libraries()
             if any(name in path for name in ("libembree", "libtbb", "libOpenImageIO"))]
    assert heavy == [], heavy
    assert any("sprune" in path for path in loaded_libraries()), sprune.__file__
