"""FormatError's three parts and the excerpt of offending text it quotes."""

from __future__ import annotations

from telearm.formats.errors import FormatError, shorten


def test_message_is_file_place_expected_and_found() -> None:
    e = FormatError("a/b.txt", "line 41", '4 numbers "x y z confidence"', "3")
    assert str(e) == 'a/b.txt line 41: expected 4 numbers "x y z confidence", found 3'
    assert (e.path, e.where, e.expected, e.found) == ("a/b.txt", "line 41", '4 numbers "x y z confidence"', "3")
    assert isinstance(e, ValueError)


def test_excerpts_are_stripped_quoted_and_cut_at_40_characters() -> None:
    assert shorten("  up \n") == "'up'"
    forty = "x" * 40
    assert shorten(forty) == repr(forty)
    assert shorten(forty + "y") == repr("x" * 37 + "...")  # 40 characters with the ellipsis
    assert shorten("abcdefgh", limit=5) == "'ab...'"
