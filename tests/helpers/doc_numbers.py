"""A section of the docs that a benchmark writes, compared with the code's text of it now
(tests/test_accuracy_doc.py, tests/test_exchange_doc.py): the same words, and each number
within one unit of its last printed digit."""
from __future__ import annotations

import re

NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)?")


def unit_of_last_digit(text: str) -> float:
    mantissa, _, exponent = text.lstrip("-").partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def assert_same_numbers(doc: str, now: str) -> None:
    """``doc`` (the section in the docs) and ``now`` (the code's) agree: the text with every
    number masked is the same, every number within one unit of its last digit in ``doc``."""
    assert NUMBER.sub("#", now).strip() == NUMBER.sub("#", doc).strip()
    for old, new in zip(NUMBER.findall(doc), NUMBER.findall(now)):
        assert abs(float(old) - float(new)) <= 1.0001 * unit_of_last_digit(old), (old, new)
