"""make_protocol: every registered name gives its protocol; wrong names and models are clear errors."""

from __future__ import annotations

import pytest

from telearm.protocols import PROTOCOLS, make_protocol


def test_every_name_makes_the_protocol_of_that_name() -> None:
    for name in PROTOCOLS:
        if name.startswith("dynamixel"):
            pytest.importorskip("dynamixel_sdk", reason="the dynamixel extra is not installed")
        assert make_protocol(name).name == name


def test_wrong_names_and_models_are_refused_with_what_is_known() -> None:
    with pytest.raises(ValueError, match=r"^unknown protocol 'dmx'; known: telearm-ascii, ssc32, maestro"):
        make_protocol("dmx")
    with pytest.raises(ValueError, match=r"^protocol 'ssc32' has no servo models \(got model 'MX-28'\)$"):
        make_protocol("ssc32", "MX-28")
