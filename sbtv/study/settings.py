"""A study's ``[envelope]`` table as :class:`sbtv.problem.envelope.EnvelopeSettings`: below
both the schema (which validates the table) and the optimiser (which computes envelopes with
it), so neither imports the other for it."""

from __future__ import annotations

from typing import Any

from sbtv.problem.envelope import EnvelopeSettings

CASE_ENVELOPE_KEYS = ("friction_bracket",)
"""``[envelope]`` keys that ask the case for more than its envelope (not settings of
:class:`sbtv.problem.envelope.EnvelopeSettings`)."""


def envelope_settings(given: dict[str, Any], **kw: Any) -> EnvelopeSettings:
    """The :class:`EnvelopeSettings` of a study's ``[envelope]`` keys ``given`` (the case
    keys :data:`CASE_ENVELOPE_KEYS` left out), with ``kw`` set besides."""
    return EnvelopeSettings(**{k: v for k, v in given.items()
                               if k not in CASE_ENVELOPE_KEYS}, **kw)
