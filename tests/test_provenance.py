"""Provenance of result files: the machine text."""
import platform

from cruisefmu.provenance import machine


def test_machine_is_the_platform_text_of_the_standard_library():
    """The record names the machine as platform.platform() does (without its subprocess)."""
    assert machine() == platform.platform()
